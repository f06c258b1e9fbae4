"""The controller under malformed input, and its preference handling, over real DDS."""

from __future__ import annotations

import array
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hypermorl_ros.core.preferences import ramp_preference
from hypermorl_ros.envs import make_env
from paths import BIN, EXAMPLES
from process_helpers import still_running
from ros_helpers import SWIMMER_JOINTS, probe_node, start_node, stop_node

pytestmark = pytest.mark.ros


def valid_state(rng: np.random.Generator) -> JointState:
    msg = JointState(name=list(SWIMMER_JOINTS))
    msg.position = rng.uniform(-1, 1, 5).tolist()
    msg.velocity = rng.uniform(-3, 3, 5).tolist()
    return msg


def malformed_states(rng: np.random.Generator, count: int):
    kinds = ["missing", "nan", "inf", "lengths", "names", "stale", "empty", "huge", "dupes"]
    for i in range(count):
        msg, kind = valid_state(rng), kinds[i % len(kinds)]
        if kind == "missing":
            keep = sorted(rng.choice(5, size=int(rng.integers(0, 5)), replace=False))
            msg.name = [SWIMMER_JOINTS[k] for k in keep]
            msg.position = [msg.position[k] for k in keep]
            msg.velocity = [msg.velocity[k] for k in keep]
        elif kind == "nan":
            msg.position[int(rng.integers(5))] = math.nan
        elif kind == "inf":
            msg.velocity[int(rng.integers(5))] = -math.inf
        elif kind == "lengths":
            msg.position = msg.position[: int(rng.integers(0, 5))]
        elif kind == "names":
            msg.name = [f"joint_{k}" for k in range(5)]
        elif kind == "stale":
            msg.header.stamp = Time(sec=1)  # long ago (the node clock is wall time here)
        elif kind == "empty":
            msg = JointState()
        elif kind == "huge":
            msg.position = (rng.normal(size=5) * 1e300).tolist()
        elif kind == "dupes":
            msg.name = [SWIMMER_JOINTS[0]] * 5
        yield msg


def malformed_preferences(rng: np.random.Generator, count: int):
    for i in range(count):
        kind = i % 6
        if kind == 0:
            data = rng.uniform(0, 1, int(rng.choice([0, 1, 3, 7]))).tolist()
        elif kind == 1:
            data = [math.nan, 0.5]
        elif kind == 2:
            data = [math.inf, 1.0]
        elif kind == 3:
            data = [-0.5, 1.5]
        elif kind == 4:
            data = [0.0, 0.0]
        else:
            data = [-math.inf, math.nan]
        yield Float64MultiArray(data=data)


