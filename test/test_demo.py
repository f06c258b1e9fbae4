"""``hypermorl-demo`` end to end: real sim_bridge and controller processes over loopback DDS."""

from __future__ import annotations

import contextlib
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hypermorl_ros.envs import BUILTIN_PROBLEMS
from hypermorl_ros.shipped import shipped_model_path
from hypermorl_ros.analysis.plots import demo_figure
from hypermorl_ros.envs.rendering import frame_plan, render_gifs
from hypermorl_ros.ros.recording.bag import read_recording
from hypermorl_ros.ros.demo import sweep_preferences
from paths import BIN, EXAMPLES
from process_helpers import children, still_running

pytestmark = pytest.mark.ros


def demo(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "hypermorl-demo"), *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.skipif(shipped_model_path("MO-Swimmer-v2") is None, reason="no shipped model")
@pytest.mark.slow
def test_demo_sweep_matches_the_evaluation(tmp_path: Path) -> None:
    """Without a ramp, every episode in the ROS loop is the training env's own rollout."""
    result = demo("--model", "MO-Swimmer-v2", "--prefs", "3", "--ramp-time", "0",
                  "--no-gif", "--out", str(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "| # | preference |" in result.stdout
    summary = json.loads((tmp_path / "demo.json").read_text())
    achieved, predicted = np.array(summary["achieved"]), np.array(summary["predicted"])
    np.testing.assert_allclose(achieved, predicted, rtol=1e-6)
    # The behaviour follows the preference: more speed weight, more speed.
    assert achieved[0, 0] > achieved[1, 0] > achieved[2, 0]
    assert achieved[0, 1] < achieved[2, 1]
    assert summary["episode_lengths"] == [500, 500, 500]
    recording = read_recording(tmp_path / "demo.mcap")
    assert not recording.truncated
    topics = {m.topic for m in recording.messages}
    assert {"/preference", "/joint_states", "/objectives", "/effort_controller/commands"} <= topics
    assert summary["recorded_joint_states"] >= 1500
    assert (tmp_path / "demo.png").stat().st_size > 10_000


@pytest.mark.skipif(shipped_model_path("MO-Swimmer-v2") is None, reason="no shipped model")
@pytest.mark.slow
def test_demo_with_ramp_stays_close_to_the_evaluation(tmp_path: Path) -> None:
    result = demo("--model", "MO-Swimmer-v2", "--prefs", "2", "--ramp-time", "2",
                  "--no-gif", "--out", str(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((tmp_path / "demo.json").read_text())
    achieved, predicted = np.array(summary["achieved"]), np.array(summary["predicted"])
    np.testing.assert_allclose(achieved[0], predicted[0], rtol=1e-6)  # no ramp into the first
    assert not np.allclose(achieved[1], predicted[1], rtol=1e-6)      # a 2 s ramp shows
    assert np.linalg.norm(achieved[1] - predicted[1]) < 0.2 * np.linalg.norm(predicted[1])


@pytest.mark.slow
def test_demo_sweeps_three_objectives_over_the_simplex(tmp_path: Path,
                                                       three_objective_model: Path) -> None:
    """Six preferences over the triangle, each episode the evaluation's, a 3-D picture."""
    model = three_objective_model
    result = demo("--model", str(model), "--prefs", "6", "--ramp-time", "0", "--no-gif",
                  "--out", str(tmp_path / "out"), timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((tmp_path / "out" / "demo.json").read_text())
    preferences = np.array(summary["preferences"])
    assert preferences.shape == (6, 3)
    assert {tuple(p) for p in np.eye(3)} <= {tuple(p) for p in preferences}
    achieved, predicted = np.array(summary["achieved"]), np.array(summary["predicted"])
    assert achieved.shape == (6, 3)
    np.testing.assert_allclose(achieved, predicted, rtol=1e-6)
    assert len(summary["objective_names"]) == 3
    assert (tmp_path / "out" / "demo.png").stat().st_size > 10_000
    picture = demo_figure(None, preferences, achieved, predicted, summary["objective_names"],
                          "three objectives")
    assert picture.axes[0].name == "3d"


@pytest.mark.skipif(shipped_model_path("arm") is None, reason="no shipped arm model")
@pytest.mark.slow
def test_demo_serves_an_example_robot_in_real_time_with_videos(tmp_path: Path) -> None:
    """
    The URDF arm of examples/ from its robot file: real time, every episode whole, on its front.

    Its videos are drawn from the recording by a renderer process, which gets the robot file
    the demo wrote out of the model (the model carries it).
    """
    result = demo("--robot", str(EXAMPLES / "arm" / "arm.yaml"), "--prefs", "2",
                  "--real-time", "--out", str(tmp_path), timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((tmp_path / "demo.json").read_text())
    assert summary["env_id"] == "arm" and summary["episode_lengths"] == [250, 250]
    achieved, predicted = np.array(summary["achieved"]), np.array(summary["predicted"])
    np.testing.assert_allclose(achieved, predicted, rtol=0.05)
    assert achieved[0, 0] > achieved[1, 0] and achieved[0, 1] < achieved[1, 1]  # the trade-off
    assert summary["real_time"] is not None
    assert summary["gifs"] or "videos" in result.stdout  # drawn, or said why not


@pytest.mark.slow
def test_demo_bad_input_is_one_line(tmp_path: Path) -> None:
    cases = [(["--model", "MO-Nope-v1"], "no shipped model of that name"),
             (["--model", str(tmp_path / "missing.pt")], "not found"),
             (["--prefs", "1"], "at least 2")]
    unshipped = [p for p in BUILTIN_PROBLEMS if shipped_model_path(p) is None]
    cases += [(["--model", p], f"no shipped model for {p}") for p in unshipped[:1]]
    for args, expected in cases:
        result = demo(*args, "--out", str(tmp_path / "out"), timeout=60)
        assert result.returncode == 2, result.stdout + result.stderr
        assert expected in result.stderr and result.stderr.startswith("error: ")


@pytest.mark.skipif(shipped_model_path("MO-Swimmer-v2") is None, reason="no shipped model")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["kill", "kill -9"])
@pytest.mark.slow
def test_a_killed_demo_stops_its_nodes_and_closes_its_recording(tmp_path: Path,
                                                                sig: int) -> None:
    """
    ``kill`` stops the demo as Ctrl-C does; after ``kill -9`` its nodes stop themselves.

    The nodes run in process groups of their own, so nothing else stops them: before, both
    were still running 20 s after either kill.  Either way the controller closes the
    recording (its summary and footer are written).
    """
    errors = tmp_path / "stderr.txt"
    process = subprocess.Popen([str(BIN / "hypermorl-demo"), "--model", "MO-Swimmer-v2",
                                "--no-gif", "--out", str(tmp_path / "out")],
                               stdout=subprocess.PIPE, stderr=open(errors, "w"))
    nodes: list[int] = []  # pidfds: they name the nodes' processes, not ids another may reuse
    try:
        output, deadline = b"", time.monotonic() + 120
        while b"episode 0" not in output:  # the nodes are up and running the sweep
            assert process.poll() is None and time.monotonic() < deadline, output
            if select.select([process.stdout], [], [], 1.0)[0]:
                output += os.read(process.stdout.fileno(), 4096)
        nodes = [os.pidfd_open(pid) for pid in children(process.pid)]
        assert len(nodes) == 2, nodes  # the sim bridge and the controller
        process.send_signal(sig)
        process.wait(timeout=60)
        if sig == signal.SIGTERM:
            assert process.returncode == 130, errors.read_text()
            assert "interrupted" in errors.read_text()
        else:
            assert process.returncode == -signal.SIGKILL
        assert not still_running(nodes, 20), "a node still runs 20 s after its demo was killed"
    finally:
        process.kill()
        process.wait()
        for pidfd in nodes:
            with contextlib.suppress(ProcessLookupError):  # (gone, as it should be)
                signal.pidfd_send_signal(pidfd, signal.SIGKILL)
            os.close(pidfd)
    recording = read_recording(tmp_path / "out" / "demo.mcap")
    assert not recording.truncated
    assert "/joint_states" in {m.topic for m in recording.messages}


def test_sweep_covers_the_simplex() -> None:
    two = sweep_preferences(2, 5)
    np.testing.assert_allclose(two[0], [1, 0])
    np.testing.assert_allclose(two[-1], [0, 1])
    three = sweep_preferences(3, 5)
    assert len(three) == 6 and np.allclose(three.sum(axis=1), 1)
    assert {tuple(p) for p in np.eye(3)} <= {tuple(p) for p in three}


def test_render_gifs_of_a_short_episode(tmp_path: Path) -> None:
    """Real offscreen rendering where the machine has it; otherwise a clear reason."""
    from hypermorl_ros.envs import make_env

    env = make_env("MO-Hopper-v2")
    env.reset(seed=0)
    rows = []
    for _ in range(40):
        env.step(env.action_space.sample())
        rows.append(env.unwrapped.data.qpos.copy())
    env.close()
    gifs, note = render_gifs("MO-Hopper-v2", {"hop": np.array(rows),
                                              "fell": np.zeros((0, len(rows[0])))}, tmp_path)
    # An episode with nothing recorded is named as such, not blamed on the renderer.
    assert "no recorded states to draw for fell" in note
    assert not (tmp_path / "fell.gif").exists()
    if not gifs:
        assert "libegl1" in note and "libosmesa6" in note
        pytest.skip(note)
    import imageio.v3 as iio

    frames = iio.imread(gifs[0])
    stride, _ = frame_plan(40, env.unwrapped.dt)
    assert frames.shape == (len(range(0, 40, stride)), 240, 320, 3)
    assert frames[0].std() > 1.0 and not np.array_equal(frames[0], frames[-1])
    assert not (tmp_path / "episodes.npz").exists()


@contextlib.contextmanager
def cpu_load(processes: int):
    """Keep ``processes`` cores busy at normal priority (stress-ng where installed)."""
    if processes and shutil.which("stress-ng"):
        command = [["stress-ng", "--cpu", str(processes), "--quiet"]]
    else:
        command = [[sys.executable, "-c", "while True: pass"]] * processes
    busy = [subprocess.Popen(c, stdout=subprocess.DEVNULL, start_new_session=True)
            for c in command]
    try:
        yield
    finally:
        for process in busy:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.mark.parametrize("busy_cores", [0, 2], ids=["as is", "both cores busy"])
@pytest.mark.slow
def test_real_time_demo_keeps_every_hopper_episode(tmp_path: Path, busy_cores: int) -> None:
    """
    Run the default demo in real time: five full Hopper episodes, close to the prediction.

    Before the bridge waited for the answer to each state, an idle machine lost episodes
    after 83-117 steps and a loaded one after 9-89.  A machine too slow to answer within
    ``answer_wait`` (a VM's slow hour) is held to what the bridge promises then: every step
    that went on with the held command is counted and reported, and the wall-clock rate
    holds except for time it reports as given up.
    """
    with cpu_load(busy_cores):
        result = demo("--real-time", "--no-gif", "--out", str(tmp_path), timeout=400)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((tmp_path / "demo.json").read_text())
    timing = summary["real_time"]
    print(timing["line"])
    assert timing["line"] in result.stdout
    if timing["late_commands"] == 0:  # every step applied the answer to its own state
        assert summary["episode_lengths"] == [500] * 5, result.stdout
        achieved, predicted = np.array(summary["achieved"]), np.array(summary["predicted"])
        gaps = np.linalg.norm(achieved - predicted, axis=1) / np.linalg.norm(predicted, axis=1)
        assert gaps.max() < 0.1, result.stdout
    assert timing["factor"] > 0.8 or timing["lost_time_s"] > 0, timing["line"]
