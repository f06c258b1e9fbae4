"""
Trainer throughput against raw env stepping, measured in the same run.

    python bench/train_throughput.py [--env MO-Hopper-v2 ...] [--iterations 3]

(a) raw single-env stepping of the problem with random actions (no policy, no learning);
(b) the trainer's end-to-end env steps/s in the Pareto-set-learning stage: K preferences x
    4 envs x 2048 steps of rollout plus the full PPO update (10 epochs x 32 minibatches), with
    evaluation excluded, over ``--iterations`` PSL iterations after a first warm-up iteration.
The ratio b/a says how much the parallel, batched trainer gains over stepping one env.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

from env_throughput import steps_per_second  # bench/ is on sys.path when run as a script
from hypermorl_ros.envs import make_env
from hypermorl_ros.envs.problems import PROBLEMS
from hypermorl_ros.training.config import default_config_path, load_config
from hypermorl_ros.training.trainer import Trainer


def trainer_steps_per_second(env_id: str, iterations: int) -> tuple[float, int]:
    """PSL steps/s over ``iterations`` iterations (the first one, with its start-up, excluded)."""
    config = load_config(default_config_path(env_id))
    obj_dim = PROBLEMS[env_id].obj_dim
    per_iteration = config.num_preferences(obj_dim) * config.steps_per_iteration
    config = config.replace(warmup_fraction=0.0, total_steps=per_iteration * (iterations + 1),
                            eval_num_prefs=3 if obj_dim == 3 else 2, eval_interval=10**6)
    with tempfile.TemporaryDirectory() as out:
        Trainer(config, out).run()
        with open(Path(out) / "log.csv") as handle:
            rows = [r for r in csv.DictReader(handle) if r["stage"] == "psl" and r["rollout_s"]]
    rows = rows[1:]
    steps = per_iteration * len(rows)
    seconds = sum(float(r["rollout_s"]) + float(r["update_s"]) for r in rows)
    return steps / seconds, config.num_envs * config.num_preferences(obj_dim)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", "--problem", dest="env", action="append")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--raw-steps", type=int, default=20000)
    args = parser.parse_args()
    print(f"{'problem':<20} {'(a) raw steps/s':>16} {'(b) trainer steps/s':>20} {'envs':>5} "
          f"{'b/a':>6}")
    for env_id in args.env or list(PROBLEMS):
        raw = steps_per_second(make_env(env_id), args.raw_steps)
        trainer, envs = trainer_steps_per_second(env_id, args.iterations)
        print(f"{env_id:<20} {raw:>16.0f} {trainer:>20.0f} {envs:>5} {trainer / raw:>6.2f}",
              flush=True)


if __name__ == "__main__":
    main()
