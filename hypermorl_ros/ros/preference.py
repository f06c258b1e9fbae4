"""
``hypermorl-preference``: set a running controller's preference from the command line.

    hypermorl-preference 0.8 0.2
    hypermorl-preference 0.2 0.3 0.5 --ns /r1 --timeout 10 [--controller NAME]

Publishes the preference on ``preference`` (in the namespace ``--ns``), again every second
until the controller's latched ``controller/active_preference`` (``NAME/active_preference``
for a controller started as ``-r __node:=NAME``) shows it, normalized to sum 1: the first
subscriber to match may be a recorder or a listener before the controller's own reader.
Exits 0 then, or 1 with a one-line message when no controller confirms within ``--timeout``
seconds (none running in this ROS domain and namespace, or one that rejected the preference:
its log says why).  For users without the ``ros2`` CLI:
``ros2 topic pub --once preference std_msgs/msg/Float64MultiArray "{data: [0.8, 0.2]}"``
does the same but cannot tell whether it took effect.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import numpy as np

from hypermorl_ros.core.command_line import fail, number, strip_ros_args
from hypermorl_ros.ros.interfaces import (ACTIVE_PREFERENCE, CONTROLLER, LATCHED_QOS,
                                          PREFERENCE, STATE_QOS, of_node,
                                          publish_until_confirmed)
from hypermorl_ros.core.preferences import PreferenceError, validate_preference


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-preference", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("weights", nargs="+", help="the preference ω, one weight per objective")
    parser.add_argument("--ns", default="", help="the controller's namespace (e.g. /r1)")
    parser.add_argument("--controller", default=CONTROLLER, metavar="NAME",
                        help=f"the controller's node name (default {CONTROLLER})")
    parser.add_argument("--timeout", type=number("(0, inf)"), default=10.0,
                        help="seconds to wait for the controller to confirm")
    return parser


def set_preference(target: np.ndarray, namespace: str, timeout: float,
                   controller: str = CONTROLLER) -> np.ndarray | None:
    """Publish ``target`` (normalized) until the active preference matches; return it, or None."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from hypermorl_ros.ros.node_main import own_arguments

    context = Context()
    own_arguments(sys.argv)  # malformed --ros-args: one line, before rcl's init logs its own
    rclpy.init(context=context)  # reads the --ros-args of sys.argv
    node = rclpy.create_node("preference_cli", namespace=namespace or "/", context=context,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        return deliver_preference(node, lambda: executor.spin_once(timeout_sec=0.05), target,
                                  timeout, controller)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def deliver_preference(node, spin_once: Callable[[], None], target: np.ndarray,
                       timeout: float, controller: str = CONTROLLER) -> np.ndarray | None:
    """
    On ``node``, publish ``target`` until its namespace's controller confirms it, or None.

    ``spin_once`` spins the executor ``node`` is on; the subscription and the publisher made
    here are gone again when it returns.
    """
    from std_msgs.msg import Float64MultiArray

    active: list[np.ndarray] = []
    subscription = node.create_subscription(
        Float64MultiArray, of_node(ACTIVE_PREFERENCE, controller),
        lambda msg: active.append(np.array(msg.data)), LATCHED_QOS)
    publisher = node.create_publisher(Float64MultiArray, PREFERENCE, STATE_QOS)
    message = Float64MultiArray(data=[float(w) for w in target])
    published: list[bool] = []

    def publish() -> bool:  # once the controller (or any reader) has matched
        if publisher.get_subscription_count() == 0:
            return False
        publisher.publish(message)
        published.append(True)
        return True

    def confirmed() -> bool:  # ours went out, and the controller's active preference is it
        return bool(published and active and active[-1].shape == target.shape
                    and np.allclose(active[-1], target, rtol=0, atol=1e-12))
    try:
        if not publish_until_confirmed(publish, confirmed, spin_once, timeout):
            return None
        return active[-1]
    finally:
        node.destroy_publisher(publisher)
        node.destroy_subscription(subscription)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    try:
        target = validate_preference([float(w) for w in args.weights], len(args.weights))
    except ValueError as exc:  # PreferenceError included
        reason = str(exc) if isinstance(exc, PreferenceError) else "not a list of numbers"
        fail(f"invalid preference {' '.join(args.weights)}: {reason}")
    try:
        active = set_preference(target, args.ns, args.timeout, args.controller)
    except KeyboardInterrupt:
        return 130
    if active is None:
        where = f"namespace {args.ns}" if args.ns else "the root namespace"
        who = "" if args.controller == CONTROLLER else f" named {args.controller}"
        print(f"error: no controller{who} in {where} confirmed the preference within "
              f"{args.timeout:g} s (is one running in this ROS_DOMAIN_ID, for "
              f"{len(target)} objectives?)", file=sys.stderr)
        return 1
    print("active preference: (" + ", ".join(f"{w:.4f}" for w in active) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
