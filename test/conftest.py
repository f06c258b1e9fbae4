"""Test environment: the ament index, loopback-only DDS and a per-run ROS domain.

These must be set before anything initialises rclpy, and are inherited by the subprocesses
(nodes, CLIs) that tests start.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 101 + 1))
os.environ.pop("RMW_IMPLEMENTATION", None)
