"""
``hypermorl-sweep`` on a real two-node Ray cluster: placement, a killed trial, Ctrl-C, resume.

The trials are tiny Swimmer runs (a few seconds each); what is tested is the sweep around
them: one trial per node, a trial whose worker process is SIGKILLed reported while the other
goes on, Ctrl-C stopping the rest at a checkpoint, the same command finishing both from
their checkpoints, and the killed trial's model equal to a plain ``hypermorl-train`` run's.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ray_cluster import two_node_cluster

from hypermorl_ros.core.training_log import read_training_log

pytestmark = pytest.mark.ray

pytest.importorskip("ray")
SWEEP = str(Path(sys.executable).parent / "hypermorl-sweep")
# 32,768 steps: 9 warm-up iterations of 4 envs x 128 steps, then PSL iterations of 6
# preferences x 512 steps, a fraction of a second each.
BUDGET = 4 * 512 + 10 * 6 * 512
TINY = ["--total-steps", str(BUDGET), "--set", "num_steps=128",
        "--set", "num_minibatches=4", "--set", "ppo_epochs=2",
        "--set", "eval_num_prefs=4", "--set", "eval_interval=20"]


def _rows(folder: Path) -> list[dict]:
    return read_training_log(folder) if (folder / "log.csv").is_file() else []


def _nodes(log: Path) -> list[str]:
    """Return the node of each "running on" line of a sweep's output, in order."""
    return re.findall(r"\] running on node (\w+)", log.read_text())


def _wait(condition, timeout: float, what: str, log: Path) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}; sweep output:\n{log.read_text()}")


@pytest.fixture(scope="module")
def cluster():
    with two_node_cluster() as running:
        yield running


