"""Running a node as an executable: ``--help``, ROS arguments, clean Ctrl-C and errors."""

from __future__ import annotations

import argparse
import gc
import os
import re
import signal
import sys
import threading
import time
from typing import Callable

import rclpy
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from hypermorl_ros.core.command_line import fail
from hypermorl_ros.ros.interfaces import clock_remap
from hypermorl_ros.ros.parameters import parameter_help


class RateLimitedLog:
    """
    Warnings that are all logged unless they flood: at most ``per_second``, then a count.

    rclpy's ``throttle_duration_sec`` drops every repeat within the period, so a second
    rejected message right after a first was never logged at all.
    """

    def __init__(self, logger, per_second: int = 5):
        self.logger, self.per_second = logger, per_second
        self.window_start, self.logged, self.suppressed = 0.0, 0, 0

    def warning(self, text: str) -> None:
        now = time.monotonic()
        if now - self.window_start >= 1.0:
            self.window_start, self.logged = now, 0
        if self.logged >= self.per_second:
            self.suppressed += 1
            return
        if self.suppressed:
            text += f" ({self.suppressed} more like it not logged)"
            self.suppressed = 0
        self.logged += 1
        self.logger.warning(text)


def start_up_error(exc: Exception) -> str:
    """
    Say on one line why a node could not start: a parameter that cannot work, a bad name.

    rclpy's type error names the expected type; ROS parameters are typed by their default, so
    ``-p state_timeout:=1`` (an integer) is refused for a double, which a hint says.
    """
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = " ".join(lines[:2])  # a name error's second line quotes the name
    if "expecting type 'DOUBLE" in text:  # DOUBLE or DOUBLE_ARRAY
        text += " (a double needs a decimal point: 1.0, not 1)"
    below = re.search(r"Parameter (\w+) out of range\.? Min: ([^,]+), Max: ([^,]+), "
                      r"value: ([^:]+)", text)
    if below and below.group(3) in ("inf", str(2**63 - 1)):  # the ranges NodeParameter sets
        name, least, _, value = below.groups()
        text = f"parameter {name} must be at least {least}, not {value} (out of range)"
    return text


def own_arguments(argv: list[str]) -> list[str]:
    """
    Return ``argv[1:]`` without its ROS arguments; malformed ones end the program (exit 2).

    rclpy raises rcl's refusal (``RCLInvalidROSArgsError``) as a traceback; its first line,
    without the C source places rcl appends, is the error every ROS executable reports.
    """
    try:
        return rclpy.utilities.remove_ros_args(argv)[1:]
    except RuntimeError as exc:
        fail(re.sub(r"(, at [^,]+\.c:\d+)+", "", str(exc).strip().splitlines()[0]))


# Set by a command that runs nodes as its children (the demo, the explorer): its process id.
PARENT_PID_VARIABLE = "HYPERMORL_PARENT_PID"


def exit_with_parent(period: float = 0.5) -> None:
    """
    Interrupt this node (SIGINT: its clean shutdown) once the command that started it is gone.

    A command that runs the bridge and the controller as its children stops them itself when it
    ends, but not when it is killed (SIGKILL, or a crash); its nodes would then run on, in
    their own process groups, stepping a robot and publishing in the domain with nobody in
    charge.  Such a command sets :data:`PARENT_PID_VARIABLE`; a thread here checks every
    ``period`` seconds that the process is still this node's parent (an orphan is taken over
    by another), and otherwise interrupts the node as Ctrl-C does, so that a recording is
    still closed; not when the node is already stopping, where a second interrupt would cut
    its closing short.
    """
    parent = os.environ.pop(PARENT_PID_VARIABLE, None)  # (not for processes this one starts)
    if not parent:
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(period)
        if rclpy.ok():
            os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def run_node(factory: Callable[..., Node], name: str, description: str,
             args: list[str] | None = None) -> int:
    """
    Spin ``factory()`` until Ctrl-C or shutdown; a node that cannot start says why on one line.

    ``--ros-args ...`` (parameters, ``--params-file``, remaps) go to rclpy as usual; the node
    gets its own arguments from :func:`clock_remap`.
    ``--help`` lists the parameters of ``factory.PARAMETERS``.
    """
    argv = sys.argv if args is None else [name, *args]
    parser = argparse.ArgumentParser(
        prog=name, description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=parameter_help(factory.PARAMETERS))
    parser.parse_args(own_arguments(argv))
    # A thread that wants the GIL gets it within 0.5 ms instead of 5 ms, so the recorder's
    # thread never holds a control callback back for half a control period (measured: the
    # controller's p99 latency fell from 11 ms to 3.5 ms).
    sys.setswitchinterval(0.0005)
    rclpy.init(args=argv)
    node = None
    try:
        exit_with_parent()  # (here, where its SIGINT ends the node as Ctrl-C's does)
        try:
            node = factory(cli_args=clock_remap(argv, name))
        except (ValueError, ParameterException, NameValidationException) as exc:
            print(f"error: {start_up_error(exc)}", file=sys.stderr)
            return 2
        # Everything the start-up allocated (torch, MuJoCo, rclpy) moves out of the garbage
        # collector's sight: a full collection over it paused a control loop for ~50 ms.
        gc.collect()
        gc.freeze()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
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
