"""
``controller``: a preference-conditioned effort controller served from a Hyper-MORL model.

Subscribes to ``preference`` (std_msgs/Float64MultiArray), ``joint_states`` and, for robots
with a free root, ``odom`` (paired with the joint state of the same stamp).  Every new joint
state becomes the policy's observation (the problem's one observation function, joints matched
by name), is normalized with the model's statistics, and the generated policy's mean action is
published on ``effort_controller/commands`` (JointGroupEffortController convention).  Names
are relative, so ``-r __ns:=/robot1`` serves the bridge in that namespace.

θ(ω) is generated once per preference change, not per step; with ``preference_ramp_time`` > 0
the preference moves linearly to the new one over that time and θ follows it.  The ramp runs on
the joint states' stamps (the bridge's sim time), from the first state after the preference
came, so a lockstep run ramps the same way every time.  The accepted preference is published
latched on ``~/active_preference`` and is also the ``preference`` parameter (during a ramp,
the one being moved to: the confirmation a publisher waits for); ``~/status`` and
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz) report the model, the preference in
use at that moment, control latency and rejected messages.  Bad input never stops the controller:
invalid preferences are rejected (the last valid one stays), unusable joint states give zero
efforts, efforts are clamped to the actuator ranges as the training env clamps them (Humanoid:
by the actuator) and are never non-finite.

With ``record`` set, the run is recorded to MCAP (rosbag2 layout): ``preference``,
``joint_states``, ``odom``, ``objectives`` and the commands, from a thread off the executor
(``ros/recording/recorder.py``); messages lost all the same are counted in ``~/status``.
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hypermorl_ros.shipped import (DEFAULT_PROBLEM, default_model_path, shipped_model_path,
                                   shipped_problems)
from hypermorl_ros.ros.interfaces import (CLOCK_IN_NAMESPACE, COMMANDS, CONTROLLER,
                                          JOINT_STATES, LATCHED_QOS, LATEST_QOS, OBJECTIVES, ODOM,
                                          PREFERENCE, RECORDED_QOS, STATE_QOS, Root,
                                          StatusPublisher, command_message, ns_from_time,
                                          root_from_odometry)
from hypermorl_ros.serving.joints import StateError, joint_source, other_problems
from hypermorl_ros.ros.node_main import RateLimitedLog, run_node
from hypermorl_ros.ros.parameters import NodeParameter, declare_all
from hypermorl_ros.ros.recording.recorder import TopicRecorder, recording_path
from hypermorl_ros.core.preferences import PreferenceError, ramp_preference, validate_preference


# Odometry messages held for the joint states of their stamps (which may come after them).
ODOMETRY_KEPT = 8


class _Window:
    """Joint states handled since the last status message, and why the last one failed."""

    def __init__(self):
        self.states = self.rejected = 0
        self.reason = ""


class Controller(Node):
    PARAMETERS = [
        NodeParameter("model", "", "model file, run folder or reference checkpoint folder "
                      "(empty: the shipped model of `problem`)", read_only=True),
        NodeParameter("problem", "", "with model empty: serve the shipped model of this "
                      f"problem (empty: {DEFAULT_PROBLEM})", read_only=True),
        NodeParameter("preference", None, "the active preference ω (normalized to sum 1)",
                      shown_default="equal weights"),
        NodeParameter("preference_ramp_time", 0.0, "seconds (of joint-state stamps) over "
                      "which ω moves linearly to a new preference (0: jump)", minimum=0),
        NodeParameter("state_timeout", 0.5, "joint states stamped further than this (s) "
                      "from the node clock, behind or ahead, give zero efforts", minimum=0),
        NodeParameter("record", "", "MCAP recording: a .mcap path, a directory (time-stamped "
                      "file) or empty (off)", read_only=True),
        NodeParameter("command_topic", COMMANDS, "where efforts are published",
                      read_only=True),
        NodeParameter("joints", [""], "the robot's names for the model's joints, in the order "
                      "the start-up log lists them, for a robot whose URDF names them otherwise "
                      "(empty: the model's own names)", read_only=True,
                      shown_default="the model's names"),
    ]

    def __init__(self, cli_args: list[str] | None = None, **kwargs):
        # The clock in the namespace, unless ``cli_args`` (the node's own arguments) say else.
        super().__init__(CONTROLLER, cli_args=CLOCK_IN_NAMESPACE if cli_args is None else cli_args,
                         **kwargs)
        declare_all(self, self.PARAMETERS, skip=("preference",))
        self.load_model()
        self.rejected_preferences = 0
        self.rejected_states = 0
        self.commands_sent = 0
        self.window = _Window()
        self.latencies: deque[float] = deque(maxlen=2000)
        # The free root's newest odometry by stamp, and the newest joint state still waiting
        # for the odometry of its own stamp.
        self.odometry: dict[int, Root] = {}
        self.pending_state: JointState | None = None
        # (start, target, start stamp in ns or None until the first state, duration in s)
        self.ramp: tuple[np.ndarray, np.ndarray, int | None, float] | None = None
        self._setting_parameter = False
        self.state_timeout = float(self.get_parameter("state_timeout").value)
        self.log = RateLimitedLog(self.get_logger())
        self.create_interfaces()

        self.recorder = None
        try:
            initial = validate_preference(self.get_parameter("preference").value, self.obj_dim)
        except PreferenceError as exc:
            raise ValueError(f"parameter preference: {exc}") from None
        self.apply_preference(initial, ramp=False)
        self.recorder = self.start_recording(self.command_pub.topic_name)
        self.get_logger().info(
            f"serving {self.server.model.env_id} from {self.model_path}; joints "
            f"[{', '.join(self.expected_names)}]; commands on {self.command_pub.topic_name} "
            f"for [{', '.join(self.command_names)}]"
            + (f"; recording to {self.recorder.path}" if self.recorder else ""))

    def load_model(self) -> None:
        """Load the model and its joint names; declare ``preference`` with its default."""
        # Imported here, not at the top: they load torch, which --help does not need.
        from hypermorl_ros.core.model_file import ModelFileError
        from hypermorl_ros.evaluation.importer import load_model
        from hypermorl_ros.serving.policy_server import PolicyServer

        path = self.get_parameter("model").value or self._shipped_model()
        try:
            model = load_model(path)
        except ModelFileError as exc:
            raise ValueError(str(exc)) from None
        self.server = PolicyServer(model)
        self.robot_names = self._robot_names()
        to_robot = {model_name: name for name, model_name in self.robot_names.items()}
        self.expected_names = tuple(to_robot.get(n, n) for n in self.server.joints.names)
        self.command_names = tuple(to_robot.get(n, n) for n in self.server.joints.command_joints)
        self.model_path = str(path)
        self.obj_dim = model.obj_dim
        parameter = next(p for p in self.PARAMETERS if p.name == "preference")
        parameter.declare(self, default=[1.0 / model.obj_dim] * model.obj_dim)

    def create_interfaces(self) -> None:
        """Create the publishers, subscriptions, parameter callbacks and the status timer."""
        self.command_pub = self.create_publisher(
            Float64MultiArray, self.get_parameter("command_topic").value, RECORDED_QOS)
        self.active_pub = self.create_publisher(Float64MultiArray, "~/active_preference",
                                                LATCHED_QOS)
        self.status = StatusPublisher(self, self.server.problem.env_id)
        self.create_subscription(Float64MultiArray, PREFERENCE, self.on_preference,
                                 STATE_QOS)
        self.state_sub = self.create_subscription(JointState, JOINT_STATES,
                                                  self.on_joint_state, LATEST_QOS)
        if self.server.joints.free_qpos_adr is not None:
            self.create_subscription(Odometry, ODOM, self.on_odometry, LATEST_QOS)
        self.add_pre_set_parameters_callback(self.normalize_parameters)
        self.add_on_set_parameters_callback(self.validate_parameters)
        self.add_post_set_parameters_callback(self.apply_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self.publish_status, clock=steady)

    def _robot_names(self) -> dict[str, str]:
        """Return the ``joints`` parameter as robot name -> model name (empty: no renaming)."""
        names = [name for name in self.get_parameter("joints").value if name]
        model = self.server.joints.names
        if not names:
            return {}
        if len(names) != len(model) or len(set(names)) != len(names):
            raise ValueError(f"parameter joints: {len(names)} names ({', '.join(names)}), the "
                             f"model has {len(model)} joints ({', '.join(model)}), each named "
                             "once")
        return dict(zip(names, model))

    def _shipped_model(self) -> str:
        problem = self.get_parameter("problem").value
        path = shipped_model_path(problem) if problem else default_model_path()
        if path is None:
            raise ValueError(f"no shipped model for {problem or 'the default problem'}: set "
                             f"-p model:=PATH (shipped: {', '.join(shipped_problems())})")
        return str(path)

    # -- preferences ------------------------------------------------------------------------

    def apply_preference(self, target: np.ndarray, ramp: bool = True,
                         mirror_parameter: bool = True) -> None:
        """Make ``target`` (validated) the active preference, ramping if configured."""
        ramp_time = float(self.get_parameter("preference_ramp_time").value)
        self.active_target = target
        if ramp and ramp_time > 0:
            self.ramp = (self.server.preference.copy(), target, None, ramp_time)
        else:
            self.ramp = None
            self.server.set_preference(target)
        self.announce(target)
        if not mirror_parameter:  # set through the parameter itself
            return
        self._setting_parameter = True
        try:
            self.set_parameters([Parameter("preference", Parameter.Type.DOUBLE_ARRAY,
                                           [float(x) for x in target])])
        finally:
            self._setting_parameter = False

    def announce(self, target: np.ndarray) -> None:
        """Publish ``target`` as the active preference (latched)."""
        self.active_pub.publish(Float64MultiArray(data=[float(x) for x in target]))

    def advance_ramp(self, stamp_ns: int) -> None:
        """
        Move a ramp on to its preference at ``stamp_ns``, the state about to be acted on.

        Stamps, not the node clock: under sim time the /clock and /joint_states messages
        arrive in either order, which would make a lockstep run ramp differently each time.
        The ramp starts at the first state after the preference came, and again from where
        it is if time runs backwards (a restarted simulation).
        """
        if self.ramp is None:
            return
        start, target, t0_ns, duration = self.ramp
        if t0_ns is None or stamp_ns < t0_ns:
            start, t0_ns = self.server.preference.copy(), stamp_ns
            self.ramp = (start, target, t0_ns, duration)
        self.server.set_preference(ramp_preference(start, target, stamp_ns - t0_ns, duration))
        if (stamp_ns - t0_ns) * 1e-9 >= duration:
            self.ramp = None

    def on_preference(self, msg: Float64MultiArray) -> None:
        try:
            target = validate_preference(msg.data, self.obj_dim)
        except PreferenceError as exc:
            self.rejected_preferences += 1
            self.log.warning(f"rejected preference {list(msg.data)[:8]}: {exc}; keeping "
                             f"({', '.join(f'{w:.4f}' for w in self.active_target)})")
            return
        if np.array_equal(target, self.active_target):
            # A repeat (a tool re-sending until it sees the confirmation): confirm it again
            # without restarting a ramp that is under way.
            self.announce(target)
            return
        self.apply_preference(target)

    # ROS 2's three parameter stages: normalize the request, validate it, then act on what was
    # stored, so a batch that fails changes nothing and a ramp time set beside a preference
    # applies to it.

    def normalize_parameters(self, parameters: list[Parameter]) -> list[Parameter]:
        """Store a requested preference normalized (integers too: ``[1, 0]``)."""
        if self._setting_parameter:
            return parameters
        normalized = []
        for parameter in parameters:
            if parameter.name == "preference":
                try:
                    values = validate_preference(parameter.value, self.obj_dim)
                except PreferenceError:
                    # As doubles, so that validate_parameters refuses it and says why (an
                    # integer array would be refused for its type before that).
                    values = _as_doubles(parameter.value)
                if values is not None:
                    parameter = Parameter("preference", Parameter.Type.DOUBLE_ARRAY,
                                          [float(x) for x in values])
            normalized.append(parameter)
        return normalized

    def validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == "preference" and not self._setting_parameter:
                try:
                    validate_preference(parameter.value, self.obj_dim)
                except PreferenceError as exc:
                    self.rejected_preferences += 1
                    self.log.warning(f"rejected parameter preference {parameter.value}: {exc}")
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def apply_parameters(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == "state_timeout":
                self.state_timeout = float(parameter.value)
            if parameter.name == "preference" and not self._setting_parameter:
                self.apply_preference(np.array(parameter.value, dtype=np.float64),
                                      mirror_parameter=False)

    # -- control ----------------------------------------------------------------------------

    def on_odometry(self, msg: Odometry) -> None:
        stamp_ns = ns_from_time(msg.header.stamp)
        self.odometry.pop(stamp_ns, None)
        self.odometry[stamp_ns] = root_from_odometry(msg)
        if len(self.odometry) > ODOMETRY_KEPT:
            del self.odometry[next(iter(self.odometry))]  # the longest held
        pending = self.pending_state
        if pending is not None and ns_from_time(pending.header.stamp) == stamp_ns:
            self.pending_state = None
            self.on_joint_state(pending)

    def on_joint_state(self, msg: JointState) -> None:
        received = time.perf_counter()
        stamp_ns = ns_from_time(msg.header.stamp)
        root = self.odometry.get(stamp_ns)
        if self.server.joints.free_qpos_adr is not None and root is None:
            # The bridge sends the root's odometry with the same stamp; topics arrive in
            # either order, so a state waits for its odometry (an exact-time pairing, also
            # when the stamps start again from zero: a restarted bridge).
            if self.pending_state is not None:
                self.log.warning("joint states without odometry of the same stamp: waiting "
                                 "for odometry")
            self.pending_state = msg
            return
        self.advance_ramp(stamp_ns)
        self.window.states += 1
        efforts = np.zeros(len(self.server.low))
        try:
            self.check_age(stamp_ns)
            names = ([self.robot_names.get(name, name) for name in msg.name]
                     if self.robot_names else msg.name)
            efforts = self.server.act(names, msg.position, msg.velocity, msg.effort, root)
        except (StateError, ValueError, TypeError, IndexError) as exc:
            self.rejected_states += 1
            self.window.rejected += 1
            self.window.reason = self.explain(msg, exc)
            self.log.warning(f"zero efforts: {self.window.reason}")
        self.command_pub.publish(command_message(efforts, stamp_ns))
        self.commands_sent += 1
        self.latencies.append(time.perf_counter() - received)

    def check_age(self, stamp_ns: int) -> None:
        """
        Raise :class:`StateError` for a state stamped more than ``state_timeout`` from the clock.

        Too old: a state stamped far behind this node's clock is most often sim time read on
        wall time (the bridge stamps with its sim time): when a clock is published in the
        namespace, the controller switches to it (``use_sim_time``, unless that was set
        false) and goes on.  Too new: a publisher whose clock runs ahead (wall-time stamps
        read on sim time, or another machine's unsynchronized clock) would otherwise pass the
        check with any delay.  Under sim time before the first clock message there is nothing
        to compare with.
        """
        now_ns = self.get_clock().now().nanoseconds
        age = (now_ns - stamp_ns) * 1e-9
        if -self.state_timeout <= age <= self.state_timeout:
            return
        on_sim_time = self.get_parameter("use_sim_time").value
        clock_topic = self.resolve_topic_name("/clock")  # the clock it follows, remaps applied
        if age < 0:
            if on_sim_time and now_ns == 0:
                return
            hint = (f"wall-time stamps read on the sim time of {clock_topic}? set "
                    "use_sim_time:=false" if on_sim_time and -age > 3600 else
                    "the publisher's clock runs ahead of this machine's: synchronize them")
            raise StateError(f"joint state is stamped {-age:.3f} s ahead of this node's "
                             f"{'sim' if on_sim_time else 'wall'} clock (state_timeout "
                             f"{self.state_timeout:g} s): {hint}")
        clock_published = self.count_publishers(clock_topic) > 0
        # use_sim_time false given on the command line or in a parameter file is the user's
        # choice, which the switch respects (rclpy keeps a node's overrides in this attribute).
        chosen = "use_sim_time" in self._parameter_overrides
        if not on_sim_time and clock_published and not chosen:
            self.get_logger().info(
                f"joint states are stamped {age:.0f} s behind wall time and {clock_topic} is "
                "published: following that sim clock (use_sim_time true)")
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
            return
        if on_sim_time:
            hint = (f"this node runs on the sim time of {clock_topic}; is that the clock of "
                    "the bridge that publishes the joint states?")
        elif age > 3600 and clock_published:
            hint = (f"its stamp looks like sim time and {clock_topic} is published, but "
                    "use_sim_time is set false: set use_sim_time:=true")
        elif age > 3600:
            hint = (f"its stamp looks like sim time, but nothing publishes {clock_topic}: "
                    "publish the simulator's clock there, or set use_sim_time:=true")
        else:
            hint = "the publisher is late or stamps with another clock; raise state_timeout?"
        raise StateError(f"joint state is {age:.3f} s old by this node's "
                         f"{'sim' if on_sim_time else 'wall'} clock "
                         f"(state_timeout {self.state_timeout:g} s): {hint}")

    def explain(self, msg: JointState, exc: Exception) -> str:
        """Say why a state was rejected, naming both problems when it is another robot's."""
        missing = [n for n in self.expected_names if n not in set(msg.name)]
        if not missing:
            return str(exc)
        model_problem = self.server.model.env_id.removeprefix("hypermorl_ros/")
        if other_problems(msg.name, model_problem):
            fix = f"serve a model of the bridge's problem or run a {model_problem} bridge"
        else:
            fix = ("if the robot names the model's joints otherwise, give its names in the "
                   f"model's order ({', '.join(self.server.joints.names)}) as -p joints:=[...]")
        return (f"{joint_source(msg.name, model_problem)} on {self.state_sub.topic_name} "
                f"({len(msg.name)} joints: {', '.join(list(msg.name)[:8])}); they lack "
                f"{', '.join(missing)}: {fix}")

    # -- status and recording ---------------------------------------------------------------

    def publish_status(self) -> None:
        latency = np.array(self.latencies) * 1e3 if self.latencies else np.zeros(1)
        values = {
            "model": self.model_path,
            "env_id": self.server.model.env_id,
            "preference": " ".join(f"{x:.4f}" for x in self.server.preference),
            "latency_p50_ms": f"{np.percentile(latency, 50):.3f}",
            "latency_p99_ms": f"{np.percentile(latency, 99):.3f}",
            "states_last_s": str(self.window.states),
            "commands_sent": str(self.commands_sent),
            "rejected_preferences": str(self.rejected_preferences),
            "rejected_states": str(self.rejected_states),
        }
        if self.recorder is not None:
            values["recording"] = f"{self.recorder.path} ({self.recorder.count} messages)"
            values["recording_lost"] = str(self.recorder.lost)
        level, message = self.health()
        self.window = _Window()
        self.status.publish(level, message, values)

    def health(self) -> tuple[bytes, str]:
        """Return (diagnostic level, message) for the second since the last status."""
        window = self.window
        if window.rejected and window.rejected * 2 >= window.states:
            return DiagnosticStatus.ERROR, (f"{window.rejected} of {window.states} joint states "
                                            f"rejected (zero efforts): {window.reason}")
        if self.recorder is not None and self.recorder.lost:
            return DiagnosticStatus.WARN, f"recording lost {self.recorder.lost} messages"
        if window.rejected:
            return DiagnosticStatus.WARN, (f"{window.rejected} of {window.states} joint states "
                                           f"rejected: {window.reason}")
        if not window.states:
            return DiagnosticStatus.WARN, (f"no joint states on {self.state_sub.topic_name} in "
                                           "the last second (the bridge paused, or none runs)")
        return DiagnosticStatus.OK, "serving"

    def start_recording(self, command_topic: str) -> TopicRecorder | None:
        target = self.get_parameter("record").value
        if not target:
            return None
        from hypermorl_ros.core.model_file import file_sha256

        identity = file_sha256(self.model_path) if os.path.isfile(self.model_path) else ""
        topics = [(PREFERENCE, Float64MultiArray, STATE_QOS),
                  (self.active_pub.topic_name, Float64MultiArray, LATCHED_QOS),
                  (JOINT_STATES, JointState, RECORDED_QOS),
                  (OBJECTIVES, Float64MultiArray, RECORDED_QOS),
                  (command_topic, Float64MultiArray, RECORDED_QOS)]
        if self.server.joints.free_qpos_adr is not None:
            topics.append((ODOM, Odometry, RECORDED_QOS))
        metadata = {"model": self.model_path, "model_sha256": identity,
                    "env_id": self.server.model.env_id, "model_source": self.server.model.source,
                    "objective_names": ",".join(self.server.model.objective_names)}
        try:  # the file opens first, so a failure here leaves no node or thread behind
            return TopicRecorder(self.context, self.get_namespace(),
                                 f"{self.get_name()}_recorder", recording_path(target), topics,
                                 metadata)
        except OSError as exc:
            raise ValueError(f"parameter record: cannot write a recording at {target} "
                             f"({exc.strerror or exc})") from None

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()


def _as_doubles(values) -> list[float] | None:
    """Return a parameter's numbers (a list, or the array.array of a service call) as floats."""
    try:
        items = list(values)
    except TypeError:
        return None
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items):
        return None
    return [float(x) for x in items]


def main(args: list[str] | None = None) -> int:
    return run_node(Controller, "controller", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())
