"""
Ray for training: sweeps of whole runs, and one run's simulation across nodes.

Sweeps: each trial is a Ray actor holding ``cpus_per_trial`` cores of some node.

Without an address a local Ray instance is started on this machine, bound to loopback; with
``auto`` or ``host:port`` the sweep joins an existing cluster (``ray start --head`` and
``ray start --address`` on the other nodes, KubeRay, ``ray up``).  Ray schedules the actors
wherever cores are free; trials that do not fit yet wait.  Every trial writes its run folder
under the sweep's ``--out`` on the node that runs it, so on a cluster that folder must be on a
filesystem every node mounts at the same path (or be synced back afterwards).

The driver asks each running actor for its newest log row every few seconds and reports it; a
trial that raises, or whose process dies, is reported and does not stop the others; stopping
the sweep asks every actor to stop after its next checkpoint.

One run across nodes: :class:`ShardedSimulator` splits a run's envs into shards, each a
:class:`BatchedSimulator` on a Ray actor, spread over the nodes (``hypermorl-train --ray``).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hypermorl_ros.training.sweep import Trial, run_trial

POLL_S = 2.0
CONNECT_TIMEOUT_S = 5.0


class ClusterError(RuntimeError):
    """The cluster cannot be used (unreachable, no Ray installed); the message is one line."""


@dataclass
class TrialOutcome:
    """How a trial ended: ``done`` (with its summary), ``failed`` (with why) or ``stopped``."""

    trial: Trial
    status: str
    detail: str = ""
    summary: dict | None = None


class TrialRunner:
    """The actor behind one trial: runs it in one thread, answers progress from another."""

    def __init__(self) -> None:
        self._row: dict | None = None
        self._stop = threading.Event()

    def run(self, trial: Trial) -> dict:
        return run_trial(trial, self._on_row, self._stop.is_set)

    def _on_row(self, row: dict) -> None:
        self._row = row

    def progress(self) -> tuple[str, dict | None]:
        """Return (the node this actor runs on, the newest log row or None)."""
        import ray

        context = ray.get_runtime_context()
        return f"node {context.get_node_id()[:8]} ({socket.gethostname()})", self._row

    def stop(self) -> None:
        self._stop.set()


def connect(address: str | None, num_cpus: int | None = None):
    """Start a local loopback Ray (no address) or join a cluster; return the ``ray`` module."""
    if address is None:
        # Ray treats a Linux machine as a possible cluster node and binds its servers to the
        # machine's routable address; as a "local only" Ray it binds everything to 127.0.0.1.
        # The flag is read when Ray is imported.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    elif address != "auto":
        _check_reachable(address)
    try:
        import ray
    except ImportError:
        raise ClusterError("Ray is not installed: pip install 'hypermorl_ros[ray]'") from None
    try:
        if address is None:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    except ConnectionError as exc:
        raise ClusterError(f"cannot join the Ray cluster at {address}: "
                           f"{str(exc).splitlines()[0]}") from None
    return ray


def _check_reachable(address: str) -> None:
    """Fail within seconds, in one line, where nothing listens at ``host:port``."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ClusterError(f"--ray {address!r} is not HOST:PORT or auto")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise ClusterError(f"cannot reach the Ray cluster at {address}: "
                           f"{exc.strerror or exc}") from None


