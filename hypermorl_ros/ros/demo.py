"""
``demo``: preference-conditioned control end to end, in one command.

    hypermorl-demo [--model PATH|NAME] [--robot FILE] [--prefs 5]
                   [--ramp-time 0.5] [--real-time] [--out hypermorl_demo] [--no-gif] [--seed 0]

``--robot FILE`` demonstrates a robot file of your own: its shipped model, or ``--model`` (which
must have been trained on it).  Starts ``sim_bridge`` and ``controller`` as two processes
talking over loopback DDS, then drives them from a third node: for each preference of a sweep
across the simplex it publishes ``/preference`` (the controller ramps to it over ``--ramp-time``
sim seconds), lets the simulation run one episode (``~/pause``, with the bridge's
``pause_at_episode_end``) and collects the episode's objectives from
``/sim_bridge/episode_return``.  The controller records the run to MCAP.  At the end it prints,
per preference, the objectives achieved in the loop next to the point the model's own evaluation
predicts (one deterministic rollout of θ(ω) in the training env) and writes into ``--out``:

* ``demo.mcap``: the recording (replay it with ``hypermorl-replay``),
* ``demo.png``: the achieved points over the model's evaluated front,
* ``episode_<i>.gif``: each episode, rendered offscreen from the recording (EGL or OSMesa),
* ``demo.json``: everything in the table.

By default the bridge runs in lockstep (one control step per command, as fast as the two
processes answer); ``--real-time`` runs it at wall-clock speed, for watching.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from diagnostic_msgs.msg import DiagnosticArray
from std_srvs.srv import SetBool

from hypermorl_ros.core.command_line import deprecated_option, fail, number, output_folder
from hypermorl_ros.envs import make_env, model_problem, robot_argument
from hypermorl_ros.core.preferences import covering_grid, preference_grid
from hypermorl_ros.shipped import add_model_arguments, resolve_model
from hypermorl_ros.ros.recording.bag import read_recording
from hypermorl_ros.ros.interfaces import (ACTIVE_PREFERENCE, BRIDGE_STATUS, CLOCK,
                                          EPISODE_RETURN, JOINT_STATES, LATCHED_QOS, ODOM, PAUSE,
                                          PREFERENCE, STATE_QOS, ns_from_time,
                                          publish_until_confirmed, root_from_odometry)
from hypermorl_ros.core.robot_layout import JointMap
from hypermorl_ros.ros.node_main import own_arguments
from hypermorl_ros.ros.processes import NodeProcesses, served_model, simulated

if TYPE_CHECKING:
    from hypermorl_ros.core.model_file import HyperMORLModel

STARTUP_TIMEOUT_S = 90.0


def sweep_preferences(obj_dim: int, count: int) -> np.ndarray:
    """At least ``count`` evenly spaced preferences covering the simplex, corners included."""
    if obj_dim == 2 and count >= 2:
        return preference_grid(2, count - 1)[::-1].copy()  # from (1, 0) to (0, 1)
    return covering_grid(obj_dim, count)


@dataclass
class Episode:
    preference: np.ndarray
    achieved: np.ndarray
    start_ns: int   # sim time of the episode's first state
    end_ns: int     # sim time when it ended (the next episode's first state)
    wall_s: float   # wall time from the un-pause to the episode's return


class Conductor:
    """The demo's own node: publishes preferences, un-pauses the bridge, collects returns."""

    def __init__(self, processes: NodeProcesses):
        self.processes = processes
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("demo", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.returns: list[np.ndarray] = []
        self.active: np.ndarray | None = None
        self.clock_ns = 0
        self.preference_pub = self.node.create_publisher(Float64MultiArray, PREFERENCE,
                                                         STATE_QOS)
        self.node.create_subscription(Float64MultiArray, EPISODE_RETURN,
                                      lambda m: self.returns.append(np.array(m.data)),
                                      STATE_QOS)
        self.node.create_subscription(Float64MultiArray, ACTIVE_PREFERENCE, self._on_active,
                                      LATCHED_QOS)
        self.node.create_subscription(Clock, CLOCK, self._on_clock, STATE_QOS)
        self.bridge_status: list[dict[str, str]] = []
        self.node.create_subscription(DiagnosticArray, BRIDGE_STATUS, self._on_bridge_status,
                                      STATE_QOS)
        self.pause_client = self.node.create_client(SetBool, PAUSE)

    def _on_bridge_status(self, msg: DiagnosticArray) -> None:
        self.bridge_status.append({kv.key: kv.value for kv in msg.status[0].values})

    def _on_active(self, msg) -> None:
        self.active = np.array(msg.data)

    def _on_clock(self, msg) -> None:
        self.clock_ns = ns_from_time(msg.clock)

    def spin_until(self, condition, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            self.processes.check_alive()
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_ready(self) -> None:
        self.spin_until(lambda: self.pause_client.service_is_ready()
                        and self.preference_pub.get_subscription_count() > 0
                        and self.active is not None,
                        STARTUP_TIMEOUT_S, "sim_bridge and controller to come up")

    def set_paused(self, paused: bool) -> None:
        future = self.pause_client.call_async(SetBool.Request(data=paused))
        self.spin_until(future.done, 10.0, "the /sim_bridge/pause service")

    def run_episode(self, preference: np.ndarray, timeout: float) -> Episode:
        """Publish ω, wait until the controller has it, run one episode, return its result."""
        message = Float64MultiArray(data=[float(w) for w in preference])

        def publish() -> bool:
            self.preference_pub.publish(message)
            return True

        def spin_once() -> None:
            self.processes.check_alive()
            self.executor.spin_once(timeout_sec=0.02)
        if not publish_until_confirmed(
                publish,
                lambda: self.active is not None and np.allclose(self.active, preference,
                                                                atol=1e-12),
                spin_once, STARTUP_TIMEOUT_S):
            raise TimeoutError("the controller never took the preference "
                               f"{message.data.tolist()}")
        start_ns, count = self.clock_ns, len(self.returns)
        unpaused = time.monotonic()
        self.set_paused(False)
        self.spin_until(lambda: len(self.returns) > count, timeout, "the episode to end")
        wall = time.monotonic() - unpaused
        self.spin_for(0.2)  # the bridge is paused again; let its last /clock arrive
        return Episode(preference, self.returns[count], start_ns, self.clock_ns, wall)

    def final_bridge_status(self) -> dict[str, str]:
        """Return the bridge's counters after the last episode (its next 1 Hz status)."""
        seen = len(self.bridge_status)
        self.spin_until(lambda: len(self.bridge_status) > seen, 5.0, "the bridge's status")
        return self.bridge_status[-1]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def episode_qpos(recording_path: Path, model: HyperMORLModel,
                 episodes: list[Episode]) -> tuple[list[np.ndarray], list[int], int]:
    """
    Each episode's qpos rows, rebuilt from the recorded joint states (and odometry).

    Returns the rows, each episode's length in control steps (from its sim-time span) and how
    many joint-state messages the recording holds.
    """
    recording = read_recording(recording_path, {f"/{JOINT_STATES}", f"/{ODOM}"})
    env = make_env(model_problem(model).robot)
    sim = env.unwrapped
    joints = JointMap.from_model(sim.model)
    odometry: dict[int, tuple] = {}
    states: dict[int, JointState] = {}  # by stamp: a reset publishes one state twice
    for message in recording.messages:
        if message.topic == f"/{ODOM}":
            odom = deserialize_message(message.data, Odometry)
            odometry[ns_from_time(odom.header.stamp)] = root_from_odometry(odom)
        else:
            state = deserialize_message(message.data, JointState)
            states[ns_from_time(state.header.stamp)] = state
    rows: list[np.ndarray] = []
    lengths = [round((e.end_ns - e.start_ns) / (sim.dt * 1e9)) for e in episodes]
    for episode in episodes:
        qpos = []
        for stamp in sorted(s for s in states if episode.start_ns <= s < episode.end_ns):
            state = states[stamp]
            joints.load(sim.data, list(state.name), state.position, state.velocity,
                        state.effort, odometry.get(stamp))
            qpos.append(sim.data.qpos.copy())
        rows.append(np.array(qpos).reshape(-1, sim.model.nq))
    env.close()
    return rows, lengths, sum(1 for m in recording.messages if m.topic == f"/{JOINT_STATES}")


def real_time_summary(episodes: list[Episode], lengths: list[int],
                      bridge: dict[str, str]) -> dict:
    """How closely the real-time episodes kept to the wall clock, and what the bridge waited."""
    sim_s = sum(e.end_ns - e.start_ns for e in episodes) * 1e-9
    wall_s = sum(e.wall_s for e in episodes)
    steps = sum(lengths)
    line = (f"real time: {sim_s:.2f} s simulated in {wall_s:.2f} s of episodes "
            f"(x{sim_s / wall_s:.3f}, at most {bridge['max_behind_schedule_ms']} ms behind); "
            f"{bridge['waited_steps']} of {steps} steps waited over a control period for the "
            f"command that answers their state (longest {bridge['max_wait_ms']} ms), "
            f"{bridge['late_commands']} applied a late one; {bridge['lost_time_s']} s given up "
            "behind the schedule")
    return {"sim_s": sim_s, "wall_s": wall_s, "factor": sim_s / wall_s,
            "lost_time_s": float(bridge["lost_time_s"]),
            "waited_steps": int(bridge["waited_steps"]),
            "max_wait_ms": float(bridge["max_wait_ms"]),
            "max_behind_schedule_ms": float(bridge["max_behind_schedule_ms"]),
            "late_commands": int(bridge["late_commands"]), "line": line}


def format_table(names: list[str], episodes: list[Episode], predicted: np.ndarray,
                 lengths: list[int]) -> str:
    """Return a Markdown table: preference, achieved and predicted objectives, relative gap."""
    header = (["#", "preference"] + [f"{n} achieved" for n in names]
              + [f"{n} predicted" for n in names] + ["gap", "steps"])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for i, (episode, point, length) in enumerate(zip(episodes, predicted, lengths)):
        gap = np.linalg.norm(episode.achieved - point) / max(np.linalg.norm(point), 1e-9)
        cells = ([str(i), "(" + ", ".join(f"{w:.2f}" for w in episode.preference) + ")"]
                 + [f"{v:.1f}" for v in episode.achieved] + [f"{v:.1f}" for v in point]
                 + [f"{100 * gap:.1f} %", str(length)])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_model_arguments(parser, robot=True)
    parser.add_argument("--prefs", type=int, default=5, dest="num_prefs",
                        help="preferences in the sweep")
    deprecated_option(parser, "--num-prefs", "--prefs", dest="num_prefs", type=int)
    parser.add_argument("--ramp-time", type=number("[0, inf)"), default=0.5,
                        help="sim seconds over which each new preference ramps in")
    parser.add_argument("--real-time", action="store_true",
                        help="simulate at wall-clock speed instead of lockstep")
    parser.add_argument("--out", default="hypermorl_demo", help="output folder")
    parser.add_argument("--seed", type=number("[0, inf)", int), default=0,
                        help="the bridge's reset seed")
    parser.add_argument("--no-gif", action="store_true", help="skip the offscreen videos")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else ["hypermorl-demo", *argv]
    args = build_parser().parse_args(own_arguments(argv))
    # Imported once the arguments are good: the evaluator and the plots, which --help and a
    # bad argument do without.
    from hypermorl_ros.analysis.plots import demo_figure, save
    from hypermorl_ros.envs.rendering import render_gifs
    from hypermorl_ros.evaluation.evaluate import rollout_deterministic

    path, origin = resolve_model(args.env, args.model, args.robot)
    model, problem = served_model(path, args.robot)
    try:
        preferences = sweep_preferences(model.obj_dim, args.num_prefs)
    except ValueError as exc:
        fail(str(exc))
    out = output_folder(args.out)
    robot = robot_argument(problem, out)  # a built-in id, or a robot file for the bridge
    recording = out / "demo.mcap"
    recording.unlink(missing_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # A pip install's ament index (message definitions for the recording) is in sys.prefix.
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    mode = "real time" if args.real_time else "lockstep"
    print(f"hypermorl-demo: {problem.env_id} with {origin}, {len(preferences)} preferences, "
          f"{mode}, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}", flush=True)

    started = time.perf_counter()
    # A plain `kill` (SIGTERM) stops the demo as Ctrl-C does: nodes stopped, recording closed.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    processes = NodeProcesses(out)
    conductor = None
    try:
        processes.start("sim_bridge", "hypermorl_ros.ros.sim_bridge", {
            **simulated(robot), "lockstep": not args.real_time,
            "real_time_factor": 1.0, "start_paused": True, "pause_at_episode_end": True,
            "republish_period": 0.1, "seed": args.seed})
        processes.start("controller", "hypermorl_ros.ros.controller", {
            "model": str(path), "use_sim_time": True, "record": str(recording),
            "preference_ramp_time": float(args.ramp_time),
            "preference": [float(w) for w in preferences[0]]})
        conductor = Conductor(processes)
        conductor.wait_ready()
        episodes = []
        episode_timeout = 300.0 if args.real_time else 120.0
        for i, preference in enumerate(preferences):
            episode = conductor.run_episode(preference, episode_timeout)
            episodes.append(episode)
            print(f"  episode {i}: ω=({', '.join(f'{w:.2f}' for w in preference)}) -> "
                  + ", ".join(f"{n} {v:.1f}"
                              for n, v in zip(model.objective_names, episode.achieved)),
                  flush=True)
        bridge = conductor.final_bridge_status() if args.real_time else None
    except (RuntimeError, TimeoutError) as exc:
        fail(f"{exc} (node logs in {out})")
    except KeyboardInterrupt:  # Ctrl-C: the nodes are stopped below, the recording closed
        print(f"interrupted; node logs and the recording so far are in {out}", file=sys.stderr)
        return 130
    finally:
        if conductor is not None:
            conductor.close()
        processes.stop()
    loop_s = time.perf_counter() - started

    thetas = model.generate(preferences)
    predicted = np.stack([rollout_deterministic(
        problem.robot, model.layout, thetas[i:i + 1], model.obs_mean, model.obs_var,
        seed=args.seed + i).objectives[0] for i in range(len(preferences))])
    qpos, lengths, recorded_states = episode_qpos(recording, model, episodes)
    table = format_table(list(model.objective_names), episodes, predicted, lengths)
    print(f"\n{problem.env_id}: objectives achieved in the ROS loop vs predicted by the "
          f"model's evaluation (first {args.ramp_time:g} s of each episode ramp from the "
          f"previous preference)\n\n{table}\n")
    timing = real_time_summary(episodes, lengths, bridge) \
        if args.real_time else None
    if timing:
        print(timing["line"])

    results_path = path.parent / "results.json" if path.is_file() else path / "results.json"
    front = json.loads(results_path.read_text()) if results_path.is_file() else None
    achieved = np.stack([e.achieved for e in episodes])
    picture = save(demo_figure(front, preferences, achieved, predicted, model.objective_names,
                               f"{problem.env_id}: ROS loop vs learned front"), out / "demo.png")
    gifs, gif_note = [], "videos skipped (--no-gif)"
    if not args.no_gif:
        gifs, gif_note = render_gifs(robot, {f"episode_{i}": rows
                                             for i, rows in enumerate(qpos)}, out)
    summary = {
        "env_id": model.env_id, "model": str(path), "mode": mode, "seed": args.seed,
        "ramp_time_s": args.ramp_time, "objective_names": list(model.objective_names),
        "preferences": preferences.tolist(), "achieved": achieved.tolist(),
        "predicted": predicted.tolist(), "episode_lengths": lengths,
        "recording": str(recording), "recorded_joint_states": recorded_states,
        "loop_wall_time_s": loop_s, "gifs": [str(g) for g in gifs],
        "real_time": timing, "bridge_status": bridge,
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=1))
    print(f"recording: {recording} ({recorded_states} joint states); plot: {picture[0]}; "
          f"{gif_note}" + (f": {', '.join(g.name for g in gifs)}" if gifs else ""))
    print(f"ROS loop {loop_s:.1f} s, total {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
