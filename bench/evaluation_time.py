"""
Evaluation time of a shipped model's 200 preferences, on the batched simulator and on gym envs.

    python bench/evaluation_time.py [--problem MO-Hopper-v2] [--prefs 200]

One process each, so the simulators compare alone:
(a) the baseline: the evaluator's lockstep rollout over gym envs stepped one after the other
    (``SequentialEnvs``, what evaluation ran on before the batched simulator);
(b) the same rollout on the :class:`BatchedSimulator`, one thread (the evaluator's setting in
    each worker process).
Both must give the same objective vectors bit for bit; the script checks it.  Then (c) the full
``evaluate_model`` with its worker pool (one process per core), as ``hypermorl-evaluate`` runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.envs.batched import SequentialEnvs
from hypermorl_ros.evaluation.evaluate import evaluate_model, rollout_deterministic
from hypermorl_ros.shipped import shipped_model_path
from record import recorded  # (bench/record.py: the docs' data file)


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", default="MO-Hopper-v2")
    parser.add_argument("--prefs", type=int, default=200, dest="num_prefs")
    args = parser.parse_args()
    path = shipped_model_path(args.problem)
    if path is None:
        raise SystemExit(f"no shipped model for {args.problem}")
    model = HyperMORLModel.load(path)
    thetas = model.generate(evaluation_preferences(model.obj_dim, args.num_prefs))

    def timed(simulator) -> tuple[float, np.ndarray, int]:
        started = time.perf_counter()
        result = rollout_deterministic(args.problem, model.layout, thetas, model.obs_mean,
                                       model.obs_var, simulator=simulator)
        return time.perf_counter() - started, result.objectives, int(result.lengths.sum())

    gym_s, gym_objectives, steps = timed(SequentialEnvs)
    batched_s, batched_objectives, _ = timed(None)
    if not np.array_equal(gym_objectives, batched_objectives):
        raise SystemExit("the batched simulator's objective vectors differ from the gym envs'")
    started = time.perf_counter()
    evaluate_model(model, num_prefs=args.num_prefs)
    pool_s = time.perf_counter() - started
    print(f"{args.problem}: {args.num_prefs} preferences, {steps:,} env steps")
    print(f"(a) gym envs, one process           {gym_s:7.1f} s  {steps / gym_s:8.0f} steps/s")
    print(f"(b) batched simulator, one process  {batched_s:7.1f} s  {steps / batched_s:8.0f} "
          f"steps/s  x{gym_s / batched_s:.2f}  (same objective vectors, bit for bit)")
    print(f"(c) hypermorl-evaluate, worker pool {pool_s:7.1f} s  {steps / pool_s:8.0f} "
          f"steps/s  x{gym_s / pool_s:.2f}")


if __name__ == "__main__":
    main()
