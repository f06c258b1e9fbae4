"""
The explorer on other models.

Three objectives on the triangle (the shipped MO-Hopper-v3 model), and a model whose
dense grid is not cached yet.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from explorer_helpers import (FRONT_POINTS, drag, element, http, running_explorer, wait_for,
                              wait_running)
from ros_helpers import start_node, stop_node


@pytest.mark.slow
@pytest.mark.ros
def test_three_objectives_on_the_triangle(browser, tmp_path: Path,
                                          three_objective_model: Path) -> None:
    model_file = three_objective_model
    with running_explorer("--model", str(model_file), "--real-time", "--prefs", "6",
                          "--ns", "/three", log=tmp_path / "explorer.log") as url:
        wait_running(url)
        wait_for(lambda: http(f"{url}/api/front")[1].get("grid") == "dense", 120,
                 "the 6-preference grid")
        browser.get(f"{url}/")
        wait_for(lambda: element(browser, "connection").text == "live", 30, "the live channel")
        assert not element(browser, "slider-picker").is_displayed()
        triangle = element(browser, "triangle")
        assert triangle.is_displayed()
        names = http(f"{url}/api/model")[1]["objective_names"]
        assert len(names) == 3 and element(browser, "corner-2").text == names[2]
        wait_for(lambda: browser.execute_script(
            FRONT_POINTS) == 6, 30, "the front")
        # The bottom-right corner of the 240 x 215 triangle is the third objective alone: press
        # at (190, 182), drag to (210, 182).
        scale = triangle.size["width"] / 240
        drag(browser, triangle, 70 * scale, 74.5 * scale, step_x=5)
        state = wait_for(lambda: (s := http(f"{url}/api/state")[1])["preference"][2] > 0.7
                         and s, 20, "the controller to take the third objective")
        assert len(state["preference"]) == 3 and set(state["predicted"]) == set(names)
        status, answer = http(f"{url}/api/target", "POST", {"maximize": names[0]})
        assert status == 200 and len(answer["preference"]) == 3


@pytest.mark.slow
@pytest.mark.ros
def test_an_uncached_grid_is_evaluated_in_the_background(untrained_model_file,
                                                         tmp_path: Path) -> None:
    model_file = untrained_model_file("MO-Swimmer-v2")
    with running_explorer("--model", str(model_file), "--ns", "/uncached",
                          log=tmp_path / "explorer.log") as url:
        status, body = http(f"{url}/api/front")
        assert status == 503 and "still being evaluated" in body["error"]
        status, body = http(f"{url}/api/target", "POST", {"maximize": "speed"})
        assert status == 503 and "2000 preferences" in body["error"]
        state = wait_running(url)   # the robot runs meanwhile
        assert state["dense_grid"] == {"num_prefs": 2000, "ready": False, "error": None}
    # Ctrl-C ended the evaluation too: no query process is left behind.
    time.sleep(0.5)
    leftover = subprocess.run(["pgrep", "-f", f"cli.query --model {model_file}"],
                              capture_output=True, text=True).stdout
    assert leftover == ""


@pytest.mark.slow
@pytest.mark.ros
def test_falls_are_marked_with_their_length(browser, untrained_model_file,
                                            tmp_path: Path) -> None:
    """An untrained hopper falls in every episode; the explorer says after how many steps."""
    model_file = untrained_model_file("MO-Hopper-v2")
    with running_explorer("--model", str(model_file), "--ns", "/falls",
                          log=tmp_path / "explorer.log") as url:
        wait_running(url)

        def whole_episodes() -> list[dict]:
            # The first may be unknown (joined under way), the newest open for a moment (its
            # last steps' messages still on their way); the rest are counted.
            return [e for e in http(f"{url}/api/state")[1]["episodes"] if e["steps"] is not None]
        whole = wait_for(lambda: len(found := whole_episodes()) >= 2 and found, 60,
                         "two counted episodes")
        browser.get(f"{url}/")
        wait_for(lambda: " fell" in element(browser, "sim-time").text, 30, "the page's count")
    assert all(e["fell"] and 0 < e["steps"] < 500 for e in whole), whole


def test_episode_lengths_survive_late_messages_and_a_mid_episode_join() -> None:
    from hypermorl_ros.ros.explorer.watcher import EpisodeTally, FinishedEpisode

    rng = np.random.default_rng(0)

    def episode(steps: int) -> tuple[np.ndarray, np.ndarray]:
        rewards = rng.normal(size=(steps, 2))
        total = np.zeros(2)
        for reward in rewards:   # the bridge's episode return, summed as it sums
            total += reward
        return rewards, total

    def record() -> FinishedEpisode:
        return FinishedEpisode(None, [], 0.0, False)

    tally = EpisodeTally(2, max_steps=500)
    joined, _ = episode(120)           # the watcher joins 80 steps into an episode of 200
    first, second, third = record(), record(), record()
    for reward in joined:
        tally.add_step(reward)
    tally.end(first, rng.normal(size=2))
    rewards, total = episode(300)      # a fall after 300 steps; its last 2 messages come late
    for reward in rewards[:-2]:
        tally.add_step(reward)
    tally.end(second, total)
    assert second.steps is None        # open until they come
    later, later_total = episode(500)  # a whole episode (the time limit)
    for reward in [*rewards[-2:], *later]:
        tally.add_step(reward)
    assert (second.steps, second.fell) == (300, True)
    assert tally.steps == 500 and np.array_equal(tally.objectives, later_total)
    tally.end(third, later_total)
    assert (first.steps, first.fell) == (None, None)   # joined under way: unknown, not a fall
    assert (third.steps, third.fell) == (500, False)
    # A message lost for good: that episode and the one whose messages it waited on stay
    # unknown, and the next one is counted again.
    lost, lender, after = record(), record(), record()
    for records, (rewards, total) in ((lost, episode(400)), (lender, episode(450)),
                                      (after, episode(350))):
        for i, reward in enumerate(rewards):
            if records is not lost or i != 100:
                tally.add_step(reward)
        tally.end(records, total)
    assert lost.steps is None and lender.steps is None and (after.steps, after.fell) == (350, True)


@pytest.mark.parametrize("args, message", [
    (["--port", "99999"], "not a port number"),
    (["--port", "{busy}"], "cannot listen on 127.0.0.1:{busy}"),
    (["--model", "{empty}"], "model file not found: {empty}/model.safetensors"),
    (["--model", "MO-Nothing-v0"], "no model file MO-Nothing-v0 and no shipped model"),
    (["--attach", "--ramp-time", "1"], "with --attach set the running controller's"),
])
def test_bad_command_lines_fail_in_one_line(args: list[str], message: str,
                                            tmp_path: Path) -> None:
    with socket.create_server(("127.0.0.1", 0)) as busy:
        values = {"busy": busy.getsockname()[1], "empty": tmp_path}
        args = [arg.format(**values) for arg in args]
        done = subprocess.run([sys.executable, "-m", "hypermorl_ros.ros.explorer.main", *args],
                              capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert message.format(**values) in lines[-1] and "Traceback" not in done.stderr


def test_live_frames_follow_the_pose_and_a_missing_gl_is_named() -> None:
    import io

    from PIL import Image

    from hypermorl_ros.envs.rendering import INSTALL_HINT, LiveRenderer

    renderer = LiveRenderer("MO-Hopper-v2")
    try:
        if renderer.first_frame is None:
            assert INSTALL_HINT in renderer.note
            pytest.skip(renderer.note)
        standing = np.array([0.0, 1.25, 0.0, 0.0, 0.0, 0.0])
        bent = standing + [0.0, -0.3, 0.4, -1.0, -1.0, 0.5]
        images = [np.asarray(Image.open(io.BytesIO(renderer.render(q)))).astype(float)
                  for q in (standing, standing, bent)]
        assert images[0].shape == (240, 320, 3)
        assert np.abs(images[0] - images[1]).mean() < 1.0    # the same pose, the same picture
        assert np.abs(images[0] - images[2]).mean() > 2.0    # another pose, another picture
    finally:
        renderer.close()
    assert renderer.render(standing) is None
    nothing = LiveRenderer("MO-Hopper-v2", backends=("no-such-gl",))
    assert nothing.first_frame is None and nothing.render(standing) is None
    assert nothing.note.startswith("no offscreen renderer works here (no-such-gl: ")
    assert INSTALL_HINT in nothing.note


@pytest.mark.slow
@pytest.mark.ros
def test_attach_joins_a_running_pair_in_its_namespace(tmp_path: Path) -> None:
    """The pair runs under node names of its own (``-r __node:=``): the explorer is told them."""
    from hypermorl_ros.shipped import shipped_model_path

    model = shipped_model_path("MO-Swimmer-v2")
    nodes = [start_node("sim-bridge", "problem:=MO-Swimmer-v2", "lockstep:=false",
                        namespace="/attached", name="swimmer_sim", log=tmp_path / "bridge.log"),
             start_node("controller", f"model:={model}", "use_sim_time:=true",
                        namespace="/attached", name="swimmer_control",
                        log=tmp_path / "controller.log")]
    try:
        with running_explorer("--attach", "--ns", "/attached", "--model", str(model),
                              "--bridge", "swimmer_sim", "--controller", "swimmer_control",
                              log=tmp_path / "explorer.log") as url:
            state = wait_running(url)
            assert http(f"{url}/api/model")[1]["attached"] is True
            status, _ = http(f"{url}/api/preference", "POST", {"preference": [0.25, 0.75]})
            assert status == 200
            wait_for(lambda: http(f"{url}/api/state")[1]["preference"] == [0.25, 0.75], 20,
                     "the attached controller to take the preference")
            assert state["joint_states"] is None
        assert all(node.poll() is None for node in nodes)   # the explorer stopped none
    finally:
        for node in nodes:
            stop_node(node)
