"""
Raw single-env stepping rate of each problem, against gymnasium's own env of the same robot.

    python bench/env_throughput.py [--steps 20000] [--env MO-Hopper-v2 ...]

Random actions, one env, auto-reset on episode end.  Both envs are stepped in the same run,
interleaved in blocks, and the ratio ours / gymnasium is printed (a ratio means more than a
rate on a noisy machine).  The gymnasium env differs in its own ways (Hopper-v5 uses frame skip
4, Ant-v5 computes contact forces), so the ratio is a sanity check, not a race.
"""

from __future__ import annotations

import argparse
import time

import gymnasium

from hypermorl_ros.envs import make_env
from hypermorl_ros.envs.problems import PROBLEMS

BASELINE = {"swimmer": "Swimmer-v5", "half_cheetah": "HalfCheetah-v5", "walker2d": "Walker2d-v5",
            "ant": "Ant-v5", "hopper": "Hopper-v5", "humanoid": "Humanoid-v5"}


def steps_per_second(env: gymnasium.Env, steps: int, seed: int = 0) -> float:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--blocks", type=int, default=4, help="interleaved measurement blocks")
    parser.add_argument("--env", action="append")
    args = parser.parse_args()
    print(f"{'problem':<20} {'ours steps/s':>13} {'baseline':<16} {'steps/s':>9} {'ratio':>6}")
    for env_id in args.env or list(PROBLEMS):
        ours = make_env(env_id)
        baseline_id = BASELINE[PROBLEMS[env_id].robot]
        theirs = gymnasium.make(baseline_id)
        block = args.steps // args.blocks
        ours_rates, their_rates = [], []
        for _ in range(args.blocks):
            ours_rates.append(steps_per_second(ours, block))
            their_rates.append(steps_per_second(theirs, block))
        a = sorted(ours_rates)[len(ours_rates) // 2]
        b = sorted(their_rates)[len(their_rates) // 2]
        print(f"{env_id:<20} {a:>13.0f} {baseline_id:<16} {b:>9.0f} {a / b:>6.2f}")


if __name__ == "__main__":
    main()
