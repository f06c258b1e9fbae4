"""Pictures, results tables and the ablation driver, through their command-line tools."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.core.training_log import LOG_FIELDS
from hypermorl_ros.shipped import shipped_model_path
from hypermorl_ros.analysis.plots import front_figure, learning_curve_figure, save, tsne_embedding
from hypermorl_ros.analysis.report import PAPER_HV, load_results, results_table
from paths import BIN
from process_helpers import evaluation_workers


def run(tool: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / tool), *args], capture_output=True, text=True,
                          timeout=timeout)


def fake_results(env_id: str, hv: float, method: str = "Hyper-MORL", m: int = 2) -> dict:
    prefs = evaluation_preferences(m, 6 if m == 3 else 5)
    return {"env_id": env_id, "method": method, "protocol": "pgmorl", "hv": hv,
            "num_nondominated": len(prefs), "preferences": prefs.tolist(),
            "objectives": (prefs * 100 + 1).tolist(), "objective_names": ["a", "b", "c"][:m],
            "training": {"env_steps": 1000, "wall_time_s": 120.0}}


def test_front_pictures_for_two_and_three_objectives(tmp_path: Path) -> None:
    for m, env_id in ((2, "MO-Swimmer-v2"), (3, "MO-Hopper-v3")):
        written = save(front_figure(fake_results(env_id, 1.0, m=m)), tmp_path / f"f{m}.png",
                       svg=True)
        assert [p.suffix for p in written] == [".png", ".svg"]
        assert all(p.stat().st_size > 5_000 for p in written)


def test_tsne_keeps_neighbouring_preferences_together() -> None:
    """θ on a smooth curve of ω: the embedding keeps grid neighbours closer than far pairs."""
    prefs = evaluation_preferences(2, 40)
    rng = np.random.default_rng(0)
    basis = rng.normal(size=(3, 300))
    thetas = np.stack([prefs[:, 0], prefs[:, 0] ** 2, np.sin(3 * prefs[:, 0])], 1) @ basis
    embedding = tsne_embedding(thetas, runs=2)
    steps = np.linalg.norm(np.diff(embedding, axis=0), axis=1)
    ends = np.linalg.norm(embedding[0] - embedding[-1])
    assert embedding.shape == (40, 2) and np.median(steps) < 0.2 * ends


def test_learning_curves_from_training_logs(tmp_path: Path) -> None:
    for seed, offset in ((1, 0.0), (2, 10.0)):
        run_dir = tmp_path / f"seed{seed}"
        run_dir.mkdir()
        with open(run_dir / "log.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=LOG_FIELDS, restval="")
            writer.writeheader()
            for i, step in enumerate((0, 100, 200)):
                writer.writerow({"stage": "psl", "iteration": i, "env_steps": step,
                                 "wall_time_s": i, "hv": step + offset})
                writer.writerow({"stage": "psl", "iteration": i, "env_steps": step + 50,
                                 "wall_time_s": i})
    figure = learning_curve_figure({"both": [tmp_path / "seed1", tmp_path / "seed2"]})
    line = figure.axes[0].lines[0]
    np.testing.assert_allclose(line.get_ydata(), [5.0, 105.0, 205.0])  # the mean of two runs
    result = run("hypermorl-report", "curves", f"a={tmp_path / 'seed1'}",
                 f"a={tmp_path / 'seed2'}", "--out", str(tmp_path / "curves.png"))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "curves.png").stat().st_size > 5_000
    missing = run("hypermorl-report", "curves", str(tmp_path / "nope"), "--out",
                  str(tmp_path / "x.png"))
    assert missing.returncode == 2 and "no log.csv" in missing.stderr


def test_results_table_groups_seeds_and_adds_the_paper(tmp_path: Path) -> None:
    entries = [fake_results("MO-Swimmer-v2", hv) for hv in (100.0, 300.0)]
    entries.append(fake_results("MO-Swimmer-v2", 50.0, method="PG-MORL (morl-baselines)"))
    table = results_table(entries)
    rows = {line.split(" | ")[1]: line for line in table.splitlines()[2:]}
    assert "2.000e+02 ± 1.000e+02 | 2 |" in rows["Hyper-MORL"]  # population std of 2 runs
    assert "| 5.000e+01 | 1 |" in rows["PG-MORL (morl-baselines)"]
    mean, std = PAPER_HV["MO-Swimmer-v2"]["PD-MORL"]
    assert f"{mean:.3e} ± {std:.3e}" in rows["PD-MORL (paper)"]
    assert "12,000,000" in rows["Hyper-MORL (paper)"] and "1.54 h" in rows["Hyper-MORL (paper)"]
    paths = []
    for i, entry in enumerate(entries):
        paths.append(tmp_path / f"r{i}.json")
        paths[-1].write_text(json.dumps(entry))
    result = run("hypermorl-report", "table", *map(str, paths), "--out",
                 str(tmp_path / "table.md"))
    assert result.returncode == 0 and result.stdout.strip() == table
    (tmp_path / "bad.json").write_text("{not json")
    for bad, message in ((tmp_path / "bad.json", "not a results JSON"),
                         (tmp_path, "hypermorl-evaluate --model")):
        result = run("hypermorl-report", "table", str(bad))
        assert result.returncode == 2 and message in result.stderr
    with pytest.raises(ValueError, match="no env_id"):
        (tmp_path / "partial.json").write_text(json.dumps({"hv": 1.0}))
        load_results(tmp_path / "partial.json")


def test_gap_table_reports_each_front_and_the_spread(tmp_path: Path) -> None:
    """Each run's widest gap with its two ends, then mean ± std; bad input is one line."""
    runs = []
    # Run 1's (45, 45) is dominated: not a front point, but a preference below the gap.
    fronts = ([[0, 100], [10, 95], [60, 20], [100, 0]],
              [[0, 100], [40, 90], [50, 80], [45, 45], [100, 0]])
    for i, (hv, front) in enumerate(zip((10.0, 20.0), fronts)):
        entry = {**fake_results("MO-HalfCheetah-v2", hv), "ref_point": [0.0, 0.0],
                 "num_nondominated": 4, "objectives": front}
        runs.append(tmp_path / f"seed={i}.json")
        runs[-1].write_text(json.dumps(entry))
    result = run("hypermorl-report", "gaps", *map(str, runs))
    assert result.returncode == 0, result.stderr
    rows = result.stdout.strip().splitlines()[2:]
    # Run 0: (10, 95) -> (60, 20) is the widest, 90.1; run 1: (50, 80) -> (100, 0), 94.3.
    assert rows[0].endswith("| 1.0000e+01 | 4 | 90.1 | (10, 95) | (60, 20) | 2 / 2 |")
    assert rows[1].endswith("| 2.0000e+01 | 4 | 94.3 | (50, 80) | (100, 0) | 4 / 1 |")
    assert rows[2] == ("| MO-HalfCheetah-v2, Hyper-MORL, pgmorl: mean ± std (2 runs) | "
                       "1.500e+01 ± 5.000e+00 | | 92.2 ± 2.1 | | | |")
    (tmp_path / "three.json").write_text(json.dumps(fake_results("MO-Hopper-v3", 1.0, m=3)))
    result = run("hypermorl-report", "gaps", str(tmp_path / "three.json"))
    assert result.returncode == 2 and "three.json: a front's widest gap needs 2 objectives" \
        in result.stderr


