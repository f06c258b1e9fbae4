"""
The trainer's evaluations of a run, one line each (the Humanoid study's table).

    python docs/design/evaluations.py RUN [RUN ...] [--every 25] [--w1 0 0.5 1]

For each ``evaluations/psl_NNNNN.json`` a training run wrote (every ``eval_interval`` PSL
iterations; the run may still be training: the files are only read): the PSL iteration, the HV,
the fastest point's first objective (speed on the locomotion problems), how many of the
evaluation's episodes ended before the robot's episode length (falls), and the objectives the
preferences nearest (w1, 1 - w1) reached.  ``--every N`` keeps the iterations that are multiples
of N.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hypermorl_ros.analysis.report import load_results
from hypermorl_ros.envs import problem_for


def iteration(path: Path) -> int:
    """Return the PSL iteration of an ``evaluations/psl_NNNNN.json``."""
    return int(path.stem.removeprefix("psl_"))


def summary(path: Path, w1s: list[float]) -> str:
    """Return one evaluation's line."""
    data = load_results(path)
    objectives, preferences = np.array(data["objectives"]), np.array(data["preferences"])
    lengths = np.array(data["episode_lengths"])
    problem = problem_for(data["env_id"])
    full = problem.max_episode_steps if problem else lengths.max()  # (a gymnasium id: the longest)
    at = []
    for w1 in w1s:
        nearest = int(np.argmin(np.abs(preferences[:, 0] - w1)))
        at.append(f"w1={w1:g}: " + "/".join(f"{v:,.0f}" for v in objectives[nearest]))
    falls = int((lengths < full).sum())
    return (f"PSL {iteration(path):4d}  HV {data['hv']:.4e}  "
            f"fastest {objectives[:, 0].max():,.0f}  falls {falls} of {len(lengths)}  "
            + "  ".join(at))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--every", type=int, default=1)
    parser.add_argument("--w1", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    args = parser.parse_args()
    for run in args.runs:
        print(run)
        for path in sorted((run / "evaluations").glob("psl_*.json")):
            if iteration(path) % args.every == 0:
                print("  " + summary(path, args.w1))


if __name__ == "__main__":
    main()
