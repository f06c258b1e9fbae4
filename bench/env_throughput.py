"""
Raw stepping rate of each problem: robot files against the hand-written problems they replaced.

    python bench/env_throughput.py [--steps 20000] [--blocks 4] [--problem MO-Hopper-v2 ...]
                                   [--baseline a99bc20]

The seven built-in problems were hand-written Python until commit a99bc20, the last with them
on main; they are robot files now (``hypermorl_ros/robots/``).  The robot files were made to
reproduce 08b08d9's problems bit for bit, a later commit that did not land (its code is in
12aa739); a99bc20's hopper still checked the foot angle for MO-Hopper-v2, so against it the
hoppers' rates differ by more than code.  This bench checks out that commit into a temporary git
worktree and measures both in the same run, in interleaved blocks, each block in a fresh
process of its own code: one gym env (``make_env``, the controller's and the demo's path) and
the batched simulator with 8 copies on one thread (the trainer's path), random actions,
auto-reset.  It prints the median rates and the median of the blocks' ratios robot file /
hand-written, each ratio from two blocks run back to back (a ratio means more than a rate on a
VM whose speed drifts, and a pair's more than the ratio of two medians); the target is 0.95 or
more on all seven.  ``--baseline HEAD`` measures the code against itself: the spread of its
ratios around 1 is the smallest difference a run on that machine resolves.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from record import recorded  # (bench/record.py: the docs' data file)

ROOT = Path(__file__).resolve().parents[1]

# One block, run in a child process whose sys.path starts at the code under test.
BLOCK = r"""
import json, sys, time
import numpy as np
import hypermorl_ros
from hypermorl_ros.envs import make_env
from hypermorl_ros.envs.batched import BatchedSimulator
env_id, steps = sys.argv[1], int(sys.argv[2])
env = make_env(env_id)
env.reset(seed=0)
env.action_space.seed(0)
actions = [env.action_space.sample() for _ in range(1000)]
start = time.perf_counter()
for i in range(steps):
    _, _, terminated, truncated, _ = env.step(actions[i % 1000])
    if terminated or truncated:
        env.reset()
single = steps / (time.perf_counter() - start)
sim = BatchedSimulator(env_id, 8, num_threads=1)
for i in range(8):
    sim.reset(i, seed=i)
batch = np.stack([np.stack(actions[i:i + 8]) for i in range(0, 1000 - 8, 8)])
start = time.perf_counter()
for i in range(steps // 8):
    _, _, terminated, truncated = sim.step(batch[i % len(batch)])
    for j in np.flatnonzero(terminated | truncated):
        sim.reset(int(j))
batched = 8 * (steps // 8) / (time.perf_counter() - start)
print(json.dumps({"single": single, "batched": batched, "code": hypermorl_ros.__file__}))
"""


def block(code: Path, env_id: str, steps: int) -> dict[str, float]:
    """
    Measure one block with the package at ``code``, checked.

    The child runs in ``code``: ``python -c`` puts its working folder first on sys.path.
    """
    env = {**os.environ, "PYTHONPATH": str(code)}
    done = subprocess.run([sys.executable, "-c", BLOCK, env_id, str(steps)], env=env, cwd=code,
                          capture_output=True, text=True, timeout=600, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if not Path(result["code"]).is_relative_to(code):
        raise RuntimeError(f"the block ran {result['code']}, not the code at {code}")
    return result


def median(values: list[float]) -> float:
    return sorted(values)[len(values) // 2]


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--blocks", type=int, default=4, help="interleaved measurement blocks")
    parser.add_argument("--problem", dest="env", action="append")
    parser.add_argument("--baseline", default="a99bc20",
                        help="the commit with the hand-written problems")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from hypermorl_ros.envs import BUILTIN_PROBLEMS

    with tempfile.TemporaryDirectory() as folder:
        baseline = Path(folder) / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(baseline),
                        args.baseline], check=True, capture_output=True)
        try:
            print(f"{'problem':<20} {'robot file/s':>13} {'hand-written/s':>15} {'ratio':>6}"
                  f"   batched: {'robot file/s':>13} {'hand-written/s':>15} {'ratio':>6}")
            for env_id in args.env or list(BUILTIN_PROBLEMS):
                ours, theirs = [], []
                for i in range(args.blocks):  # in pairs, which of the two goes first alternates
                    pair = [(ROOT, ours), (baseline, theirs)][::1 if i % 2 == 0 else -1]
                    for code, results in pair:
                        results.append(block(code, env_id, args.steps // args.blocks))
                row = []
                for key in ("single", "batched"):
                    a, b = median([r[key] for r in ours]), median([r[key] for r in theirs])
                    ratio = median([x[key] / y[key] for x, y in zip(ours, theirs)])
                    row.append(f"{a:>13.0f} {b:>15.0f} {ratio:>6.3f}")
                print(f"{env_id:<20} {row[0]}   batched: {row[1]}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(baseline)], capture_output=True)


if __name__ == "__main__":
    main()
