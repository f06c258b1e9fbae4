"""
The stratified preference sampler of Hyper-MORL's Pareto-set-learning stage (paper §3.3).

Each iteration draws one preference per cell of the simplex grid with step 1/k, so the K
preferences cover the whole simplex while still varying from one iteration to the next:

1. draw 1000 points uniformly on the simplex (Dirichlet(1, ..., 1));
2. stretch them affinely to ``x·(1 + m·s) − s`` with ``s = 1/(2k)``, an enlarged simplex whose
   cells around the edge grid points are as large as the inner ones;
3. assign each point to its nearest grid point and keep the first point of every cell
   (redraw if a cell is empty);
4. project a kept point that left the simplex onto its nearest edge (or vertex).

For m = 2, k = 5 the end slots are exactly (0, 1) or (1, 0) about half of the time and the inner
slots are uniform within ±0.1 of their grid point.
"""

from __future__ import annotations

import itertools

import numpy as np

from hypermorl_ros.core.preferences import preference_grid

NUM_CANDIDATES = 1000


def _project_to_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    direction = b - a
    t = np.clip(np.dot(x - a, direction) / np.dot(direction, direction), 0.0, 1.0)
    return a + t * direction


def project_to_simplex_edge(x: np.ndarray) -> np.ndarray:
    """Return the nearest point of the simplex's edges (segments between two vertices) to ``x``."""
    vertices = np.eye(len(x))
    candidates = [_project_to_segment(x, vertices[i], vertices[j])
                  for i, j in itertools.combinations(range(len(x)), 2)]
    return min(candidates, key=lambda p: float(np.sum((p - x) ** 2)))


def sample_preferences(obj_dim: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """K stratified preferences ``(K, m)``, one per cell of the step-1/k grid, in grid order."""
    grid = preference_grid(obj_dim, k)
    stretch = 1.0 / (2 * k)
    while True:
        points = rng.dirichlet(np.ones(obj_dim), NUM_CANDIDATES)
        points = points * (1.0 + obj_dim * stretch) - stretch
        distances = np.linalg.norm(points[:, None, :] - grid[None, :, :], axis=-1)
        cell = distances.argmin(axis=1)
        if len(np.unique(cell)) == len(grid):
            break
    chosen = points[[int(np.flatnonzero(cell == c)[0]) for c in range(len(grid))]]
    for i in np.flatnonzero(((chosen < 0.0) | (chosen > 1.0)).any(axis=1)):
        chosen[i] = project_to_simplex_edge(chosen[i])
    return chosen
