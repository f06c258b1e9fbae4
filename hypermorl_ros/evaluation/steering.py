"""
Steering a learned Pareto set: falls when the preference changes under way.

The evaluation (paper §4.3) holds one preference for a whole episode.  A robot steered live
sees the preference change under way: the controller moves ω linearly from the old preference
to the new one over ``preference_ramp_time`` seconds of sim time, generating θ(ω) at every
state on the way (``ros/controller.py``).  The policies acting then are the front's between the
two, each from states another policy reached.  Whether the robot keeps its feet through that is
a property of the model the HV does not see: two models of similar HV can differ in it.

:func:`steering_rollouts` runs the controller's schedule for many episodes at once: preference
``a`` before state ``change_step``, from that state on the ramp of :func:`ramp_preference`
(``k·dt / ramp_time`` of the way to ``b`` at the k-th state; ``ramp_time`` 0 is a jump), then
``b`` to the end; or in equal stairs ``stair_time`` seconds apart, each ramped so, as a user
stepping the preference by hand would.  The actions are the controller's deterministic ones,
the same bits (:meth:`Hypernet.generate` and :class:`DeterministicActor` are row-independent).
An episode *falls* when the problem's termination ends it before the time limit.  With a = b
an episode is the evaluation's own episode at that preference, bit for bit.

:func:`steering_study` runs every ordered pair of a preference grid at each of some change steps
and :func:`steering_summary` reduces the episodes to fall rates; ``hypermorl-steering`` writes
both.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

import numpy as np

from hypermorl_ros.core.normalization import normalize_observation
from hypermorl_ros.core.policy import DeterministicActor
from hypermorl_ros.core.preferences import preference_grid, ramp_preference
from hypermorl_ros.core.reproducible import platform_record
from hypermorl_ros.envs import model_problem, problem_ref
from hypermorl_ros.envs.batched import make_simulator
from hypermorl_ros.envs.problems import control_period_ns
from hypermorl_ros.evaluation.evaluate import evaluation_pool, progress_bar, work_chunks

if TYPE_CHECKING:
    from hypermorl_ros.core.model_file import HyperMORLModel


@dataclass
class SteeringEpisodes:
    """One row per episode: the schedule and what came of it."""

    starts: np.ndarray        # (P, m) preference before the change
    targets: np.ndarray       # (P, m) preference after the ramp
    change_steps: np.ndarray  # (P,) the preference comes just before this state (0: the reset)
    stairs: np.ndarray        # (P,) equal stairs the change is taken in (1: one change)
    objectives: np.ndarray    # (P, m) undiscounted sums of the raw rewards
    lengths: np.ndarray       # (P,) episode lengths
    fell: np.ndarray          # (P,) ended by the problem's termination, not the time limit


def steering_rollouts(model: "HyperMORLModel", starts: np.ndarray, targets: np.ndarray,
                      change_steps: np.ndarray, ramp_time: float, env_id: str | None = None,
                      seed: int = 0, stairs: np.ndarray | None = None,
                      stair_time: float = 0.0) -> SteeringEpisodes:
    """
    Run one deterministic episode per row, all in lockstep in this process (see the module).

    Row i acts with ``starts[i]`` on its first ``change_steps[i]`` states and ramps to
    ``targets[i]`` from there (the preference came just before state ``change_steps[i]``); θ is
    generated again only for rows whose preference moved.  With ``stairs[i]`` = n > 1 the way
    goes in n equal stairs: the k-th (from 0) comes k·``stair_time`` seconds (in whole states)
    after the change and ramps from the stair before's end to its own.  One stair (the
    default) is one change; stairs due after the episode's end never come.
    """
    env_id = env_id or problem_ref(model)
    starts = np.asarray(starts, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64)
    change_steps = np.asarray(change_steps, dtype=np.int64)
    count = len(starts)
    stairs = np.ones(count, dtype=np.int64) if stairs is None else np.asarray(stairs, np.int64)

    def stair_end(k: np.ndarray) -> np.ndarray:
        """Where stair k ends (k = 0: the start); the last stair ends on the target's bits."""
        point = starts + (k / stairs)[:, None] * (targets - starts)  # (k = 0: starts' bits)
        return np.where((k == stairs)[:, None], targets, point)

    sim = make_simulator(env_id, count, num_threads=1)
    obs = np.stack([sim.reset(i, seed=seed) for i in range(count)])
    preferences = starts.copy()
    thetas = model.generate(preferences)
    actor = DeterministicActor(model.layout, thetas)
    totals = np.zeros((count, model.obj_dim))
    lengths = np.zeros(count, dtype=np.int64)
    alive = np.ones(count, dtype=bool)
    fell = np.zeros(count, dtype=bool)
    # A repeated preference is no change (the controller ignores it), and a ramp from a to a
    # would move a's last bits.
    held = (starts == targets).all(axis=1, keepdims=True)
    period_ns = control_period_ns(sim.dt)  # the bridge's stamps advance by this much a state
    stair_steps = int(round(stair_time * 1e9 / period_ns))  # states from one stair to the next
    if (stairs < 1).any() or ((stairs > 1).any() and (
            stair_steps < 1 or ramp_time > stair_steps * period_ns * 1e-9)):
        sim.close()  # (a stair that came mid-ramp would ramp from where the last was headed)
        raise ValueError(f"stairs must be >= 1, and more than one needs a stair time of at "
                         f"least one control step ({sim.dt:g} s) and the ramp time "
                         f"({ramp_time:g} s), got {stair_time:g} s")
    while alive.any():
        since = lengths - change_steps  # states since the change; < 0: not yet
        stair = np.clip(since // max(stair_steps, 1), 0, stairs - 1)  # the stair under way
        wanted = np.where((since < 0)[:, None] | held, starts,
                          ramp_preference(stair_end(stair), stair_end(stair + 1),
                                          (since - stair * stair_steps) * period_ns, ramp_time))
        moved = alive & (wanted != preferences).any(axis=1)
        if moved.any():
            preferences[moved] = wanted[moved]
            thetas[moved] = model.generate(preferences[moved])
            actor = DeterministicActor(model.layout, thetas)
        actions = actor(normalize_observation(obs, model.obs_mean, model.obs_var))
        step_obs, rewards, terminated, truncated = sim.step(actions, alive)
        obs[alive] = step_obs[alive]
        totals[alive] += rewards[alive]
        lengths[alive] += 1
        fell |= alive & terminated & ~truncated
        alive &= ~(terminated | truncated)
    sim.close()
    return SteeringEpisodes(starts, targets, change_steps, stairs, totals, lengths, fell)


def default_points(obj_dim: int) -> int:
    """
    Return the default grid points per edge: 11 (step 0.1) for two objectives, 5 for three.

    Three objectives at 11 points would be 66 preferences and 4,356 pairs per change step; 5
    (step 0.25) gives 15 preferences and 225 pairs.
    """
    return 11 if obj_dim == 2 else 5


def steering_pairs(obj_dim: int, points: int, change_steps: Iterable[int]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Every ordered pair (a, b) of the ``points``-point grid, a = b included, at each change step.

    For three objectives ``points`` is the step count k + 1 along an edge (a grid of
    (k + 1)(k + 2)/2 preferences).
    """
    if points < 2:
        raise ValueError(f"the steering grid needs at least 2 points per edge, got {points}")
    grid = preference_grid(obj_dim, points - 1)
    a, b = np.meshgrid(np.arange(len(grid)), np.arange(len(grid)), indexing="ij")
    steps = np.asarray(list(change_steps), dtype=np.int64)
    starts = np.tile(grid[a.ravel()], (len(steps), 1))
    targets = np.tile(grid[b.ravel()], (len(steps), 1))
    return starts, targets, np.repeat(steps, a.size)


def stair_counts(starts: np.ndarray, targets: np.ndarray, stair: float) -> np.ndarray:
    """Return the fewest equal stairs per row that move no weight by more than ``stair``."""
    if stair <= 0.0:
        return np.ones(len(starts), dtype=np.int64)
    largest = np.abs(np.asarray(targets) - np.asarray(starts)).max(axis=1)
    # rounded first: a change of 0.3 can be 0.30000000000000004 in floats, 4 stairs of 0.1
    return np.maximum(1, np.ceil(np.round(largest / stair, 9))).astype(np.int64)


def steering_study(model: "HyperMORLModel", points: int, change_steps: Iterable[int],
                   ramp_time: float, workers: int | None = None, progress: bool = False,
                   seed: int = 0, stair: float = 0.0, stair_time: float = 0.0
                   ) -> SteeringEpisodes:
    """
    Every pair of :func:`steering_pairs`, split over ``workers`` processes (default: cores).

    ``stair`` > 0 steps each change in the fewest equal stairs that move no objective's weight
    by more than ``stair``, ``stair_time`` seconds apart (see :func:`steering_rollouts`).
    """
    problem = model_problem(model)
    if problem is None:
        raise ValueError(f"{model.env_id} has no robot file")
    change_steps = sorted({int(step) for step in change_steps})
    bad = [step for step in change_steps if not 0 <= step < problem.max_episode_steps]
    if bad:
        raise ValueError(f"change steps must be in [0, {problem.max_episode_steps}) "
                         f"(the episode length), got {bad}")
    if not (math.isfinite(ramp_time) and ramp_time >= 0.0):
        raise ValueError(f"the ramp time must be a finite number of seconds >= 0, "
                         f"got {ramp_time}")
    if not (math.isfinite(stair) and 0.0 <= stair <= 1.0):
        raise ValueError(f"the stair must be a preference step in [0, 1] (0: one change), "
                         f"got {stair}")
    starts, targets, steps = steering_pairs(model.obj_dim, points, change_steps)
    stairs = stair_counts(starts, targets, stair)
    workers = workers or os.cpu_count() or 1
    chunks = work_chunks(len(starts), workers)
    parts: list[SteeringEpisodes] = []
    bar = progress_bar(len(starts), progress, f"steering {model.env_id}", unit="episode")
    with evaluation_pool(workers) as pool:
        futures = [pool.submit(steering_rollouts, model, starts[chunk], targets[chunk],
                               steps[chunk], ramp_time, None, seed, stairs[chunk], stair_time)
                   for chunk in chunks]
        try:
            for chunk, future in zip(chunks, futures):
                parts.append(future.result())
                bar.update(len(chunk))
        finally:
            bar.close()
    return SteeringEpisodes(*(np.concatenate([getattr(part, field) for part in parts])
                              for field in SteeringEpisodes.__dataclass_fields__))


def steering_summary(episodes: SteeringEpisodes) -> dict:
    """
    Fall rates of a study: held (a = b, the evaluation's episodes), changed, and per change step.

    ``changed_by_distance`` groups the changed episodes by how far the preference moved (L1
    distance, rounded to the grid).
    """
    same = (episodes.starts == episodes.targets).all(axis=1)

    def rate(mask: np.ndarray) -> dict:
        count = int(mask.sum())
        falls = int((episodes.fell & mask).sum())
        return {"episodes": count, "falls": falls,
                "fall_rate": falls / count if count else None}

    distance = np.round(np.abs(episodes.starts - episodes.targets).sum(axis=1), 6)
    return {
        "held": rate(same),
        "changed": rate(~same),
        "changed_by_step": {int(step): rate(~same & (episodes.change_steps == step))
                            for step in np.unique(episodes.change_steps)},
        "changed_by_distance": {float(d): rate(~same & (distance == d))
                                for d in np.unique(distance[~same])},
    }


def steering_report(model: "HyperMORLModel", points: int, change_steps: Iterable[int],
                    ramp_time: float, workers: int | None = None,
                    progress: bool = False, seed: int = 0, stair: float = 0.0,
                    stair_time: float = 0.0) -> dict:
    """Return the JSON ``hypermorl-steering`` writes: the summary, then every episode."""
    start = time.perf_counter()
    episodes = steering_study(model, points, change_steps, ramp_time, workers, progress, seed,
                              stair, stair_time)
    return {
        "env_id": model.env_id,
        "seed": seed,
        "ramp_time_s": ramp_time,
        "stair": stair,
        "stair_time_s": stair_time if stair > 0.0 else 0.0,
        "grid_points": points,
        "change_steps": np.unique(episodes.change_steps).tolist(),
        "objective_names": list(model.objective_names),
        "summary": steering_summary(episodes),
        "episodes": [{"start": a.tolist(), "target": b.tolist(), "change_step": int(step),
                      "stairs": int(stairs), "objectives": f.tolist(), "length": int(length),
                      "fell": bool(fell)}
                     for a, b, step, stairs, f, length, fell in zip(
                         episodes.starts, episodes.targets, episodes.change_steps,
                         episodes.stairs, episodes.objectives, episodes.lengths, episodes.fell)],
        "wall_time_s": time.perf_counter() - start,
        "platform": platform_record(),
    }
