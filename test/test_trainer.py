"""
Real training on real MuJoCo at tiny budgets, and the trainer's command line.

The budgets are small (seconds to a minute of training), so these tests use shorter rollouts
and a larger learning rate than the paper; everything else is the real algorithm.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from hypermorl_ros.evaluation.evaluate import rollout_deterministic
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.training.config import TrainConfig
from hypermorl_ros.core.training_log import read_training_log
from hypermorl_ros.training.trainer import Trainer, TrainingStopped, start_from_warmup
from paths import BIN
from process_helpers import evaluation_workers, still_running


def _rows(run: Path) -> list[dict]:
    return read_training_log(run)


@pytest.mark.slow
def test_warmup_improves_and_psl_learns_the_trade_off(tmp_path: Path) -> None:
    warmup, psl, K = 20 * 1024, 20 * 6 * 1024, 6
    total = warmup + psl + 50
    config = TrainConfig(env_id="MO-Swimmer-v2", total_steps=total, num_steps=256,
                         num_minibatches=8, warmup_fraction=warmup / total + 1e-6,
                         warmup_lr=3e-4, psl_lr=3e-3, eval_num_prefs=10, eval_interval=10,
                         seed=0)
    trainer = Trainer(config, tmp_path)
    assert (trainer.warmup_iterations, trainer.psl_iterations, trainer.num_prefs) == (20, 20, K)
    model = trainer.run()

    rows = _rows(tmp_path)
    warm = [r for r in rows if r["stage"] == "warmup" and r["mean_reward"]]
    equal_pref = [np.mean([float(x) for x in r["mean_reward"].split()]) for r in warm]
    assert np.mean(equal_pref[-5:]) > np.mean(equal_pref[:5])

    prefs = np.array([[1.0, 0.0], [0.0, 1.0]])
    thetas = model.generate(prefs)
    assert np.abs(thetas[0] - thetas[1]).max() > 1e-3  # different policies
    result = rollout_deterministic("MO-Swimmer-v2", model.layout, thetas, model.obs_mean,
                                   model.obs_var)
    (speed_fast, energy_fast), (speed_frugal, energy_frugal) = result.objectives
    print("ω=(1,0):", result.objectives[0], "ω=(0,1):", result.objectives[1])
    # Energy efficiency is learned within these few iterations, speed barely starts to be:
    # the frugal policy is clearly more efficient, and each policy scores better on its own
    # preference than the other one does (ω·F summed over the two, the swap test).
    assert energy_frugal > energy_fast + 20.0
    assert speed_fast + energy_frugal > speed_frugal + energy_fast + 20.0

    hv_rows = [r for r in rows if r["hv"]]
    assert [int(r["iteration"]) for r in hv_rows] == [0, 10, 20]
    assert len(list((tmp_path / "evaluations").glob("psl_*.json"))) == 3
    assert (tmp_path / "tensorboard").is_dir()
    saved = HyperMORLModel.load(tmp_path / "model.safetensors", env_id="MO-Swimmer-v2")
    np.testing.assert_allclose(saved.generate(prefs), thetas)


SMALL = {"env_id": "MO-Swimmer-v2", "total_steps": 4 * 512 + 3 * 6 * 512 + 100,
         "num_steps": 128, "num_minibatches": 4, "ppo_epochs": 2, "eval_num_prefs": 4,
         "eval_interval": 2, "seed": 3}


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "hypermorl-train"), *args, "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for_rows(run: Path, count: int, process: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (run / "log.csv").exists() and len(_rows(run)) >= count:
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError("the run made no progress")


def _check_completed(run: Path) -> None:
    """Every iteration logged exactly once, and a valid final model."""
    warmup, psl = TrainConfig(**SMALL).iterations(obj_dim=2)
    assert warmup >= 3 and psl >= 2
    rows = [r for r in _rows(run) if r["rollout_s"]]
    keys = [(r["stage"], int(r["iteration"])) for r in rows]
    assert keys == ([("warmup", i) for i in range(1, warmup + 1)]
                    + [("psl", i) for i in range(1, psl + 1)])
    model = HyperMORLModel.load(run / "model.safetensors", env_id="MO-Swimmer-v2")
    assert model.training_config["total_steps"] == SMALL["total_steps"]


def _start_small_run(tmp_path: Path, rows: int) -> tuple[subprocess.Popen, Path]:
    """Start a small training run and wait until it has logged ``rows`` rows."""
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump(SMALL))
    run = tmp_path / "run"
    process = _start(["--config", str(config), "--out", str(run)])
    _wait_for_rows(run, rows, process)
    return process, run


@pytest.mark.slow
def test_sigkill_then_resume_completes(tmp_path: Path) -> None:
    """
    Kill a run in Pareto-set learning, resume it: the model is the uninterrupted run's.

    The kill also cuts the log's last row short: the resume leaves it out.
    """
    process, run = _start_small_run(tmp_path, rows=6)  # 3 warm-up rows, 2 evaluations, PSL 1
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert not (run / "model.safetensors").exists()
    assert any(row["stage"] == "psl" and row["rollout_s"] for row in _rows(run))
    with open(run / "log.csv", "a") as handle:
        handle.write("ps")  # a kill while the log's row is written leaves it cut short
    resumed = _start(["--out", str(run), "--resume"])
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    assert "done:" in out
    _check_completed(run)

    whole = _start(["--config", str(tmp_path / "small.yaml"), "--out", str(tmp_path / "whole")])
    _, err = whole.communicate(timeout=300)
    assert whole.returncode == 0, err
    whole = tmp_path / "whole" / "model.safetensors"
    assert (run / "model.safetensors").read_bytes() == whole.read_bytes()

    # The model it wrote evaluates with hypermorl-evaluate.
    results = tmp_path / "results.json"
    evaluate = subprocess.run([str(BIN / "hypermorl-evaluate"), "--model", str(run), "--out",
                               str(results), "--prefs", "5", "--quiet"],
                              capture_output=True, text=True, timeout=300)
    assert evaluate.returncode == 0, evaluate.stderr
    assert len(json.loads(results.read_text())["objectives"]) == 5


# The per-problem configs' float32 update, and with it every option that carries state or
# changes how a PSL iteration runs (the Hopper study's and the scalarization comparison's).
OPTION_RUNS = {
    "float32": {"update_dtype": "float32"},
    "reference-statistics-tchebycheff": {
        "update_dtype": "float32", "psl_statistics": "per-slot-normalized",
        "shared_noise": True, "scalarization": "tchebycheff"},
}


@pytest.mark.parametrize("name", sorted(OPTION_RUNS))
def test_option_runs_resume_exactly_and_save_float64(tmp_path: Path, name: str) -> None:
    """A run stopped in PSL and resumed ends as the uninterrupted one, bit for bit."""
    config = TrainConfig(**{**SMALL, **OPTION_RUNS[name]})
    whole = Trainer(config, tmp_path / "whole").run()
    assert whole.training_config["update_dtype"] == "float32"
    assert all(v.dtype == np.float64 for v in whole.hypernet.state_dict().values())

    psl_rows = []
    stopped = Trainer(config, tmp_path / "run",
                      stop_requested=lambda: stopped.stage == "psl" and stopped.iteration >= 1)
    with pytest.raises(TrainingStopped):
        stopped.run()
    Trainer(config, tmp_path / "run", resume=True,
            on_iteration=lambda row: psl_rows.append(row["stage"])).run()
    assert psl_rows and set(psl_rows) == {"psl"}
    assert ((tmp_path / "run" / "model.safetensors").read_bytes()
            == (tmp_path / "whole" / "model.safetensors").read_bytes())


def test_a_resume_keeps_a_stop_point_not_yet_reached(tmp_path: Path) -> None:
    """
    Stop at ``stop_after_psl`` after a resume that did not repeat it; train on once there.

    A fork from the run's warm-up is a run of its own and does not inherit the stop point.
    """
    config, run = TrainConfig(**SMALL), tmp_path / "run"
    interrupted = Trainer(config, run, stop_after_psl=2,
                          stop_requested=lambda: interrupted.iteration >= 1)
    with pytest.raises(TrainingStopped, match="stopped at iteration 1 \\(warmup\\)"):
        interrupted.run()
    with pytest.raises(TrainingStopped, match="stopped after PSL iteration 2"):
        Trainer(config, run, resume=True).run()
    assert not (run / "model.safetensors").exists()
    Trainer(config, run, resume=True).run()  # reached: on to the end of the budget
    assert (run / "model.safetensors").is_file()

    start_from_warmup(run, config, tmp_path / "fork")
    Trainer(config, tmp_path / "fork", resume=True).run()
    assert ((tmp_path / "fork" / "model.safetensors").read_bytes()
            == (run / "model.safetensors").read_bytes())


def test_how_often_a_run_is_scored_does_not_change_what_it_trains(tmp_path: Path) -> None:
    """A run resumed with another eval_interval trains the same θ network, bit for bit."""
    config = TrainConfig(**SMALL)
    whole = Trainer(config, tmp_path / "whole").run()
    stopped = Trainer(config, tmp_path / "run",
                      stop_requested=lambda: stopped.stage == "psl" and stopped.iteration >= 1)
    with pytest.raises(TrainingStopped):
        stopped.run()
    resumed = Trainer(config.replace(eval_interval=1), tmp_path / "run", resume=True).run()
    for name, tensor in whole.hypernet.state_dict().items():
        assert np.array_equal(resumed.hypernet.state_dict()[name], tensor), name

    def scored(run: Path) -> list[int]:
        return [int(r["iteration"]) for r in _rows(run) if r["stage"] == "psl" and r["hv"]]
    assert scored(tmp_path / "whole") == [0, 2, 3]  # every 2 PSL iterations and the last
    assert scored(tmp_path / "run") == [0, 1, 2, 3]  # resumed at 1, then every one
    assert yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["eval_interval"] == 1


@pytest.mark.slow
def test_arms_forked_from_one_warm_up_train_what_whole_runs_train(tmp_path: Path) -> None:
    """
    ``--from-warmup`` skips the warm-up and changes nothing else, bit for bit.

    A fork with no change ends with the source run's model; a fork with a Pareto-set-learning
    option ends with the model of a whole run of that option; ``--stop-after`` stops a fork
    where a study compares its arms, and ``--resume`` finishes it; a warm-up option is refused.
    """
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump(SMALL))

    def train(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(BIN / "hypermorl-train"), *args, "--quiet"],
                              capture_output=True, text=True, timeout=300)

    source = tmp_path / "default"
    assert train("--config", str(config), "--out", str(source)).returncode == 0
    assert (source / "warmup.pt").is_file()

    same = train("--from-warmup", str(source), "--out", str(tmp_path / "same"))
    assert same.returncode == 0, same.stderr
    assert ((tmp_path / "same" / "model.safetensors").read_bytes()
            == (source / "model.safetensors").read_bytes())
    # The fork's log is the source's warm-up followed by its own PSL.
    rows = _rows(tmp_path / "same")
    assert [r for r in rows if r["stage"] == "warmup"] == \
        [r for r in _rows(source) if r["stage"] == "warmup"]

    keep = ["--set", "reset_logstd=false", "--set", "psl_statistics=per-slot-normalized"]
    stopped = train("--from-warmup", str(source), "--out", str(tmp_path / "arm"), *keep,
                    "--stop-after", "2")
    assert stopped.returncode == 0, stopped.stderr
    assert "stopped after PSL iteration 2" in stopped.stderr
    assert not (tmp_path / "arm" / "model.safetensors").exists()
    assert max(int(r["iteration"]) for r in _rows(tmp_path / "arm") if r["stage"] == "psl") == 2
    assert train("--out", str(tmp_path / "arm"), "--resume").returncode == 0
    whole = train("--config", str(config), *keep, "--out", str(tmp_path / "whole"))
    assert whole.returncode == 0, whole.stderr
    arm = (tmp_path / "arm" / "model.safetensors").read_bytes()
    assert arm == (tmp_path / "whole" / "model.safetensors").read_bytes()
    assert arm != (source / "model.safetensors").read_bytes()

    refused = train("--from-warmup", str(source), "--out", str(tmp_path / "no"),
                    "--set", "warmup_lr=1e-3")
    assert refused.returncode == 2 and "warmup_lr" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "no").exists()


@pytest.mark.slow
def test_ctrl_c_saves_and_exits_zero(tmp_path: Path) -> None:
    process, run = _start_small_run(tmp_path, rows=2)
    os.killpg(process.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert "--resume" in err
    assert (run / "checkpoint.pt").is_file()

    # A checkpoint whose content no longer matches its digest is refused, on one line.
    corrupt = tmp_path / "corrupt"
    shutil.copytree(run, corrupt)
    state = torch.load(corrupt / "checkpoint.pt", weights_only=True)
    next(iter(state["theta_net"].values())).view(-1)[0] += 1e-9
    torch.save(state, corrupt / "checkpoint.pt")
    refused = _start(["--out", str(corrupt), "--resume"])
    _, err = refused.communicate(timeout=120)
    assert refused.returncode == 2 and "corrupt checkpoint" in err, err
    assert len(err.strip().splitlines()) == 1, err

    resumed = _start(["--out", str(run), "--resume"])
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    _check_completed(run)


@pytest.mark.slow
def test_kill_stops_a_run_as_ctrl_c_does(tmp_path: Path) -> None:
    process, run = _start_small_run(tmp_path, rows=2)  # (a row is logged, then checkpointed)
    process.terminate()  # SIGTERM
    _, err = process.communicate(timeout=300)
    assert process.returncode == 0 and "--resume" in err, err
    assert (run / "checkpoint.pt").is_file()


def _wait_for_first_evaluation(run: Path, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + 120
    while not (run / "log.csv").exists() or not any(row["hv"] for row in _rows(run)):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)


def test_ctrl_c_between_evaluations_is_one_line(tmp_path: Path) -> None:
    """
    Ctrl-C in a terminal reaches the run's evaluation workers too, idle between evaluations.

    Before, each of them printed a KeyboardInterrupt traceback beside the resume line.
    """
    config = tmp_path / "small.yaml"  # (8+ preferences: evaluated by the pool of 2 workers)
    config.write_text(yaml.safe_dump({**SMALL, "total_steps": 40 * 6 * 512,
                                      "warmup_fraction": 0.02, "eval_num_prefs": 16,
                                      "eval_interval": 50, "sim_threads": 2}))
    run = tmp_path / "run"
    process = _start(["--config", str(config), "--out", str(run)])
    _wait_for_first_evaluation(run, process)  # (at PSL iteration 0; 39 are left)
    workers = evaluation_workers(process.pid, 2)
    try:
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=120)
        assert process.returncode == 0
        assert err.splitlines() == [f"interrupted: continue with  hypermorl-train --out {run} "
                                    "--resume"]
        assert not still_running(workers, 10)
    finally:
        for pidfd in workers:
            os.close(pidfd)


@pytest.mark.slow
def test_a_killed_evaluation_worker_is_one_line_and_the_run_resumes(tmp_path: Path) -> None:
    """
    A worker killed between evaluations (the OOM killer, a stray kill) breaks the next one.

    Before, the run ended there with BrokenProcessPool's traceback.  The iteration before
    the evaluation is checkpointed, so the resume evaluates it and goes on.
    """
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump({**SMALL, "eval_num_prefs": 16, "sim_threads": 2}))
    run = tmp_path / "run"
    process = _start(["--config", str(config), "--out", str(run)])
    _wait_for_first_evaluation(run, process)  # (at PSL iteration 0; the next at 2)
    workers = evaluation_workers(process.pid, 2)
    signal.pidfd_send_signal(workers[0], signal.SIGKILL)
    for pidfd in workers:
        os.close(pidfd)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 2
    assert err.splitlines() == ["error: an evaluation worker process died; continue with  "
                                f"hypermorl-train --out {run} --resume"]
    resumed = _start(["--out", str(run), "--resume"])
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0 and "done:" in out, err
    _check_completed(run)


def test_bias_hyperinit_sets_the_exploration_std(tmp_path: Path) -> None:
    """Bias-HyperInit's b is the warm-up policy with its log-std reset (to 0 or log reset_std)."""
    arms = {"paper": ({}, 0.0), "smaller": ({"reset_std": 0.25}, math.log(0.25)),
            "keep": ({"reset_logstd": False}, None)}
    for name, (changes, log_std) in arms.items():
        (tmp_path / name).mkdir()  # (run() makes it; this test calls the stages itself)
        trainer = Trainer(TrainConfig(**{**SMALL, **changes}), tmp_path / name)
        trainer._iteration(trainer._equal_preference(), lr=1e-3)  # moves the log-std off 0
        warmup = trainer.layout.split(trainer.theta_net.theta.detach().clone())
        assert warmup["log_std"].abs().min() > 1e-4
        trainer._start_psl()
        b = trainer.layout.split(trainer.theta_net.b.detach())
        for part, values in warmup.items():
            expected = values if part != "log_std" or log_std is None else \
                torch.full_like(values, log_std)
            assert torch.equal(b[part], expected), (name, part)


