"""
Results tables: HV mean ± std per problem and method, next to the published numbers.

Also each two-objective front's widest gap (:func:`gap_table`): how much of a concave stretch
a scalarization leaves unreached; and a training run's summary from its ``log.csv``
(:func:`run_summary`), with the time a shared machine cost taken out.

The published rows are the Hyper-MORL paper's (IJCAI 2024, Table 3): Hyper-MORL's
own nine runs, and PG-MORL and PD-MORL as the paper reports them, all at the paper's env-step
budget (``config/train/<problem>.yaml``).  They use the PGMORL protocol (undiscounted returns,
reference point 0); the protocol column says which protocol each row's numbers come from, and
only rows of the same protocol are comparable.
"""

from __future__ import annotations

import json
import statistics
from collections import defaultdict
from pathlib import Path

import numpy as np

from hypermorl_ros.core.preferences import default_num_prefs
from hypermorl_ros.core.training_log import read_training_log
from hypermorl_ros.evaluation.metrics import widest_gap

# problem -> method -> (HV mean, HV std) over 9 runs, reference point 0.
PAPER_HV: dict[str, dict[str, tuple[float, float]]] = {
    "MO-Swimmer-v2": {"Hyper-MORL": (2.883e4, 4.360e3), "PG-MORL": (2.60e4, 0.71e4),
                      "PD-MORL": (3.13e4, 0.14e4)},
    "MO-HalfCheetah-v2": {"Hyper-MORL": (5.533e6, 1.016e5), "PG-MORL": (5.75e6, 0.02e6),
                          "PD-MORL": (5.89e6, 0.01e6)},
    "MO-Walker2d-v2": {"Hyper-MORL": (5.368e6, 3.466e5), "PG-MORL": (4.41e6, 0.74e6),
                       "PD-MORL": (5.08e6, 0.23e6)},
    "MO-Ant-v2": {"Hyper-MORL": (7.490e6, 1.604e5), "PG-MORL": (5.79e6, 0.25e6),
                  "PD-MORL": (7.05e6, 1.13e6)},
    "MO-Hopper-v2": {"Hyper-MORL": (2.054e7, 5.643e5), "PG-MORL": (1.96e7, 0.17e7),
                     "PD-MORL": (5.84e6, 8.12e6)},
    "MO-Humanoid-v2": {"Hyper-MORL": (4.322e7, 4.166e6), "PG-MORL": (4.69e7, 0.29e7),
                       "PD-MORL": (1.66e7, 0.60e7)},
    "MO-Hopper-v3": {"Hyper-MORL": (3.580e10, 2.457e9), "PG-MORL": (3.31e10, 0.23e10),
                     "PD-MORL": (1.14e10, 1.24e10)},
}
# Mean wall time of the authors' Hyper-MORL runs (4x AMD EPYC 7702), seconds.
PAPER_WALL_TIME_S = {"MO-Swimmer-v2": 5551, "MO-HalfCheetah-v2": 16439,
                     "MO-Walker2d-v2": 18023, "MO-Hopper-v2": 26206, "MO-Ant-v2": 30447,
                     "MO-Hopper-v3": 52576, "MO-Humanoid-v2": 89075}


def paper_budget(problem: str) -> int:
    """Return the paper's env-step budget for a problem: the total of its training config."""
    from hypermorl_ros.training.config import default_config_path, load_config

    return load_config(default_config_path(problem)).total_steps


def load_results(path: str | Path) -> dict:
    """Return a results JSON, or the ``results.json`` inside a run folder."""
    path = Path(path)
    file = path / "results.json" if path.is_dir() else path
    if not file.is_file():
        hint = (f"; write one with hypermorl-evaluate --model {path} --out {file}"
                if path.is_dir() else "")
        raise FileNotFoundError(f"{file}: no results{hint}")
    try:
        results = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{file}: not a results JSON ({exc})") from None
    missing = [key for key in ("env_id", "hv") if key not in results]
    if missing:
        raise ValueError(f"{file}: not a hypermorl-evaluate report (no {', '.join(missing)})")
    results["source"] = str(path)
    return results


def protocol_of(results: dict) -> str:
    """Return the protocol name; reports from before protocols had names are PGMORL's."""
    protocol = results.get("protocol", "pgmorl")
    return "pgmorl" if protocol.startswith("pgmorl") else protocol


