"""
``controller``: a preference-conditioned effort controller served from a Hyper-MORL model.

Subscribes to ``preference`` (std_msgs/Float64MultiArray), ``joint_states`` and, for robots
with a free root, ``odom`` (paired with the joint state of the same stamp).  Where a sim bridge
publishes the robot it simulates (``robot``, latched), a robot other than the model's (another
model digest: another robot file, or the same one edited since training) is named in one line
and gets zero efforts.  Every new joint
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

A managed (lifecycle) node: *configure* loads and validates the model, creates the interfaces
and starts the recording; *activate* starts commanding; *deactivate* publishes zero efforts
once and stops commanding; *cleanup* frees the model.  With ``autostart`` (the default) it
configures and activates itself, the one-command start; with ``autostart:=false`` a lifecycle
manager drives it (``~/change_state``).  Setting the ``model`` parameter while it runs swaps the
model: the new one is loaded and checked first (a model of another robot is refused, and the
old one goes on serving), then replaces the old one between two control steps; the loading
holds the control callbacks for its tens of milliseconds, which a real-time bridge's
``answer_wait`` covers.  Deactivation, cleanup and shutdown leave the robot on zero efforts.  With
``blend_in_steps`` > 0, the command moves linearly from the previous one to the policy's over
that many steps on activation, after a swap and on a preference jump; ``max_command_change``
bounds each command entry's change per step.  Both are off by default (the policy's action as
evaluated); ``~/policy_action`` carries the action before them.

With ``record`` set, the run is recorded to MCAP (rosbag2 layout): ``preference``,
``joint_states``, ``odom``, ``objectives``, the commands and the policy's actions, from a thread
off the executor (``ros/recording/recorder.py``); messages lost all the same are counted in
``~/status``.
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import NameValidationException
from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from hypermorl_ros.shipped import (DEFAULT_PROBLEM, default_model_path, shipped_model_path,
                                   shipped_problems)
from hypermorl_ros.ros.interfaces import (CLOCK_IN_NAMESPACE, COMMANDS, CONTROLLER,
                                          JOINT_STATES, LATCHED_QOS, LATEST_QOS, OBJECTIVES, ODOM,
                                          PREFERENCE, RECORDED_QOS, ROBOT, STATE_QOS, Root,
                                          StatusPublisher, command_message, ns_from_time,
                                          robot_from_message, root_from_odometry)
from hypermorl_ros.serving.command_shaping import CommandShaper, PreferenceRamp
from hypermorl_ros.core.robot_layout import StateError
from hypermorl_ros.serving.joints import joint_source, other_problems
from hypermorl_ros.serving.state_age import Clocks, follows_sim_clock
from hypermorl_ros.ros.node_main import RateLimitedLog, run_node
from hypermorl_ros.ros.parameters import NodeParameter, declare_all
from hypermorl_ros.core.preferences import PreferenceError, validate_preference

if TYPE_CHECKING:
    from hypermorl_ros.ros.recording.recorder import TopicRecorder


# Odometry messages held for the joint states of their stamps (which may come after them).
ODOMETRY_KEPT = 8
# The longest configure waits for the recorder to match the controller's own publishers
# (milliseconds in one process; a bound, so a stalled discovery cannot hang the lifecycle).
RECORDER_MATCH_TIMEOUT = 5.0


class _Window:
    """Joint states handled since the last status message, and why the last one failed."""

    def __init__(self):
        self.states = self.rejected = 0
        self.reason = ""


class Controller(LifecycleNode):
    PARAMETERS = [
        NodeParameter("model", "", "model file, run folder or a shipped model's name (empty: "
                      f"{DEFAULT_PROBLEM}'s); set while running to swap in a model of the same "
                      "robot"),
        NodeParameter("problem", "", "deprecated: the shipped model of this problem (use "
                      "model:=NAME)", read_only=True),
        NodeParameter("preference", None, "the active preference ω (normalized to sum 1)",
                      shown_default="equal weights"),
        NodeParameter("preference_ramp_time", 0.0, "seconds (of joint-state stamps) over "
                      "which ω moves linearly to a new preference (0: jump)", minimum=0),
        NodeParameter("blend_in_steps", 0, "control steps over which the command moves from "
                      "the previous one to the policy's, on activation, a model swap and a "
                      "preference jump (0: off)", minimum=0),
        NodeParameter("max_command_change", 0.0, "the most a command entry may change in one "
                      "control step, in control units (0: no limit)", minimum=0),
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
        NodeParameter("autostart", True, "configure and activate at start (false: wait for a "
                      "lifecycle manager's transitions)", read_only=True),
    ]

    def __init__(self, cli_args: list[str] | None = None, **kwargs):
        # The clock in the namespace, unless ``cli_args`` (the node's own arguments) say else.
        super().__init__(CONTROLLER, cli_args=CLOCK_IN_NAMESPACE if cli_args is None else cli_args,
                         **kwargs)
        declare_all(self, self.PARAMETERS, skip=("preference",))
        self.server = None  # the model, from configure to cleanup
        self.active = False
        self.interfaces: list = []  # what configure created and cleanup destroys
        self.recorder = None
        self.rejected_preferences = 0
        self.rejected_states = 0
        self.commands_sent = 0
        self.model_swaps = 0
        self.window = _Window()
        self.latencies: deque[float] = deque(maxlen=2000)
        # The free root's newest odometry by stamp, and the newest joint state still waiting
        # for the odometry of its own stamp.
        self.odometry: dict[int, Root] = {}
        self.pending_state: JointState | None = None
        self.robot_mismatch = ""  # why the simulated robot is not the model's, if it is not
        self.robot_seen = False   # whether a bridge's robot message has arrived
        self.ramp: PreferenceRamp | None = None
        self.swap_candidate = None  # (path, model) validated by a set of the model parameter
        self._configure_error: ValueError | None = None
        self._autostarting = False
        self._setting_parameter = False
        self.state_timeout = float(self.get_parameter("state_timeout").value)
        self.clock_topic = self.resolve_topic_name("/clock")  # what sim time follows, remapped
        self.log = RateLimitedLog(self.get_logger())
        self.add_pre_set_parameters_callback(self.normalize_parameters)
        self.add_on_set_parameters_callback(self.validate_parameters)
        self.add_post_set_parameters_callback(self.apply_parameters)
        if self.get_parameter("autostart").value:
            # A start that cannot work says why on one line, as before lifecycles.
            self.configure(raise_errors=True)
            self.trigger_activate()

    # -- the lifecycle ----------------------------------------------------------------------

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        try:
            self.configure()
        except ValueError as exc:
            if not self._autostarting:  # (an autostart's caller prints it, on one line)
                self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def configure(self, raise_errors: bool = False) -> None:
        """Load the model, create the interfaces and start the recording (see the module)."""
        if raise_errors:  # the autostart: through the state machine, errors kept for the caller
            self._configure_error, self._autostarting = None, True
            try:
                self.trigger_configure()
            finally:
                self._autostarting = False
            if self._configure_error is not None:
                raise self._configure_error
            if self.server is None:  # (a failure rclpy swallowed: say so rather than go on)
                raise ValueError("configure failed")
            return
        try:
            self.load_model(self.get_parameter("model").value or self._shipped_model())
            self.create_interfaces()
            try:
                initial = validate_preference(self.get_parameter("preference").value,
                                              self.obj_dim)
            except PreferenceError as exc:
                raise ValueError(f"parameter preference: {exc}") from None
            self.recorder = self.start_recording(self.command_pub.topic_name)
            self.apply_preference(initial, ramp=False)  # (recorded: after the match)
        except Exception as exc:  # rclpy would swallow it: kept, released, said on one line
            message = str(exc) if isinstance(exc, (ValueError, NameValidationException)) \
                else f"{type(exc).__name__}: {exc}"  # (a topic name that is none is the former)
            self._configure_error = ValueError(message)
            self.release()
            raise self._configure_error from None
        self.get_logger().info(
            f"serving {self.server.model.env_id} from {self.model_path}; joints "
            f"[{', '.join(self.expected_names)}]; commands on {self.command_pub.topic_name} "
            f"for [{', '.join(self.command_names)}]"
            + (f"; recording to {self.recorder.path}" if self.recorder else ""))

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self.active = True
        self.shaper.blend_in(np.zeros(len(self.server.low)))  # (from rest: zero efforts)
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        zero = self.shaper.hold_zero()
        self.command_pub.publish(command_message(zero, self.get_clock().now().nanoseconds))
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def release(self) -> None:
        """Stop commanding (zero efforts), close the recording, destroy the interfaces, forget."""
        if self.active:  # (shutdown, Ctrl-C: the robot is not left on the last effort)
            try:
                self.command_pub.publish(command_message(
                    self.shaper.hold_zero(), self.get_clock().now().nanoseconds))
            except Exception:  # (Ctrl-C may have shut the context down: the bridge's
                pass           # command_timeout then drops the efforts to zero)
        self.active = False
        self.robot_mismatch, self.robot_seen, self.pending_state = "", False, None
        self.odometry.clear()
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        for entity in self.interfaces:
            destroy = {"Publisher": self.destroy_publisher, "Subscription":
                       self.destroy_subscription, "Timer": self.destroy_timer}
            destroy[type(entity).__name__](entity)
        self.interfaces = []
        self.server = None

    # -- the model --------------------------------------------------------------------------

    def read_model(self, path: str):
        """Load and check a model (a path or a shipped model's name): ValueError saying why."""
        from hypermorl_ros.core.model_file import ModelFileError, load_model
        from hypermorl_ros.serving.policy_server import PolicyServer

        path = _model_path(path)
        try:
            return PolicyServer(load_model(path))
        except ModelFileError as exc:
            raise ValueError(str(exc)) from None

    def load_model(self, path: str, server=None) -> None:
        """Serve the model at ``path`` (``server``: it, already read); declare ``preference``."""
        server = server or self.read_model(path)
        model = server.model
        self.server = server
        self.robot_names = self._robot_names()
        to_robot = {model_name: name for name, model_name in self.robot_names.items()}
        self.expected_names = tuple(to_robot.get(n, n) for n in self.server.joints.names)
        self.command_names = tuple(to_robot.get(n, n) for n in self.server.joints.command_joints)
        self.model_path = _model_path(str(path))
        self.obj_dim = model.obj_dim
        self.shaper = CommandShaper(len(self.server.low),
                                    self.get_parameter("blend_in_steps").value,
                                    self.get_parameter("max_command_change").value)
        equal = [1.0 / model.obj_dim] * model.obj_dim
        self._setting_parameter = True  # (setting runs the callbacks: configure applies it)
        try:
            if not self.has_parameter("preference"):
                next(p for p in self.PARAMETERS if p.name == "preference").declare(
                    self, default=equal)
            elif len(self.get_parameter("preference").value) != model.obj_dim:
                # configured again with a model of another objective count (after cleanup)
                self.set_parameters([Parameter("preference", Parameter.Type.DOUBLE_ARRAY,
                                               equal)])
        finally:
            self._setting_parameter = False

    def check_swap(self, path: str) -> str | None:
        """Read the model a set of ``model`` names; return why it cannot serve (or None)."""
        try:
            server = self.read_model(path)
        except ValueError as exc:
            return str(exc)
        if self.server is not None:
            old, new = self.server.layout, server.layout
            if new.digest != old.digest:
                return (f"{path} is a model of robot {new.name} (model digest "
                        f"{new.digest[:12]}), this controller serves {old.name} "
                        f"(model digest {old.digest[:12]}); still serving "
                        f"{self.model_path}")
            new_m, old_m = server.model.obj_dim, self.server.model.obj_dim
            if new.observation_labels != old.observation_labels or new_m != old_m:
                return (f"{path} observes {new.name} otherwise or has {new_m} "
                        f"objectives (this controller's preference has {old_m}); still "
                        f"serving {self.model_path}")
        self.swap_candidate = (path, server)
        return None

    def swap_model(self) -> None:
        """Put the validated model in place, keeping the preference, blending in from here."""
        path, server = self.swap_candidate
        self.swap_candidate = None
        if self.server is None:  # not configured: the next configure loads it
            return
        last, preference = self.shaper.last.copy(), self.server.preference.copy()
        self.load_model(path, server)
        server.set_preference(preference)
        self.shaper.last = last
        self.shaper.blend_in()
        self.model_swaps += 1
        if self.recorder is not None:  # (the recording's header names the first model)
            self.recorder.file.add_metadata(
                f"hypermorl swap {self.model_swaps}",
                {**self.model_metadata(), "time_ns": self.get_clock().now().nanoseconds})
        self.get_logger().info(f"swapped in {path} (preference kept)")

    def create_interfaces(self) -> None:
        """Create the publishers, subscriptions and the status timer (configure)."""
        made = self.interfaces
        self.command_pub = self.create_publisher(
            Float64MultiArray, self.get_parameter("command_topic").value, RECORDED_QOS)
        self.action_pub = self.create_publisher(Float64MultiArray, "~/policy_action",
                                                RECORDED_QOS)
        self.active_pub = self.create_publisher(Float64MultiArray, "~/active_preference",
                                                LATCHED_QOS)
        self.status = StatusPublisher(self, self.server.layout.name)
        made += [self.command_pub, self.action_pub, self.active_pub, self.status.own,
                 self.status.shared]
        made.append(self.create_subscription(Float64MultiArray, PREFERENCE,
                                             self.on_preference, STATE_QOS))
        self.state_sub = self.create_subscription(JointState, JOINT_STATES,
                                                  self.on_joint_state, LATEST_QOS)
        made.append(self.state_sub)
        if self.server.joints.free_qpos_adr is not None:
            made.append(self.create_subscription(Odometry, ODOM, self.on_odometry, LATEST_QOS))
        self.robot_sub = self.create_subscription(String, ROBOT, self.on_robot, LATCHED_QOS)
        made.append(self.robot_sub)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        made.append(self.create_timer(1.0, self.publish_status, clock=steady))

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
        if problem:
            self.get_logger().warning("the parameter problem is deprecated; use "
                                      f"model:={problem}")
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
            self.ramp = PreferenceRamp(self.server.preference, target, ramp_time)
        else:
            self.ramp = None
            self.server.set_preference(target)
            if ramp:  # a jump while serving: the command blends in (with blend_in_steps)
                self.shaper.blend_in()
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
        """Move a ramp on to its preference at ``stamp_ns``, the state about to be acted on."""
        if self.ramp is None:
            return
        preference, over = self.ramp.at(stamp_ns, self.server.preference)
        self.server.set_preference(preference)
        if over:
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
        if self._setting_parameter or self.server is None:  # (unconfigured: validate refuses)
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
        self.swap_candidate = None  # (a model validated in a batch that failed is dropped)
        result = self._validate(parameters)
        if not result.successful:
            self.swap_candidate = None
        return result

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == "preference" and not self._setting_parameter:
                if self.server is None:
                    return SetParametersResult(successful=False, reason="not configured")
                try:
                    validate_preference(parameter.value, self.obj_dim)
                except PreferenceError as exc:
                    self.rejected_preferences += 1
                    self.log.warning(f"rejected parameter preference {parameter.value}: {exc}")
                    return SetParametersResult(successful=False, reason=str(exc))
            if parameter.name == "model" and self.server is not None:
                # A swap: the new model is read and checked before anything changes.
                why = self.check_swap(parameter.value or self._shipped_model())
                if why is not None:
                    self.log.warning(f"refused model swap: {why}")
                    return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    def apply_parameters(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == "state_timeout":
                self.state_timeout = float(parameter.value)
            if parameter.name == "preference" and not self._setting_parameter:
                self.apply_preference(np.array(parameter.value, dtype=np.float64),
                                      mirror_parameter=False)
            if parameter.name == "model" and self.swap_candidate is not None:
                self.swap_model()
            if parameter.name in ("blend_in_steps", "max_command_change") and self.server:
                self.shaper.blend_in_steps = int(self.get_parameter("blend_in_steps").value)
                self.shaper.max_change = float(self.get_parameter("max_command_change").value)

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

    def on_robot(self, msg: String) -> None:
        """Compare the robot a bridge simulates with the model's (name and model digest)."""
        self.robot_seen = True
        robot = robot_from_message(msg)
        layout = self.server.layout
        if robot is None or robot[1] == layout.digest:
            self.robot_mismatch = ""
            return
        name, digest = robot
        self.robot_mismatch = (
            f"the model is for robot {layout.name} (model digest "
            f"{layout.digest[:12]}), the bridge simulates {name} (model digest "
            f"{digest[:12]}): " + ("its robot file was edited since training; retrain, or "
                                   "restore the file" if name == layout.name else
                                   f"serve a model of {name} or run a {layout.name} bridge"))
        self.get_logger().error(self.robot_mismatch)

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
        if not self.active:  # configured, not activated (or deactivated): no commands
            return
        if not self.robot_seen and self.count_publishers(self.robot_sub.topic_name):
            # A bridge says which robot it simulates, and its first joint states can arrive
            # before that: none is answered until the robot is known to be the model's (the
            # bridge sends its state again).  7 µs a state until then; a real robot publishes
            # no robot message.
            return
        self.advance_ramp(stamp_ns)
        self.window.states += 1
        try:
            if self.robot_mismatch:
                raise StateError(self.robot_mismatch)
            self.check_age(stamp_ns)
            names = ([self.robot_names.get(name, name) for name in msg.name]
                     if self.robot_names else msg.name)
            action = self.server.act(names, msg.position, msg.velocity, msg.effort, root)
            efforts = self.shaper(action)
            self.action_pub.publish(command_message(action, stamp_ns))
        except (StateError, ValueError, TypeError, IndexError) as exc:
            efforts = self.shaper.hold_zero()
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

        The rules are :func:`~hypermorl_ros.serving.state_age.follows_sim_clock`'s: a state
        stamped in sim time while a clock is published switches this node to that clock, and
        is used.
        """
        clocks = Clocks(
            now_ns=self.get_clock().now().nanoseconds,
            on_sim_time=self.get_parameter("use_sim_time").value,
            # use_sim_time false given on the command line or in a parameter file is the
            # user's choice, which the switch respects (rclpy keeps a node's overrides here).
            sim_time_chosen="use_sim_time" in self._parameter_overrides,
            clock_published=lambda: self.count_publishers(self.clock_topic) > 0,
            clock_topic=self.clock_topic)
        if follows_sim_clock(stamp_ns, self.state_timeout, clocks):
            age = (clocks.now_ns - stamp_ns) * 1e-9
            self.get_logger().info(
                f"joint states are stamped {age:.0f} s behind wall time and "
                f"{self.clock_topic} is published: following that sim clock (use_sim_time true)")
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])

    def explain(self, msg: JointState, exc: Exception) -> str:
        """Say why a state was rejected, naming both problems when it is another robot's."""
        missing = [n for n in self.expected_names if n not in set(msg.name)]
        if not missing or self.robot_mismatch:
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
            "state": "active" if self.active else "inactive",
            "model": self.model_path,
            "env_id": self.server.model.env_id,
            "preference": " ".join(f"{x:.4f}" for x in self.server.preference),
            "blend_in_steps": str(self.shaper.blend_in_steps),
            "blending_steps_left": str(self.shaper.remaining),
            "max_command_change": f"{self.shaper.max_change:g}",
            "rate_limited_commands": str(self.shaper.limited_steps),
            "model_swaps": str(self.model_swaps),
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
        if not self.active:
            return DiagnosticStatus.OK, "inactive: configured, not commanding"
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

    def start_recording(self, command_topic: str) -> "TopicRecorder | None":
        target = self.get_parameter("record").value
        if not target:
            return None
        # (imported only to record: MCAP and its compressors are memory a robot's controller
        # that does not record should not hold)
        from hypermorl_ros.ros.recording.recorder import TopicRecorder, recording_path

        topics = [(PREFERENCE, Float64MultiArray, STATE_QOS),
                  (self.active_pub.topic_name, Float64MultiArray, LATCHED_QOS),
                  (JOINT_STATES, JointState, RECORDED_QOS),
                  (OBJECTIVES, Float64MultiArray, RECORDED_QOS),
                  (command_topic, Float64MultiArray, RECORDED_QOS),
                  (self.action_pub.topic_name, Float64MultiArray, RECORDED_QOS)]
        if self.server.joints.free_qpos_adr is not None:
            topics.append((ODOM, Odometry, RECORDED_QOS))
        metadata = {**self.model_metadata(),
                    "objective_names": ",".join(self.server.model.objective_names)}
        try:  # the file opens first, so a failure here leaves no node or thread behind
            recorder = TopicRecorder(self.context, self.get_namespace(),
                                     f"{self.get_name()}_recorder", recording_path(target),
                                     topics, metadata)
        except OSError as exc:
            raise ValueError(f"parameter record: cannot write a recording at {target} "
                             f"({exc.strerror or exc})") from None
        own = [self.active_pub.topic_name, command_topic, self.action_pub.topic_name]
        unmatched = recorder.wait_until_matched(own, timeout=RECORDER_MATCH_TIMEOUT)
        if unmatched:
            self.get_logger().warning(
                f"the recorder has not matched {', '.join(unmatched)} after "
                f"{RECORDER_MATCH_TIMEOUT:g} s; the recording may miss their first messages")
        return recorder

    def model_metadata(self) -> dict[str, str]:
        """Return what a recording says of the model served: file, digest, problem, source."""
        from hypermorl_ros.core.model_file import file_sha256

        identity = file_sha256(self.model_path) if os.path.isfile(self.model_path) else ""
        return {"model": self.model_path, "model_sha256": identity,
                "env_id": self.server.model.env_id, "model_source": self.server.model.source}

    def close(self) -> None:
        self.release()


def _model_path(path: str) -> str:
    """Return a model's path: a shipped model's name (model:=MO-Swimmer-v2) becomes its file."""
    if not os.path.exists(path) and shipped_model_path(path) is not None:
        return str(shipped_model_path(path))
    return path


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