def test_run_summary_counts_slowed_iterations_at_their_median(tmp_path: Path) -> None:
    """A stop inside an iteration shows in the clock; the summary takes it out."""
    (tmp_path / "run").mkdir()
    with open(tmp_path / "run" / "log.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=["stage", "iteration", "env_steps",
                                                    "wall_time_s", "rollout_s", "update_s",
                                                    "steps_per_s", "clip_fraction",
                                                    "approx_kl", "hv"])
        writer.writeheader()
        clock, steps = 0.0, 0
        # warm-up: 1 + 1 s each, one of them stopped for 100 s; PSL: 3 + 1 s each.
        for stage, iteration, rollout, update, hv in (
                ("warmup", 1, 1, 1, ""), ("warmup", 2, 101, 1, ""), ("warmup", 3, 1, 1, ""),
                ("psl", 1, 3, 1, "5.0"), ("psl", 2, 3, 1, "7.0"), ("psl", 3, 3, 1, "6.0")):
            clock, steps = clock + rollout + update, steps + 100
            writer.writerow({"stage": stage, "iteration": iteration, "env_steps": steps,
                             "wall_time_s": clock, "rollout_s": rollout, "update_s": update,
                             "steps_per_s": 100 / (rollout + update),
                             "clip_fraction": {"warmup": 0.1, "psl": 0.3}[stage] + iteration / 100,
                             "approx_kl": {"warmup": 0.01, "psl": 0.05}[stage], "hv": hv})
        handle.write("psl,4,700,122,3,1,25,9.0")  # a row cut short by a kill: left out
    result = run("hypermorl-report", "summary", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "env steps            600 (3 warm-up + 3 PSL iterations)"
    assert lines[1].startswith("last HV              6.00000e+00 at PSL iteration 3")
    assert lines[2].startswith("peak HV              7.00000e+00 at PSL iteration 2")
    assert lines[3] == "trainer clock        118 s (0.03 h)"
    assert lines[4].startswith("slowdowns taken out  18 s (0.01 h): 1 iteration over 3x")
    assert lines[5] == "median throughput    50 env steps/s in warm-up, 25 env steps/s in PSL"
    assert lines[6] == ("median PPO update    clip fraction 0.120 and approx. KL 0.0100 in "
                        "warm-up, clip fraction 0.320 and approx. KL 0.0500 in PSL")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "log.csv").write_text("stage,iteration,env_steps,wall_time_s\n")
    result = run("hypermorl-report", "summary", str(tmp_path / "empty"))
    assert result.returncode == 2 and "no training iterations logged yet" in result.stderr
    for text, message in ((b"\x89PNG\r\n\x1a\n\xff", "can't decode"),
                          (b"epoch,loss\n1,0.5\n", "no stage, iteration, env_steps")):
        (tmp_path / "empty" / "log.csv").write_bytes(text)
        result = run("hypermorl-report", "summary", str(tmp_path / "empty"))
        assert result.returncode == 2 and "log.csv: not a training log" in result.stderr
        assert message in result.stderr


