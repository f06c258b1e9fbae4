"""
What the explorer knows about the running robot, and the robot's picture.

:class:`Watcher` is a ROS node beside the ``sim_bridge`` and ``controller`` pair, in their
namespace (relative names, so ``--ns`` or ``__ns`` moves it with them).  Its callbacks run in
the executor's thread; the web server reads :meth:`Watcher.snapshot` from another, so every
field they share is behind one lock.  :class:`RobotView` turns the newest joint state into a
JPEG at a fixed rate in its own thread, drawn by a :class:`LiveRenderer` child process.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hypermorl_ros.envs.rendering import LiveRenderer
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.envs import model_problem
from hypermorl_ros.ros.interfaces import (ACTIVE_PREFERENCE, BRIDGE, BRIDGE_STATUS, CLOCK,
                                          CONTROLLER, EPISODE_RETURN, JOINT_STATES, LATCHED_QOS,
                                          LATEST_QOS, OBJECTIVES, ODOM, PREFERENCE,
                                          RESEND_PERIOD_S, STATE_QOS, STATUS, ns_from_time,
                                          of_node, root_from_odometry)
from hypermorl_ros.core.robot_layout import JointMap, StateError
from hypermorl_ros.serving.joints import joint_source, other_problems

EPISODES_KEPT = 100
# Every step's objectives count towards the running episode: a deep queue, and as many of a
# finished episode's steps may still be on their way when its return comes.
OBJECTIVES_DEPTH = 200
SEEN_WITHIN_S = 3.0   # a node counts as running while its messages are this recent
LEVELS = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN",
          DiagnosticStatus.ERROR: "ERROR", DiagnosticStatus.STALE: "STALE"}


@dataclass
class FinishedEpisode:
    """One episode's return, with the preference the controller held when it ended."""

    preference: list[float] | None
    objectives: list[float]
    end_sim_time: float
    mixed: bool   # the preference changed during the episode (or was still ramping in)
    steps: int | None = None   # its control steps; None until every step's objectives came
    fell: bool | None = None   # ended by the robot's termination before the time limit


class EpisodeTally:
    """
    The running episode's objectives and steps, counted from the bridge's ``/objectives``.

    The bridge publishes an episode's return on another topic right after its last step's
    objectives, so the return may be taken before the last steps' messages.  Those still count
    towards the finished episode, never the next one: until they have come its length is open.
    The bridge sums the same vectors in the same order, so the sum equals the return to the bit
    exactly when every step has come.  An episode the watcher joined under way keeps an unknown
    length; so does one whose sum is still short after ``OBJECTIVES_DEPTH`` more messages (one
    was lost), and then the episode that lent it those messages too, and no other.
    """

    def __init__(self, obj_dim: int, max_steps: int):
        self.max_steps = max_steps
        self.objectives = np.zeros(obj_dim)
        self.steps = 0
        self.whole = False        # the running episode got all its messages so far
        # (episode, its return, the sum so far, its steps so far, late messages taken)
        self._open: tuple[FinishedEpisode, np.ndarray, np.ndarray, int, int] | None = None

    def add_step(self, objectives: np.ndarray) -> None:
        """Count one step's objectives: the finished episode's while its length is open."""
        if self._open is not None:
            episode, total, sum_so_far, steps, late = self._open
            if late < OBJECTIVES_DEPTH:
                sum_so_far += objectives
                self._open = (episode, total, sum_so_far, steps + 1, late + 1)
                if np.array_equal(sum_so_far, total):
                    self._close(episode, steps + 1)
                return
            self._open, self.whole = None, False  # one was lost; this one's first went there
        self.objectives += objectives
        self.steps += 1

    def end(self, episode: FinishedEpisode, episode_return: np.ndarray) -> None:
        """Close the running episode (``episode``, whose return the bridge just published)."""
        if self._open is not None:   # the one before lost a step and took this one's messages
            self._open, self.whole = None, False
        if np.array_equal(self.objectives, episode_return):
            self._close(episode, self.steps)
        elif self.whole:
            self._open = (episode, episode_return.copy(), self.objectives.copy(), self.steps, 0)
        self.objectives[:] = 0.0
        self.steps, self.whole = 0, True

    def _close(self, episode: FinishedEpisode, steps: int) -> None:
        episode.steps, episode.fell = steps, steps < self.max_steps
        self._open = None


