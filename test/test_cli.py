"""The command-line tools end to end, as a user runs them (subprocesses of the venv)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from paths import BIN
from process_helpers import evaluation_workers, still_running


def run(tool: str, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / tool), *args], capture_output=True, text=True,
                          timeout=timeout)


def test_evaluate_writes_results(tmp_path: Path, hopper_model) -> None:
    model_path = hopper_model.save(tmp_path / "model.safetensors")
    out = tmp_path / "results.json"
    result = run("hypermorl-evaluate", "--model", str(model_path), "--out", str(out),
                 "--prefs", "10", "--workers", "2", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "HV" in result.stdout
    report = json.loads(out.read_text())
    assert report["env_id"] == "MO-Hopper-v2" and report["num_prefs"] == 10
    assert len(report["objectives"]) == 10 and len(report["model_sha256"]) == 64
    assert report["hv"] >= 0.0 and report["ref_point"] == [0.0, 0.0]


def _ctrl_c(process: subprocess.Popen, workers: list[int]) -> None:
    os.killpg(process.pid, signal.SIGINT)  # (a terminal signals the whole process group)


def _kill_a_worker(process: subprocess.Popen, workers: list[int]) -> None:
    signal.pidfd_send_signal(workers[0], signal.SIGKILL)  # (as the out-of-memory killer does)


@pytest.mark.parametrize("after_s,stop,status,line", [
    (0.0, _ctrl_c, 130, "hypermorl-evaluate: interrupted"),
    (4.0, _ctrl_c, 130, "hypermorl-evaluate: interrupted"),
    (0.0, _kill_a_worker, 2, "error: a worker process died (out of memory or killed) before "
                             "the tool finished: run the command again"),
], ids=["ctrl-c, workers importing", "ctrl-c, workers running", "a worker killed"])
@pytest.mark.slow
def test_a_stopped_evaluation_ends_in_one_line(tmp_path: Path, untrained_model_file,
                                               after_s: float, stop, status: int,
                                               line: str) -> None:
    """
    Ctrl-C, or a worker killed on its own: one line, no worker left running, nothing written.

    Before, Ctrl-C made each worker print a KeyboardInterrupt traceback of its own,
    interleaved, and the tool one more; a killed worker ended the tool in BrokenProcessPool's
    traceback.  ``after_s`` after the workers started they still import (the first seconds)
    or roll out (6,000 Swimmer episodes of 500 steps: 2.5 min on the two cores here).
    """
    out = tmp_path / "results.json"
    process = subprocess.Popen(
        [str(BIN / "hypermorl-evaluate"), "--model", str(untrained_model_file()),
         "--out", str(out), "--prefs", "6000", "--workers", "2", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    workers = []
    try:
        workers = evaluation_workers(process.pid, 2)
        time.sleep(after_s)
        stop(process, workers)
        _, err = process.communicate(timeout=60)
        assert process.returncode == status, err
        assert err.splitlines() == [line]
        assert not still_running(workers, 10)
        assert not out.exists()
    finally:
        process.kill()
        process.wait()
        for pidfd in workers:
            os.close(pidfd)


def test_evaluate_bad_input_is_one_line(tmp_path: Path, hopper_model) -> None:
    cases = [
        ["--model", str(tmp_path / "missing.pt")],
        ["--model", str(hopper_model.save(tmp_path / "m.pt")), "--problem", "MO-Ant-v2"],
        ["--model", str(tmp_path / "m.pt"), "--prefs", "1"],
    ]
    for args in cases:
        result = run("hypermorl-evaluate", *args, "--out", str(tmp_path / "r.json"))
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr


@pytest.mark.slow
def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path: Path) -> None:
    """Every tool that writes checks its output first: none trains or evaluates in vain."""
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    model = str(Path(__file__).parents[1] / "hypermorl_ros" / "shipped" / "MO-Swimmer-v2")
    # (command, the folder it cannot create)
    cases = [
        (["hypermorl-train", "--problem", "MO-Swimmer-v2", "--out", f"{blocked}/run"],
         f"{blocked}/run"),
        (["hypermorl-evaluate", "--model", model, "--out", f"{blocked}/results.json"],
         str(blocked)),
        (["hypermorl-evaluate", "--model", model, "--out", str(tmp_path / "results.json"),
          "--plots", f"{blocked}/plots"], f"{blocked}/plots"),
        (["hypermorl-sweep", "--problem", "MO-Swimmer-v2", "--seeds", "1", "--out",
          f"{blocked}/s"], f"{blocked}/s"),
        (["hypermorl-ablation", "--study", "d", "--problem", "MO-Swimmer-v2", "--total-steps",
          "100000", "--out", f"{blocked}/ablation"], f"{blocked}/ablation"),
        (["hypermorl-report", "front", model, "--out", f"{blocked}/front.png"], str(blocked)),
        (["hypermorl-import", str(tmp_path), "--out", f"{blocked}/model.safetensors"],
         str(blocked)),
        (["hypermorl-demo", "--model", "MO-Swimmer-v2", "--out", f"{blocked}/demo"],
         f"{blocked}/demo"),
    ]
    # All at once: each spends its seconds importing.
    processes = [subprocess.Popen([str(BIN / tool), *args], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
                 for (tool, *args), _ in cases]
    for (command, folder), process in zip(cases, processes):
        _, err = process.communicate(timeout=120)
        assert process.returncode == 2, (command, err)
        assert err.strip().splitlines() == [
            f"error: cannot write to {folder}: {blocked} is a file, not a folder"], (command, err)
    assert blocked.read_text() == "" and sorted(tmp_path.iterdir()) == [blocked]


def test_numbers_out_of_range_are_refused_by_the_parsers(capsys) -> None:
    """A negative seed or worker count, a NaN reference point or timeout never reach the work."""
    import pytest

    from hypermorl_ros.cli import evaluate, sweep, train
    from hypermorl_ros.ros import preference, replay

    evaluation = ["--model", "m", "--out", "o"]
    sweeping = ["--problem", "MO-Swimmer-v2", "--out", "o"]
    for tool, args, said in [
            (evaluate, [*evaluation, "--seed", "-1"], "--seed: must be in [0, inf), not -1"),
            (evaluate, [*evaluation, "--workers", "0"], "--workers: must be in [1, inf), not 0"),
            (evaluate, [*evaluation, "--ref-point", "nan", "0"], "--ref-point: must be finite"),
            (evaluate, [*evaluation, "--seed", "x"], "--seed: not an integer: 'x'"),
            (sweep, [*sweeping, "--seeds", "0"], "--seeds: must be in [1, inf), not 0"),
            (sweep, [*sweeping, "--seed", "-2"], "--seed: must be in [0, inf), not -2"),
            (sweep, [*sweeping, "--seed", "1", "--progress-every", "nan"],
             "--progress-every: must be in (0, inf), not nan"),
            (replay, ["r.mcap", "--rate", "0"], "--rate: must be in (0, inf), not 0"),
            (preference, ["0.5", "0.5", "--timeout", "nan"], "--timeout: must be in (0, inf)"),
            (train, ["--out", "o", "--ray", "local", "--ray-shards", "0"],
             "--ray-shards: must be in [1, inf), not 0")]:
        with pytest.raises(SystemExit) as stop:
            tool.build_parser().parse_args(args)
        assert stop.value.code == 2 and f"error: argument {said}" in capsys.readouterr().err


def test_rollout_prints_every_problem() -> None:
    result = run("hypermorl-rollout", "--problem", "MO-Swimmer-v2", "--problem", "MO-Hopper-v3")
    assert result.returncode == 0, result.stderr
    assert "MO-Swimmer-v2" in result.stdout and "MO-Hopper-v3" in result.stdout
    bad = run("hypermorl-rollout", "--problem", "MO-Swimmer-v2", "--problem", "MO-Nope-v1")
    assert bad.returncode == 2 and "unknown problem" in bad.stderr
    assert bad.stdout == ""  # no table header before the error


def test_ros_arguments_are_stripped_as_rclpy_strips_them() -> None:
    """``--ros-args`` sections end at ``--``: what follows is the tool's again."""
    from rclpy.utilities import remove_ros_args

    from hypermorl_ros.core.command_line import strip_ros_args

    for argv in (["--prefs", "3"], ["--ros-args", "-r", "__ns:=/r1"],
                 ["--ros-args", "-p", "a:=1", "--", "--prefs", "3"],
                 ["-x", "--ros-args", "--", "--ros-args", "-p", "q:=1", "--", "y"]):
        assert strip_ros_args(argv) == remove_ros_args(["tool", *argv])[1:], argv


