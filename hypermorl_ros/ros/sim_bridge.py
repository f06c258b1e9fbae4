"""
``sim_bridge``: one of the seven problems in MuJoCo, behind ros2_control's topic conventions.

Publishes ``joint_states`` (every named 1-DoF joint: position, velocity, applied actuator
effort), ``odom`` (the free root body of Ant and Humanoid, REP-105), ``clock`` (sim time,
continuous across episodes) and ``objectives`` (the reward vector of each control step), all
stamped with sim time; at the end of an episode also ``~/episode_return`` (the summed
objectives).  The services ``~/reset`` and ``~/pause`` restart the episode and hold the
simulation; with ``pause_at_episode_end`` every episode ends paused, the next one already
reset.  Subscribes to ``effort_controller/commands`` (std_msgs/Float64MultiArray, one value per
actuator, in the order of :attr:`JointMap.command_joints`).  Every name is relative
(``--ros-args -r __ns:=/robot1`` moves them all; see ``ros/interfaces.py``).

Two modes: ``real_time_factor`` > 0 steps the simulation at that multiple of real time, holding
the latest command (zero efforts once none came for ``command_timeout`` seconds); ``lockstep``
steps one control period per received command, as fast as the controller answers.  The physics
is the training env itself (:class:`MOMujocoEnv`), so episodes end and reset exactly as there.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool, Trigger

from hypermorl_ros.envs import make_env, problem_for
from hypermorl_ros.ros.interfaces import (BRIDGE, CLOCK, CLOCK_IN_NAMESPACE, COMMANDS,
                                          JOINT_STATES, OBJECTIVES, ODOM, RECORDED_QOS, STATE_QOS,
                                          answered_stamp, odometry_message, time_from_ns)
from hypermorl_ros.ros.node_main import run_node
from hypermorl_ros.serving.joints import JointMap


def objectives_message(values: np.ndarray, names: list[str]) -> Float64MultiArray:
    """Return a reward vector message, the objective names as its one dimension's label."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(names), size=len(values),
                                          stride=len(values))]
    msg.data = [float(v) for v in values]
    return msg


