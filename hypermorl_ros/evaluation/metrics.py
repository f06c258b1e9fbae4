"""
The measures of a learned Pareto front (paper §4.3): hypervolume, sparsity, expected utility.

Also the widest hole of a two-objective front, which shows where a scalarization falls short.

All maximise; the hypervolume's reference point defaults to 0, as PGMORL and the paper use it.
"""

from __future__ import annotations

import warnings
from typing import Iterable

import moocore
import numpy as np

from hypermorl_ros.core.reproducible import linear


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Return the non-dominated subset (maximisation) of finite points, duplicates kept once."""
    points = np.asarray(points, dtype=np.float64)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        return points
    points = np.unique(points, axis=0)
    return points[moocore.is_nondominated(points, maximise=True)]


def hypervolume(points: np.ndarray, ref: Iterable[float] | None = None) -> float:
    """
    Exact HV (moocore's) of maximised ``points`` w.r.t. ``ref`` (default 0).

    Points with any objective below the reference are discarded (they add no volume), as
    PGMORL does for ref 0.  An empty set has HV 0, with a warning.
    """
    front = _front_above(points, ref)
    if len(front) == 0:
        warnings.warn("hypervolume of an empty front (no point dominates the reference point) "
                      "is 0", stacklevel=2)
        return 0.0
    return float(moocore.hypervolume(front, ref=_ref(points, ref), maximise=True))


def sparsity(points: np.ndarray, ref: Iterable[float] | None = None) -> float:
    """
    Return PGMORL's sparsity of the non-dominated set above ``ref``.

    ``1/(|P|-1) Σ_j Σ_i (P̃_j(i) − P̃_j(i+1))²`` with P̃_j objective j of the set, sorted.
    """
    front = _front_above(points, ref)
    if len(front) < 2:
        return 0.0
    gaps = np.diff(np.sort(front, axis=0), axis=0)
    return float(np.square(gaps).sum() / (len(front) - 1))


def widest_gap(points: np.ndarray, ref: Iterable[float] | None = None
               ) -> tuple[float, np.ndarray, np.ndarray]:
    """
    Return the largest distance between neighbouring points of a 2-objective front above ref.

    Returns (distance, one end, the other end), the ends ordered by the first objective.  A
    linear scalarization cannot reach a concave stretch of a front (paper §4.3): its points
    pile up at the stretch's two ends, and this is the hole left between them.
    """
    front = _front_above(points, ref)
    if front.shape[-1] != 2:
        raise ValueError(f"a front's widest gap needs 2 objectives, not {front.shape[-1]}")
    if len(front) < 2:
        raise ValueError(f"a front of {len(front)} point(s) has no gap")
    front = front[np.argsort(front[:, 0])]
    distances = np.linalg.norm(np.diff(front, axis=0), axis=1)
    i = int(np.argmax(distances))
    return float(distances[i]), front[i], front[i + 1]


def expected_utility(points: np.ndarray, weights: np.ndarray) -> float:
    """Mean over the weights of the best linear utility ``max_f w·f`` (0 for an empty set)."""
    points = np.asarray(points, dtype=np.float64)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        return 0.0
    # w·f in the CPU-independent arithmetic, as the objectives themselves: BLAS's would not be.
    utilities = linear(np.asarray(weights, dtype=np.float64), points.T, 0.0)
    return float(utilities.max(axis=1).mean())


def _ref(points: np.ndarray, ref: Iterable[float] | None) -> np.ndarray:
    m = np.shape(points)[-1]
    return np.zeros(m) if ref is None else np.asarray(list(ref), dtype=np.float64)


def _front_above(points: np.ndarray, ref: Iterable[float] | None) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])
    front = pareto_front(points)
    return front[(front >= _ref(points, ref)).all(axis=1)]
