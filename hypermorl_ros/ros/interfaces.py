"""
The ROS interface of the package in one place: names, QoS profiles, message helpers.

Topic, service and node names are relative, so ``--ros-args -r __ns:=/robot1`` moves a bridge
and controller pair as a whole, and two robots share a domain in two namespaces.  They follow
ros2_control's conventions (``joint_states``, ``effort_controller/commands``).  Each robot's
sim time is published on its own ``clock`` too: every node remaps the ``/clock`` subscription
that ``use_sim_time`` creates to the relative name (:func:`clock_remap`); outside a namespace
that is ``/clock`` as usual, and a command line that remaps the clock itself
(``-r /clock:=/clock`` for a simulator's global clock) has its way.
"""

from __future__ import annotations

import json
import time
from typing import Callable

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String

from hypermorl_ros.core.command_line import split_ros_args

BRIDGE, CONTROLLER = "sim_bridge", "controller"  # default node names (others: of_node)
PREFERENCE = "preference"
JOINT_STATES = "joint_states"
ODOM = "odom"
OBJECTIVES = "objectives"
COMMANDS = "effort_controller/commands"
CLOCK = "clock"
# Latched std_msgs/String, JSON {"name", "digest"}: the robot a bridge simulates, which a
# controller compares with its model's (robot_file.model_digest).
ROBOT = "robot"
DIAGNOSTICS = "/diagnostics"  # absolute, as diagnostic_updater's: one topic for all robots
EPISODE_RETURN = f"{BRIDGE}/episode_return"
PAUSE = f"{BRIDGE}/pause"
BRIDGE_STATUS = f"{BRIDGE}/status"
ACTIVE_PREFERENCE = f"{CONTROLLER}/active_preference"
STATUS = f"{CONTROLLER}/status"
CLOCK_IN_NAMESPACE = ["--ros-args", "-r", f"/clock:={CLOCK}"]


def of_node(topic: str, node: str) -> str:
    """
    Return a node's private topic (``~/status`` and the like) under another node name.

    The constants above name them under the default node names; the nodes of a launch that
    renames them (``-r __node:=left_controller``) are reached with the names it gave:
    ``of_node(ACTIVE_PREFERENCE, "left_controller")`` is ``left_controller/active_preference``.
    """
    return f"{node}/{topic.partition('/')[2]}"


# Reliable, volatile, depth 10: SystemDefaultsQoS, as ros2_control uses for states and commands.
STATE_QOS = QoSProfile(depth=10)
# Control inputs (the controller's joint states and odometry, the bridge's commands): only the
# newest one matters.  A node that fell behind acts on the newest, not on a queue of stale ones
# (measured: a controller stalled for 0.2 s answered the next ten states 100 ms late each).
LATEST_QOS = QoSProfile(depth=1)
# Publishers of topics the controller records, and the recorder's and the replay's readers and
# writers: a reliable writer resends only what its history still holds, so one second at
# 1 kHz lets a recorder that was descheduled catch up, on either side.
RECORDED_QOS = QoSProfile(depth=1000)
# Latched: a late subscriber still gets the last message (the active preference).
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def clock_remap(argv: list[str], node: str) -> list[str]:
    """
    Return a node's own arguments: the clock in its namespace, unless ``argv`` remaps it.

    A node's own remap rules win over the command line's, so the rule is left out where the
    command line has one for ``/clock`` (``-r /clock:=...``, or ``NODE:/clock:=...`` for this
    node by its default name); rclpy reads that one then.  A relative ``clock:=`` rule is for
    the namespace's clock topic, which the node's own rule leads to, so it leaves that rule.
    """
    ros = split_ros_args(argv)[1]
    rules = [following for arg, following in zip(ros, [*ros[1:], ""])
             if arg in ("-r", "--remap")]
    sources = {rule.partition(":=")[0] for rule in rules if ":=" in rule}
    return [] if sources & {"/clock", f"{node}:/clock"} else CLOCK_IN_NAMESPACE


# A preference not yet confirmed on the controller's latched active preference is published
# again after this long: the first publication can go to a reader that matched first (a
# recorder, a listener) before the controller's own.
RESEND_PERIOD_S = 1.0