def run_trials(ray, trials: list[Trial], cpus_per_trial: int,
               report: Callable[[str], None], stop: threading.Event,
               progress_every_s: float = 30.0) -> list[TrialOutcome]:
    """
    Run ``trials`` as actors until each is done, failed or stopped; return their outcomes.

    ``report`` gets one line per event (running, progress, done, failed); ``stop`` set (by
    Ctrl-C) asks every running actor to stop after its next checkpoint, and ends the trials
    still waiting for cores.
    """
    from ray.exceptions import RayError

    from hypermorl_ros.training.progress import progress_line

    runner = ray.remote(TrialRunner).options(num_cpus=cpus_per_trial, max_concurrency=3)
    by_name = {trial.name: trial for trial in trials}
    actors = {trial.name: runner.remote() for trial in trials}
    pending = {actors[trial.name].run.remote(trial): trial.name for trial in trials}
    # One progress question in flight per actor, asked again POLL_S after its answer; an
    # actor still waiting for cores answers once it is placed, and that answer is read at
    # once, so "running on" is reported as the trial starts.
    asked = {actors[name].progress.remote(): name for name in actors}
    ask_again: dict[str, float] = {}
    placed: set[str] = set()
    last_report = {name: 0.0 for name in actors}
    outcomes, stop_sent = [], False
    while pending:
        if stop.is_set() and not stop_sent:
            stop_sent = True
            report("stopping: every trial ends after its next checkpoint")
            for ref, name in list(pending.items()):
                if name in placed:
                    actors[name].stop.remote()
                else:  # still waiting for cores (or not yet heard from): checkpoints are atomic
                    ray.kill(actors[name])
                    del pending[ref]
                    outcomes.append(TrialOutcome(by_name[name], "stopped",
                                                 "ended while waiting for cores"))
                    report(_outcome_line(outcomes[-1]))
        now = time.monotonic()
        for name, when in list(ask_again.items()):
            if when <= now:
                del ask_again[name]
                if name in pending.values():
                    asked[actors[name].progress.remote()] = name
        timeout = min([POLL_S, *(when - now for when in ask_again.values())])
        ready, _ = ray.wait([*pending, *asked], timeout=max(timeout, 0.0), num_returns=1)
        for ref in ready:
            if ref in pending:
                name = pending.pop(ref)
                outcomes.append(_outcome(ray, ref, by_name[name]))
                report(_outcome_line(outcomes[-1]))
                ray.kill(actors[name])
                continue
            name = asked.pop(ref)
            if name not in pending.values():
                continue
            try:
                node, row = ray.get(ref)
            except RayError:
                continue  # the actor died: its run() reports why
            if name not in placed:
                placed.add(name)
                report(f"[{name}] running on {node}")
            if row is not None and time.monotonic() - last_report[name] >= progress_every_s:
                last_report[name] = time.monotonic()
                report(f"[{name}] {progress_line({**row, 'hv': row.get('last_hv')})}")
            ask_again[name] = time.monotonic() + POLL_S
    return outcomes


def _outcome(ray, ref, trial: Trial) -> TrialOutcome:
    """Read a finished ``run()``: done, stopped at a checkpoint, or failed (and why)."""
    from ray.exceptions import RayActorError, RayError, RayTaskError

    from hypermorl_ros.training.trainer import TrainingStopped

    try:
        return TrialOutcome(trial, "done", summary=ray.get(ref))
    except RayTaskError as exc:
        cause = getattr(exc, "cause", None) or exc
        if isinstance(cause, TrainingStopped):
            return TrialOutcome(trial, "stopped", str(cause))
        lines = str(cause).strip().splitlines()
        return TrialOutcome(trial, "failed",
                            f"{type(cause).__name__}: {lines[-1] if lines else ''}")
    except RayActorError as exc:
        lines = str(exc).strip().splitlines()
        return TrialOutcome(trial, "failed", "its worker process died"
                            + (f" ({lines[0][:200]})" if lines else ""))
    except RayError as exc:  # a node lost, out of memory, ...
        lines = str(exc).strip().splitlines()
        return TrialOutcome(trial, "failed", f"{type(exc).__name__}: "
                            + (lines[0][:200] if lines else ""))


def _outcome_line(outcome: TrialOutcome) -> str:
    name = outcome.trial.name
    if outcome.status == "done":
        summary = outcome.summary or {}
        return f"[{name}] done: HV {summary.get('hv', float('nan')):.6g}"
    if outcome.status == "stopped":
        return f"[{name}] stopped ({outcome.detail}); run the same command to resume"
    return f"[{name}] FAILED: {outcome.detail}; run the same command to resume it"


# -- one run's simulation across nodes ----------------------------------------------------------

