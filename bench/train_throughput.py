"""
Trainer throughput against raw env stepping, measured in the same run, with its time split.

    python bench/train_throughput.py [--problem MO-Hopper-v2 ...] [--iterations 2]
                                     [--raw-steps 20000]
                                     [--update-dtype float64 --update-dtype float32]

(a) raw single-env stepping of the problem with random actions (no policy, no learning);
(b) the trainer's end-to-end env steps/s in each stage, the paper's settings: the warm-up (one
    policy x 4 envs x 2048 steps per iteration) and Pareto-set learning (K preferences x 4
    envs x 2048 steps), each iteration's rollout plus its full PPO update (10 epochs x 32
    minibatches), evaluation excluded, over ``--iterations`` iterations of each stage after
    its first.
(a) is measured right before and right after each trainer run, and their mean is the
baseline (both are printed: a large gap means the machine's speed changed during the run).
The ratio b/a says how much the batched trainer gains over stepping one env, and the split
says where an iteration's time goes: stepping the envs, the policy (actions, values and
log-probabilities), the PPO update, and the rest of the rollout (normalization, buffers).
Each problem runs once per ``--update-dtype`` (default: both), and the last column is the
full paper budget's training time at these rates (evaluations excluded) next to the authors'
median wall time (theirs on a 256-core server, evaluations included).
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings

from hypermorl_ros.core.training_log import read_training_log
from hypermorl_ros.envs import BUILTIN_PROBLEMS, make_env, problem_for
from hypermorl_ros.training.config import default_config_path, load_config
from hypermorl_ros.training.trainer import Trainer
from record import recorded  # (bench/record.py: the docs' data file; bench/ is on sys.path)


def steps_per_second(env, steps: int, seed: int = 0) -> float:
    """Return one env's raw stepping rate with random actions (the baseline)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


# The authors' median wall time per run, hours (their released runs' objs.txt).
AUTHORS_HOURS = {"MO-Swimmer-v2": 1.53, "MO-HalfCheetah-v2": 4.57, "MO-Walker2d-v2": 5.00,
                 "MO-Ant-v2": 8.45, "MO-Hopper-v2": 7.28, "MO-Humanoid-v2": 24.73,
                 "MO-Hopper-v3": 14.62}


def trainer_stages(env_id: str, iterations: int,
                   update_dtype: str) -> dict[str, dict[str, float]]:
    """
    Per stage: env steps/s and seconds per iteration in each part, first iterations excluded.

    The run has ``iterations + 1`` iterations of each stage: the warm-up fraction is set to
    1 / (1 + K), so that both stages get the same count.
    """
    config = load_config(default_config_path(env_id))
    k = config.num_preferences(problem_for(env_id).obj_dim)
    spi = config.steps_per_iteration
    config = config.replace(update_dtype=update_dtype, warmup_fraction=1.0 / (1 + k),
                            total_steps=(iterations + 1) * spi * (1 + k) + 1 + k,
                            eval_num_prefs=3 if k > 6 else 2, eval_interval=10**6)
    with tempfile.TemporaryDirectory() as out:
        Trainer(config, out).run()
        rows = [r for r in read_training_log(out) if r["rollout_s"]]
    stages = {}
    for stage, per_iteration in (("warmup", spi), ("psl", k * spi)):
        measured = [r for r in rows if r["stage"] == stage][1:]
        parts = {name: sum(float(r[f"{name}_s"]) for r in measured) / len(measured)
                 for name in ("rollout", "step", "policy", "update")}
        total = parts["rollout"] + parts["update"]
        stages[stage] = {"steps_per_s": per_iteration / total,
                         "step": parts["step"], "policy": parts["policy"],
                         "update": parts["update"],
                         "other": parts["rollout"] - parts["step"] - parts["policy"]}
    return stages


def full_budget_hours(env_id: str, stages: dict[str, dict[str, float]]) -> float:
    """Return the paper budget's training hours at the measured per-stage rates."""
    config = load_config(default_config_path(env_id))
    warmup, psl = config.iterations(problem_for(env_id).obj_dim)
    spi, k = config.steps_per_iteration, config.num_preferences(problem_for(env_id).obj_dim)
    seconds = (warmup * spi / stages["warmup"]["steps_per_s"]
               + psl * k * spi / stages["psl"]["steps_per_s"])
    return seconds / 3600.0


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env", action="append")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--raw-steps", type=int, default=20000)
    parser.add_argument("--update-dtype", action="append", choices=("float64", "float32"))
    args = parser.parse_args()
    # The runs' one evaluation (2-3 preferences of a barely trained policy) often finds no
    # point that dominates the reference point; that says nothing about throughput.
    warnings.filterwarnings("ignore", message="hypervolume of an empty front")
    print(f"{'problem':<20} {'update':<8}{'stage':<7} {'(a) raw/s':>10} {'(b) trainer/s':>14} "
          f"{'b/a':>5}   seconds per iteration: stepping / policy / update / other"
          f"   full budget h (authors')")
    for env_id in args.env or list(BUILTIN_PROBLEMS):
        for dtype in args.update_dtype or ["float64", "float32"]:
            # The baseline right before and right after the trainer: this VM's speed drifts
            # by up to 1.7x within an hour, so a baseline taken once per problem misleads.
            before = steps_per_second(make_env(env_id), args.raw_steps)
            stages = trainer_stages(env_id, args.iterations, dtype)
            after = steps_per_second(make_env(env_id), args.raw_steps)
            raw = (before + after) / 2.0
            print(f"# {env_id} {dtype}: raw {before:.0f} steps/s before the trainer, "
                  f"{after:.0f} after", flush=True)
            for stage, m in stages.items():
                hours = (f"   {full_budget_hours(env_id, stages):.1f} "
                         f"({AUTHORS_HOURS[env_id]})" if stage == "psl" else "")
                print(f"{env_id:<20} {dtype:<8}{stage:<7} {raw:>10.0f} {m['steps_per_s']:>14.0f} "
                      f"{m['steps_per_s'] / raw:>5.2f}   {m['step']:.2f} / {m['policy']:.2f} / "
                      f"{m['update']:.2f} / {m['other']:.2f}{hours}", flush=True)


if __name__ == "__main__":
    main()
