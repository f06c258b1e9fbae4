"""
One run's simulation on Ray actors (``hypermorl-train --ray``) against the local simulator.

    python bench/ray_simulation.py [--problem MO-Swimmer-v2] [--envs 24] [--steps 2000]
                                   [--ray HOST:PORT]

Steps the envs of one PSL iteration (K x E copies, random actions) with the in-process
:class:`BatchedSimulator` (the baseline, all cores) and with :class:`ShardedSimulator` on 1
and 2 shards of one core each, in the same run, and prints steps per second and the ratio to
the baseline.  The time split: an empty step (no env active, so no physics) measures what
Ray adds per step (serializing the actions and results, one task per shard, gathering), and
the rest is physics and the problem's own code.  Without ``--ray`` it uses a local Ray on
this machine, where shards share its cores: the figure then says what Ray costs, and what
more nodes could give is bounded by that overhead per step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hypermorl_ros.envs.batched import BatchedSimulator
from hypermorl_ros.training.cluster import ShardedSimulator, connect
from record import recorded  # (bench/record.py: the docs' data file)


def step_rate(sim, steps: int, seed: int = 0) -> tuple[float, float]:
    """Return (env steps per second, ms per empty step) of a simulator."""
    rng = np.random.default_rng(seed)
    for i in range(sim.num_envs):
        sim.reset(i, seed=seed + i)
    actions = rng.uniform(sim.low, sim.high, size=(steps, sim.num_envs, len(sim.low)))
    start = time.perf_counter()
    for t in range(steps):
        _, _, terminated, truncated = sim.step(actions[t])
        for i in np.flatnonzero(terminated | truncated):
            sim.reset(i)
    rate = steps * sim.num_envs / (time.perf_counter() - start)
    idle = np.zeros(sim.num_envs, dtype=bool)
    start = time.perf_counter()
    for _ in range(200):
        sim.step(actions[0], idle)
    return rate, (time.perf_counter() - start) / 200 * 1e3


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env", default="MO-Swimmer-v2")
    parser.add_argument("--envs", type=int, default=24, help="K x E (PSL: 6 x 4)")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--ray", dest="address", default=None,
                        help="a Ray cluster (default: local)")
    args = parser.parse_args()
    ray = connect(args.address)
    arms = [("local BatchedSimulator (baseline)",
             lambda: BatchedSimulator(args.env, args.envs))]
    for shards in (1, 2):
        arms.append((f"Ray, {shards} shard(s) x 1 core",
                     lambda shards=shards: ShardedSimulator(ray, args.env, args.envs, shards, 1)))
    baseline = None
    for label, make in arms:
        sim = make()
        try:
            rate, empty_ms = step_rate(sim, args.steps)
        finally:
            sim.close()
        baseline = baseline or rate
        per_step = 1e3 * args.envs / rate
        print(f"{label:36s} {rate:9.0f} env steps/s  x{rate / baseline:5.2f}  "
              f"{per_step:6.2f} ms/step = {empty_ms:5.2f} ms overhead + "
              f"{per_step - empty_ms:6.2f} ms physics and problem code")
    ray.shutdown()


if __name__ == "__main__":
    main()
