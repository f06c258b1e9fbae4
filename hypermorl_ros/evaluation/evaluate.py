"""
Evaluating a learned Pareto set: the preference grid, deterministic rollouts, HV, sparsity.

The default protocol is PGMORL's, as the paper uses it (paper §4.3): for each preference of a
fixed grid (200 for two objectives, 406 for three) generate θ(ω) and run one episode with the
Gaussian mean as the action; the objective vector is the undiscounted sum of the raw rewards.
The hypervolume is that of the non-dominated, non-negative points with reference point 0.
The ``morl-baselines`` protocol instead discounts the returns with γ and measures HV from a
reference point below zero, as MORL-Baselines reports its MuJoCo results.  Every report names
the protocol that produced it.

Rollouts for many preferences run in lockstep, so each control step is one batched policy
forward for all of them, and the grid is split over worker processes, one per core.  θ(ω) and
the actions come from CPU-independent arithmetic (``hypermorl_ros.core.reproducible``), so a
model's objective vectors are the same bits on every x86-64 machine, whatever the chunking.
"""

from __future__ import annotations

import math
import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from hypermorl_ros.envs import ProblemRef, name_of, problem_ref
from hypermorl_ros.envs.batched import make_simulator
from hypermorl_ros.evaluation.metrics import expected_utility, hypervolume, pareto_front, sparsity
from hypermorl_ros.evaluation.protocols import PROTOCOLS, Protocol
from hypermorl_ros.core.normalization import normalize_observation
from hypermorl_ros.core.policy import DeterministicActor, PolicyLayout
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.core.reproducible import platform_record

if TYPE_CHECKING:
    from hypermorl_ros.core.model_file import HyperMORLModel


@dataclass
class RolloutResult:
    objectives: np.ndarray   # (P, m) undiscounted sums of the raw rewards
    lengths: np.ndarray      # (P,) episode lengths


def rollout_deterministic(env_id: ProblemRef, layout: PolicyLayout, thetas: np.ndarray,
                          obs_mean: np.ndarray, obs_var: np.ndarray, seed: int = 0,
                          gamma: float = 1.0, simulator: Callable | None = None
                          ) -> RolloutResult:
    """
    One deterministic episode per θ, all in lockstep in this process.

    ``obs_mean``/``obs_var`` are one set of statistics ``(S,)`` or one per θ ``(P, S)`` (an
    archive of separately trained policies); ``gamma`` < 1 discounts the returns.
    ``simulator(env_id, count)`` builds the envs (default: :func:`make_simulator` on one
    thread, since the evaluation's worker processes already use every core).
    """
    count = len(thetas)
    if simulator is None:
        sim = make_simulator(env_id, count, num_threads=1)
    else:
        sim = simulator(env_id, count)
    obs = np.stack([sim.reset(i, seed=seed) for i in range(count)])
    mean = np.broadcast_to(np.asarray(obs_mean, dtype=np.float64), obs.shape)
    var = np.broadcast_to(np.asarray(obs_var, dtype=np.float64), obs.shape)
    actor = DeterministicActor(layout, thetas)
    totals = np.zeros((count, layout.obj_dim))
    lengths = np.zeros(count, dtype=np.int64)
    alive = np.ones(count, dtype=bool)
    while alive.any():
        # Every row is computed, finished episodes too: rows never mix, and one full-size
        # forward is cheaper than gathering the live rows' weights every step.
        actions = actor(normalize_observation(obs, mean, var))
        step_obs, rewards, terminated, truncated = sim.step(actions, alive)
        obs[alive] = step_obs[alive]
        totals[alive] += (gamma ** lengths[alive])[:, None] * rewards[alive]
        lengths[alive] += 1
        alive &= ~(terminated | truncated)
    sim.close()
    return RolloutResult(totals, lengths)


def work_chunks(n: int, workers: int) -> list[np.ndarray]:
    """Split ``n`` rows into index chunks, about four per worker (at least 4 rows each)."""
    size = max(4, math.ceil(n / (workers * 4)))
    return [np.arange(start, min(n, start + size)) for start in range(0, n, size)]


class EvaluationPool(ProcessPoolExecutor):
    """
    Rollout worker processes that leave Ctrl-C to the process that started them.

    Spawned, not forked, since the parent may hold torch threads or a live rclpy context.
    Ctrl-C in a terminal signals every process of the foreground group, the workers too, and a
    worker raising KeyboardInterrupt prints a traceback of its own (one per worker, interleaved,
    wherever it was: importing the package, or idle between tasks).  Here a worker instead
    ends at once and in silence (SIGINT's default action), and the parent stops as its own
    Ctrl-C says.  A worker is spawned inside :meth:`submit` and inherits the calling thread's
    signal mask: SIGINT is held there, so that one arriving while the worker still imports
    waits until :func:`_end_on_interrupt` has run.  (A SIGINT the parent receives meanwhile is
    handled by another of its threads, or on release: none is lost.)

    All workers start in the first :meth:`submit`, before the pool begins to watch them.
    Started one per submit (the standard library's way with "spawn"), a worker killed while
    the next one was still starting broke the pool before that next one was on its list: it
    was never stopped, and the tool waited for it at exit for ever (a CI run of
    ``test_a_stopped_evaluation_ends_in_one_line``; Python 3.14 fixes it in its own way).
    """

    def __init__(self, workers: int | None = None):
        super().__init__(workers or os.cpu_count() or 1, mp_context=get_context("spawn"),
                         initializer=_end_on_interrupt)
        # The flag the standard library clears for "fork", where all workers must exist before
        # its watcher thread starts; the same order closes the race above.
        self._safe_to_dynamically_spawn_children = False

    def submit(self, fn, /, *args, **kwargs):
        held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            return super().submit(fn, *args, **kwargs)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _end_on_interrupt() -> None:
    """In a worker: let SIGINT end the process without Python (see :class:`EvaluationPool`)."""
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # (as the parent's, if ignored)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def evaluation_pool(workers: int | None = None) -> EvaluationPool:
    """Return a pool of rollout workers (one per core by default) to reuse across calls."""
    return EvaluationPool(workers)


