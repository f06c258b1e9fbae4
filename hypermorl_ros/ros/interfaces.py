"""The ROS interface of the package in one place: topic names, QoS profiles, time helpers.

Topic names are relative, so ``--ros-args -r __ns:=/robot1`` moves a bridge and controller
pair as a whole; they follow ros2_control's conventions (``joint_states``,
``effort_controller/commands``).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile

# Reliable, volatile, depth 10: SystemDefaultsQoS, as ros2_control uses for states and commands.
STATE_QOS = QoSProfile(depth=10)
# Publishers of topics the controller records: a reliable writer resends only what its history
# still holds, so one second at 1 kHz lets a recorder that was descheduled catch up.
RECORDED_QOS = QoSProfile(depth=1000)
# The recorder's own subscriptions: the same second of backlog on the reader side.
RECORD_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST)
# Latched: a late subscriber still gets the last message (the active preference).
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
