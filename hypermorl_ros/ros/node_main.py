"""Running a node as an executable: ``--help``, ROS arguments, clean Ctrl-C and errors."""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(factory: Callable[..., Node], name: str, description: str,
             args: list[str] | None = None) -> int:
    """
    Spin ``factory()`` until Ctrl-C or shutdown; a bad parameter is a one-line error.

    ``--ros-args ...`` (parameters, ``--params-file``, remaps) go to rclpy as usual.
    """
    argv = sys.argv if args is None else [name, *args]
    parser = argparse.ArgumentParser(
        prog=name, description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"ROS parameters: {name} --ros-args -p name:=value "
               "(or --params-file config/<node>.yaml)")
    parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # a parameter that cannot work: say so on one line
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError:
        # Ctrl-C shuts the context down from rclpy's signal handler; a spin that was just
        # building its wait set then fails on the dead context.  That is a clean stop.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