class SimulatorShard:
    """The actor behind one shard: a :class:`BatchedSimulator` over a slice of a run's envs."""

    def __init__(self, env_id: str, num_envs: int, num_threads: int):
        from hypermorl_ros.envs.batched import BatchedSimulator

        self.sim = BatchedSimulator(env_id, num_envs, num_threads)

    def describe(self) -> tuple[int, np.ndarray, np.ndarray, str]:
        import ray

        return (self.sim.obs_dim, self.sim.low, self.sim.high,
                ray.get_runtime_context().get_node_id()[:8])

    def reset(self, index: int, seed: int | None) -> np.ndarray:
        return self.sim.reset(index, seed)

    def step(self, actions: np.ndarray, active: np.ndarray | None):
        return self.sim.step(actions, active)

    def get_state(self) -> dict:
        return self.sim.get_state()

    def set_state(self, state: dict) -> None:
        self.sim.set_state(state)


class ShardedSimulator:
    """
    :class:`BatchedSimulator`'s interface over shards on Ray actors, spread across the nodes.

    Env ``i`` lives in the shard holding its slice and keeps its own RNG and physics there, so
    a run steps exactly as on one machine (``test/test_sweep.py`` compares the model files);
    each step sends every shard its slice of the actions and gathers the results in order.
    The state of :meth:`get_state` is the local simulator's, so a run may resume either way.
    """

    def __init__(self, ray, env_id: str, num_envs: int, num_shards: int, cpus_per_shard: int):
        self.ray, self.num_envs = ray, num_envs
        slices = [part for part in np.array_split(np.arange(num_envs), num_shards) if len(part)]
        self.bounds = [(int(part[0]), int(part[-1]) + 1) for part in slices]
        shard = ray.remote(SimulatorShard).options(num_cpus=cpus_per_shard,
                                                   scheduling_strategy="SPREAD")
        self.shards = [shard.remote(env_id, end - start, cpus_per_shard)
                       for start, end in self.bounds]
        described = ray.get([s.describe.remote() for s in self.shards])
        self.obs_dim, self.low, self.high = described[0][:3]
        self.nodes = [node for *_, node in described]

    def _shard_of(self, index: int) -> tuple[object, int]:
        for shard, (start, end) in zip(self.shards, self.bounds):
            if start <= index < end:
                return shard, index - start
        raise IndexError(f"env {index} of {self.num_envs}")

    def reset(self, index: int, seed: int | None = None) -> np.ndarray:
        shard, local = self._shard_of(index)
        return self.ray.get(shard.reset.remote(local, seed))

    def step(self, actions: np.ndarray, active: np.ndarray | None = None):
        parts = self.ray.get([
            shard.step.remote(actions[start:end], None if active is None else active[start:end])
            for shard, (start, end) in zip(self.shards, self.bounds)])
        return tuple(np.concatenate(column) for column in zip(*parts))

    def get_state(self) -> dict:
        states = self.ray.get([shard.get_state.remote() for shard in self.shards])
        merged = {key: np.concatenate([s[key] for s in states]) for key in states[0]
                  if key != "rngs"}
        return {**merged, "rngs": [rng for s in states for rng in s["rngs"]]}

    def set_state(self, state: dict) -> None:
        def part(key: str, start: int, end: int):
            return list(state[key][start:end]) if key == "rngs" else \
                np.asarray(state[key])[start:end]

        self.ray.get([shard.set_state.remote({key: part(key, start, end) for key in state})
                      for shard, (start, end) in zip(self.shards, self.bounds)])

    def close(self) -> None:
        for shard in self.shards:
            self.ray.kill(shard)


def sharded_simulators(address: str | None, num_shards: int | None = None,
                       cpus_per_shard: int = 1, report: Callable[[str], None] | None = None):
    """
    Return a ``simulator_factory`` for the trainer that puts each run's envs on Ray actors.

    ``address``: None for a local Ray, ``auto`` or ``host:port`` to join a cluster;
    ``num_shards`` defaults to one per node.  ``report`` gets a line per simulator made.
    """
    ray = connect(address)
    shards = num_shards or len([node for node in ray.nodes() if node["Alive"]])

    def factory(env_id: str, num_envs: int) -> ShardedSimulator:
        simulator = ShardedSimulator(ray, env_id, num_envs, shards, cpus_per_shard)
        if report is not None:
            report(f"ray: {num_envs} envs of {env_id} in {len(simulator.shards)} shard(s) on "
                   f"node(s) {', '.join(simulator.nodes)}")
        return simulator

    return factory