@pytest.mark.slow
def test_fuzzed_input_never_breaks_the_controller(tmp_path: Path, untrained_model_file) -> None:
    model = untrained_model_file("MO-Swimmer-v2")
    controller = start_node("controller", f"model:={model}", "use_sim_time:=false",
                            "state_timeout:=5.0", log=tmp_path / "controller.log")
    action_space = make_env("MO-Swimmer-v2").action_space
    low, high = action_space.low, action_space.high
    commands: list[list[float]] = []
    active: list[list[float]] = []
    status: list[DiagnosticArray] = []
    rng = np.random.default_rng(0)
    try:
        with probe_node() as probe:
            node = probe.node
            node.create_subscription(Float64MultiArray, "/effort_controller/commands",
                                     lambda m: commands.append(list(m.data)),
                                     QoSProfile(depth=1000))
            node.create_subscription(
                Float64MultiArray, "/controller/active_preference",
                lambda m: active.append(list(m.data)),
                QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            node.create_subscription(DiagnosticArray, "/controller/status", status.append,
                                     QoSProfile(depth=10))
            states = node.create_publisher(JointState, "/joint_states", QoSProfile(depth=100))
            prefs = node.create_publisher(Float64MultiArray, "/preference", QoSProfile(depth=100))
            assert probe.spin_until(lambda: states.get_subscription_count() > 0
                                    and prefs.get_subscription_count() > 0, timeout=60)
            assert probe.spin_until(lambda: active == [[0.5, 0.5]], timeout=60)

            now = node.get_clock().now().to_msg()
            bad_states = malformed_states(rng, 5000)
            bad_prefs = malformed_preferences(rng, 5000)
            for i, (state, pref) in enumerate(zip(bad_states, bad_prefs)):
                if state.header.stamp.sec == 0:
                    state.header.stamp = now
                states.publish(state)
                prefs.publish(pref)
                if i % 50 == 0:
                    probe.spin_for(0.005)
            probe.spin_for(2.0)

            # Let the controller work through what it queued, until it falls quiet.
            quiet_since, last = time.monotonic(), len(commands)
            deadline = quiet_since + 120.0
            while time.monotonic() - quiet_since < 0.5:
                assert time.monotonic() < deadline, \
                    "commands kept coming for 2 min after the input stopped: another node?"
                probe.spin_for(0.05)
                if len(commands) != last:
                    quiet_since, last = time.monotonic(), len(commands)

            def answer(state: JointState) -> list[float]:
                seen = len(commands)
                state.header.stamp = node.get_clock().now().to_msg()
                states.publish(state)
                assert probe.spin_until(lambda: len(commands) > seen, timeout=60)
                return commands[-1]

            # Valid input is still answered, and the last valid preference is unchanged.
            assert active[-1] == [0.5, 0.5]
            good = valid_state(rng)
            before = answer(good)
            assert np.abs(before).sum() > 0
            prefs.publish(Float64MultiArray(data=[3.0, 1.0]))  # normalized to (0.75, 0.25)
            assert probe.spin_until(lambda: active[-1] == [0.75, 0.25], timeout=60)
            assert answer(good) != before  # a new θ for the new preference

            # The preference is also a runtime parameter, validated the same way.
            client = node.create_client(SetParameters, "/controller/set_parameters")
            assert client.wait_for_service(timeout_sec=10)

            def set_preference(values):
                request = SetParameters.Request(parameters=[
                    Parameter("preference", Parameter.Type.DOUBLE_ARRAY,
                              values).to_parameter_msg()])
                future = client.call_async(request)
                assert probe.spin_until(future.done, timeout=60)
                return future.result().results[0]

            assert not set_preference([-1.0, 2.0]).successful
            assert set_preference([0.0, 2.0]).successful
            assert probe.spin_until(lambda: active[-1] == [0.0, 1.0], timeout=60)
            seen = len(status)
            assert probe.spin_until(lambda: len(status) > seen, timeout=60)
            assert controller.poll() is None
    finally:
        assert stop_node(controller) == 0

    # The controller acts on the newest joint state (and queues ten preferences), so it sees
    # a share of the 10,000 sent; every one it saw was rejected with a reason.
    values = {kv.key: kv.value for kv in status[-1].status[0].values}
    assert int(values["rejected_preferences"]) >= 200
    assert int(values["rejected_states"]) >= 200
    array = np.array(commands)
    assert len(array) > 200
    assert np.isfinite(array).all()
    assert (array >= low - 1e-12).all() and (array <= high + 1e-12).all()


def test_preference_ramp_moves_linearly(tmp_path: Path, untrained_model_file) -> None:
    """
    Ramp ω with preference_ramp_time from the old preference to the new one.

    The ramp runs in the time of the joint states' stamps, from the first state after the
    preference came.
    """
    import rclpy
    from rclpy.context import Context

    from hypermorl_ros.ros.controller import Controller

    model = untrained_model_file("MO-Swimmer-v2")
    context = Context()
    rclpy.init(context=context)
    try:
        node = Controller(context=context, parameter_overrides=[
            Parameter("model", value=str(model)), Parameter("use_sim_time", value=False),
            Parameter("preference", value=[1.0, 0.0]),
            Parameter("preference_ramp_time", value=1.0)])
        np.testing.assert_allclose(node.server.preference, [1.0, 0.0])
        node.on_preference(Float64MultiArray(data=[0.0, 1.0]))
        seen = []
        for k in range(26):   # states stamped 10.0 .. 11.25 s, as a bridge's clock counts
            node.advance_ramp(10 * 10**9 + k * 50_000_000)
            seen.append(node.server.preference.copy())
        seen = np.array(seen)
        # The bits hypermorl-steering ramps with: the states since the change times the period.
        expected = ramp_preference(np.array([1.0, 0.0]), np.array([0.0, 1.0]),
                                   np.arange(26) * 50_000_000, 1.0)
        assert np.array_equal(seen, expected)
        np.testing.assert_allclose(seen[0], [1.0, 0.0])      # the ramp starts at the first state
        np.testing.assert_allclose(seen[10], [0.5, 0.5])     # halfway at 10.5 s
        np.testing.assert_allclose(seen[20:], [[0.0, 1.0]] * 6)
        assert (np.diff(seen[:, 1]) >= -1e-12).all()         # monotonically towards the target
        assert node.ramp is None
        # Time running backwards mid-ramp (a restarted sim) restarts the ramp from where it is.
        node.on_preference(Float64MultiArray(data=[1.0, 0.0]))
        node.advance_ramp(20 * 10**9)
        node.advance_ramp(20_500_000_000)
        np.testing.assert_allclose(node.server.preference, [0.5, 0.5])
        node.advance_ramp(2 * 10**9)
        np.testing.assert_allclose(node.server.preference, [0.5, 0.5])
        node.advance_ramp(2_500_000_000)
        np.testing.assert_allclose(node.server.preference, [0.75, 0.25])
        node.close()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def _statuses(probe, topic: str) -> list[DiagnosticArray]:
    return probe.collect(DiagnosticArray, topic)


def test_a_mismatched_pair_is_named_by_both_nodes(tmp_path: Path) -> None:
    """
    A Hopper model against a Swimmer bridge: both ``~/status`` say ERROR and name both.

    Before, the controller repeated "joint state lacks joint(s) rootx, ..." and the bridge
    "dropped a command: 3 values, expected 2", while both reported OK.
    """
    bridge = start_node("sim-bridge", "problem:=MO-Swimmer-v2", log=tmp_path / "bridge.log")
    controller = start_node("controller", "model:=MO-Hopper-v2", "use_sim_time:=true",
                            log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            bridge_status = _statuses(probe, "/sim_bridge/status")
            controller_status = _statuses(probe, "/controller/status")

            def errors(statuses):
                return [s.status[0] for s in statuses if s.status[0].level == b"\x02"]
            assert probe.spin_until(lambda: errors(bridge_status) and errors(controller_status),
                                    timeout=90), (bridge_status[-1:], controller_status[-1:])
            said = errors(controller_status)[-1].message
            assert "the model is for robot MO-Hopper-v2" in said, said
            assert "the bridge simulates MO-Swimmer-v2" in said, said
            said = errors(bridge_status)[-1].message
            assert "commands have 3 values, MO-Swimmer-v2 takes 2" in said
            assert "MO-Hopper-v2" in said
    finally:
        assert stop_node(controller) == 0 and stop_node(bridge) == 0


def test_a_robot_file_edited_after_training_is_refused_by_the_controller(
        tmp_path: Path, untrained_model_file) -> None:
    """
    The arm's model against a bridge on a copy of its robot file with one gear changed.

    Same robot name, same joints: only the model digests tell them apart, and the controller
    names both and commands zero efforts instead of driving a robot it was not trained on.
    """
    model = untrained_model_file(str(EXAMPLES / "arm" / "arm.yaml"))
    edited = tmp_path / "arm"
    shutil.copytree(EXAMPLES / "arm", edited)
    text = (edited / "arm.yaml").read_text()
    assert "gear: 25" in text
    (edited / "arm.yaml").write_text(text.replace("gear: 25", "gear: 30"))
    bridge = start_node("sim-bridge", f"robot:={edited / 'arm.yaml'}",
                        log=tmp_path / "bridge.log")
    controller = start_node("controller", f"model:={model}", "use_sim_time:=true",
                            log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            status = _statuses(probe, "/controller/status")
            commands = probe.collect(Float64MultiArray, "/effort_controller/commands")

            def error() -> str:
                return next((s.status[0].message for s in reversed(status)
                             if s.status[0].level == b"\x02"), "")
            assert probe.spin_until(lambda: error() and commands, timeout=90), status[-1:]
            assert "its robot file was edited since training" in error(), error()
            assert "model digest" in error()
            assert all(not any(c.data) for c in commands)  # zero efforts only
    finally:
        assert stop_node(controller) == 0 and stop_node(bridge) == 0


def test_stale_states_without_a_clock_say_why(tmp_path: Path, untrained_model_file) -> None:
    """Sim-time stamps and no clock published: zero efforts, a WARN/ERROR naming the fix."""
    controller = start_node("controller", f"model:={untrained_model_file()}",
                            log=tmp_path / "controller.log")
    try:
        with probe_node() as probe:
            status = _statuses(probe, "/controller/status")
            states = probe.node.create_publisher(JointState, "/joint_states",
                                                 QoSProfile(depth=10))
            assert probe.spin_until(lambda: states.get_subscription_count() > 0, timeout=60)
            rng = np.random.default_rng(1)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not any(
                    s.status[0].level == b"\x02" for s in status):
                msg = valid_state(rng)
                msg.header.stamp = Time(sec=12, nanosec=0)  # sim time, far from wall time
                states.publish(msg)
                probe.spin_for(0.02)
            error = next(s.status[0] for s in status if s.status[0].level == b"\x02")
            assert "joint state is" in error.message and "old by this node's wall clock" in \
                error.message and "use_sim_time:=true" in error.message, error.message
    finally:
        assert stop_node(controller) == 0


def test_the_age_check_refuses_states_ahead_and_keeps_an_explicit_wall_clock(
        untrained_model_file) -> None:
    """
    States stamped ahead of the clock are refused; ``use_sim_time:=false`` given is kept.

    Before, only old states were refused: a state 10 s ahead passed the age check however
    late it arrived.  Under sim time before the first clock there is nothing to compare with.
    Sim-time stamps with a clock published switch a controller to sim time, unless its
    ``use_sim_time`` was set false, which then says so.
    """
    import rclpy
    from rclpy.context import Context
    from rosgraph_msgs.msg import Clock

    from hypermorl_ros.ros.controller import Controller
    from hypermorl_ros.core.robot_layout import StateError

    model = Parameter("model", value=str(untrained_model_file("MO-Swimmer-v2")))
    context = Context()
    rclpy.init(context=context)
    try:
        node = Controller(context=context, parameter_overrides=[
            model, Parameter("use_sim_time", value=True)])
        assert node.get_clock().now().nanoseconds == 0
        node.check_age(12 * 10**9)     # no clock message yet: accepted
        node.destroy_node()

        node = Controller(context=context, parameter_overrides=[model])
        now = node.get_clock().now().nanoseconds
        node.check_age(now + 400_000_000)   # 0.4 s ahead, inside state_timeout 0.5
        refusal = r"stamped (\d+\.\d{3}) s ahead of this node's wall clock.*synchronize"
        with pytest.raises(StateError, match=refusal) as refused:
            node.check_age(now + 10 * 10**9)
        # 10 s less the time since ``now`` was read (a few ms; more under load).
        since = (node.get_clock().now().nanoseconds - now) / 1e9
        ahead = float(re.search(refusal, str(refused.value)).group(1))
        assert 10.0 - since - 0.001 <= ahead <= 10.0
        clock = node.create_publisher(Clock, "/clock", 10)
        # At least: a bridge of an earlier test that ended under load may still be listed
        # until its DDS lease runs out, and it publishes nothing.
        assert node.count_publishers("/clock") >= 1
        node.check_age(12 * 10**9)         # sim-time stamps, a clock: switched to it
        assert node.get_parameter("use_sim_time").value is True
        node.destroy_publisher(clock)
        node.destroy_node()

        node = Controller(context=context, parameter_overrides=[
            model, Parameter("use_sim_time", value=False)])
        clock = node.create_publisher(Clock, "/clock", 10)
        with pytest.raises(StateError, match="use_sim_time is set false"):
            node.check_age(12 * 10**9)
        assert node.get_parameter("use_sim_time").value is False
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_node_that_cannot_start_says_why_on_one_line(tmp_path: Path) -> None:
    """
    Exit 2 with one ``error:`` line for every value a node cannot start with.

    Wrong types, out-of-range values, NaN, bad names, a malformed ``--ros-args`` rule (rcl's
    parse error) and a recording that cannot be written.
    """
    not_a_folder = tmp_path / "a-file"
    not_a_folder.write_text("")
    cases = [
        ("controller", "preference:=[0.5,abc]", "Couldn't parse parameter override rule"),
        ("sim-bridge", "seed:=[1,x]", "Couldn't parse parameter override rule"),
        ("controller", f"record:={not_a_folder / 'run.mcap'}", "cannot write a recording at"),
        ("controller", "state_timeout:=1", "expecting type 'DOUBLE'"),
        ("controller", "state_timeout:=-0.5", "out of range"),
        ("controller", "preference_ramp_time:=.nan", "out of range"),
        ("controller", "command_topic:=a b", "Invalid topic name"),
        ("sim-bridge", "seed:=-1", "out of range"),
        ("sim-bridge", "command_timeout:=-1.0", "out of range"),
    ]
    # All at once: each spends its few seconds importing, so two cores halve the wait.
    logs = [tmp_path / f"node-{i}.log" for i in range(len(cases))]
    processes = [start_node(executable, parameter, log=log)
                 for (executable, parameter, _), log in zip(cases, logs)]
    try:
        for (executable, parameter, said), process, log in zip(cases, processes, logs):
            code = process.wait(timeout=120)
            text = log.read_text()
            errors = [line for line in text.splitlines() if line.startswith("error: ")]
            assert code == 2 and len(errors) == 1 and "Traceback" not in text, (parameter, text)
            assert said in errors[0], (parameter, errors)
            assert parameter.split(":=")[0] in errors[0] or "topic" in errors[0], errors
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()


def test_parameters_are_normalized_validated_then_applied(tmp_path: Path,
                                                          untrained_model_file) -> None:
    """
    The controller's three parameter stages (ROS 2's pre-set, on-set and post-set callbacks).

    A preference set as integers is stored normalized; a ramp time set beside a preference
    ramps that preference; a batch with one bad value changes nothing.  A node-name remap on
    the command line renames the controller but not its recorder, and a quoted ``-p`` string
    stays a string (what the demo and the explorer pass).
    """
    import rclpy
    from rclpy.context import Context

    from hypermorl_ros.ros.controller import Controller
    from hypermorl_ros.ros.processes import parameter_value
    from hypermorl_ros.core.preferences import PreferenceError, validate_preference

    with pytest.raises(PreferenceError, match="overflows"):
        validate_preference([1e308, 1e308], 2)
    record = tmp_path / "2024 #1.mcap"
    context = Context()
    rclpy.init(context=context, args=[
        "controller", "--ros-args", "-r", "__node:=ctrl",
        "-p", f"record:={parameter_value(str(record))}", "-p", "use_sim_time:=false"])
    try:
        node = Controller(context=context, parameter_overrides=[
            Parameter("model", value=str(untrained_model_file("MO-Swimmer-v2")))])
        assert node.get_name() == "ctrl" and node.recorder.node.get_name() == "ctrl_recorder"
        assert node.get_parameter("record").value == str(record)

        assert node.set_parameters([Parameter("preference", value=[1, 3])])[0].successful
        assert list(node.get_parameter("preference").value) == [0.25, 0.75]
        assert node.server.preference.tolist() == [0.25, 0.75]
        for zeros in ([0, 0], array.array("q", [0, 0])):  # as a list, as a service call has it
            refused = node.set_parameters([Parameter("preference", value=zeros)])[0]
            assert not refused.successful and refused.reason == "all entries are zero"

        result = node.set_parameters_atomically([Parameter("preference_ramp_time", value=2.0),
                                                 Parameter("preference", value=[1.0, 0.0])])
        assert result.successful
        assert node.ramp is not None and node.ramp.duration == 2.0
        assert node.active_target.tolist() == [1.0, 0.0]

        result = node.set_parameters_atomically([Parameter("state_timeout", value=9.0),
                                                 Parameter("preference", value=[-1.0, 2.0])])
        assert not result.successful and "negative entry" in result.reason
        assert node.state_timeout == 0.5 and node.get_parameter("state_timeout").value == 0.5
        assert node.active_target.tolist() == [1.0, 0.0]
        assert not node.set_parameters([Parameter("state_timeout", value=-1.0)])[0].successful
        assert node.set_parameters([Parameter("state_timeout", value=3.0)])[0].successful
        assert node.state_timeout == 3.0
        node.close()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_robot_that_names_its_joints_otherwise(untrained_model_file) -> None:
    """
    Map the robot's joint names onto the model's with the ``joints`` parameter.

    The same state under the robot's names gets the same efforts; other names are refused with
    the fix, a wrong count at start-up.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from hypermorl_ros.ros.controller import Controller

    model = Parameter("model", value=str(untrained_model_file("MO-Swimmer-v2")))
    robot = [f"robot_{name}" for name in SWIMMER_JOINTS]
    context = Context()
    rclpy.init(context=context)
    nodes = []
    try:
        # Stamped once, answered whenever: a long state_timeout keeps the test off the clock.
        settings = [model, Parameter("use_sim_time", value=False),
                    Parameter("state_timeout", value=600.0)]
        plain = Controller(context=context, namespace="/plain", parameter_overrides=settings)
        renamed = Controller(context=context, namespace="/renamed", parameter_overrides=[
            *settings, Parameter("joints", value=robot)])
        probe = rclpy.create_node("probe", context=context)
        nodes = [plain, renamed, probe]
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        got: dict[str, list[float]] = {}
        for ns in ("/plain", "/renamed"):
            probe.create_subscription(Float64MultiArray, f"{ns}/effort_controller/commands",
                                      lambda msg, ns=ns: got.__setitem__(ns, list(msg.data)),
                                      QoSProfile(depth=10))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(
                node.command_pub.get_subscription_count() for node in (plain, renamed)):
            executor.spin_once(timeout_sec=0.05)

        state = valid_state(np.random.default_rng(3))
        state.header.stamp = plain.get_clock().now().to_msg()
        plain.on_joint_state(state)
        state.name = robot
        renamed.on_joint_state(state)
        while time.monotonic() < deadline and len(got) < 2:
            executor.spin_once(timeout_sec=0.05)
        assert got["/plain"] == got["/renamed"] and any(got["/plain"]), got

        state.name = [f"other_{name}" for name in SWIMMER_JOINTS]
        renamed.on_joint_state(state)
        assert "robot_rot" in renamed.window.reason and "-p joints:=" in renamed.window.reason
        with pytest.raises(ValueError, match="parameter joints: 2 names"):
            nodes.append(Controller(context=context, namespace="/wrong", parameter_overrides=[
                model, Parameter("joints", value=["a", "b"])]))
        # -p joints:=[] (rclpy keeps an empty list as NOT_SET): the model's own names.
        nodes.append(Controller(context=context, namespace="/empty", parameter_overrides=settings,
                                cli_args=["--ros-args", "-p", "joints:=[]"]))
        assert nodes[-1].expected_names == plain.expected_names == tuple(SWIMMER_JOINTS)
    finally:
        for node in nodes:
            getattr(node, "close", lambda: None)()
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_preference_is_published_again_until_confirmed() -> None:
    """The first publication may reach another reader: it goes out again until confirmed."""
    from hypermorl_ros.ros.interfaces import RESEND_PERIOD_S, publish_until_confirmed

    sent, spins = [], []

    def publish() -> bool:  # held back over the first three spins (no reader yet)
        if len(spins) < 3:
            return False
        sent.append(time.monotonic())
        return True

    def spin_once() -> None:
        spins.append(1)
        time.sleep(0.01)
    assert publish_until_confirmed(publish, lambda: len(sent) == 2, spin_once, timeout=10)
    assert len(spins) >= 3 and sent[1] - sent[0] >= RESEND_PERIOD_S
    assert not publish_until_confirmed(lambda: True, lambda: False, spin_once, timeout=0.1)


def test_malformed_ros_arguments_are_one_line_errors_of_every_ros_executable() -> None:
    """Report rcl's refusal of a malformed rule on one line (rclpy raises it as a traceback)."""
    import subprocess

    commands = [["hypermorl-preference", "0.5", "0.5"], ["hypermorl-replay", "any.mcap"],
                ["hypermorl-demo"], ["hypermorl-explorer"]]
    processes = [subprocess.Popen([str(BIN / name), *rest, "--ros-args", "-r", "no-arrow"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for name, *rest in commands]
    for (name, *_), process in zip(commands, processes):
        _, err = process.communicate(timeout=120)
        assert process.returncode == 2, (name, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(
            "error: Failed to parse ROS arguments: Couldn't parse remap rule: '-r no-arrow'"), err
        assert ".c:" not in lines[0], err  # rcl's C source places are dropped


def test_the_preference_client_starts_without_torch() -> None:
    """``hypermorl-preference`` runs once per preference a user sends: no torch to load."""
    import subprocess
    import sys

    check = ("import sys; from hypermorl_ros.ros.preference import main; "
             "print('torch' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_a_free_root_state_is_paired_with_the_odometry_of_its_stamp(untrained_model_file) -> None:
    """
    Ant's joint state acts with the odometry of its own stamp, whichever arrives first.

    Also when the stamps go back (a restarted bridge starts its sim time at zero again: the
    state waits for its odometry instead of taking the old run's) and when a newer odometry
    came before the state's own.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from hypermorl_ros.core.model_file import HyperMORLModel
    from hypermorl_ros.ros.controller import Controller
    from hypermorl_ros.ros.interfaces import answered_stamp, odometry_message, time_from_ns
    from hypermorl_ros.serving.policy_server import PolicyServer

    path = untrained_model_file("MO-Ant-v2")
    server = PolicyServer(HyperMORLModel.load(path))
    env = make_env("MO-Ant-v2")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    poses = []  # (joint state, odometry root, the efforts they call for)
    for _ in range(3):
        for _ in range(20):
            env.step(rng.uniform(-1, 1, env.action_space.shape))
        data = env.unwrapped.data
        position, velocity, effort = server.joints.joint_state(data)
        root = server.joints.odometry(data)
        state = JointState(name=list(server.joints.names), position=position.tolist(),
                           velocity=velocity.tolist(), effort=effort.tolist())
        poses.append((state, root, server.act(state.name, position, velocity, effort, root)))
    assert not np.array_equal(poses[0][2], poses[1][2])

    context = Context()
    rclpy.init(context=context)
    nodes = []
    try:
        node = Controller(context=context, parameter_overrides=[
            Parameter("model", value=str(path)), Parameter("use_sim_time", value=False),
            Parameter("state_timeout", value=600.0)])
        probe = rclpy.create_node("probe", context=context)
        nodes = [node, probe]
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        got: list[Float64MultiArray] = []
        probe.create_subscription(Float64MultiArray, "effort_controller/commands", got.append,
                                  QoSProfile(depth=10))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not node.command_pub.get_subscription_count():
            executor.spin_once(timeout_sec=0.05)

        def send(kind: str, pose: int, stamp_ns: int) -> None:
            state, root, _ = poses[pose]
            if kind == "odom":
                node.on_odometry(odometry_message(root, time_from_ns(stamp_ns), "torso"))
            else:
                state.header.stamp = time_from_ns(stamp_ns)
                node.on_joint_state(state)

        def commands(count: int) -> list[tuple[int, list[float]]]:
            while time.monotonic() < deadline and len(got) < count:
                executor.spin_once(timeout_sec=0.05)
            return [(answered_stamp(msg), list(msg.data)) for msg in got]

        now = node.get_clock().now().nanoseconds
        send("odom", 0, now)
        send("state", 0, now)                 # odometry first
        send("state", 1, now + 10**7)         # the state first: it waits ...
        assert len(commands(1)) == 1
        send("odom", 1, now + 10**7)          # ... for its odometry
        restart = now - 10**8                 # stamps back: no odometry of this stamp yet
        send("state", 2, restart)
        send("odom", 2, restart)
        send("odom", 0, now + 2 * 10**7)      # a newer odometry before the state's own
        send("odom", 1, now + 3 * 10**7)
        send("state", 0, now + 2 * 10**7)
        expected = [(now, 0), (now + 10**7, 1), (restart, 2), (now + 2 * 10**7, 0)]
        assert commands(4) == [(stamp, poses[pose][2].tolist()) for stamp, pose in expected]
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["timeout", "kill -9"])
@pytest.mark.slow
def test_nodes_end_with_the_test_run_however_it_ends(tmp_path: Path, sig: int) -> None:
    """A test run ended by a timeout's SIGTERM or by SIGKILL leaves none of its nodes running."""
    inner = tmp_path / "test_inner.py"
    inner.write_text(
        "import sys, time\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from ros_helpers import start_node\n\n"
        "def test_runs_a_node():\n"
        "    node = start_node('sim-bridge', 'problem:=MO-Swimmer-v2', 'lockstep:=true')\n"
        "    print('NODE', node.pid, flush=True)\n"
        "    time.sleep(600)\n")
    run = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                            str(inner)], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    try:
        line = next(line for line in run.stdout if line.startswith("NODE"))
        node = os.pidfd_open(int(line.split()[1]))
        time.sleep(2.0)  # (the node starting up, or spinning: both must end)
    finally:
        run.send_signal(sig)
        run.wait()
    assert not still_running([node], timeout=20), "the node outlived its test run"