def _hv(mean: float, std: float, runs: int) -> str:
    """``mean ± std`` in one exponent format; a single run has no spread to show."""
    return f"{mean:.3e}" if runs == 1 else f"{mean:.3e} ± {std:.3e}"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return ""
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def distinct_runs(results: list[dict]) -> tuple[list[dict], list[str]]:
    """
    Keep one evaluation per model and protocol; return (kept, one line per dropped one).

    Two reports of the same model file (same ``model_sha256``) are one run, not two: the one
    on the larger preference grid stays (the paper's 200 / 406 over a quick check's 11).
    """
    def key(entry: dict) -> tuple[str, str]:
        return entry["model_sha256"], protocol_of(entry)

    best: dict[tuple[str, str], dict] = {}
    for entry in results:
        if entry.get("model_sha256") and (key(entry) not in best or entry.get("num_prefs", 0)
                                          > best[key(entry)].get("num_prefs", 0)):
            best[key(entry)] = entry
    kept = [e for e in results if not e.get("model_sha256") or best[key(e)] is e]
    dropped = [f"dropped {e.get('source', '?')} ({e.get('num_prefs')} preferences): the same "
               f"model as {best[key(e)].get('source', '?')} ({best[key(e)].get('num_prefs')} "
               f"preferences, sha256 {e['model_sha256'][:12]})"
               for e in results if not any(e is k for k in kept)]
    return kept, dropped


def _protocol_cell(entry: dict) -> str:
    """Return the protocol, with the grid size where it is not the evaluation's default."""
    protocol = protocol_of(entry)
    size, obj_dim = entry.get("num_prefs"), len(entry.get("objective_names") or ()) or 2
    return protocol if size in (None, default_num_prefs(obj_dim)) else \
        f"{protocol}, {size} prefs"


def _group_key(entry: dict) -> tuple[str, str, str]:
    """Return the row a result pools into: its problem, method and protocol (with grid)."""
    return entry["env_id"], entry.get("method", "Hyper-MORL"), _protocol_cell(entry)


def results_table(results: list[dict], paper_rows: bool = True) -> str:
    """
    Markdown: one row per (problem, method, protocol, grid), mean ± std (ddof 0) over runs.

    Pass the results through :func:`distinct_runs` first, so no model counts twice.
    """
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for entry in results:
        groups[_group_key(entry)].append(entry)
    header = ("| problem | method | protocol | HV mean ± std | runs | env steps | wall time |\n"
              "|---|---|---|---|---|---|---|")
    lines = [header]
    # The paper's problems in its order, then any other (a robot file's) by name.
    problems = sorted({key[0] for key in groups}, key=lambda p: (
        list(PAPER_HV).index(p) if p in PAPER_HV else len(PAPER_HV), p))
    for problem in problems:
        for (env_id, method, protocol), entries in sorted(groups.items()):
            if env_id != problem:
                continue
            hv = np.array([entry["hv"] for entry in entries])
            steps = {(entry.get("training") or {}).get("env_steps") for entry in entries}
            walls = [(entry.get("training") or {}).get("wall_time_s") for entry in entries]
            walls = [w for w in walls if w is not None]
            lines.append(
                f"| {env_id} | {method} | {protocol} | {_hv(hv.mean(), hv.std(), len(hv))} | "
                f"{len(hv)} | "
                f"{', '.join(f'{s:,}' for s in sorted(x for x in steps if x)) or ''} | "
                f"{_duration(float(np.mean(walls))) if walls else ''} |")
        if paper_rows and problem in PAPER_HV:
            budget = f"{paper_budget(problem):,}"
            for method, (mean, std) in PAPER_HV[problem].items():
                wall = _duration(PAPER_WALL_TIME_S[problem]) if method == "Hyper-MORL" else ""
                lines.append(f"| {problem} | {method} (paper) | pgmorl | {_hv(mean, std, 9)} | "
                             f"9 | {budget} | {wall} |")
    return "\n".join(lines)


def gap_table(results: list[dict]) -> str:
    """
    Markdown: each run's HV and its front's widest gap (two objectives), mean ± std per group.

    Runs are grouped by problem, method and protocol, as in :func:`results_table` (pass them
    through :func:`distinct_runs` first).  The gap is the Euclidean distance, in raw objective
    units, between the two neighbouring points of the front above the results' reference
    point that lie farthest apart.  "points below / above" count the evaluated points (one per
    preference for Hyper-MORL) whose first objective lands at or below the gap's lower end and
    at or above its upper end: where a scalarization piles them up.
    """
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for entry in results:
        groups[_group_key(entry)].append(entry)
    lines = ["| run | HV | non-dominated | widest gap | from | to | points below / above |",
             "|---|---|---|---|---|---|---|"]
    for (env_id, method, protocol), entries in groups.items():
        hvs, gaps = [], []
        for entry in entries:
            objectives = np.array(entry["objectives"], dtype=np.float64)
            try:
                gap, low, high = widest_gap(objectives.reshape(len(objectives), -1),
                                            entry.get("ref_point"))
            except ValueError as exc:
                raise ValueError(f"{entry['source']}: {exc}") from None
            hvs.append(entry["hv"])
            gaps.append(gap)
            below = int((objectives[:, 0] <= low[0]).sum())
            above = int((objectives[:, 0] >= high[0]).sum())
            lines.append(f"| {entry['source']} | {entry['hv']:.4e} | "
                         f"{entry['num_nondominated']} | {_number(gap)} | {_point(low)} | "
                         f"{_point(high)} | {below} / {above} |")
        if len(entries) > 1:
            lines.append(f"| {env_id}, {method}, {protocol}: mean ± std ({len(entries)} runs) | "
                         f"{_hv(np.mean(hvs), np.std(hvs), len(hvs))} | | "
                         f"{_number(np.mean(gaps))} ± {_number(np.std(gaps))} | | | |")
    return "\n".join(lines)


