"""Evaluating a learned Pareto set: the preference grid, deterministic rollouts, HV, sparsity.

The protocol is PGMORL's, as the paper uses it (spec §5): for each preference of a fixed grid
(200 for two objectives, 406 for three) generate θ(ω) and run one episode with the Gaussian
mean as the action; the objective vector is the undiscounted sum of the raw rewards.  The
hypervolume is that of the non-dominated, non-negative points with reference point 0.

Rollouts for many preferences run in lockstep, so each control step is one batched policy
forward for all of them, and the grid is split over worker processes, one per core.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import TYPE_CHECKING, Iterable

import moocore
import numpy as np
import torch

from hypermorl_ros.envs import make_env
from hypermorl_ros.normalization import normalize_observation
from hypermorl_ros.policy import PolicyLayout, action_mean

if TYPE_CHECKING:
    from hypermorl_ros.model_file import HyperMORLModel


def preference_grid(obj_dim: int, k: int) -> np.ndarray:
    """The evenly spaced simplex grid with step 1/k: ``k+1`` points (m=2), ``(k+1)(k+2)/2`` (m=3).

    For two objectives the order is ``(i/k, 1 - i/k)``, i = 0..k, as in the reference.
    """
    if obj_dim == 2:
        i = np.arange(k + 1) / k
        return np.stack([i, 1.0 - i], axis=1)
    if obj_dim == 3:
        return np.array([(i / k, j / k, (k - i - j) / k)
                         for i in range(k + 1) for j in range(k + 1 - i)])
    raise ValueError(f"preference grids are defined for 2 or 3 objectives, not {obj_dim}")


def default_num_prefs(obj_dim: int) -> int:
    return {2: 200, 3: 406}[obj_dim]


def evaluation_preferences(obj_dim: int, num_prefs: int | None = None) -> np.ndarray:
    """The grid with ``num_prefs`` points (default 200 / 406); m=3 needs a triangular number."""
    num_prefs = num_prefs or default_num_prefs(obj_dim)
    if obj_dim == 2:
        if num_prefs < 2:
            raise ValueError("--num-prefs must be at least 2")
        return preference_grid(2, num_prefs - 1)
    k = int(round((math.sqrt(8 * num_prefs + 1) - 3) / 2))
    if (k + 1) * (k + 2) // 2 != num_prefs or k < 1:
        raise ValueError(f"{num_prefs} preferences do not form a 3-objective grid; use a number "
                         "(k+1)(k+2)/2 such as 406 (k=27) or 20100 (k=199)")
    return preference_grid(3, k)


@dataclass
class RolloutResult:
    objectives: np.ndarray   # (P, m) undiscounted sums of the raw rewards
    lengths: np.ndarray      # (P,) episode lengths


def rollout_deterministic(env_id: str, layout: PolicyLayout, thetas: np.ndarray,
                          obs_mean: np.ndarray, obs_var: np.ndarray,
                          seed: int = 0) -> RolloutResult:
    """One deterministic episode per θ, all in lockstep in this process."""
    torch.set_num_threads(1)
    envs = [make_env(env_id) for _ in range(len(thetas))]
    obs = np.stack([env.reset(seed=seed)[0] for env in envs]).astype(np.float64)
    params = layout.split(torch.as_tensor(thetas, dtype=torch.float64))
    totals = np.zeros((len(envs), layout.obj_dim))
    lengths = np.zeros(len(envs), dtype=np.int64)
    alive = np.ones(len(envs), dtype=bool)
    while alive.any():
        idx = np.flatnonzero(alive)
        x = torch.as_tensor(normalize_observation(obs[idx], obs_mean, obs_var))[:, None, :]
        sub = {name: value[idx] for name, value in params.items()}
        with torch.no_grad():
            actions = action_mean(layout, sub, x)[:, 0, :].numpy()
        for j, i in enumerate(idx):
            o, reward, terminated, truncated, _ = envs[i].step(actions[j])
            obs[i] = o
            totals[i] += reward
            lengths[i] += 1
            if terminated or truncated:
                alive[i] = False
    for env in envs:
        env.close()
    return RolloutResult(totals, lengths)


def _chunks(n: int, size: int) -> list[np.ndarray]:
    return [np.arange(start, min(n, start + size)) for start in range(0, n, size)]


def evaluation_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """A pool of rollout workers; spawned, not forked, since the parent may hold torch threads
    or a live rclpy context."""
    return ProcessPoolExecutor(workers or os.cpu_count() or 1, mp_context=get_context("spawn"))


def evaluate_thetas(env_id: str, layout: PolicyLayout, thetas: np.ndarray, obs_mean: np.ndarray,
                    obs_var: np.ndarray, seed: int = 0, workers: int | None = None,
                    progress: bool = False,
                    pool: ProcessPoolExecutor | None = None) -> RolloutResult:
    """Roll out every θ, split over ``workers`` processes (default: one per core).

    Pass a ``pool`` from :func:`evaluation_pool` to reuse its processes across calls.
    """
    workers = workers or os.cpu_count() or 1
    n = len(thetas)
    if workers <= 1 or n < 8:
        return rollout_deterministic(env_id, layout, thetas, obs_mean, obs_var, seed)
    chunks = _chunks(n, max(4, math.ceil(n / (workers * 4))))
    objectives = np.zeros((n, layout.obj_dim))
    lengths = np.zeros(n, dtype=np.int64)
    bar = _progress_bar(n, progress, f"evaluating {env_id}")
    owned = pool is None
    pool = pool or evaluation_pool(workers)
    try:
        futures = [(chunk, pool.submit(rollout_deterministic, env_id, layout, thetas[chunk],
                                       obs_mean, obs_var, seed)) for chunk in chunks]
        for chunk, future in futures:
            result = future.result()
            objectives[chunk], lengths[chunk] = result.objectives, result.lengths
            bar.update(len(chunk))
    finally:
        bar.close()
        if owned:
            pool.shutdown()
    return RolloutResult(objectives, lengths)


PGMORL_PROTOCOL = ("pgmorl: one deterministic episode per preference, undiscounted raw "
                   "objective sums, HV of the non-dominated non-negative points, ref point 0")


def evaluate_model(model: "HyperMORLModel", env_id: str | None = None,
                   num_prefs: int | None = None, seed: int = 0, workers: int | None = None,
                   progress: bool = False, pool: ProcessPoolExecutor | None = None) -> dict:
    """Evaluate a model on the preference grid; the report ``hypermorl-evaluate`` writes."""
    env_id = env_id or model.env_id
    prefs = evaluation_preferences(model.obj_dim, num_prefs)
    start = time.perf_counter()
    result = evaluate_thetas(env_id, model.layout, model.generate(prefs).numpy(),
                             model.obs_mean, model.obs_var, seed=seed, workers=workers,
                             progress=progress, pool=pool)
    return {
        "env_id": env_id,
        "protocol": PGMORL_PROTOCOL,
        "hv": hypervolume(result.objectives),
        "ref_point": [0.0] * model.obj_dim,
        "sparsity": sparsity(result.objectives),
        "num_prefs": len(prefs),
        "num_nondominated": int(len(pareto_front(result.objectives))),
        "seed": seed,
        "objective_names": list(model.objective_names),
        "preferences": prefs.tolist(),
        "objectives": result.objectives.tolist(),
        "episode_lengths": result.lengths.tolist(),
        "wall_time_s": time.perf_counter() - start,
    }


def _progress_bar(total: int, enabled: bool, desc: str):
    from tqdm import tqdm
    return tqdm(total=total, disable=not enabled, desc=desc, unit="pref", leave=False)


# ---------------------------------------------------------------------------------------------
# Metrics.


def pareto_front(points: np.ndarray) -> np.ndarray:
    """The non-dominated subset (maximisation) of finite points, duplicates kept once."""
    points = np.asarray(points, dtype=np.float64)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        return points
    points = np.unique(points, axis=0)
    return points[moocore.is_nondominated(points, maximise=True)]


def hypervolume(points: np.ndarray, ref: Iterable[float] | None = None) -> float:
    """Exact HV of maximised ``points`` w.r.t. ``ref`` (default 0), after PGMORL's filtering.

    Points with any objective below the reference are discarded (they add no volume).  An empty
    set has HV 0, with a warning.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])
    ref = np.zeros(points.shape[1]) if ref is None else np.asarray(list(ref), dtype=np.float64)
    front = pareto_front(points)
    front = front[(front >= ref).all(axis=1)]
    if len(front) == 0:
        warnings.warn("hypervolume of an empty front (no point dominates the reference point) "
                      "is 0", stacklevel=2)
        return 0.0
    return float(moocore.hypervolume(front, ref=ref, maximise=True))


def sparsity(points: np.ndarray) -> float:
    """PGMORL's sparsity of the non-dominated, non-negative set: mean squared gap per objective."""
    front = pareto_front(points)
    front = front[(front >= 0).all(axis=1)]
    if len(front) < 2:
        return 0.0
    gaps = np.diff(np.sort(front, axis=0), axis=0)
    return float(np.square(gaps).sum() / (len(front) - 1))
