"""
Target queries: which preference gives the behaviour a user asks for.

A learned Pareto set answers "at least this speed, and then as much jump height as possible"
by a search over preferences: the model is evaluated once on a dense grid (2,000 preferences
for two objectives, 2,016 for three), the result is cached beside the model, and a query picks
the grid point that satisfies every constraint and maximises the chosen objective.  When no
point satisfies them all, the answer is "infeasible" with the point closest to feasible (the
smallest constraint violation, each measured in units of its objective's range on the front).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hypermorl_ros.core.model_file import (atomic_write_bytes, file_sha256, load_model,
                                           model_file_path)
from hypermorl_ros.core.preferences import grid_size
from hypermorl_ros.evaluation.evaluate import evaluate_model

# Two objectives: 2,000 points (k = 1999); three: the first grid with at least 2,000 (k = 62).
DENSE_SIZE = {2: 2000, 3: grid_size(3, 62)}
CACHE_NAME = "dense_front.json"


@dataclass(frozen=True)
class Constraint:
    """A bound on one objective: ``min <= value <= max`` (either may be None)."""

    objective: str
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class TargetAnswer:
    """The chosen grid point: its preference, the objectives the model achieves there."""

    preference: list[float]
    predicted: dict[str, float]
    feasible: bool

    def to_dict(self) -> dict:
        return {"preference": self.preference, "predicted": self.predicted,
                "feasible": self.feasible}


def dense_front(model_path: str | os.PathLike, num_prefs: int | None = None,
                workers: int | None = None, progress: bool = False,
                cache_dir: str | os.PathLike | None = None) -> dict:
    """
    Return the model's evaluation on the dense grid, from the cache when it is there.

    The cache is ``dense_front.json`` beside the model file, or in ``cache_dir`` (default
    ``$XDG_CACHE_HOME/hypermorl_ros``, ``~/.cache/hypermorl_ros`` without it) when that folder
    cannot be written (a shipped model inside a read-only install).  It is keyed by the model
    file's SHA-256, so a retrained model is evaluated afresh.  ``num_prefs`` overrides the grid
    size (default :data:`DENSE_SIZE`); a grid of another size is cached in ``cache_dir`` only,
    under a name with its size, so it never replaces the default grid beside the model (a
    shipped model's).
    """
    model_file, identity, candidates = _cache_places(model_path, cache_dir, num_prefs)
    cached = _first_cached(candidates, identity, num_prefs)
    if cached is not None:
        return cached
    model = load_model(model_file)
    report = evaluate_model(model, num_prefs=num_prefs or DENSE_SIZE[model.obj_dim],
                            workers=workers, progress=progress)
    report["model_sha256"] = identity
    data = json.dumps(report).encode()
    for candidate in candidates:
        try:
            candidate.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(candidate, data)
            break
        except OSError:
            continue
    return report


def cached_dense_front(model_path: str | os.PathLike, num_prefs: int | None = None,
                       cache_dir: str | os.PathLike | None = None) -> dict | None:
    """Return the cached dense front of this model file and grid size, or None."""
    _, identity, candidates = _cache_places(model_path, cache_dir, num_prefs)
    return _first_cached(candidates, identity, num_prefs)


def _first_cached(candidates: list[Path], identity: str, num_prefs: int | None) -> dict | None:
    """Return the first of ``candidates`` that holds this model's grid, or None."""
    for candidate in candidates:
        cached = _read_cache(candidate, identity, num_prefs)
        if cached is not None:
            return cached
    return None


def _cache_places(model_path, cache_dir, num_prefs: int | None
                  ) -> tuple[Path, str, list[Path]]:
    """
    Return (model file, its SHA-256, where its cache may be).

    The default grid: beside the model, then the user cache.  Another size: the user cache
    only, named with the size.
    """
    path = Path(model_path)
    obj_dim = load_model(path).obj_dim  # (first: a path that holds no model says why)
    model_file = model_file_path(path)
    identity = file_sha256(model_file)
    fallback = Path(cache_dir or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
                    / "hypermorl_ros")
    if num_prefs is None or num_prefs == DENSE_SIZE[obj_dim]:
        return model_file, identity, [model_file.parent / CACHE_NAME,
                                      fallback / f"{identity}.json"]
    return model_file, identity, [fallback / f"{identity}-{num_prefs}.json"]


def _read_cache(path: Path, identity: str, num_prefs: int | None) -> dict | None:
    """Return the cached report if it is this model's, on the asked (or default) grid."""
    try:
        report = json.loads(path.read_text())
        size = num_prefs or DENSE_SIZE[len(report["objective_names"])]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if report.get("model_sha256") != identity or report.get("num_prefs") != size:
        return None
    return report


def parse_bound(text: str) -> tuple[str, float]:
    """Parse ``name=value`` (the CLI's ``--min speed=3000``); raise ValueError saying why."""
    name, sep, value = text.rpartition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not name.strip() or not math.isfinite(number):
        raise ValueError(f"{text!r} is not NAME=NUMBER (e.g. speed=3000)")
    return name.strip(), number


def best_preference(front: dict, constraints: list[Constraint],
                    maximize: str | None = None) -> TargetAnswer:
    """
    Answer a target query on an evaluated front (a ``hypermorl-evaluate`` report).

    Feasible: of the points that satisfy every constraint, the one with the largest
    ``maximize`` objective (without one, the first in grid order).  Infeasible: the point
    with the smallest violation.
    """
    names = list(front["objective_names"])
    objectives = np.asarray(front["objectives"], dtype=np.float64)
    preferences = np.asarray(front["preferences"], dtype=np.float64)
    index = {name: i for i, name in enumerate(names)}
    for name in [c.objective for c in constraints] + ([maximize] if maximize else []):
        if name not in index:
            raise ValueError(f"unknown objective {name!r}; this model has "
                             + ", ".join(repr(n) for n in names))
    for c in constraints:
        if c.min is None and c.max is None:
            raise ValueError(f"constraint on {c.objective!r} has neither min nor max")
        if c.min is not None and c.max is not None and c.min > c.max:
            raise ValueError(f"constraint on {c.objective!r}: min {c.min:g} > max {c.max:g}")
    scale = np.ptp(objectives, axis=0)
    scale[scale == 0] = 1.0
    violation = np.zeros(len(objectives))
    for c in constraints:
        column = objectives[:, index[c.objective]]
        if c.min is not None:
            violation += np.maximum(c.min - column, 0.0) / scale[index[c.objective]]
        if c.max is not None:
            violation += np.maximum(column - c.max, 0.0) / scale[index[c.objective]]
    feasible = violation == 0
    if feasible.any():
        candidates = np.flatnonzero(feasible)
        if maximize is not None:
            best = candidates[np.argmax(objectives[candidates, index[maximize]])]
        else:
            best = candidates[0]
    else:
        best = int(np.argmin(violation))
    return TargetAnswer([float(w) for w in preferences[best]],
                        {name: float(objectives[best, i]) for i, name in enumerate(names)},
                        bool(feasible.any()))


def predicted_at(front: dict, preference) -> dict[str, float]:
    """
    Return the objectives the model achieves at ``preference``: its nearest grid point.

    On the dense grid neighbouring preferences are 0.0005 apart (two objectives), so this is
    the model's own prediction to that resolution, not an interpolation.
    """
    preferences = np.asarray(front["preferences"], dtype=np.float64)
    objectives = np.asarray(front["objectives"], dtype=np.float64)
    nearest = int(np.argmin(np.linalg.norm(preferences - np.asarray(preference), axis=1)))
    return {name: float(objectives[nearest, i])
            for i, name in enumerate(front["objective_names"])}