def test_results_table_orders_the_paper_problems_then_others_by_name() -> None:
    """The docs' table is regenerated and compared: its row order may not vary between runs."""
    names = ["quadruped", "MO-Hopper-v2", "arm", "MO-Swimmer-v2", "biped"]
    for order in (names, names[::-1]):
        table = results_table([fake_results(name, 1.0) for name in order], paper_rows=False)
        assert [line.split(" | ")[0].lstrip("| ") for line in table.splitlines()[2:]] == [
            "MO-Swimmer-v2", "MO-Hopper-v2", "arm", "biped", "quadruped"]


def test_results_table_never_pools_a_model_twice_or_two_grids(tmp_path: Path) -> None:
    """
    Count one run per model, and keep grid sizes apart.

    Before, an 11-preference check and the 200-preference result of the same model were
    pooled as "2 runs, mean ± std".
    """
    shipped = {**fake_results("MO-Swimmer-v2", 300.0), "num_prefs": 200, "model_sha256": "a" * 64}
    quick = {**fake_results("MO-Swimmer-v2", 100.0), "num_prefs": 11, "model_sha256": "a" * 64}
    other = {**fake_results("MO-Swimmer-v2", 200.0), "num_prefs": 11, "model_sha256": "b" * 64}
    paths = []
    for name, entry in (("shipped", shipped), ("quick", quick), ("other", other)):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(entry))
    result = run("hypermorl-report", "table", *map(str, paths), "--no-paper")
    assert result.returncode == 0, result.stderr
    rows = result.stdout.strip().splitlines()[2:]
    assert len(rows) == 2, result.stdout
    assert "| pgmorl | 3.000e+02 | 1 |" in rows[0]           # the shipped one, alone
    assert "| pgmorl, 11 prefs | 2.000e+02 | 1 |" in rows[1]  # another model, another grid
    assert result.stderr.strip().splitlines() == [
        f"dropped {paths[1]} (11 preferences): the same model as {paths[0]} (200 preferences, "
        "sha256 aaaaaaaaaaaa)"]