@pytest.mark.parametrize("tool", [
    *(f"cli.{name}" for name in ("ablation", "evaluate", "import_reference", "pgmorl", "query",
                                 "report", "rollout", "steering", "sweep", "train")),
    "ros.controller", "ros.demo", "ros.explorer.main"])
def test_help_answers_without_loading_torch(tool: str) -> None:
    """``--help`` answers in about 0.5 s: torch's import would take 2 s more."""
    code = (f"import sys\nimport hypermorl_ros.{tool} as cli\n"
            "try:\n    cli.main(['--help'])\nexcept SystemExit as stop:\n"
            "    print('exit', stop.code, 'torch' in sys.modules)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert "usage:" in result.stdout and result.stdout.strip().endswith("exit 0 False")


ENTRY_POINTS = [line.split("=", 1)[1].strip().split(":")[0].removeprefix("hypermorl_ros.")
                for line in subprocess.run(
                    [sys.executable, "-c", "import importlib.metadata as m\n"
                     "for e in m.entry_points(group='console_scripts'):\n"
                     "    print(e.name, '=', e.value) if e.value.startswith('hypermorl_ros.')"
                     " else None"], capture_output=True, text=True).stdout.splitlines()]


@pytest.mark.parametrize("tool", sorted(set(ENTRY_POINTS)))
def test_entry_points_import_mujoco_without_a_gl_child(tool: str) -> None:
    """
    No tool sets up OpenGL in its own process, so MuJoCo's import starts no child.

    With GLFW installed, MuJoCo's import asks GLFW's version in a Python child; Ctrl-C in a
    tool's first second caught that child mid-answer, and its ``BrokenPipeError`` traceback
    broke the tool's one-line exit (a CI run of ``test_a_stopped_evaluation_ends_in_one_line``).
    """
    code = (f"import sys\nimport hypermorl_ros.{tool}\nimport mujoco\n"
            "print('glfw' in sys.modules)\n")
    env = {key: value for key, value in os.environ.items() if key != "MUJOCO_GL"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
