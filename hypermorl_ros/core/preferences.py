"""
Preferences on the simplex: checking a user's, and the grids of evaluation and the sampler.

A grid with step 1/k has ``k+1`` points for two objectives and ``(k+1)(k+2)/2`` for three
(paper §4.3; the reference evaluates 200 and 406 preferences: k = 199 and k = 27).
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_EVALUATION_SIZE = {2: 200, 3: 406}


class PreferenceError(ValueError):
    """A preference that cannot be used; the message says why."""


def validate_preference(values, obj_dim: int) -> np.ndarray:
    """Return a preference normalized to sum 1, or raise :class:`PreferenceError` saying why."""
    try:
        w = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise PreferenceError("not a list of numbers") from None
    if w.size != obj_dim:
        raise PreferenceError(f"{w.size} entries, the model has {obj_dim} objectives")
    if not np.isfinite(w).all():
        raise PreferenceError("non-finite entry")
    if (w < 0).any():
        raise PreferenceError("negative entry")
    with np.errstate(over="ignore"):
        total = w.sum()
    if total <= 0:
        raise PreferenceError("all entries are zero")
    if not np.isfinite(total):
        raise PreferenceError("entries too large: their sum overflows")
    return w / total


def ramp_preference(start: np.ndarray, target: np.ndarray, elapsed_ns,
                    duration: float) -> np.ndarray:
    """
    Return the preference ``elapsed_ns`` into a linear ramp of ``duration`` s to ``target``.

    The controller's ``preference_ramp_time`` (``elapsed_ns``: the joint-state stamps since the
    first state after the preference came) and ``hypermorl-steering`` (the states since the
    change times the control period, one value per row) both ramp with it.  Elapsed time is
    counted in whole nanoseconds, as the stamps are, so both get the same bits.  A duration of
    0 is a jump to the target.
    """
    elapsed = np.asarray(elapsed_ns, dtype=np.int64) * 1e-9
    if duration <= 0.0:
        fraction = np.ones_like(elapsed)
    else:
        fraction = np.minimum(1.0, elapsed / duration)
    fraction = fraction[..., None]
    return (1.0 - fraction) * start + fraction * target


def grid_size(obj_dim: int, k: int) -> int:
    """Return the number of points of the step-1/k grid."""
    if obj_dim == 2:
        return k + 1
    if obj_dim == 3:
        return (k + 1) * (k + 2) // 2
    raise ValueError(f"preference grids are defined for 2 or 3 objectives, not {obj_dim}")


def preference_grid(obj_dim: int, k: int) -> np.ndarray:
    """
    Return the evenly spaced simplex grid with step 1/k, :func:`grid_size` points.

    For two objectives the order is ``(i/k, 1 - i/k)``, i = 0..k, as in the reference.
    """
    grid_size(obj_dim, k)  # validates obj_dim
    if obj_dim == 2:
        i = np.arange(k + 1) / k
        return np.stack([i, 1.0 - i], axis=1)
    return np.array([(i / k, j / k, (k - i - j) / k)
                     for i in range(k + 1) for j in range(k + 1 - i)])


def default_num_prefs(obj_dim: int) -> int:
    return DEFAULT_EVALUATION_SIZE[obj_dim]


def evaluation_preferences(obj_dim: int, num_prefs: int | None = None) -> np.ndarray:
    """Return the grid of ``num_prefs`` points (default 200 / 406; m=3: a triangular number)."""
    num_prefs = num_prefs or default_num_prefs(obj_dim)
    if obj_dim == 2:
        if num_prefs < 2:
            raise ValueError(f"at least 2 preferences are needed, not {num_prefs}")
        return preference_grid(2, num_prefs - 1)
    k = int(round((math.sqrt(8 * num_prefs + 1) - 3) / 2))  # grid_size(3, k) = num_prefs
    if k < 1 or grid_size(3, k) != num_prefs:
        raise ValueError(f"{num_prefs} preferences do not form a 3-objective grid; use a number "
                         "(k+1)(k+2)/2 such as 406 (k=27) or 20100 (k=199)")
    return preference_grid(3, k)


def covering_grid(obj_dim: int, count: int) -> np.ndarray:
    """Return the coarsest grid with at least ``count`` points, corners included."""
    if count < 2:
        raise ValueError("--prefs must be at least 2")
    k = 1
    while grid_size(obj_dim, k) < count:
        k += 1
    return preference_grid(obj_dim, k)
