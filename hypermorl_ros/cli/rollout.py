"""
``hypermorl-rollout``: roll out problems with random actions and print their objective vectors.

One seeded episode of uniformly random actions per problem: a quick check that the seven
built-in problems, or a robot file of your own (``--robot FILE``), build, step and score on
this machine, with their raw single-env stepping rate.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from hypermorl_ros.core.command_line import deprecated_option, fail, number, strip_ros_args
from hypermorl_ros.envs import BUILTIN_PROBLEMS, load_problem, make_env


def rollout_random(env_id: str, seed: int) -> tuple[np.ndarray, int, float]:
    """(objective sums, episode length, steps/s) of one random-action episode."""
    env = make_env(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    total, steps = 0.0, 0
    start = time.perf_counter()
    done = False
    while not done:
        _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        total, steps, done = total + reward, steps + 1, terminated or truncated
    rate = steps / (time.perf_counter() - start)
    env.close()
    return np.asarray(total), steps, rate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hypermorl-rollout", description=__doc__)
    parser.add_argument("--problem", dest="env", action="append",
                        help="a built-in problem or env id (repeatable; default: all seven)")
    deprecated_option(parser, "--env", "--problem", dest="env", append=True)
    parser.add_argument("--robot", metavar="FILE", action="append", default=[],
                        help="a robot file (repeatable)")
    parser.add_argument("--seed", type=number("[0, inf)", int), default=0)
    args = parser.parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    dims = {}
    try:
        robots = [load_problem(path).env_id for path in args.robot]
    except ValueError as exc:
        fail(str(exc))
    for env_id in (args.env or []) + robots or list(BUILTIN_PROBLEMS):  # all checked first
        try:
            env = make_env(env_id)
        except ValueError as exc:
            fail(str(exc))
        dims[env_id] = env.observation_space.shape[0], env.action_space.shape[0]
        env.close()
    print(f"{'problem':<20} {'S':>4} {'A':>3} {'m':>2} {'steps':>6} {'steps/s':>8}  objectives")
    for env_id, (obs_dim, act_dim) in dims.items():
        objectives, steps, rate = rollout_random(env_id, args.seed)
        print(f"{env_id:<20} {obs_dim:>4} {act_dim:>3} {objectives.size:>2} {steps:>6} "
              f"{rate:>8.0f}  {np.array2string(objectives, precision=2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