def _number(x: float) -> str:
    """Return ``x`` with thousands separators, or to 3 digits where it is small."""
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def _point(objectives: np.ndarray) -> str:
    return "(" + ", ".join(_number(x) for x in objectives) + ")"


# An iteration over this many times its stage's median was slowed by something else (a stop,
# other jobs on the cores); run_summary counts it at the median.
SLOW_ITERATION_FACTOR = 3.0


def run_summary(run: str | Path) -> str:
    """
    Summarize a training run from its ``log.csv``: steps, HV, clock, throughput, update size.

    The trainer's clock holds every pause and every slowdown from sharing the machine.  The
    clock with slowdowns taken out sums the iterations' rollout and update seconds, counting
    each iteration over ``SLOW_ITERATION_FACTOR`` x its stage's median at that median.  It
    takes out stops and heavy sharing, not a mild or stage-long slowdown (which moves the
    median itself), so it is an upper bound on what the run would have taken alone.
    """
    rows = read_training_log(run)
    try:
        return _summary(rows)
    except ValueError as exc:  # a number the log cannot hold
        raise ValueError(f"{run}: {exc}") from None


def _summary(rows: list[dict[str, str]]) -> str:
    timed = [row for row in rows if row.get("rollout_s")]
    if not timed:
        raise ValueError("no training iterations logged yet")
    seconds: dict[str, list[float]] = defaultdict(list)
    rates: dict[str, list[float]] = defaultdict(list)
    updates: dict[str, list[tuple[float, float]]] = defaultdict(list)  # (clip fraction, KL)
    for row in timed:
        seconds[row["stage"]].append(float(row["rollout_s"]) + float(row["update_s"]))
        rates[row["stage"]].append(float(row["steps_per_s"]))
        if row.get("clip_fraction") and row.get("approx_kl"):
            updates[row["stage"]].append((float(row["clip_fraction"]), float(row["approx_kl"])))
    alone, slow = 0.0, 0
    for times in seconds.values():
        median = statistics.median(times)
        alone += sum(median if t > SLOW_ITERATION_FACTOR * median else t for t in times)
        slow += sum(t > SLOW_ITERATION_FACTOR * median for t in times)
    stage_names = {"warmup": "warm-up", "psl": "PSL"}
    clock = float(rows[-1]["wall_time_s"])
    lines = [f"env steps            {int(rows[-1]['env_steps']):,} ("
             + " + ".join(f"{len(t)} {stage_names.get(s, s)}" for s, t in seconds.items())
             + " iterations)"]
    evaluated = [row for row in rows if row.get("hv") and np.isfinite(float(row["hv"]))]
    if evaluated:
        last = evaluated[-1]
        peak = max(evaluated, key=lambda row: float(row["hv"]))
        for label, row in (("last HV", last), ("peak HV", peak)):
            lines.append(f"{label:20} {float(row['hv']):.5e} at "
                         f"{stage_names.get(row['stage'], row['stage'])} iteration "
                         f"{row['iteration']} (the trainer's evaluation)")
    lines += [f"trainer clock        {clock:,.0f} s ({clock / 3600:.2f} h)",
              f"slowdowns taken out  {alone:,.0f} s ({alone / 3600:.2f} h): {slow} "
              f"iteration{'' if slow == 1 else 's'} over {SLOW_ITERATION_FACTOR:g}x their "
              "stage's median counted at it",
              "median throughput    " + ", ".join(
                  f"{statistics.median(r):,.0f} env steps/s in {stage_names.get(s, s)}"
                  for s, r in rates.items())]
    if updates:  # how far the updates moved the policy: the share of samples clipped, and KL
        lines.append("median PPO update    " + ", ".join(
            f"clip fraction {statistics.median(c for c, _ in u):.3f} and approx. KL "
            f"{statistics.median(k for _, k in u):.4f} in {stage_names.get(s, s)}"
            for s, u in updates.items()))
    return "\n".join(lines)
