"""
A node's ROS parameters as one table: declared from it, and listed by the node's ``--help``.

One table per node keeps the declaration, the parameter files in ``config/`` and ``--help``
from drifting apart (``test/test_launch.py`` checks the files against the declarations).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

_INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class NodeParameter:
    """One declared parameter: its name, default, what it does, whether it is fixed at start."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    shown_default: str | None = None
    """What ``--help`` prints as the default, where the value is only known at start-up."""
    minimum: float | None = None
    """The smallest value a number may take (rclpy then refuses less, and NaN, with a reason)."""

    def descriptor(self) -> ParameterDescriptor:
        """Return the descriptor rclpy enforces: description, read-only, range."""
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.minimum is not None and isinstance(self.default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(self.minimum),
                                                     to_value=_INT64_MAX)]
        elif self.minimum is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.minimum), to_value=float("inf"))]
        return descriptor

    def declare(self, node: Node, default: Any = None) -> None:
        """Declare on ``node``; ``default`` replaces the table's (a value known at start-up)."""
        # ``-p name:=[]``: an empty YAML list has no element type, so rclpy keeps it as NOT_SET
        # and refuses every read of it.  A list parameter whose default is empty (written [""],
        # since rclpy cannot type an empty list either) takes it as that default.
        given = node._parameter_overrides.get(self.name)  # rclpy's store of -p values
        empty = (isinstance(self.default, list) and not any(self.default)
                 and given is not None and given.type_ == Parameter.Type.NOT_SET)
        node.declare_parameter(self.name, self.default if default is None else default,
                               self.descriptor(), ignore_override=empty)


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
        least = f", at least {p.minimum:g}" if p.minimum is not None else ""
        lines.append(f"  {p.name:<{width}}  {p.description} (default {default}{least}{fixed})")
    lines.append(f"  {'use_sim_time':<{width}}  (every ROS node) run on the sim time of the "
                 "namespace's clock topic (default False)")
    return "\n".join(lines)
