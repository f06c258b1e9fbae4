"""
A node's ROS parameters as one table: declared from it, and listed by the node's ``--help``.

One table per node keeps the declaration, the parameter files in ``config/`` and ``--help``
from drifting apart (``test/test_launch.py`` checks the files against the declarations).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node


@dataclass(frozen=True)
class NodeParameter:
    """One declared parameter: its name, default, what it does, whether it is fixed at start."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    shown_default: str | None = None
    """What ``--help`` prints as the default, where the value is only known at start-up."""

    def declare(self, node: Node, default: Any = None) -> None:
        """Declare on ``node``; ``default`` replaces the table's (a value known at start-up)."""
        node.declare_parameter(self.name, self.default if default is None else default,
                               ParameterDescriptor(description=self.description,
                                                   read_only=self.read_only))


def declare_all(node: Node, table: list[NodeParameter], skip: tuple[str, ...] = ()) -> None:
    """Declare every parameter of ``table`` except those in ``skip`` (declared later)."""
    for parameter in table:
        if parameter.name not in skip:
            parameter.declare(node)


def parameter_help(table: list[NodeParameter]) -> str:
    """Return the ``--help`` section: one line per parameter with its default."""
    width = max(len(p.name) for p in table)
    lines = ["ROS parameters (--ros-args -p name:=value, or --params-file FILE):"]
    for p in table:
        default = p.shown_default if p.shown_default is not None else repr(p.default)
        fixed = ", read-only" if p.read_only else ""
        lines.append(f"  {p.name:<{width}}  {p.description} (default {default}{fixed})")
    lines.append(f"  {'use_sim_time':<{width}}  (every ROS node) run on the sim time of the "
                 "namespace's clock topic (default False)")
    return "\n".join(lines)
