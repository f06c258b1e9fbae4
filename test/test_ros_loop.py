"""The sim bridge and the controller in separate processes close the loop over loopback DDS."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from hypermorl_ros.evaluation.evaluate import rollout_deterministic
from hypermorl_ros.evaluation.importer import import_reference
from hypermorl_ros.ros.interfaces import STATE_QOS, command_message, ns_from_time
from reference_data import reference_path
from ros_helpers import probe_node, start_node, stop_node

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def swimmer_model(tmp_path_factory) -> Path:
    """Return the authors' pretrained MO-Swimmer-v2 hypernet, imported (it really trades)."""
    model = import_reference(reference_path("upstream-checkpoints", "MO-Swimmer-v2"))
    return model.save(tmp_path_factory.mktemp("model") / "model.safetensors")


@pytest.mark.slow
def test_closed_loop_follows_the_preference(swimmer_model: Path, tmp_path: Path) -> None:
    bridge = start_node("sim-bridge", "problem:=MO-Swimmer-v2", "lockstep:=true",
                        log=tmp_path / "bridge.log")
    controller = start_node("controller", f"model:={swimmer_model}", "preference:=[1.0, 0.0]",
                            "use_sim_time:=true", log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            episodes = probe.collect(Float64MultiArray, "/sim_bridge/episode_return",
                                     lambda msg: np.array(msg.data))
            assert probe.spin_until(lambda: len(episodes) >= 1, timeout=120), \
                (tmp_path / "controller.log").read_text()
            probe.set_preference([0.0, 1.0])
            # The episode under way switches preference midway; the next runs on (0, 1).
            switched = len(episodes)
            assert probe.spin_until(lambda: len(episodes) >= switched + 2, timeout=120)
    finally:
        assert stop_node(controller) == 0
        assert stop_node(bridge) == 0

    from hypermorl_ros.core.model_file import HyperMORLModel
    model = HyperMORLModel.load(swimmer_model)
    prefs = np.array([[1.0, 0.0], [0.0, 1.0]])
    expected = rollout_deterministic("MO-Swimmer-v2", model.layout,
                                     model.generate(prefs), model.obs_mean,
                                     model.obs_var).objectives
    fast, frugal = episodes[0], episodes[switched + 1]
    print("closed loop", fast, frugal, "evaluate", expected)
    assert fast[0] > frugal[0] and frugal[1] > fast[1]  # the trade-off follows ω
    # Lockstep makes the loop the evaluator's rollout: same numbers up to float round-off.
    np.testing.assert_allclose(fast, expected[0], rtol=1e-6)
    np.testing.assert_allclose(frugal, expected[1], rtol=1e-6)


def test_humanoid_loop_equals_evaluation(tmp_path: Path, untrained_model_file) -> None:
    """
    Run MO-Humanoid-v2 in the lockstep loop: it is still the evaluator's rollout.

    Free root, odometry, forward-derived observation, unclamped commands.
    """
    model_path = untrained_model_file("MO-Humanoid-v2")
    bridge = start_node("sim-bridge", "problem:=MO-Humanoid-v2", "lockstep:=true",
                        "start_paused:=true", "pause_at_episode_end:=true",
                        log=tmp_path / "bridge.log")
    controller = start_node("controller", f"model:={model_path}", "use_sim_time:=true",
                            log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            episodes = probe.collect(Float64MultiArray, "/sim_bridge/episode_return",
                                     lambda msg: np.array(msg.data))
            # An untrained humanoid falls within a second: run its one episode only once
            # this probe hears the bridge, or its return can go out before discovery.
            pause = probe.node.create_client(SetBool, "/sim_bridge/pause")
            assert probe.spin_until(lambda: pause.service_is_ready() and probe.node
                                    .count_publishers("/sim_bridge/episode_return") > 0,
                                    timeout=90)
            probe.spin_for(1.0)
            pause.call_async(SetBool.Request(data=False))
            assert probe.spin_until(lambda: len(episodes) >= 1, timeout=120), \
                (tmp_path / "controller.log").read_text()
    finally:
        assert stop_node(controller) == 0
        assert stop_node(bridge) == 0
    from hypermorl_ros.core.model_file import HyperMORLModel
    model = HyperMORLModel.load(model_path)
    expected = rollout_deterministic("MO-Humanoid-v2", model.layout,
                                     model.generate(np.array([[0.5, 0.5]])), model.obs_mean,
                                     model.obs_var)
    print("loop", episodes[0], "evaluate", expected.objectives[0], expected.lengths[0])
    # The root's linear velocity crosses in the body frame (REP-105) and back: ~1e-15 a step.
    np.testing.assert_allclose(episodes[0], expected.objectives[0], rtol=1e-6)


def test_lockstep_bridge_steps_only_on_the_answer_to_its_state(tmp_path: Path) -> None:
    """
    Step a lockstep simulation only on the answer to the state it sent.

    A late answer to an earlier state (sent before a pause, or to a republished state) must
    not move it: that would apply last step's action now.
    """
    bridge = start_node("sim-bridge", "problem:=MO-Swimmer-v2", "lockstep:=true",
                        log=tmp_path / "bridge.log")
    try:
        with probe_node() as probe:
            states = probe.collect(JointState, "/joint_states")
            objectives = probe.collect(Float64MultiArray, "/objectives")
            pub = probe.node.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                              STATE_QOS)
            assert probe.spin_until(lambda: states and pub.get_subscription_count() > 0, 60)
            stamp = ns_from_time(states[-1].header.stamp)
            pub.publish(command_message(np.zeros(2), stamp - 1))  # answers an earlier state
            probe.spin_for(1.0)
            assert not objectives
            pub.publish(command_message(np.zeros(2), stamp))
            assert probe.spin_until(lambda: len(objectives) == 1, timeout=60)
            pub.publish(command_message(np.zeros(2), stamp))  # the same answer once more
            probe.spin_for(1.0)
            assert len(objectives) == 1
            pub.publish(Float64MultiArray(data=[0.0, 0.0]))  # a plain command still steps
            assert probe.spin_until(lambda: len(objectives) == 2, timeout=60)
    finally:
        assert stop_node(bridge) == 0
