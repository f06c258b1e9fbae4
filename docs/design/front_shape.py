"""
The shape of two-objective fronts next to the authors' stored ones (the Humanoid study).

    python docs/design/front_shape.py FRONT [FRONT ...] [--w1 0 0.5 0.7 0.9 1] [--min-energy 4000]

A FRONT is a results JSON (``hypermorl-evaluate``'s, a folder holding one, or a training run's
``evaluations/psl_NNNNN.json``) or the reference code's ``objs.txt`` (the authors' stored runs:
``../shared/reference/authors-fronts/MO-Humanoid-v2/run*-objs.txt``).  Both hold one objective
vector per preference of the same grid, (i/199, 1 - i/199) for i = 0..199, in order.  Printed
per front: its HV (reference point 0, recomputed), the objectives reached at the chosen ω₁, the
fastest point, and the fastest point whose second objective (MO-Humanoid-v2's energy
efficiency) is at least ``--min-energy``: at the same energy, the better gait runs faster.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hypermorl_ros.analysis.report import load_results
from hypermorl_ros.evaluation.metrics import hypervolume


def read_front(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Return (preferences, objectives) of a results JSON or an ``objs.txt``."""
    if path.suffix != ".txt":
        result = load_results(path)
        return np.array(result["preferences"]), np.array(result["objectives"])
    objectives = np.loadtxt(path, delimiter=",", skiprows=2)  # (lines 1-2: hv=, time=)
    w1 = np.arange(len(objectives)) / (len(objectives) - 1)
    return np.stack([w1, 1.0 - w1], axis=1), objectives


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("fronts", nargs="+", type=Path)
    parser.add_argument("--w1", type=float, nargs="+", default=[0.0, 0.5, 0.7, 0.9, 1.0])
    parser.add_argument("--min-energy", type=float, default=4000.0)
    args = parser.parse_args()
    for path in args.fronts:
        preferences, objectives = read_front(path)
        at = [int(np.argmin(np.abs(preferences[:, 0] - w1))) for w1 in args.w1]
        points = ", ".join(f"ω₁ {preferences[i, 0]:.1f}: {objectives[i, 0]:,.0f}/"
                           f"{objectives[i, 1]:,.0f}" for i in at)
        fastest = objectives[np.argmax(objectives[:, 0])]
        efficient = objectives[objectives[:, 1] >= args.min_energy]
        fast_efficient = (f"{efficient[:, 0].max():,.0f}" if len(efficient) else "none")
        print(f"{path}: HV {hypervolume(objectives):.4g}; {points}; fastest "
              f"{fastest[0]:,.0f}/{fastest[1]:,.0f}; fastest with the second objective "
              f"≥ {args.min_energy:,.0f}: {fast_efficient}")


if __name__ == "__main__":
    main()
