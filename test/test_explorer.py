"""
The preference explorer on the shipped MO-Hopper-v2 model, end to end.

Every route and bad input of its JSON API over a live real-time ROS loop, and the page in a
real headless browser.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

from explorer_helpers import (FRONT_POINTS, active_text, drag, element, frames, http,
                              running_explorer, screenshot, wait_for, wait_running)
from paths import ROOT
from ros_helpers import probe_node

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def hopper(tmp_path_factory) -> Iterator[str]:
    """
    One explorer for every test of this module, started by the README's command.

    ``./quickstart.sh explorer`` (here with any free port): the default model, MO-Hopper-v2,
    in real time.
    """
    log = tmp_path_factory.mktemp("explorer") / "explorer.log"
    with running_explorer(log=log, command=[str(ROOT / "quickstart.sh"), "explorer"]) as url:
        model = http(f"{url}/api/model")[1]
        assert model["env_id"] == "MO-Hopper-v2" and model["real_time"] is True
        assert model["origin"] == "the default model"
        wait_running(url)
        yield url


# -- the API ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_api_routes(hopper: str) -> None:
    status, model = http(f"{hopper}/api/model")
    assert status == 200
    assert model["env_id"] == "MO-Hopper-v2" and model["objective_names"] == [
        "speed", "jump height"] and len(model["model_sha256"]) == 64
    status, front = http(f"{hopper}/api/front")
    assert status == 200 and front["grid"] == "dense" and len(front["preferences"]) == 2000
    first = http(f"{hopper}/api/state")[1]
    time.sleep(1.0)
    second = http(f"{hopper}/api/state")[1]
    assert second["sim_time"] > first["sim_time"]               # the loop runs
    assert second["running"]["steps"] != first["running"]["steps"] or second["episodes"]
    assert set(second["predicted"]) == {"speed", "jump height"}
    assert second["robot_view"]["frames"] > first["robot_view"]["frames"]
    with urllib.request.urlopen(f"{hopper}/") as page:
        assert b"/static/explorer.js" in page.read()
    for name, least in (("plotly.min.js", 1_000_000), ("explorer.js", 1000),
                        ("explorer.css", 100)):
        with urllib.request.urlopen(f"{hopper}/static/{name}") as asset:
            assert len(asset.read()) > least


BAD_REQUESTS = [
    ("POST", "/api/preference", b"{not json", 400, "not JSON"),
    ("POST", "/api/preference", b"[0.5, 0.5]", 400, "JSON object"),
    ("POST", "/api/preference", b'{"weights": [0.5, 0.5]}', 400, "list of numbers"),
    ("POST", "/api/preference", b'{"preference": [0.2, 0.3, 0.5]}', 400, "2 objectives"),
    ("POST", "/api/preference", b'{"preference": [1.2, -0.2]}', 400, "negative"),
    ("POST", "/api/preference", b'{"preference": [NaN, 1]}', 400, "non-finite"),
    ("POST", "/api/preference", b'{"preference": [0, 0]}', 400, "zero"),
    ("POST", "/api/preference", b'{"preference": ["0.5", "0.5"]}', 400, "list of numbers"),
    ("POST", "/api/preference", b'{"preference": [true, false]}', 400, "list of numbers"),
    ("POST", "/api/preference", b'{"preference": [' + b"0.5, " * 20000 + b'0.5]}', 413,
     "bytes"),
    ("POST", "/api/target", b'{"constraints": [{"objective": "height", "min": 1}]}', 400,
     "unknown objective 'height'"),
    ("POST", "/api/target", b'{"maximize": "energy"}', 400, "unknown objective 'energy'"),
    ("POST", "/api/target", b'{"constraints": {"objective": "speed"}}', 400, "must be a list"),
    ("POST", "/api/target", b'{"constraints": [{"objective": "speed"}]}', 400,
     "neither min nor max"),
    ("POST", "/api/target", b'{"constraints": [{"objective": "speed", "min": "fast"}]}', 400,
     "must be a number"),
    ("POST", "/api/target", b'{"constraints": [{"objective": "speed", "least": 1}]}', 400,
     "unknown key"),
    ("POST", "/api/target", b'{"constraints": [{"objective": "speed", "min": 5, "max": 1}]}',
     400, "min 5 > max 1"),
    ("POST", "/api/target", b'{"maximize": 3}', 400, "objective name or null"),
    ("GET", "/api/nothing", None, 404, "no such page"),
    ("GET", "/static/../model.pt", None, 404, "no such page"),
    ("GET", "/api/preference", None, 405, "takes POST"),
    ("DELETE", "/api/state", None, 405, "takes GET"),
]


@pytest.mark.slow
def test_bad_requests_get_a_one_line_4xx_and_the_loop_keeps_running(hopper: str) -> None:
    before = http(f"{hopper}/api/state")[1]
    for method, path, raw, status, words in BAD_REQUESTS:
        got, body = http(f"{hopper}{path}", method, raw=raw)
        assert (got, words in body.get("error", "")) == (status, True), (path, raw, body)
        assert "\n" not in body["error"]
    after = http(f"{hopper}/api/state")[1]
    assert after["preference"] == before["preference"]            # nothing bad got through
    time.sleep(0.5)
    assert http(f"{hopper}/api/state")[1]["sim_time"] > after["sim_time"]


@pytest.mark.slow
def test_a_posted_preference_reaches_the_controller(hopper: str) -> None:
    status, answer = http(f"{hopper}/api/preference", "POST", {"preference": [9, 1]})
    assert status == 200 and answer["requested"] == pytest.approx([0.9, 0.1])
    with probe_node("explorer_probe") as probe:  # the controller's own latched topic
        from hypermorl_ros.ros.interfaces import ACTIVE_PREFERENCE, LATCHED_QOS

        active: list[list[float]] = []
        probe.node.create_subscription(Float64MultiArray, ACTIVE_PREFERENCE,
                                       lambda msg: active.append(list(msg.data)), LATCHED_QOS)
        assert probe.spin_until(lambda: active and np.allclose(active[-1], [0.9, 0.1]), 20)
        # The explorer's controller ramps a new preference in (2 s: fewer falls than a jump).
        assert probe.parameter("/controller", "preference_ramp_time") == 2.0
    state = wait_for(lambda: (s := http(f"{hopper}/api/state")[1])["preference"] == active[-1]
                     and s, 10, "the explorer to see it")
    assert state["requested"] == pytest.approx([0.9, 0.1])


@pytest.mark.slow
def test_a_preference_posted_before_the_controller_runs_is_delivered(tmp_path: Path) -> None:
    """
    Post to an explorer that joins nodes (``--attach``) before any runs: pending, then applied.

    Before, the explorer published it once, into a domain with no controller, and showed it
    as requested forever while the controller served its own.  (In a namespace of its own:
    this module's Hopper explorer runs beside it.)
    """
    from ros_helpers import start_node, stop_node

    with running_explorer("--attach", "--ns", "/late", log=tmp_path / "explorer.log") as url:
        status, answer = http(f"{url}/api/preference", "POST", {"preference": [0.9, 0.1]})
        assert status == 200 and answer["requested"] == pytest.approx([0.9, 0.1])
        assert answer["delivery"]["state"] == "pending"
        assert "no controller has answered yet" in answer["delivery"]["why"]
        bridge = start_node("sim-bridge", log=tmp_path / "bridge.log", namespace="/late")
        controller = start_node("controller", "use_sim_time:=true", namespace="/late",
                                log=tmp_path / "controller.log")
        try:
            state = wait_for(lambda: (s := http(f"{url}/api/state")[1])["delivery"]["state"]
                             == "confirmed" and s, 60, "the controller to confirm it")
            assert state["preference"] == pytest.approx([0.9, 0.1])
        finally:
            assert stop_node(controller) == 0 and stop_node(bridge) == 0


@pytest.mark.skipif(not (ROOT / "hypermorl_ros" / "shipped" / "quadruped").is_dir(),
                    reason="no shipped quadruped model")
@pytest.mark.slow
def test_the_explorer_serves_an_example_robot(tmp_path: Path) -> None:
    """The MJCF quadruped of examples/, from its robot file, steered in real time."""
    robot = ROOT / "examples" / "quadruped" / "quadruped.yaml"
    # (in a namespace of its own: this module's Hopper explorer runs beside it)
    with running_explorer("--robot", str(robot), "--real-time", "--ns", "/quadruped",
                          log=tmp_path / "explorer.log") as url:
        model = http(f"{url}/api/model")[1]
        assert model["env_id"] == "quadruped"
        assert model["objective_names"] == ["speed", "energy efficiency"]
        wait_running(url)
        status, answer = http(f"{url}/api/preference", "POST", {"preference": [1, 0]})
        assert status == 200
        state = wait_for(lambda: (s := http(f"{url}/api/state")[1])["delivery"]["state"]
                         == "confirmed" and s["running"]["steps"] > 50 and s, 60,
                         "the quadruped to run at the new preference")
        assert state["preference"] == [1.0, 0.0] and state["joint_states"] is None


@pytest.mark.slow
def test_the_target_query_is_the_command_lines(hopper: str) -> None:
    query = {"constraints": [{"objective": "speed", "min": 3000}], "maximize": "jump height"}
    status, answer = http(f"{hopper}/api/target", "POST", query)
    assert status == 200 and answer["feasible"] and answer["predicted"]["speed"] >= 3000
    cli = subprocess.run([sys.executable, "-m", "hypermorl_ros.cli.query", "--model",
                          "MO-Hopper-v2", "--min", "speed=3000", "--maximize", "jump height",
                          "--json"], capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout) == answer
    status, infeasible = http(f"{hopper}/api/target", "POST", {
        "constraints": [{"objective": "speed", "min": 1e6}]})
    assert status == 200 and not infeasible["feasible"]
    assert infeasible["predicted"]["speed"] == max(http(f"{hopper}/api/front")[1]["objectives"],
                                                   key=lambda p: p[0])[0]


# -- the page in a browser ----------------------------------------------------------------------

@pytest.mark.slow
def test_the_page_steers_the_robot(hopper: str, browser, tmp_path: Path) -> None:
    browser.get(f"{hopper}/")
    wait_for(lambda: element(browser, "connection").text == "live", 30, "the live channel")
    wait_for(lambda: browser.execute_script(
        FRONT_POINTS) == 2000, 30, "the front")
    # (a frame that has just arrived reads 0 until the browser has decoded it)
    wait_for(lambda: browser.execute_script(
        "return document.getElementById('robot').naturalWidth") == 320, 10, "a 320-px frame")
    # Once frames show, the robot view keeps updating (the renderer aims at 15 frames a
    # second; bench/live_frames.py measures what a frame costs).  A functional floor, not a
    # speed: a suite run on a slow machine beside two training runs once read 9.67.
    start, t0 = frames(browser), time.monotonic()
    time.sleep(5.0)
    rate = (frames(browser) - start) / (time.monotonic() - t0)
    assert rate >= 2.0, f"{rate:.1f} frames/s"
    assert http(f"{hopper}/api/state")[1]["robot_view"]["fps"] >= 2.0

    # Drag the slider towards speed: the controller takes the new preference.
    before = http(f"{hopper}/api/state")[1]["preference"]
    slider = element(browser, "slider")
    width = slider.size["width"]
    drag(browser, slider, -0.25 * width, 0)
    state = wait_for(lambda: _settled(hopper, lambda p: p[0] > 0.6 and p != before), 20,
                     "the dragged preference")
    wanted = "(" + ", ".join(f"{w:.3f}" for w in state["preference"]) + ")"
    wait_for(lambda: active_text(browser) == wanted, 10, f"the page to show {wanted}")
    # The live objectives move while the robot runs.
    running = element(browser, "running-0").text
    wait_for(lambda: element(browser, "running-0").text != running, 10, "live objectives")

    # A target query, then one click applies its answer.
    element(browser, "min-0").send_keys("3000")
    element(browser, "find").click()
    result = wait_for(lambda: element(browser, "target-result").text, 20, "the answer")
    assert result.startswith("feasible: preference ("), result
    answer = http(f"{hopper}/api/target", "POST", {
        "constraints": [{"objective": "speed", "min": 3000}], "maximize": "jump height"})[1]
    element(browser, "apply").click()
    wait_for(lambda: np.allclose(http(f"{hopper}/api/state")[1]["preference"],
                                 answer["preference"], rtol=0, atol=1e-12), 20,
             "the controller to take the answer")
    wanted = "(" + ", ".join(f"{w:.3f}" for w in answer["preference"]) + ")"
    wait_for(lambda: active_text(browser) == wanted, 10, "the page to show it")
    wait_for(lambda: math.isclose(float(element(browser, "slider").get_attribute("value")),
                                  answer["preference"][1], abs_tol=1e-3), 10,
             "the slider to move there")
    screenshot(browser, tmp_path / "explorer.png")


def _settled(url: str, wanted) -> dict | None:
    """Return the state once its preference is ``wanted`` and stays put for half a second."""
    state = http(f"{url}/api/state")[1]
    if state["preference"] is None or not wanted(state["preference"]):
        return None
    time.sleep(0.5)
    again = http(f"{url}/api/state")[1]
    return again if again["preference"] == state["preference"] else None
