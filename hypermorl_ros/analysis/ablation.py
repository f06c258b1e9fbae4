"""The paper's two ablations (§5.4): the hypernet's reduced dimension d, and the warm-up α.

    hypermorl-ablation --study d --env MO-Swimmer-v2 --total-steps 2000000 --out runs/abl-d
                       [--values 1 2 3 5 10 20] [--seeds 470241 ...] [--eval-num-prefs N]

Each (value, seed) is an ordinary training run with the problem's paper config, the budget
given and one setting changed, in ``OUT/<study>=<value>/seed=<seed>``.  Finished runs are kept
and interrupted ones resumed, so the driver can be stopped and started again.  At the end it
prints (and writes to ``OUT/ablation.md``, ``OUT/ablation.png``) the final HV per value as mean
± std over seeds, and the percentage against the reference value: the hypervolume improvement
percentage HVIP = (HV_α − HV_α=0) / HV_α=0 · 100 of the paper for α, and the change against
the default d = 10 for d.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hypermorl_ros.cli.common import fail, strip_ros_args

STUDIES = {
    # study -> (config field, values in the paper, reference value of the percentage)
    "d": ("hypernet_dim", [1, 2, 3, 5, 10, 20], 10),
    "alpha": ("warmup_fraction", [0.0, 0.05, 0.1, 0.15, 0.2], 0.0),
}


def run_folder(out: Path, study: str, value: float, seed: int) -> Path:
    return out / f"{study}={value:g}" / f"seed={seed}"


def train_one(config, folder: Path, quiet: bool) -> float:
    """Train (or resume, or just read) one run; returns its final HV."""
    from hypermorl_ros.cli.train import ProgressReporter
    from hypermorl_ros.analysis.plots import read_hv_curve
    from hypermorl_ros.training.trainer import Trainer

    if not (folder / "model.pt").is_file():
        resume = (folder / "checkpoint.pt").is_file()
        if not resume:  # killed before its first checkpoint: start that run over
            (folder / "log.csv").unlink(missing_ok=True)
        progress = ProgressReporter(quiet=quiet)
        trainer = Trainer(config, folder, resume=resume, on_iteration=progress)
        progress.start(trainer)
        try:
            trainer.run()
        finally:
            progress.close()
    return float(read_hv_curve(folder)[1][-1])


def summarize(study: str, hv: dict[float, list[float]]) -> tuple[str, list[float], np.ndarray,
                                                                  np.ndarray]:
    """The Markdown table, and (values, means, stds) for the picture."""
    reference = STUDIES[study][2]
    values = sorted(hv)
    means = np.array([np.mean(hv[v]) for v in values])
    stds = np.array([np.std(hv[v]) for v in values])
    base = np.mean(hv[reference]) if reference in hv else None
    label = "HVIP vs α = 0" if study == "alpha" else "vs d = 10"
    lines = [f"| {study} | runs | HV mean ± std | {label} |", "|---|---|---|---|"]
    for value, mean, std in zip(values, means, stds):
        change = f"{100 * (mean - base) / base:+.1f} %" if base else ""
        lines.append(f"| {value:g} | {len(hv[value])} | {mean:.4g} ± {std:.3g} | {change} |")
    return "\n".join(lines), values, means, stds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hypermorl-ablation", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", choices=sorted(STUDIES), required=True)
    parser.add_argument("--env", required=True, help="problem, e.g. MO-Swimmer-v2")
    parser.add_argument("--total-steps", type=int, required=True, help="budget of every run")
    parser.add_argument("--out", required=True)
    parser.add_argument("--values", type=float, nargs="+", help="default: the paper's")
    parser.add_argument("--seeds", type=int, nargs="+", default=[470241])
    parser.add_argument("--eval-num-prefs", type=int, default=None,
                        help="preferences of the trainer's evaluations (default 200 / 406)")
    parser.add_argument("--quiet", action="store_true", help="log lines instead of bars")
    args = parser.parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))

    from hypermorl_ros.training.config import ConfigError, default_config_path, load_config

    field, paper_values, _ = STUDIES[args.study]
    values = args.values or paper_values
    path = default_config_path(args.env)
    if path is None:
        fail(f"no paper config for {args.env!r}")
    out = Path(args.out)
    hv: dict[float, list[float]] = {}
    try:
        for value in values:
            setting = int(value) if field == "hypernet_dim" else float(value)
            if field == "hypernet_dim" and (setting != value or setting < 1):
                raise ConfigError(f"d must be a positive integer, not {value:g}")
            for seed in args.seeds:
                config = load_config(path).replace(total_steps=args.total_steps, seed=seed,
                                                   eval_num_prefs=args.eval_num_prefs or 0,
                                                   **{field: setting})
                folder = run_folder(out, args.study, value, seed)
                print(f"== {args.study}={value:g} seed={seed} -> {folder}", flush=True)
                hv.setdefault(value, []).append(train_one(config, folder, args.quiet))
    except (ConfigError, ValueError) as exc:
        fail(str(exc).splitlines()[0])
    except KeyboardInterrupt:
        print(f"interrupted: run the same command again to continue ({out})", file=sys.stderr)
        return 130
    table, xs, means, stds = summarize(args.study, hv)
    print(f"\n{args.env}, {args.total_steps:,} env steps per run\n\n{table}")
    (out / "ablation.md").write_text(f"{args.env}, {args.total_steps:,} env steps per run\n\n"
                                     f"{table}\n")
    from hypermorl_ros.analysis.plots import ablation_figure, save

    save(ablation_figure(args.study, xs, means, stds, args.env), out / "ablation.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
