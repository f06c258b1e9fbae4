"""ROS 2 serving: the MuJoCo sim bridge, the preference-conditioned controller, MCAP logs."""

from hypermorl_ros.core import headless  # noqa: F401  (before MuJoCo's import: see there)