def publish_until_confirmed(publish: Callable[[], bool], confirmed: Callable[[], bool],
                            spin_once: Callable[[], None], timeout: float) -> bool:
    """
    Publish every :data:`RESEND_PERIOD_S` until ``confirmed()``; False on timeout.

    ``publish`` returns whether the message went out (a caller may hold it back until a
    subscriber has matched); one that did not is tried again at the next spin.
    """
    start = time.monotonic()
    last = None
    while not confirmed():
        now = time.monotonic()
        if now - start > timeout:
            return False
        if (last is None or now - last >= RESEND_PERIOD_S) and publish():
            last = now
        spin_once()
    return True


def is_topic(resolved: str, name: str) -> bool:
    """Whether a resolved topic (``/r1/joint_states``) is ``name`` in some namespace."""
    return resolved == f"/{name}" or resolved.endswith(f"/{name}")


def time_from_ns(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)


def ns_from_time(stamp: Time) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


# A command answers one joint state: the controller names that state's stamp in the layout's
# label, so a lockstep bridge steps on the answer to the state it sent, never on a late answer
# to an earlier one (sent before a pause, or to a republished state).  Controllers that leave
# the layout empty (any JointGroupEffortController client) are taken as they come.
_ANSWERS = "answers_stamp_ns="


def command_message(efforts: np.ndarray, stamp_ns: int) -> Float64MultiArray:
    """Return efforts as a command that names the joint state (its stamp) it answers."""
    size = len(efforts)
    layout = MultiArrayLayout(dim=[MultiArrayDimension(label=f"{_ANSWERS}{stamp_ns}",
                                                       size=size, stride=size)])
    return Float64MultiArray(layout=layout, data=[float(x) for x in efforts])


def answered_stamp(msg: Float64MultiArray) -> int | None:
    """Return the stamp a command answers (ns), or None for a command that names none."""
    for dim in msg.layout.dim:
        if dim.label.startswith(_ANSWERS):
            try:
                return int(dim.label[len(_ANSWERS):])
            except ValueError:
                return None
    return None


class StatusPublisher:
    """
    A node's health (1 Hz): on its own ``~/status`` and on ``/diagnostics``.

    ``/diagnostics`` is where ROS 2's diagnostic tools (diagnostic_aggregator,
    rqt_robot_monitor) look, for every node of every namespace; a status there is named by its
    node's full name (``/r1/controller``) and carries the robot (the problem) as hardware id.
    """

    def __init__(self, node, hardware_id: str):
        self.node, self.hardware_id = node, hardware_id
        self.own = node.create_publisher(DiagnosticArray, "~/status", STATE_QOS)
        self.shared = node.create_publisher(DiagnosticArray, DIAGNOSTICS, STATE_QOS)

    def publish(self, level: bytes, message: str, values: dict[str, str]) -> None:
        status = DiagnosticStatus(name=self.node.get_fully_qualified_name(),
                                  hardware_id=self.hardware_id, level=level, message=message,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.own.publish(msg)
        self.shared.publish(msg)


Root = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def robot_message(name: str, digest: str) -> String:
    """Return the latched message naming the robot a node simulates or serves (:data:`ROBOT`)."""
    return String(data=json.dumps({"name": name, "digest": digest}))


def robot_from_message(msg: String) -> tuple[str, str] | None:
    """Return (name, digest) of a :func:`robot_message`, or None for anything else."""
    try:
        values = json.loads(msg.data)
        return str(values["name"]), str(values["digest"])
    except (ValueError, TypeError, KeyError):
        return None


def odometry_message(root: Root, stamp: Time, child_frame: str) -> Odometry:
    """
    Return REP-105 odometry of a free root.

    ``root`` is (position, quaternion xyzw, body-frame linear and angular velocity), as
    :meth:`JointMap.odometry` gives them.
    """
    position, quat, linear, angular = root
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, "odom", child_frame
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = map(float, position)
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = map(float, quat)
    twist.linear.x, twist.linear.y, twist.linear.z = map(float, linear)
    twist.angular.x, twist.angular.y, twist.angular.z = map(float, angular)
    return msg


def root_from_odometry(msg: Odometry) -> Root:
    """Return the inverse of :func:`odometry_message`."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return (np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]),
            np.array([v.x, v.y, v.z]), np.array([w.x, w.y, w.z]))
