"""
``sim_bridge``: a robot file's robot in MuJoCo, behind ros2_control's topic conventions.

Simulates ``robot`` (a robot file) or ``problem`` (a built-in one, by id).  Publishes
``joint_states`` (every named 1-DoF joint: position, velocity, applied actuator effort),
``odom`` (a free root body, Ant's or Humanoid's, REP-105), ``clock`` (sim time, continuous
across episodes) and ``objectives`` (the reward vector of each control step), all stamped with
sim time; at the end of an episode also ``~/episode_return`` (the summed objectives).  Latched
on ``robot``: its name and model digest, which the controller checks against its model's.
``~/status`` and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz) say whether it keeps
real time, how many steps used a late command and why commands were dropped.  The services
``~/reset`` and ``~/pause`` restart the episode and hold the simulation; with
``pause_at_episode_end`` every episode ends paused, the next one already reset.  Subscribes to
``effort_controller/commands`` (std_msgs/Float64MultiArray, one value per actuator, in the order
of :attr:`JointMap.command_joints`).  Every name is relative (``--ros-args -r __ns:=/robot1``
moves them all; see ``ros/interfaces.py``).

Two modes.  Real time (``real_time_factor`` > 0) steps the physics on a fixed wall-clock
schedule, one control period per step.  Each step applies the command that answers the state
it starts from; one that has not come when the step is due is waited for up to
``answer_wait`` seconds, then the step applies the latest command, held as an actuator holds
it, and counts as late (zero efforts once none came for ``command_timeout``).  The wait stands
in for the real-time kernel a robot's controller runs on: without it the scheduling stalls of
a shared machine (tens of ms, measured here) act on the robot as control delay, and a hopper
falls within 100 steps.  The schedule is absolute, so steps that waited are
caught up and the average rate holds; ``~/status`` reports the real-time factor achieved and
the late steps.  Each episode's first step waits until a controller answers the episode's
first state.  ``lockstep`` steps once per command that answers the current state, as fast as
the controller answers.  The physics is the training env itself
(:class:`MOMujocoEnv`), so episodes end and reset exactly as there.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock as NodeClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import SetBool, Trigger

from hypermorl_ros.envs import BUILTIN_PROBLEMS, load_problem, make_env, problem_for
from hypermorl_ros.envs.problems import control_period_ns
from hypermorl_ros.ros.interfaces import (BRIDGE, CLOCK, CLOCK_IN_NAMESPACE, COMMANDS,
                                          JOINT_STATES, LATCHED_QOS, LATEST_QOS, OBJECTIVES,
                                          ODOM, RECORDED_QOS, ROBOT, STATE_QOS,
                                          StatusPublisher, answered_stamp, odometry_message,
                                          robot_message, time_from_ns)
from hypermorl_ros.ros.node_main import RateLimitedLog, run_node
from hypermorl_ros.ros.parameters import NodeParameter, declare_all
from hypermorl_ros.core.robot_layout import JointMap
from hypermorl_ros.serving.joints import problems_with_actuators
from hypermorl_ros.serving.real_time import RealTimeSchedule


def objectives_message(values: np.ndarray, names: list[str]) -> Float64MultiArray:
    """Return a reward vector message, the objective names as its one dimension's label."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(names), size=len(values),
                                          stride=len(values))]
    msg.data = [float(v) for v in values]
    return msg


class _Window:
    """What happened since the last status message."""

    def __init__(self, sim_time_ns: int):
        self.started = time.monotonic()
        self.sim_start_ns = sim_time_ns
        self.interrupted = False  # paused or waiting for a controller at some point
        self.steps = self.late = self.zero = 0
        self.commands = self.dropped = 0
        self.lost_s = 0.0


