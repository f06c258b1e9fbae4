"""Command-line entry points; each is also a ``ros2 run hypermorl_ros <name>`` executable."""