@pytest.mark.skipif(shipped_model_path("MO-Swimmer-v2") is None, reason="no shipped model")
@pytest.mark.slow
def test_evaluate_plots_and_tsne_of_a_shipped_model(tmp_path: Path) -> None:
    result = run("hypermorl-evaluate", "--model", str(shipped_model_path("MO-Swimmer-v2")),
                 "--out", str(tmp_path / "r.json"), "--prefs", "30", "--quiet",
                 "--plots", str(tmp_path))
    assert result.returncode == 0, result.stderr
    for name in ("front.png", "front.svg", "tsne.png"):
        assert (tmp_path / name).stat().st_size > 5_000, name
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["method"] == "Hyper-MORL" and report["training"]["env_steps"] > 11_000_000


def test_evaluate_rejects_a_model_for_another_env(tmp_path: Path, hopper_model) -> None:
    path = hopper_model.save(tmp_path / "m.pt")
    result = run("hypermorl-evaluate", "--model", str(path), "--problem", "MO-Swimmer-v2",
                 "--out", str(tmp_path / "r.json"))
    assert result.returncode == 2 and "MO-Hopper-v2" in result.stderr


@pytest.mark.slow
def test_ablation_driver_trains_resumes_and_tabulates(tmp_path: Path) -> None:
    """
    Two tiny d-ablation runs, the first stopped by a killed evaluation worker.

    The second call continues and finishes both; the third finds them finished and only
    tabulates.
    """
    args = ["--study", "d", "--problem", "MO-Swimmer-v2", "--total-steps", "60000",
            "--values", "1", "10", "--prefs", "8", "--out", str(tmp_path), "--quiet"]
    killed = subprocess.Popen([str(BIN / "hypermorl-ablation"), *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        # (the d = 1 run's first evaluation: 8 or more preferences go to the worker pool)
        workers = evaluation_workers(killed.pid, 2)
        signal.pidfd_send_signal(workers[0], signal.SIGKILL)
        for pidfd in workers:
            os.close(pidfd)
        _, err = killed.communicate(timeout=120)
    finally:
        killed.kill()
        killed.wait()
    assert killed.returncode == 2 and err.splitlines()[-1] == (
        "error: an evaluation worker process died; run the same command again to continue "
        f"({tmp_path})")
    first = run("hypermorl-ablation", *args)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr
    table = first.stdout[first.stdout.index("| d |"):].strip().splitlines()
    assert len(table) == 4 and table[3].startswith("| 10 | 1 |") and "+0.0 %" in table[3]
    for value in ("1", "10"):
        assert (tmp_path / f"d={value}" / "seed=470241" / "model.safetensors").is_file()
    again = run("hypermorl-ablation", *args)
    assert again.returncode == 0 and "psl" not in again.stdout  # nothing retrained
    assert again.stdout[again.stdout.index("| d |"):].strip().splitlines() == table
    assert (tmp_path / "ablation.png").is_file() and (tmp_path / "ablation.md").is_file()
    bad = run("hypermorl-ablation", "--study", "d", "--problem", "MO-Swimmer-v2",
              "--total-steps", "60000", "--values", "1.5", "--out", str(tmp_path / "b"))
    assert bad.returncode == 2 and "positive integer" in bad.stderr
