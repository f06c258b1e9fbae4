"""
The measures of a learned Pareto front (paper §4.3): hypervolume, sparsity, expected utility.

All maximise; the hypervolume's reference point defaults to 0, as PGMORL and the paper use it.
"""

from __future__ import annotations

import warnings
from typing import Iterable

import moocore
import numpy as np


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


def expected_utility(points: np.ndarray, weights: np.ndarray) -> float:
    """Mean over the weights of the best linear utility ``max_f w·f`` (0 for an empty set)."""
    points = np.asarray(points, dtype=np.float64)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        return 0.0
    return float((np.asarray(weights, dtype=np.float64) @ points.T).max(axis=1).mean())


def _ref(points: np.ndarray, ref: Iterable[float] | None) -> np.ndarray:
    m = np.shape(points)[-1]
    return np.zeros(m) if ref is None else np.asarray(list(ref), dtype=np.float64)


def _front_above(points: np.ndarray, ref: Iterable[float] | None) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])
    front = pareto_front(points)
    return front[(front >= _ref(points, ref)).all(axis=1)]
