"""
``hypermorl-train``: learn a Hyper-MORL hypernet for one problem.

    hypermorl-train --env MO-Hopper-v2 --out runs/hopper [--config FILE] [--set K=V ...]
                    [--total-steps N] [--seed S] [--resume] [--quiet]
                    [--ray local|auto|HOST:PORT [--ray-shards N] [--ray-cpus-per-shard C]]

Without --config the problem's ``config/train/<problem>.yaml`` (the paper's settings) is used;
``--set K=V`` changes single keys of it (``--set scalarization=tchebycheff``).
DIR receives config.yaml, checkpoint.pt (every iteration, written atomically), log.csv,
tensorboard/, evaluations/ and, at the end, model.pt.  A run stopped at any moment (Ctrl-C
saves and exits 0; even SIGKILL) continues with --resume, which may ``--set`` the options that
do not change what it trains: ``num_workers`` and ``eval_interval`` (a long run scored less
often: ``--resume --set eval_interval=50``).

``--ray`` places the envs' physics on Ray actors (``local``: a Ray instance on this machine;
``auto`` or ``HOST:PORT``: an existing cluster), one shard per node unless ``--ray-shards``
says otherwise, each with ``--ray-cpus-per-shard`` threads.  The policy and the PPO update stay
in this process.  It changes where the steps run, not what they compute: the same seed gives
the same model file, and a run may resume with or without it.
"""

from __future__ import annotations

import argparse
import signal
import sys
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from hypermorl_ros.core.command_line import fail, number, output_folder, strip_ros_args
from hypermorl_ros.envs import check_env_id
from hypermorl_ros.training.progress import ProgressReporter
from hypermorl_ros.training.config import (NOT_TRAINING, ConfigError, TrainConfig,
                                           default_config_path, load_config, parse_overrides)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", "--problem", dest="env",
                        help="env id (default: the config's env_id)")
    parser.add_argument("--out", required=True, help="run folder")
    parser.add_argument("--config", help="a whole training config YAML instead of the "
                        "problem's (keys it leaves out take the built-in defaults; to change "
                        "a few keys of the problem's config, use --set)")
    parser.add_argument("--set", action="append", default=[], metavar="K=V", dest="overrides",
                        help="change one config key (V is YAML), e.g. --set ppo_epochs=5 "
                        "--set scalarization=tchebycheff; repeatable")
    parser.add_argument("--total-steps", type=int, help="env-step budget (overrides config)")
    parser.add_argument("--seed", type=int, help="seed (overrides config)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--quiet", action="store_true", help="log lines instead of a bar")
    parser.add_argument("--ray", metavar="ADDRESS",
                        help="simulate on Ray actors: local, auto or HOST:PORT")
    parser.add_argument("--ray-shards", type=number("[1, inf)", int), default=None,
                        help="simulation actors (default: one per node)")
    parser.add_argument("--ray-cpus-per-shard", type=number("[1, inf)", int), default=1,
                        help="cores (physics threads) of each simulation actor")
    return parser


def resolve_config(args: argparse.Namespace) -> TrainConfig:
    """Load the config (explicit, or the problem's default) and apply the command line."""
    if args.resume:
        saved = Path(args.out) / "config.yaml"
        if not saved.is_file():
            raise ConfigError(f"{args.out}: nothing to resume (no config.yaml)")
        if args.config or args.total_steps is not None or args.seed is not None:
            raise ConfigError("--resume continues a run with its own config; drop --config, "
                              "--total-steps and --seed")
        overrides = parse_overrides(args.overrides, "--set")
        training = sorted(set(overrides) - NOT_TRAINING)
        if training:
            raise ConfigError(f"--resume keeps what the run trains: --set may change only "
                              f"{', '.join(sorted(NOT_TRAINING))}, not {', '.join(training)}")
        return load_config(saved).replace(**overrides)
    if args.env:
        check_env_id(args.env)  # before "no budget": an unknown id has no config to give one
    if args.config:
        config = load_config(args.config)
    else:
        if not args.env:
            raise ConfigError("give --env or --config")
        path = default_config_path(args.env)
        config = load_config(path) if path else TrainConfig()
    changes = {"env_id": args.env, "total_steps": args.total_steps, "seed": args.seed}
    # --env, --total-steps and --seed win over a --set of the same key.
    config = config.replace(**{**parse_overrides(args.overrides, "--set"),
                               **{k: v for k, v in changes.items() if v is not None}})
    if config.total_steps <= 0:
        raise ConfigError(f"no budget for {config.env_id or 'this env'}: pass --total-steps")
    out = Path(args.out)
    if out.is_dir() and any(out.iterdir()):  # a file there: output_folder says so
        raise ConfigError(f"{out} exists and is not empty; use --resume to continue that run "
                          "or choose another --out")
    return config


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    try:
        config = resolve_config(args)
        # Imported once the config is good: the trainer loads torch, which --help and a bad
        # argument do without (test/test_cli.py).
        from hypermorl_ros.core.model_file import MODEL_FILENAME
        from hypermorl_ros.training.trainer import Trainer
        factory = None
        if args.ray:
            from hypermorl_ros.training.cluster import sharded_simulators
            factory = sharded_simulators(None if args.ray == "local" else args.ray,
                                         args.ray_shards, args.ray_cpus_per_shard,
                                         lambda line: print(line, file=sys.stderr))
        progress = ProgressReporter(quiet=args.quiet)
        trainer = Trainer(config, args.out, resume=args.resume, on_iteration=progress,
                          simulator_factory=factory)
    except (ConfigError, ValueError, RuntimeError) as exc:  # RuntimeError: ClusterError
        fail(str(exc).splitlines()[0])
    output_folder(args.out)
    progress.start(trainer)
    # Ctrl-C: stop where we are; the last completed iteration is already checkpointed.  A
    # plain `kill` (SIGTERM) stops it the same way, and a local Ray instance the run started
    # is shut down with it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    ray_errors: tuple[type[Exception], ...] = ()
    if args.ray:
        from ray.exceptions import RayError
        ray_errors = (RayError,)
    resume = f"hypermorl-train --out {args.out} --resume"
    if args.ray:
        resume += f" --ray {args.ray}"
    try:
        model = trainer.run()
    except KeyboardInterrupt:
        progress.close()
        print(f"interrupted: continue with  {resume}", file=sys.stderr)
        return 0
    except BrokenProcessPool:  # an evaluation worker killed (out of memory, a stray kill)
        progress.close()
        fail(f"an evaluation worker process died; continue with  {resume}")
    except ray_errors as exc:  # a node or a simulation shard lost
        progress.close()
        fail(f"the Ray simulation failed ({type(exc).__name__}: "
             f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''}); "
             f"continue with  {resume}")
    progress.close()
    print(f"done: {trainer.env_steps} env steps, model -> {Path(args.out) / MODEL_FILENAME}"
          + (f", last HV {trainer.last_hv:.6g}" if trainer.last_hv is not None else ""))
    del model
    return 0


if __name__ == "__main__":
    sys.exit(main())