class SimBridge(Node):
    def __init__(self, **kwargs):
        super().__init__(BRIDGE, cli_args=CLOCK_IN_NAMESPACE, **kwargs)
        describe = ParameterDescriptor
        self.declare_parameter("problem", "MO-Hopper-v2", describe(
            description="benchmark problem to simulate, e.g. MO-Hopper-v2", read_only=True))
        self.declare_parameter("real_time_factor", 1.0, describe(
            description="real-time mode: simulate at this multiple of real time (> 0)"))
        self.declare_parameter("lockstep", False, describe(
            description="step one control period per received command instead of a timer"))
        self.declare_parameter("command_timeout", 0.5, describe(
            description="real-time mode: seconds without a command before efforts drop to 0"))
        self.declare_parameter("seed", 0, describe(
            description="reset seed (only Humanoid's reset noise uses it)", read_only=True))
        self.declare_parameter("command_topic", COMMANDS, describe(
            description="Float64MultiArray effort commands, one per actuator", read_only=True))
        self.declare_parameter("start_paused", False, describe(
            description="start paused; ~/pause (std_srvs/SetBool) false starts stepping",
            read_only=True))
        self.declare_parameter("pause_at_episode_end", False, describe(
            description="pause after each episode (the next one is already reset), so a "
                        "driver can change the preference between episodes"))
        self.declare_parameter("republish_period", 0.5, describe(
            description="lockstep: re-publish the state after this many idle seconds, so a "
                        "controller that starts late gets going"))

        problem_id = self.get_parameter("problem").value
        self.problem = problem_for(problem_id)
        if self.problem is None:
            raise ValueError(f"unknown problem {problem_id!r}")
        self.env = make_env(self.problem.env_id)
        self.sim = self.env.unwrapped
        self.joints = JointMap.from_model(self.sim.model)
        self.seed = int(self.get_parameter("seed").value)
        self.dt_ns = int(round(self.sim.dt * 1e9))
        self.sim_time_ns = 0
        self.paused = bool(self.get_parameter("start_paused").value)
        self.command = np.zeros(self.sim.model.nu)
        self.last_command_wall = -np.inf
        self.last_publish_wall = time.monotonic()
        self.episode_return = np.zeros(self.problem.obj_dim)
        self.episodes = 0
        self.dropped_commands = 0

        self.clock_pub = self.create_publisher(Clock, CLOCK, STATE_QOS)
        self.joint_pub = self.create_publisher(JointState, JOINT_STATES, RECORDED_QOS)
        self.odom_pub = (self.create_publisher(Odometry, ODOM, RECORDED_QOS)
                         if self.joints.free_qpos_adr is not None else None)
        self.objectives_pub = self.create_publisher(Float64MultiArray, OBJECTIVES, RECORDED_QOS)
        self.episode_pub = self.create_publisher(Float64MultiArray, "~/episode_return",
                                                 STATE_QOS)
        self.create_subscription(Float64MultiArray, self.get_parameter("command_topic").value,
                                 self.on_command, STATE_QOS)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(SetBool, "~/pause", self.on_pause)

        self.lockstep = bool(self.get_parameter("lockstep").value)
        if self.lockstep:
            self.create_timer(0.05, self.republish_if_idle)
        else:
            rate = float(self.get_parameter("real_time_factor").value)
            if rate <= 0:
                raise ValueError("real_time_factor must be > 0 (or set lockstep: true)")
            self.create_timer(self.sim.dt / rate, self.on_timer)
        self.reset_episode()
        mode = "lockstep" if self.lockstep else f"real time x{rate:g}"
        self.get_logger().info(
            f"{self.problem.env_id} ({mode}, dt {self.sim.dt:g} s); commands on "
            f"{self.get_parameter('command_topic').value} in order "
            f"[{', '.join(self.joints.command_joints)}]")

    # -- simulation -------------------------------------------------------------------------

    def reset_episode(self) -> None:
        self.env.reset(seed=self.seed + self.episodes)
        self.episode_return[:] = 0.0
        self.publish_state()

    def advance(self, command: np.ndarray) -> None:
        """
        Run one control step with ``command``; publish its objectives and the new state.

        (``publish_state`` advances the clock.)
        """
        _, objectives, terminated, truncated, _ = self.env.step(command)
        self.sim_time_ns += self.dt_ns
        self.episode_return += objectives
        self.objectives_pub.publish(objectives_message(objectives, self.problem.objective_names))
        if terminated or truncated:
            self.episode_pub.publish(objectives_message(self.episode_return,
                                                        self.problem.objective_names))
            self.episodes += 1
            self.reset_episode()
            if self.get_parameter("pause_at_episode_end").value:
                self.paused = True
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

    # -- callbacks --------------------------------------------------------------------------

    def on_command(self, msg: Float64MultiArray) -> None:
        values = np.asarray(msg.data, dtype=np.float64)
        if values.shape != (self.sim.model.nu,) or not np.isfinite(values).all():
            self.dropped_commands += 1
            why = (f"{values.size} values, expected {self.sim.model.nu}"
                   if values.shape != (self.sim.model.nu,) else "non-finite values")
            self.get_logger().warning(f"dropped a command: {why} (dropped so far: "
                                      f"{self.dropped_commands})", throttle_duration_sec=2.0)
            return
        self.command, self.last_command_wall = values, time.monotonic()
        answers = answered_stamp(msg)
        if self.lockstep and answers is not None and answers != self.sim_time_ns:
            return  # a late answer to an earlier state: not this step's
        if self.lockstep and not self.paused:
            self.advance(values)

    def on_timer(self) -> None:
        if self.paused:
            return
        timeout = float(self.get_parameter("command_timeout").value)
        stale = time.monotonic() - self.last_command_wall > timeout
        self.advance(np.zeros_like(self.command) if stale else self.command)

    def republish_if_idle(self) -> None:
        period = float(self.get_parameter("republish_period").value)
        if not self.paused and time.monotonic() - self.last_publish_wall > period:
            self.publish_state()

    def on_reset(self, request: Trigger.Request, response: Trigger.Response):
        self.episodes += 1
        self.reset_episode()
        response.success, response.message = True, f"episode {self.episodes} started"
        return response

    def on_pause(self, request: SetBool.Request, response: SetBool.Response):
        self.paused = bool(request.data)
        response.success, response.message = True, "paused" if self.paused else "running"
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(SimBridge, "sim_bridge", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())
