"""
How much exploration noise a policy's gait survives (the Humanoid study).

    python docs/design/noise_tolerance.py MODEL_OR_RUN [--std 0.061 0.1 0.2 1] [--episodes 16]
                                          [--w1 0.5]

For each std σ, ``--episodes`` episodes of θ(w1, 1 - w1) whose actions are the Gaussian mean plus
noise of std σ on every action entry, as Pareto-set learning samples them after Bias-HyperInit
sets every entry's std to σ (paper §3.3: σ = 1).  MODEL_OR_RUN is what
``docs/design/action_range.py`` reads (a run's ``warmup.pt`` gives the warm-up policy).  Printed:
how many episodes fall before the time limit, the mean episode length, and the objectives per
step, the energy term paid on the noisy actions as in training.  The noise is seeded (0), so
the figures repeat.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from action_range import load
from hypermorl_ros.envs.batched import make_simulator
from hypermorl_ros.evaluation.evaluate import rollout_deterministic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", type=Path)
    parser.add_argument("--std", type=float, nargs="+", default=[0.061, 0.1, 0.2, 0.4, 1.0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--w1", type=float, default=0.5)
    args = parser.parse_args()
    model, stage = load(args.model)
    preference = np.tile([[args.w1, 1.0 - args.w1]], (args.episodes, 1))
    thetas = model.generate(preference)
    print(f"{args.model} ({stage}), ω = ({args.w1:g}, {1 - args.w1:g})")
    time_limit = []  # (the episode length of the robot's env)
    for std in args.std:
        noise = np.random.default_rng(0)

        def simulator(env_id, count):
            sim = make_simulator(env_id, count, num_threads=1)
            time_limit.append(sim.problem.max_episode_steps)
            step = sim.step
            sim.step = lambda actions, alive: step(
                actions + std * noise.standard_normal(actions.shape), alive)
            return sim
        result = rollout_deterministic(model.env_id, model.layout, thetas, model.obs_mean,
                                       model.obs_var, simulator=simulator)
        lengths = result.lengths
        per_step = (result.objectives / lengths[:, None]).mean(axis=0)
        print(f"  std {std:g}: {(lengths < time_limit[-1]).sum()} of "
              f"{args.episodes} fall, {lengths.mean():.0f} steps on average, objectives a "
              f"step {np.round(per_step, 2)}")


if __name__ == "__main__":
    main()