@pytest.mark.slow
def test_a_sweep_across_two_nodes_survives_a_killed_trial_and_ctrl_c(cluster,
                                                                     tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    trials = [out / "MO-Swimmer-v2" / f"seed={seed}" for seed in (0, 1)]
    command = [SWEEP, "--problem", "MO-Swimmer-v2", "--seeds", "2", "--out", str(out),
               "--ray", cluster.address, "--progress-every", "1", *TINY]
    first = tmp_path / "first.log"
    sweep = cluster.start(*command, log=first)
    _wait(lambda: all(len(_rows(t)) >= 3 for t in trials) and len(_nodes(first)) == 2, 180,
          "both trials to run and their nodes to be reported", first)
    # One trial per node: each node has one CPU and each trial holds one.
    assert len(set(_nodes(first))) == 2, first.read_text()

    # Freeze both trials, so that neither can finish while the test acts (on a fast machine
    # a trial lasts seconds); kill the older one's process, thaw the other: it goes on.
    runners = cluster.run("pgrep", "-f", "ray::TrialRunner").stdout.split()
    assert len(runners) == 2, runners
    assert cluster.run("kill", "-STOP", *runners).returncode == 0
    victim, other = sorted(runners, key=int)
    assert cluster.run("kill", "-9", victim).returncode == 0
    _wait(lambda: "FAILED: its worker process died" in first.read_text(), 60,
          "the killed trial to be reported", first)
    failed = re.findall(r"\[MO-Swimmer-v2/seed=(\d)\] FAILED", first.read_text())
    assert len(failed) == 1
    survivor = trials[1 - int(failed[0])]
    rows_before = len(_rows(survivor))
    assert cluster.run("kill", "-CONT", other).returncode == 0
    _wait(lambda: len(_rows(survivor)) > rows_before, 60, "the other to go on", first)

    cluster.interrupt(sweep)   # Ctrl-C: the survivor stops at its next checkpoint
    assert sweep.wait(timeout=120) == 130, first.read_text()
    text = first.read_text()
    assert "stopping: every trial ends after its next checkpoint" in text
    assert re.search(r"stopped \(stopped at iteration \d+ \((warmup|psl)\), \d+ env steps, "
                     r"checkpointed\)", text), text
    stopped_at = [len(_rows(t)) for t in trials]
    assert not any((t / "results.json").exists() for t in trials)

    # The same command again: both resume from their checkpoints and finish.
    again = cluster.run(*command, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("partial ->") == 2
    assert "2 of 2 trials finished, 0 failed" in again.stdout
    assert re.search(r"\| MO-Swimmer-v2 \| Hyper-MORL \| pgmorl, 4 prefs \| .* \| 2 \|",
                     again.stdout), again.stdout
    for trial, before in zip(trials, stopped_at):
        rows = _rows(trial)
        assert len(rows) > before
        iterations = [(row["stage"], int(row["iteration"])) for row in rows
                      if row["hv"] == "" and row["eval_objectives"] == ""]
        assert len(iterations) == len(set(iterations))  # resumed, no iteration twice
        results = json.loads((trial / "results.json").read_text())
        assert results["training"]["env_steps"] == int(rows[-1]["env_steps"]) <= BUDGET
        assert results["model_sha256"] and results["num_prefs"] == 4

    # A trial is an ordinary run: the killed-and-resumed trial's model is the one a plain,
    # uninterrupted ``hypermorl-train`` of the same problem, seed and options writes.
    plain = tmp_path / "plain"
    train = [str(Path(SWEEP).with_name("hypermorl-train")), "--problem", "MO-Swimmer-v2",
             "--seed", failed[0], "--out", str(plain), "--quiet", "--set", "sim_threads=1", *TINY]
    done = subprocess.run(train, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (plain / "model.safetensors").read_bytes() == (
        trials[int(failed[0])] / "model.safetensors").read_bytes()


def test_an_unreachable_cluster_is_a_one_line_error_within_seconds(tmp_path: Path) -> None:
    for address, words in (("127.0.0.1:1", "cannot reach the Ray cluster at 127.0.0.1:1"),
                           ("6379", "is not HOST:PORT or auto")):
        started = time.monotonic()
        done = subprocess.run([SWEEP, "--problem", "MO-Swimmer-v2", "--seeds", "1", "--out",
                               str(tmp_path / "s"), "--ray", address, *TINY],
                              capture_output=True, text=True, timeout=60)
        assert time.monotonic() - started < 20
        assert done.returncode == 2 and words in done.stderr.strip().splitlines()[-1], (
            done.stderr)
        assert "Traceback" not in done.stderr


def test_bad_sweep_options_are_one_line_errors(tmp_path: Path) -> None:
    from hypermorl_ros.training.config import ConfigError, parse_overrides
    from hypermorl_ros.training.sweep import plan_trials

    for items, words in ((["ppo_epoch=5"], "unknown option(s) ppo_epoch"),
                         (["ppo_epochs"], "is not KEY=VALUE"),
                         (["clip=wide"], "clip must be a number"),
                         (["ppo_epochs=-1"], "--set: ppo_epochs must be in [1, inf), not -1")):
        with pytest.raises(ConfigError, match=re.escape(words)):
            plan_trials(["MO-Swimmer-v2"], [3], tmp_path, 1000,
                        parse_overrides(items, "--set"))
    with pytest.raises(ConfigError, match="too small for one Pareto-set-learning iteration"):
        plan_trials(["MO-Swimmer-v2"], [3], tmp_path, 10)
    with pytest.raises(ConfigError, match="unknown problem 'MO-Nothing-v0'"):
        plan_trials(["MO-Nothing-v0"], [3], tmp_path)
    # On the command line: a folder started with other options is refused, in one line.
    folder = tmp_path / "s" / "MO-Swimmer-v2" / "seed=3"
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text("env_id: MO-Swimmer-v2\ntotal_steps: 5\nseed: 3\n")
    done = subprocess.run([SWEEP, "--problem", "MO-Swimmer-v2", "--seed", "3", "--out",
                           str(tmp_path / "s"), *TINY], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "was started with another config" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


SMALL_RUN = """env_id: MO-Swimmer-v2
total_steps: 10000
num_steps: 128
num_minibatches: 4
ppo_epochs: 2
eval_num_prefs: 4
eval_interval: 5
seed: 3
"""


@pytest.mark.slow
def test_one_run_simulated_across_two_nodes_learns_the_same_model(cluster,
                                                                  tmp_path: Path) -> None:
    config = tmp_path / "small.yaml"
    config.write_text(SMALL_RUN)
    train = str(Path(sys.executable).parent / "hypermorl-train")
    local = subprocess.run([train, "--config", str(config), "--out", str(tmp_path / "local"),
                            "--quiet"], capture_output=True, text=True, timeout=300)
    assert local.returncode == 0, local.stderr
    spread = cluster.run(train, "--config", str(config), "--out", str(tmp_path / "ray"),
                         "--quiet", "--ray", cluster.address, timeout=600)
    assert spread.returncode == 0, spread.stderr
    # One shard per node, for the warm-up's 4 envs and for PSL's 24.
    placements = re.findall(r"ray: (\d+) envs of MO-Swimmer-v2 in 2 shard\(s\) on node\(s\) "
                            r"(\w+), (\w+)", spread.stderr)
    assert [count for count, *_ in placements] == ["4", "24"], spread.stderr
    assert all(a != b for _, a, b in placements)
    assert (tmp_path / "local" / "model.safetensors").read_bytes() == (
        tmp_path / "ray" / "model.safetensors").read_bytes()