def evaluate_thetas(env_id: ProblemRef, layout: PolicyLayout, thetas: np.ndarray,
                    obs_mean: np.ndarray, obs_var: np.ndarray, seed: int = 0,
                    workers: int | None = None, progress: bool = False,
                    pool: ProcessPoolExecutor | None = None,
                    gamma: float = 1.0) -> RolloutResult:
    """
    Roll out every θ, split over ``workers`` processes (default: one per core).

    Pass a ``pool`` from :func:`evaluation_pool` to reuse its processes across calls.
    """
    workers = workers or os.cpu_count() or 1
    n = len(thetas)
    if workers <= 1 or n < 8:
        return rollout_deterministic(env_id, layout, thetas, obs_mean, obs_var, seed, gamma)
    shape = (n, layout.obs_dim)
    obs_mean, obs_var = np.broadcast_to(obs_mean, shape), np.broadcast_to(obs_var, shape)
    chunks = work_chunks(n, workers)
    objectives = np.zeros((n, layout.obj_dim))
    lengths = np.zeros(n, dtype=np.int64)
    bar = progress_bar(n, progress, f"evaluating {env_id}")
    owned = pool is None
    pool = pool or evaluation_pool(workers)
    try:
        futures = [(chunk, pool.submit(rollout_deterministic, env_id, layout, thetas[chunk],
                                       obs_mean[chunk], obs_var[chunk], seed, gamma))
                   for chunk in chunks]
        for chunk, future in futures:
            result = future.result()
            objectives[chunk], lengths[chunk] = result.objectives, result.lengths
            bar.update(len(chunk))
    finally:
        bar.close()
        if owned:
            pool.shutdown()
    return RolloutResult(objectives, lengths)


def front_report(objectives: np.ndarray, preferences: np.ndarray | None,
                 protocol: Protocol, ref_point: Iterable[float] | None = None) -> dict:
    """
    Return the metrics of one evaluated set: HV, sparsity, EU, non-dominated count.

    EU is the expected utility over ``preferences`` (the evaluation grid): the mean over ω of
    the best ω·f the set offers.  Without preferences (an archive of policies) it uses the grid
    of the same size as the default evaluation.
    """
    objectives = np.asarray(objectives, dtype=np.float64)
    m = objectives.shape[1]
    ref = (np.full(m, protocol.ref_value) if ref_point is None
           else np.asarray(list(ref_point), dtype=np.float64))
    if ref.shape != (m,):
        raise ValueError(f"the reference point needs {m} values, got {ref.tolist()}")
    weights = preferences if preferences is not None else evaluation_preferences(m)
    return {
        "protocol": protocol.name,
        "protocol_description": protocol.description,
        "gamma": protocol.gamma,
        "ref_point": ref.tolist(),
        "hv": hypervolume(objectives, ref),
        "sparsity": sparsity(objectives, ref),
        "eu": expected_utility(objectives, weights),
        "num_nondominated": int(len(pareto_front(objectives))),
    }


def evaluate_model(model: "HyperMORLModel", env_id: ProblemRef | None = None,
                   num_prefs: int | None = None, seed: int = 0, workers: int | None = None,
                   progress: bool = False, pool: ProcessPoolExecutor | None = None,
                   protocol: str = "pgmorl", ref_point: Iterable[float] | None = None,
                   gamma: float | None = None) -> dict:
    """
    Evaluate a model on the preference grid; the report ``hypermorl-evaluate`` writes.

    ``gamma`` overrides the protocol's discount (morl-baselines protocol only).
    """
    env_id = env_id or problem_ref(model)
    chosen = PROTOCOLS[protocol]
    if chosen.gamma is not None and gamma is not None:
        chosen = Protocol(chosen.name, gamma, chosen.ref_value, chosen.description)
    prefs = evaluation_preferences(model.obj_dim, num_prefs)
    start = time.perf_counter()
    result = evaluate_thetas(env_id, model.layout, model.generate(prefs),
                             model.obs_mean, model.obs_var, seed=seed, workers=workers,
                             progress=progress, pool=pool, gamma=chosen.gamma or 1.0)
    hypernet_size = model.hypernet.num_parameters
    report = front_report(result.objectives, prefs, chosen, ref_point)
    return {
        "env_id": name_of(env_id),
        **report,
        "num_prefs": len(prefs),
        "seed": seed,
        "num_parameters": {
            "hypernet": int(hypernet_size),
            "policy": int(model.layout.n),
            "separate_policies_for_the_front": int(model.layout.n
                                                   * report["num_nondominated"]),
        },
        "objective_names": list(model.objective_names),
        "preferences": prefs.tolist(),
        "objectives": result.objectives.tolist(),
        "episode_lengths": result.lengths.tolist(),
        "wall_time_s": time.perf_counter() - start,
        "platform": platform_record(),
    }


def progress_bar(total: int, enabled: bool, desc: str, unit: str = "pref"):
    from tqdm import tqdm
    return tqdm(total=total, disable=not enabled, desc=desc, unit=unit, leave=False)
