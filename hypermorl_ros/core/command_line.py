"""
Plumbing every command-line tool shares: one-line errors and ROS argument stripping.

Used by the tools in cli/ and by the ROS executables in ros/.
"""

from __future__ import annotations

import sys
from typing import NoReturn


def fail(message: str, code: int = 2) -> NoReturn:
    """Print ``error: message`` on one line to stderr and exit."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(code)


def strip_ros_args(argv: list[str]) -> list[str]:
    """Drop a trailing ``--ros-args ...`` section (``ros2 run`` users may pass one to any tool)."""
    return argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
