"""
``hypermorl-explorer``: steer a live robot across its Pareto front from a web page.

    hypermorl-explorer [--model PATH|NAME] [--robot FILE] [--attach [--bridge B]
                       [--controller C]] [--ns /r1] [--host 127.0.0.1] [--port 8765]
                       [--real-time] [--prefs N] [--seed 0] [--ramp-time 2.0]

Starts ``sim_bridge`` and ``controller`` for the model (or, with ``--attach``, joins a pair
already running in this ROS domain and namespace, under the node names ``--bridge`` and
``--controller`` if it was started under others) and serves a page at
``http://127.0.0.1:8765/``: the model's front with the point it predicts for the active
preference and the points finished episodes achieved, a preference slider (a triangle for three
objectives) that publishes ``preference``, the running episode's objectives, the robot drawn by
MuJoCo at 15 frames a second, and target queries ("speed at least 3000, then the most jump
height").  The same JSON API serves scripts: see :mod:`hypermorl_ros.ros.explorer.web`.
The controller it starts ramps each new preference in over ``--ramp-time`` sim seconds (2 by
default: over the whole front the shipped hoppers fell far less often than after a jump,
``hypermorl-steering``).

It listens on loopback only unless ``--host`` names another address: whoever reaches the page
steers the robot.  Ctrl-C stops the page and the nodes it started.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import socket
import sys
import tempfile
import threading
from pathlib import Path

from hypermorl_ros.core.command_line import deprecated_option, fail, number
from hypermorl_ros.envs import robot_argument
from hypermorl_ros.ros.interfaces import BRIDGE, CONTROLLER
from hypermorl_ros.shipped import add_model_arguments, resolve_model

LOOPBACK = ("127.0.0.1", "localhost", "::1")
# A slider's new preference ramps in over this many sim seconds (hypermorl-steering: the shipped
# MO-Hopper-v2 fell after none of 330 mid-episode changes ramped over 2 s, after 21 jumps).
DEFAULT_RAMP_TIME = 2.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-explorer", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_model_arguments(parser, robot=True)
    parser.add_argument("--attach", action="store_true",
                        help="join a sim_bridge and controller already running (start none)")
    parser.add_argument("--ns", default="", help="the robot's namespace (e.g. /r1)")
    parser.add_argument("--bridge", metavar="NAME", help="with --attach: the bridge's node name "
                        f"(default {BRIDGE})")
    parser.add_argument("--controller", metavar="NAME", help="with --attach: the controller's "
                        f"node name (default {CONTROLLER})")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default loopback; another host must be "
                             "named explicitly)")
    parser.add_argument("--port", type=port_number, default=8765,
                        help="port (0: any free one)")
    parser.add_argument("--real-time", action="store_true",
                        help="simulate at wall-clock speed (default: lockstep, as fast as the "
                             "loop goes)")
    parser.add_argument("--prefs", type=int, default=None, dest="num_prefs",
                        help="dense grid size for target queries (default 2,000 / 2,016)")
    deprecated_option(parser, "--num-prefs", "--prefs", dest="num_prefs", type=int)
    parser.add_argument("--seed", type=number("[0, inf)", int), default=0,
                        help="the bridge's reset seed")
    parser.add_argument("--ramp-time", type=number("[0, inf)"), default=None,
                        help=f"sim seconds over which the controller moves to a new preference "
                             f"(default {DEFAULT_RAMP_TIME:g}; 0 jumps; not with --attach)")
    return parser


def port_number(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0-65535)")
    return port


def listen(host: str, port: int) -> socket.socket:
    """Bind the server's socket first, so a busy port fails before any node starts."""
    try:
        return socket.create_server((host, port), reuse_port=False)
    except OSError as exc:
        fail(f"cannot listen on {host}:{port}: {exc.strerror or exc}")


def start_nodes(processes, args, model_path: Path, robot: str) -> None:
    """Start the bridge (``robot``: a built-in id or a robot file) and the controller."""
    from hypermorl_ros.ros.processes import simulated

    processes.start("sim_bridge", "hypermorl_ros.ros.sim_bridge", {
        **simulated(robot), "lockstep": not args.real_time,
        "real_time_factor": 1.0, "start_paused": False, "pause_at_episode_end": False,
        "seed": args.seed}, namespace=args.ns)
    processes.start("controller", "hypermorl_ros.ros.controller", {
        "model": str(model_path), "use_sim_time": True,
        "preference_ramp_time": ramp_time(args)}, namespace=args.ns)