@pytest.mark.parametrize("args,message", [
    (["--problem", "MO-Nope-v1", "--total-steps", "100000"], "unknown problem"),
    (["--problem", "MO-Nope-v1"], "unknown problem 'MO-Nope-v1'"),  # not "no budget"
    (["--problem", "MO-Swimmer-v2", "--set", "ppo_epochs=-1"],
     "ppo_epochs must be in [1, inf), not -1"),  # it would train without updates
    (["--problem", "MO-Swimmer-v2", "--set", "clip=.nan"], "clip must be in (0, inf), not nan"),
    (["--problem", "MO-Swimmer-v2", "--set", "reset_std=0"], "reset_std must be in (0, inf)"),
    (["--problem", "MO-Swimmer-v2", "--total-steps", "1000"],
     "set at least 57,826 (runs train whole iterations, 8,192 steps per warm-up iteration "
     "and 6 x 8,192 = 49,152 per PSL iteration, so fewer steps than the budget)"),
    (["--problem", "MO-Swimmer-v2", "--resume"], "nothing to resume"),
])
def test_bad_input_is_one_line_before_any_work(tmp_path: Path, args, message) -> None:
    result = subprocess.run([str(BIN / "hypermorl-train"), *args, "--out", str(tmp_path / "r")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "r").exists()


def test_bad_config_and_occupied_out_dir(tmp_path: Path) -> None:
    config = tmp_path / "typo.yaml"
    config.write_text("env_id: MO-Swimmer-v2\ntotal_step: 100000\n")
    result = subprocess.run([str(BIN / "hypermorl-train"), "--config", str(config), "--out",
                             str(tmp_path / "r")], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "unknown option(s) total_step" in result.stderr
    occupied = tmp_path / "occupied"
    occupied.mkdir()
    (occupied / "notes.txt").write_text("keep me")
    result = subprocess.run([str(BIN / "hypermorl-train"), "--problem", "MO-Swimmer-v2", "--out",
                             str(occupied)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "not empty" in result.stderr
    assert (occupied / "notes.txt").read_text() == "keep me"


def test_set_changes_single_keys_of_the_problems_config(tmp_path: Path) -> None:
    from hypermorl_ros.cli.train import build_parser, resolve_config
    from hypermorl_ros.training.config import ConfigError, default_config_path, load_config

    paper = load_config(default_config_path("MO-Swimmer-v2"))
    args = build_parser().parse_args(["--problem", "MO-Swimmer-v2", "--out", str(tmp_path / "r"),
                                      "--set", "ppo_epochs=5",
                                      "--set", "scalarization=tchebycheff"])
    config = resolve_config(args)
    assert (config.ppo_epochs, config.scalarization) == (5, "tchebycheff")
    assert config.replace(ppo_epochs=paper.ppo_epochs,
                          scalarization=paper.scalarization) == paper.replace(
                              env_id=config.env_id)
    # A flag wins over a --set of the same key.
    args = build_parser().parse_args(["--problem", "MO-Swimmer-v2", "--out", str(tmp_path / "r"),
                                      "--set", "seed=1", "--seed", "2"])
    assert resolve_config(args).seed == 2
    # --resume may change only what does not change the training.
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump(paper.to_dict()))
    resume = ["--out", str(run), "--resume", "--set", "eval_interval=50"]
    assert resolve_config(build_parser().parse_args(resume)) == paper.replace(eval_interval=50)
    with pytest.raises(ConfigError, match="may change only eval_interval, sim_threads, not "
                                          "clip, ppo_epochs"):
        resolve_config(build_parser().parse_args(resume + ["--set", "ppo_epochs=5",
                                                           "--set", "clip=0.1"]))
    for item, said in (("ppo_epoch=5", "unknown option(s) ppo_epoch"),
                       ("ppo_epochs", "--set 'ppo_epochs' is not KEY=VALUE")):
        args = build_parser().parse_args(["--problem", "MO-Swimmer-v2", "--out",
                                          str(tmp_path / "r"), "--set", item])
        with pytest.raises(ConfigError, match=re.escape(said)):
            resolve_config(args)