class SimBridge(Node):
    PARAMETERS = [
        NodeParameter("robot", "", "robot file to simulate (empty: the built-in problem)",
                      read_only=True),
        NodeParameter("problem", "MO-Hopper-v2", "built-in problem to simulate when robot is "
                      "empty, e.g. MO-Swimmer-v2", read_only=True),
        NodeParameter("real_time_factor", 1.0, "real-time mode: simulate at this multiple of "
                      "real time (> 0)", read_only=True),
        NodeParameter("lockstep", False, "step one control period per command that answers "
                      "the current state, instead of on a wall-clock schedule", read_only=True),
        NodeParameter("command_timeout", 0.5, "real-time mode: seconds without a command "
                      "before efforts drop to 0", minimum=0),
        NodeParameter("answer_wait", 0.25, "real-time mode: seconds a due step waits for the "
                      "command that answers its state before it applies the held one (0: never "
                      "wait, as a hardware loop)", read_only=True, minimum=0),
        NodeParameter("seed", 0, "reset seed (robots with reset noise use it: Humanoid, a "
                      "robot file's episode.reset_noise)",
                      read_only=True, minimum=0),
        NodeParameter("command_topic", COMMANDS, "Float64MultiArray effort commands, one per "
                      "actuator", read_only=True),
        NodeParameter("start_paused", False, "start paused; ~/pause (std_srvs/SetBool) false "
                      "starts stepping", read_only=True),
        NodeParameter("pause_at_episode_end", False, "pause after each episode (the next one "
                      "is already reset), so a driver can change the preference between "
                      "episodes"),
        NodeParameter("republish_period", 0.5, "while waiting for a command, publish the "
                      "current state again after this many seconds without one, so a "
                      "controller that starts late gets going", minimum=0),
    ]

    def __init__(self, cli_args: list[str] | None = None, **kwargs):
        # The clock in the namespace, unless ``cli_args`` (the node's own arguments) say else.
        super().__init__(BRIDGE, cli_args=CLOCK_IN_NAMESPACE if cli_args is None else cli_args,
                         **kwargs)
        declare_all(self, self.PARAMETERS)
        self.load_problem()
        self.init_schedule()
        self.log = RateLimitedLog(self.get_logger())
        self.create_interfaces()
        self.reset_episode()
        mode = "lockstep" if self.lockstep else f"real time x{self.rate:g}"
        self.get_logger().info(
            f"{self.problem.env_id} ({mode}, dt {self.sim.dt:g} s); commands on "
            f"{self.get_parameter('command_topic').value} in order "
            f"[{', '.join(self.joints.command_joints)}]")

    def load_problem(self) -> None:
        """Make the problem's env (the training env itself) and read the stepping mode."""
        robot, problem_id = (self.get_parameter(name).value for name in ("robot", "problem"))
        self.problem = load_problem(robot) if robot else problem_for(problem_id)
        if self.problem is None:
            raise ValueError(f"unknown problem {problem_id!r}; the problems are "
                             f"{', '.join(BUILTIN_PROBLEMS)}, or give a robot file (robot)")
        self.lockstep = bool(self.get_parameter("lockstep").value)
        self.rate = float(self.get_parameter("real_time_factor").value)
        if not self.lockstep and not self.rate > 0:  # NaN too
            raise ValueError("real_time_factor must be > 0 (or set lockstep: true)")
        self.env = make_env(self.problem.robot)
        self.sim = self.env.unwrapped
        self.joints = JointMap.from_model(self.sim.model)
        self.seed = int(self.get_parameter("seed").value)
        self.dt_ns = control_period_ns(self.sim.dt)

    def init_schedule(self) -> None:
        """Set up the stepping state (sim time, held command, schedule) and its statistics."""
        self.sim_time_ns = 0
        self.paused = bool(self.get_parameter("start_paused").value)
        self.command = np.zeros(self.sim.model.nu)
        self.command_answers: int | None = None   # the stamp the held command answers
        self.last_command_wall = -np.inf
        self.last_publish_wall = time.monotonic()
        self.schedule = None if self.lockstep else RealTimeSchedule(
            self.sim.dt / self.rate, float(self.get_parameter("answer_wait").value),
            time.monotonic())
        self.episode_return = np.zeros(self.problem.obj_dim)
        self.episodes = self.steps = 0
        self.late_commands = self.dropped_commands = 0
        self.drop_reason = ""
        self.window = _Window(0)

    def create_interfaces(self) -> None:
        """Create the publishers, the command subscription, the services and the timers."""
        self.clock_pub = self.create_publisher(Clock, CLOCK, STATE_QOS)
        self.joint_pub = self.create_publisher(JointState, JOINT_STATES, RECORDED_QOS)
        self.odom_pub = (self.create_publisher(Odometry, ODOM, RECORDED_QOS)
                         if self.joints.free_qpos_adr is not None else None)
        self.objectives_pub = self.create_publisher(Float64MultiArray, OBJECTIVES, RECORDED_QOS)
        self.episode_pub = self.create_publisher(Float64MultiArray, "~/episode_return",
                                                 STATE_QOS)
        self.status = StatusPublisher(self, self.problem.env_id)
        self.robot_pub = self.create_publisher(String, ROBOT, LATCHED_QOS)
        self.robot_pub.publish(robot_message(self.problem.env_id, self.problem.robot.digest))
        self.create_subscription(Float64MultiArray, self.get_parameter("command_topic").value,
                                 self.on_command, LATEST_QOS)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(SetBool, "~/pause", self.on_pause)
        steady = NodeClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self.publish_status, clock=steady)
        self.create_timer(0.05, self.republish_if_idle, clock=steady)
        self.tick = (None if self.lockstep else
                     self.create_timer(self.schedule.period, self.step_if_due, clock=steady))

    # -- simulation -------------------------------------------------------------------------

    def reset_episode(self) -> None:
        self.env.reset(seed=self.seed + self.episodes)
        self.episode_return[:] = 0.0
        self.await_answer()
        self.publish_state()

    @property
    def awaiting_answer(self) -> bool:
        """Real time: no command has answered the episode's first state yet."""
        return self.schedule is not None and self.schedule.awaiting_answer

    def await_answer(self) -> None:
        """Real time: hold the next step until a command answers the state about to be sent."""
        if self.schedule is not None:
            self.schedule.await_answer(time.monotonic())
            self.window.interrupted = True

    def advance(self, command: np.ndarray) -> None:
        """Run one control step with ``command``; publish its objectives and the new state."""
        _, objectives, terminated, truncated, _ = self.env.step(command)
        self.sim_time_ns += self.dt_ns
        self.steps += 1
        self.window.steps += 1
        self.episode_return += objectives
        self.objectives_pub.publish(objectives_message(objectives, self.problem.objective_names))
        if terminated or truncated:
            self.episode_pub.publish(objectives_message(self.episode_return,
                                                        self.problem.objective_names))
            self.episodes += 1
            if self.get_parameter("pause_at_episode_end").value:
                self.paused = True
            self.reset_episode()
        else:
            self.publish_state()

    def publish_state(self) -> None:
        now = time_from_ns(self.sim_time_ns)
        self.clock_pub.publish(Clock(clock=now))
        if self.odom_pub is not None:
            self.odom_pub.publish(odometry_message(self.joints.odometry(self.sim.data), now,
                                                   self.joints.root_body))
        positions, velocities, efforts = self.joints.joint_state(self.sim.data)
        msg = JointState()
        msg.header.stamp = now
        msg.name = list(self.joints.names)
        msg.position, msg.velocity, msg.effort = (positions.tolist(), velocities.tolist(),
                                                  efforts.tolist())
        self.joint_pub.publish(msg)
        self.last_publish_wall = time.monotonic()

    def republish_if_idle(self) -> None:
        """Publish the current state again when none went out for ``republish_period``."""
        period = float(self.get_parameter("republish_period").value)
        waiting = self.lockstep or self.paused or self.awaiting_answer
        if waiting and time.monotonic() - self.last_publish_wall > period:
            self.publish_state()

    # -- real time --------------------------------------------------------------------------

    def start_schedule(self) -> None:
        """Make the next step due one control period from now, the tick timer in phase."""
        self.schedule.start(time.monotonic())
        self.tick.reset()

    def step_if_due(self) -> None:
        """
        Real time: take the next step if it is due, and its command has come or waited enough.

        Called by the tick timer (one control period, in phase with the schedule) and on every
        command, so a step that waited goes as soon as its answer comes.  One step per call:
        the next one waits for the answer to the state this one publishes.
        """
        if self.paused:
            return
        now, lost_before = time.monotonic(), self.schedule.lost_time_s
        answered = self.command_answers is None or self.command_answers == self.sim_time_ns
        step = self.schedule.due(now, answered, self.last_publish_wall)
        if self.schedule.lost_time_s > lost_before:  # gave time up: the tick back in phase
            self.window.lost_s += self.schedule.lost_time_s - lost_before
            self.tick.reset()
        if step is None:
            return
        timeout = float(self.get_parameter("command_timeout").value)
        if now - self.last_command_wall > timeout:
            self.window.zero += 1
            self.advance(np.zeros_like(self.command))
            return
        if step.late:
            self.late_commands += 1
            self.window.late += 1
        self.advance(self.command)

    # -- callbacks --------------------------------------------------------------------------

    def on_command(self, msg: Float64MultiArray) -> None:
        values = np.asarray(msg.data, dtype=np.float64)
        self.window.commands += 1
        if values.shape != (self.sim.model.nu,) or not np.isfinite(values).all():
            self.drop_command(values)
            return
        answers = answered_stamp(msg)
        self.command, self.command_answers = values, answers
        self.last_command_wall = time.monotonic()
        answers_now = answers is None or answers == self.sim_time_ns
        if self.paused or not answers_now:
            return
        if self.lockstep:
            self.advance(values)
        elif self.awaiting_answer:  # the episode starts: its first step is one period away
            self.start_schedule()
        else:
            self.step_if_due()

    def drop_command(self, values: np.ndarray) -> None:
        self.dropped_commands += 1
        self.window.dropped += 1
        nu = self.sim.model.nu
        if values.shape == (nu,):
            self.drop_reason = "a command holds non-finite values"
        else:
            others = problems_with_actuators(values.size)
            guess = (f": is the controller serving a model of another problem "
                     f"({values.size} actuators: {', '.join(others)})?" if others else "")
            self.drop_reason = (f"commands have {values.size} values, {self.problem.env_id} "
                                f"takes {nu} [{', '.join(self.joints.command_joints)}]{guess}")
        self.log.warning(f"dropped a command: {self.drop_reason} (dropped so far: "
                         f"{self.dropped_commands})")

    def on_reset(self, request: Trigger.Request, response: Trigger.Response):
        self.episodes += 1
        self.reset_episode()
        response.success, response.message = True, f"episode {self.episodes} started"
        return response

    def on_pause(self, request: SetBool.Request, response: SetBool.Response):
        was_paused, self.paused = self.paused, bool(request.data)
        self.window.interrupted = True
        if was_paused and not self.paused:
            self.await_answer()
            self.publish_state()  # the controller answers it with its current preference
        response.success, response.message = True, "paused" if self.paused else "running"
        return response

    # -- status -----------------------------------------------------------------------------

    def publish_status(self) -> None:
        level, message = self.health()
        window, now = self.window, time.monotonic()
        wall = max(now - window.started, 1e-9)
        sim = (self.sim_time_ns - window.sim_start_ns) * 1e-9
        values = {
            "problem": self.problem.env_id,
            "robot_digest": self.problem.robot.digest[:12],
            "mode": "lockstep" if self.lockstep else f"real time x{self.rate:g}",
            "state": ("paused" if self.paused else "waiting for a controller"
                      if self.awaiting_answer else "running"),
            "sim_time_s": f"{self.sim_time_ns * 1e-9:.3f}",
            "real_time_factor": f"{sim / wall:.3f}",
            "episodes": str(self.episodes), "steps": str(self.steps),
            "late_commands": str(self.late_commands),
            "dropped_commands": str(self.dropped_commands),
            **(self.schedule.statistics() if self.schedule else {}),
        }
        self.window = _Window(self.sim_time_ns)
        self.window.interrupted = self.paused or self.awaiting_answer
        self.status.publish(level, message, values)

    def health(self) -> tuple[bytes, str]:
        """Return (diagnostic level, message) for the window since the last status."""
        window, now = self.window, time.monotonic()
        if window.dropped and window.dropped * 2 >= window.commands:
            return DiagnosticStatus.ERROR, f"dropping commands: {self.drop_reason}"
        if self.paused:
            return DiagnosticStatus.OK, "paused"
        if self.awaiting_answer and now - self.schedule.awaiting_since > 1.0:
            return DiagnosticStatus.WARN, (
                f"waiting for a controller: no command answered the episode's first state "
                f"for {now - self.schedule.awaiting_since:.0f} s")
        if self.lockstep:
            return DiagnosticStatus.OK, "lockstep"
        wall = now - window.started
        expected = wall * self.rate / self.sim.dt
        if window.lost_s > 0 or (not window.interrupted and wall > 0.5
                                 and window.steps < 0.9 * expected):
            return DiagnosticStatus.WARN, (f"cannot keep real time: {window.steps} steps in "
                                           f"{wall:.2f} s, {expected:.0f} due")
        if window.zero:
            return DiagnosticStatus.WARN, (f"{window.zero} steps with zero efforts: no "
                                           "command came within command_timeout")
        if window.late * 10 > window.steps:
            return DiagnosticStatus.WARN, (f"{window.late} of {window.steps} steps used a "
                                           "late command (it answered an earlier state)")
        return DiagnosticStatus.OK, f"real time x{self.rate:g}"


def main(args: list[str] | None = None) -> int:
    return run_node(SimBridge, "sim_bridge", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())