class Watcher(Node):
    """Publishes preferences and keeps the newest of everything the pair publishes."""

    def __init__(self, model: HyperMORLModel, namespace: str = "", bridge: str = BRIDGE,
                 controller: str = CONTROLLER, ramp_time: float = 0.0, **kwargs):
        """``ramp_time``: the controller's preference_ramp_time, where the explorer set it."""
        super().__init__("explorer", namespace=namespace or "/", **kwargs)
        self.names = list(model.objective_names)
        self.problem = model_problem(model)
        self.mj_model = self.problem.build_model()
        self.mj_data = mujoco.MjData(self.mj_model)
        self.joints = JointMap.from_model(self.mj_model)
        self.lock = threading.Lock()
        self.active: np.ndarray | None = None
        self.requested: np.ndarray | None = None
        self.tally = EpisodeTally(len(self.names), self.problem.max_episode_steps)
        self.mixed = False
        # An episode that starts before a ramp has ended is mixed too.
        self.ramp_ns = int(round(ramp_time * 1e9))
        self.ramp_until_ns = 0
        self.episodes: deque[FinishedEpisode] = deque(maxlen=EPISODES_KEPT)
        self.sim_time_ns: int | None = None
        self.joint_state: JointState | None = None
        self.odometry = None
        self.joint_problem: str | None = None    # why the joint states cannot be drawn
        self.status: dict[str, dict] = {}
        self.seen: dict[str, float] = {}

        self.requested_at = 0.0  # (monotonic) when the newest request was made
        self.preference_pub = self.create_publisher(Float64MultiArray, PREFERENCE, STATE_QOS)
        # A request is published again every second until the controller's latched
        # active preference confirms it: one published before the controller runs (or before
        # it has matched) would otherwise never arrive.
        self.create_timer(RESEND_PERIOD_S, self.resend_unconfirmed)
        self.create_subscription(Float64MultiArray, of_node(ACTIVE_PREFERENCE, controller),
                                 self.on_active, LATCHED_QOS)
        self.create_subscription(JointState, JOINT_STATES, self.on_joint_state, LATEST_QOS)
        if self.joints.free_qpos_adr is not None:
            self.create_subscription(Odometry, ODOM, self.on_odometry, LATEST_QOS)
        self.create_subscription(Float64MultiArray, OBJECTIVES, self.on_objectives,
                                 QoSProfile(depth=OBJECTIVES_DEPTH))
        self.create_subscription(Float64MultiArray, of_node(EPISODE_RETURN, bridge),
                                 self.on_episode_return, STATE_QOS)
        self.create_subscription(Clock, CLOCK, self.on_clock, STATE_QOS)
        # Keyed by role (the page's names), whatever the nodes are called.
        for topic, node in ((of_node(BRIDGE_STATUS, bridge), "sim_bridge"),
                            (of_node(STATUS, controller), "controller")):
            self.create_subscription(DiagnosticArray, topic,
                                     lambda msg, node=node: self.on_status(node, msg), STATE_QOS)

    # -- the page asks ----------------------------------------------------------------------

    def request_preference(self, preference: np.ndarray) -> None:
        """Publish a validated preference, again until it is confirmed (ramped, if set)."""
        with self.lock:
            self.requested, self.requested_at = preference, time.monotonic()
        self.preference_pub.publish(Float64MultiArray(data=[float(w) for w in preference]))

    def _unconfirmed(self) -> bool:
        """Whether a request waits for the controller's confirmation (hold the lock)."""
        return self.requested is not None and not (
            self.active is not None and np.array_equal(self.active, self.requested))

    def delivery(self) -> dict:
        """Say whether the newest request reached the controller: confirmed, or pending."""
        with self.lock:
            if self.requested is None:
                return {"state": "none"}
            if not self._unconfirmed():
                return {"state": "confirmed"}
            waited = time.monotonic() - self.requested_at
        controller = "no controller has answered yet" if self.active is None else \
            "the controller has not confirmed it yet"
        return {"state": "pending", "waited_s": round(waited, 1),
                "why": f"{controller}; publishing it again every {RESEND_PERIOD_S:g} s"}

    def resend_unconfirmed(self) -> None:
        with self.lock:
            pending, preference = self._unconfirmed(), self.requested
        if pending:
            self.preference_pub.publish(Float64MultiArray(data=[float(w) for w in preference]))

    def snapshot(self) -> dict:
        """Return the state the page shows (``GET /api/state``), as JSON-ready values."""
        now = time.monotonic()
        delivery = self.delivery()
        with self.lock:
            last = self.episodes[-1] if self.episodes else None
            return {
                "preference": _listed(self.active),
                "requested": _listed(self.requested),
                "delivery": delivery,
                "sim_time": None if self.sim_time_ns is None else self.sim_time_ns * 1e-9,
                "running": {"steps": self.tally.steps,
                            "objectives": dict(zip(self.names, self.tally.objectives.tolist())),
                            "mixed": self.mixed},
                "last_episode": None if last is None else self._episode(last),
                "episodes": [self._episode(e) for e in self.episodes],
                "nodes": {node: {"running": now - self.seen.get(node, -1e9) < SEEN_WITHIN_S,
                                 **self.status.get(node, {})}
                          for node in ("sim_bridge", "controller")},
                "joint_states": self.joint_problem,
            }

    def _episode(self, episode: FinishedEpisode) -> dict:
        return {**asdict(episode), "objectives": dict(zip(self.names, episode.objectives))}

    def latest_pose(self) -> tuple[int, np.ndarray] | None:
        """Return (stamp ns, qpos) of the newest joint state, or None when it cannot be drawn."""
        with self.lock:
            state, odometry = self.joint_state, self.odometry
        if state is None:
            return None
        try:
            self.joints.load(self.mj_data, list(state.name), state.position, state.velocity,
                             state.effort, odometry)
        except StateError as exc:
            problem = (joint_source(state.name, self.problem.env_id)
                       if other_problems(state.name, self.problem.env_id) else str(exc))
            with self.lock:
                self.joint_problem = problem
            return None
        with self.lock:
            self.joint_problem = None
        return ns_from_time(state.header.stamp), self.mj_data.qpos.copy()

    # -- callbacks (the executor's thread) --------------------------------------------------

    def on_active(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != len(self.names):
            return  # a controller of another model: the joint-state check names it
        with self.lock:
            self.seen["controller"] = time.monotonic()
            if self.active is not None and not np.array_equal(self.active, msg.data):
                self.mixed = self.mixed or self.tally.steps > 0
                self.ramp_until_ns = (self.sim_time_ns or 0) + self.ramp_ns
            self.active = np.array(msg.data)

    def on_joint_state(self, msg: JointState) -> None:
        with self.lock:
            self.joint_state = msg

    def on_odometry(self, msg: Odometry) -> None:
        with self.lock:
            self.odometry = root_from_odometry(msg)

    def on_objectives(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != len(self.names):
            return  # another problem's bridge: the joint-state check names it
        with self.lock:
            self.tally.add_step(np.asarray(msg.data))

    def on_episode_return(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != len(self.names):
            return
        with self.lock:
            episode = FinishedEpisode(_listed(self.active), [float(v) for v in msg.data],
                                      (self.sim_time_ns or 0) * 1e-9, self.mixed)
            self.tally.end(episode, np.asarray(msg.data))
            self.episodes.append(episode)
            self.mixed = (self.sim_time_ns or 0) < self.ramp_until_ns

    def on_clock(self, msg: Clock) -> None:
        with self.lock:
            self.seen["sim_bridge"] = time.monotonic()
            self.sim_time_ns = ns_from_time(msg.clock)

    def on_status(self, node: str, msg: DiagnosticArray) -> None:
        if not msg.status:
            return
        status = msg.status[0]
        with self.lock:
            self.seen[node] = time.monotonic()
            self.status[node] = {"level": LEVELS.get(status.level, str(status.level)),
                                 "message": status.message}


def _listed(values: np.ndarray | None) -> list[float] | None:
    return None if values is None else [float(v) for v in values]


class RobotView:
    """
    The newest joint state drawn as a JPEG, ``fps`` times a second, in a thread of its own.

    A frame is drawn only when a new joint state has arrived, so a paused robot costs nothing;
    :meth:`stats` gives the frames drawn, the rate over the last two seconds and the
    renderer's note (which GL backend, or why there is none).
    """

    def __init__(self, watcher: Watcher, env_id: str, fps: float = 15.0):
        self.watcher, self.env_id, self.period = watcher, env_id, 1.0 / fps
        self.frame: bytes | None = None
        self.frames = 0
        self.note = "starting the renderer"
        self._times: deque[float] = deque(maxlen=64)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="robot-view", daemon=True)
        self._thread.start()

    def latest(self) -> tuple[int, bytes | None]:
        return self.frames, self.frame

    def stats(self) -> dict:
        now = time.monotonic()
        recent = [t for t in list(self._times) if now - t <= 2.0]  # a copy: the thread appends
        fps = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 2 else 0.0
        return {"frames": self.frames, "fps": round(fps, 2), "note": self.note}

    def _run(self) -> None:
        try:
            renderer = LiveRenderer(self.env_id)
        except OSError as exc:
            self.note = f"the renderer could not start: {exc}"
            return
        self.note = renderer.note
        if renderer.first_frame is None:
            return
        self._publish(renderer.first_frame)
        drawn_stamp, due = None, time.monotonic()
        try:
            while True:
                due = max(due + self.period, time.monotonic())  # a late frame is not caught up
                if self._stop.wait(due - time.monotonic()):
                    return
                pose = self.watcher.latest_pose()
                if pose is None or pose[0] == drawn_stamp:
                    continue
                frame = renderer.render(pose[1])
                self.note = renderer.note
                if frame is None:
                    return
                drawn_stamp = pose[0]
                self._publish(frame)
        finally:
            renderer.close()

    def _publish(self, frame: bytes) -> None:
        self.frame = frame
        self.frames += 1
        self._times.append(time.monotonic())

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
