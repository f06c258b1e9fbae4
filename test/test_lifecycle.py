"""
The controller as a managed node, through ROS: its lifecycle, a model swap and the blend-in.

Real nodes over loopback DDS: the lifecycle transitions are the ``lifecycle_msgs`` services a
manager calls, the swap is a set of the ``model`` parameter, and the commands are what the
robot (a lockstep sim bridge here) receives.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from hypermorl_ros.core.model_file import file_sha256
from hypermorl_ros.ros.recording.bag import read_recording
from hypermorl_ros.shipped import shipped_model_path
from ros_helpers import probe_node, start_node, stop_node

pytestmark = pytest.mark.ros

HOPPER = shipped_model_path("MO-Hopper-v2")
needs_models = pytest.mark.skipif(HOPPER is None or shipped_model_path("MO-Swimmer-v2") is None,
                                  reason="no shipped models")


def _call(probe, client, request, timeout: float = 60):
    assert probe.spin_until(client.service_is_ready, timeout), client.srv_name
    future = client.call_async(request)
    assert probe.spin_until(future.done, timeout), client.srv_name
    return future.result()


def _state(probe) -> str:
    client = probe.node.create_client(GetState, "/controller/get_state")
    try:
        return _call(probe, client, GetState.Request()).current_state.label
    finally:
        probe.node.destroy_client(client)


def _transition(probe, transition: int) -> bool:
    client = probe.node.create_client(ChangeState, "/controller/change_state")
    try:
        request = ChangeState.Request(transition=Transition(id=transition))
        return _call(probe, client, request).success
    finally:
        probe.node.destroy_client(client)


def _set_model(probe, path: str):
    client = probe.node.create_client(SetParameters, "/controller/set_parameters")
    try:
        request = SetParameters.Request(parameters=[
            Parameter("model", Parameter.Type.STRING, path).to_parameter_msg()])
        return _call(probe, client, request).results[0]
    finally:
        probe.node.destroy_client(client)


def _status_value(statuses: list, key: str) -> str | None:
    for status in reversed(statuses):
        for item in status.status[0].values:
            if item.key == key:
                return item.value
    return None


@needs_models
@pytest.mark.slow
def test_a_manager_configures_activates_deactivates_and_cleans_up(tmp_path: Path) -> None:
    bridge = start_node("sim-bridge", "problem:=MO-Swimmer-v2", "lockstep:=true",
                        log=tmp_path / "bridge.log")
    controller = start_node("controller", "model:=MO-Swimmer-v2", "autostart:=false",
                            "use_sim_time:=true", log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            commands = probe.collect(Float64MultiArray, "/effort_controller/commands",
                                     lambda msg: list(msg.data))
            assert _state(probe) == "unconfigured"
            probe.spin_for(2.0)
            assert not commands  # nothing loaded, nothing commanded
            assert _transition(probe, Transition.TRANSITION_CONFIGURE)
            assert _state(probe) == "inactive"
            assert probe.matched("/effort_controller/commands")  # a command would arrive now
            probe.spin_for(2.0)
            assert not commands  # configured: the model is loaded, the robot not commanded
            assert _transition(probe, Transition.TRANSITION_ACTIVATE)
            assert _state(probe) == "active"
            assert probe.spin_until(lambda: len(commands) > 50, timeout=60)
            assert any(any(c) for c in commands)  # a policy's efforts, not zeros
            assert _transition(probe, Transition.TRANSITION_DEACTIVATE)
            assert _state(probe) == "inactive"
            probe.spin_for(1.0)
            stopped = len(commands)
            assert commands[-1] == [0.0, 0.0]  # deactivation leaves the robot at zero effort
            probe.spin_for(2.0)
            assert len(commands) == stopped  # and commands no more
            assert _transition(probe, Transition.TRANSITION_CLEANUP)
            assert _state(probe) == "unconfigured"
            # Configured again (the model is loaded anew), it serves again.
            assert _transition(probe, Transition.TRANSITION_CONFIGURE)
            assert _transition(probe, Transition.TRANSITION_ACTIVATE)
            assert probe.spin_until(lambda: len(commands) > stopped + 50, timeout=60)
    finally:
        assert stop_node(controller) == 0 and stop_node(bridge) == 0


@needs_models
@pytest.mark.slow
def test_a_model_swap_is_checked_first_and_never_drops_a_step(tmp_path: Path) -> None:
    """
    Refuse a Swimmer model and serve on; swap the second Hopper seed in between two steps.

    The bridge runs in lockstep and waits for every state's command, so a step left without
    one would stall it.
    """
    other_seed = HOPPER.parent / "seed52016" / "model.safetensors"
    bridge = start_node("sim-bridge", "problem:=MO-Hopper-v2", "lockstep:=true",
                        log=tmp_path / "bridge.log")
    controller = start_node("controller", f"model:={HOPPER}", "use_sim_time:=true",
                            "blend_in_steps:=5", f"record:={tmp_path / 'swap.mcap'}",
                            log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            commands = probe.collect(Float64MultiArray, "/effort_controller/commands",
                                     lambda msg: list(msg.data))
            statuses = probe.collect(DiagnosticArray, "/controller/status")
            assert probe.spin_until(lambda: len(commands) > 100, timeout=60)
            refused = _set_model(probe, str(shipped_model_path("MO-Swimmer-v2")))
            assert not refused.successful
            assert "MO-Swimmer-v2" in refused.reason and "MO-Hopper-v2" in refused.reason
            assert "still serving" in refused.reason
            bad = _set_model(probe, str(tmp_path / "missing.safetensors"))
            assert not bad.successful and "not found" in bad.reason
            before = len(commands)
            assert probe.spin_until(lambda: len(commands) > before + 100, timeout=60)
            assert _set_model(probe, str(other_seed)).successful
            after = len(commands)
            assert probe.spin_until(lambda: len(commands) > after + 200, timeout=60)
            assert probe.spin_until(lambda: _status_value(statuses, "model") == str(other_seed),
                                    timeout=30)
            assert _status_value(statuses, "model_swaps") == "1"
            assert controller.poll() is None and bridge.poll() is None
    finally:
        assert stop_node(controller) == 0 and stop_node(bridge) == 0
    log = (tmp_path / "controller.log").read_text()
    assert "refused model swap" in log and f"swapped in {other_seed}" in log
    # The recording names both models: the first in its header, the swapped-in one after.
    metadata = read_recording(tmp_path / "swap.mcap").metadata
    assert metadata["hypermorl"]["model_sha256"] == file_sha256(HOPPER)
    swap = metadata["hypermorl swap 1"]
    assert swap["model"] == str(other_seed) and swap["model_sha256"] == file_sha256(other_seed)
    assert "hypermorl swap 2" not in metadata  # (the refused ones are not swaps)


@needs_models
@pytest.mark.slow
def test_blend_in_moves_the_command_from_rest_to_the_policy(tmp_path: Path) -> None:
    """With blend_in_steps:=10 the k-th command after activation is k/10 of the action."""
    bridge = start_node("sim-bridge", "problem:=MO-Swimmer-v2", "lockstep:=true",
                        log=tmp_path / "bridge.log")
    controller = start_node("controller", "model:=MO-Swimmer-v2", "autostart:=false",
                            "use_sim_time:=true", "blend_in_steps:=10",
                            log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            commands = probe.collect(Float64MultiArray, "/effort_controller/commands",
                                     lambda msg: np.array(msg.data))
            actions = probe.collect(Float64MultiArray, "/controller/policy_action",
                                    lambda msg: np.array(msg.data))
            assert _transition(probe, Transition.TRANSITION_CONFIGURE)
            # Both readers know their writers before the first command is sent.
            assert probe.matched("/effort_controller/commands")
            assert probe.matched("/controller/policy_action")
            assert _transition(probe, Transition.TRANSITION_ACTIVATE)
            assert probe.spin_until(lambda: len(commands) >= 30 and len(actions) >= 30,
                                    timeout=60)
    finally:
        assert stop_node(controller) == 0 and stop_node(bridge) == 0
    # The first states may be answered with zeros before the sim clock is followed; the blend
    # counts the policy's commands.
    first = next(i for i, c in enumerate(commands) if c.any())
    offset = len(commands) - len(actions)  # zero commands carry no policy action
    for k in range(1, 11):
        command, action = commands[first + k - 1], actions[first + k - 1 - offset]
        np.testing.assert_allclose(command, action * (k / 10), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(commands[first + 12], actions[first + 12 - offset])