def ramp_time(args: argparse.Namespace) -> float:
    """Return the controller's preference ramp time the explorer sets (--ramp-time)."""
    return float(DEFAULT_RAMP_TIME if args.ramp_time is None else args.ramp_time)


def main(argv: list[str] | None = None) -> int:
    from hypermorl_ros.ros.node_main import own_arguments  # rclpy

    argv = sys.argv if argv is None else ["hypermorl-explorer", *argv]
    args = build_parser().parse_args(own_arguments(argv))
    if (args.bridge or args.controller) and not args.attach:
        fail("--bridge and --controller name running nodes: use them with --attach")
    if args.attach and args.ramp_time is not None:
        fail("--ramp-time sets the controller the explorer starts; with --attach set the "
             "running controller's preference_ramp_time parameter instead")
    try:
        from hypermorl_ros.ros.explorer.web import build_app  # noqa: F401  (aiohttp, plotly)
        import plotly  # noqa: F401
    except ImportError as exc:
        fail(f"the explorer needs aiohttp and plotly ({exc.name} is missing): "
             "pip install 'hypermorl_ros[explorer]'")
    from hypermorl_ros.core.model_file import model_file_path
    from hypermorl_ros.ros.processes import served_model

    path, origin = resolve_model(args.env, args.model, args.robot)
    model_file = model_file_path(path)
    model, problem = served_model(path, args.robot)
    if args.host not in LOOPBACK:
        print(f"warning: listening on {args.host}: anyone who reaches it can steer the robot",
              file=sys.stderr)
    server_socket = listen(args.host, args.port)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    try:
        return asyncio.run(_run(args, argv, model_file, origin, model, problem, server_socket))
    except RuntimeError as exc:
        fail(str(exc))


async def _run(args, argv: list[str], path: Path, origin: str, model, problem,
               server_socket: socket.socket) -> int:
    import rclpy
    from aiohttp import web
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from hypermorl_ros.core.model_file import file_sha256
    from hypermorl_ros.ros.explorer.front import FrontStore
    from hypermorl_ros.ros.explorer.watcher import RobotView, Watcher
    from hypermorl_ros.ros.explorer.web import Explorer, build_app
    from hypermorl_ros.ros.processes import NodeProcesses

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    processes = NodeProcesses(Path(tempfile.mkdtemp(prefix="hypermorl-explorer-")))
    failure = None
    # Every part is stopped in reverse order however far the start got.
    async with contextlib.AsyncExitStack() as parts:
        parts.callback(processes.stop)
        robot = robot_argument(problem, processes.out)  # for the bridge and the renderer
        if not args.attach:
            start_nodes(processes, args, path, robot)
        context = Context()
        rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
        parts.callback(rclpy.try_shutdown, context=context)
        watcher = Watcher(model, args.ns, bridge=args.bridge or BRIDGE,
                          controller=args.controller or CONTROLLER,
                          ramp_time=0.0 if args.attach else ramp_time(args), context=context)
        parts.callback(watcher.destroy_node)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(watcher)
        # Shut down, then joined: a spin thread still inside rcl when the interpreter exits
        # aborts the process (SIGABRT, "terminate called without an active exception").
        spinner = threading.Thread(target=executor.spin, name="ros", daemon=True)
        parts.callback(spinner.join, 5.0)
        parts.callback(executor.shutdown)
        spinner.start()
        view = RobotView(watcher, robot)
        parts.callback(view.stop)
        front = FrontStore(model, path, args.num_prefs)
        parts.callback(front.close)
        explorer = Explorer(model, path, file_sha256(path), origin, args.real_time,
                            args.attach, front, watcher, view)
        runner = web.AppRunner(build_app(explorer), handle_signals=False, access_log=None,
                               shutdown_timeout=2.0)
        await runner.setup()
        parts.push_async_callback(runner.cleanup)
        await web.SockSite(runner, server_socket).start()
        host, port = server_socket.getsockname()[:2]
        nodes = ("joining the nodes in this domain" if args.attach
                 else f"started sim_bridge and controller (logs in {processes.out})")
        print(f"hypermorl-explorer: {model.env_id} with {origin}, {nodes}; "
              f"open http://{'[' + host + ']' if ':' in host else host}:{port}/", flush=True)
        while not stop.is_set():
            try:
                processes.check_alive()
            except RuntimeError as exc:
                failure = str(exc)
                break
            try:
                await asyncio.wait_for(stop.wait(), 1.0)
            except asyncio.TimeoutError:
                pass
    if failure:
        raise RuntimeError(f"{failure} (node logs in {processes.out})")
    print("hypermorl-explorer: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
