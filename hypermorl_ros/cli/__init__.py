"""Command-line entry points; each is also a ``ros2 run hypermorl_ros <name>`` executable."""

from hypermorl_ros.core import headless  # noqa: F401  (before MuJoCo's import: see there)
