"""
``hypermorl-train``: learn a Hyper-MORL hypernet for one problem.

    hypermorl-train (--problem MO-Hopper-v2 | --robot FILE) --out runs/hopper [--config FILE]
                    [--set K=V ...]
                    [--total-steps N] [--seed S] [--resume] [--quiet]
                    [--ray local|auto|HOST:PORT [--ray-shards N] [--ray-cpus-per-shard C]]

Without --config the problem's ``config/train/<problem>.yaml`` (the paper's settings) is used;
``--set K=V`` changes single keys of it (``--set scalarization=tchebycheff``).  ``--robot FILE``
trains on a robot file of your own (docs/robots.md): its settings are the paper's, with K from
its number of objectives and a budget from its actuators (``training.robot_defaults``), then
the robot file's ``training`` section, then ``--set``.
DIR receives config.yaml, checkpoint.pt (every iteration, written atomically), log.csv,
tensorboard/, evaluations/ and, at the end, model.safetensors.  A run stopped at any moment (Ctrl-C
saves and exits 0; even SIGKILL) continues with --resume, which may ``--set`` the options that
do not change what it trains: ``sim_threads`` and ``eval_interval`` (a long run scored less
often: ``--resume --set eval_interval=50``).

``--from-warmup RUN`` starts a run from the end of RUN's warm-up (its ``warmup.pt``) with RUN's
config and ``--set`` changes of Pareto-set-learning options only (``--set reset_logstd=false``):
the arms of a study share one warm-up, and each trains what a run of its config from scratch
trains.  ``--stop-after N`` stops after PSL iteration N (and its evaluation, when one is due);
``--resume`` continues it.  A run interrupted before N keeps N: resumed without
``--stop-after``, it still stops there (give another N to move it).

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

from hypermorl_ros.core.command_line import (deprecated_option, fail, number, output_folder,
                                             strip_ros_args)
from hypermorl_ros.envs import check_env_id
from hypermorl_ros.training.progress import ProgressReporter
from hypermorl_ros.training.config import (NOT_TRAINING, RENAMED, ConfigError, TrainConfig,
                                           default_config_path, from_dict, load_config,
                                           parse_overrides, robot_defaults)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env",
                        help="a built-in problem, or any env id make_env takes (default: the "
                        "config's env_id)")
    deprecated_option(parser, "--env", "--problem", dest="env")
    parser.add_argument("--robot", metavar="FILE", help="a robot file to train on (instead "
                        "of --problem)")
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
    parser.add_argument("--from-warmup", metavar="RUN",
                        help="start from the end of RUN's warm-up, with RUN's config and "
                        "--set changes of Pareto-set-learning options only")
    parser.add_argument("--stop-after", type=number("[0, inf)", int), metavar="N",
                        help="stop after PSL iteration N (checkpointed; a --resume before it "
                        "still stops there, one after it continues)")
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
            allowed = sorted(NOT_TRAINING - set(RENAMED))
            raise ConfigError(f"--resume keeps what the run trains: --set may change only "
                              f"{', '.join(allowed)}, not {', '.join(training)}")
        return load_config(saved).replace(**overrides)
    if args.robot and (args.env or args.config or args.from_warmup):
        raise ConfigError("--robot takes the place of --problem, --config and --from-warmup")
    if args.env:
        check_env_id(args.env)  # before "no budget": an unknown id has no config to give one
    if args.robot:  # (absolute: a --resume from another folder finds it)
        config = robot_config(str(Path(args.robot).resolve()))
    elif args.from_warmup:
        if args.config:
            raise ConfigError("--from-warmup takes the config of its run; change options "
                              "with --set")
        saved = Path(args.from_warmup) / "config.yaml"
        if not saved.is_file():
            raise ConfigError(f"{args.from_warmup}: not a run folder (no config.yaml)")
        config = load_config(saved)
    elif args.config:
        config = load_config(args.config)
    else:
        if not args.env:
            raise ConfigError("give --problem, --robot or --config")
        path = default_config_path(args.env)
        config = load_config(path) if path else TrainConfig()
    changes = {"env_id": args.env, "total_steps": args.total_steps, "seed": args.seed}
    if args.robot:
        changes["env_id"] = config.env_id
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


def robot_config(path: str) -> TrainConfig:
    """Return a robot file's config: robot defaults, then the file's ``training`` section."""
    from hypermorl_ros.envs import load_problem  # (MuJoCo: after the arguments are parsed)

    problem = load_problem(path)
    model = problem.build_model()
    values = {**robot_defaults(problem.obj_dim, model.nu),
              **problem.robot.values.get("training", {}),
              "env_id": problem.env_id, "robot": str(Path(path).resolve())}
    return from_dict(values, f"{path}: training")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    try:
        config = resolve_config(args)
        # Imported once the config is good: the trainer loads torch, which --help and a bad
        # argument do without (test/test_cli.py).
        from hypermorl_ros.core.model_file import MODEL_FILENAME
        from hypermorl_ros.training.trainer import Trainer, TrainingStopped, start_from_warmup
        factory = None
        if args.ray:
            from hypermorl_ros.training.cluster import sharded_simulators
            factory = sharded_simulators(None if args.ray == "local" else args.ray,
                                         args.ray_shards, args.ray_cpus_per_shard,
                                         lambda line: print(line, file=sys.stderr))
        progress = ProgressReporter(quiet=args.quiet)
        if args.from_warmup:
            start_from_warmup(args.from_warmup, config, args.out)
        trainer = Trainer(config, args.out, resume=args.resume or bool(args.from_warmup),
                          on_iteration=progress, simulator_factory=factory,
                          stop_after_psl=args.stop_after)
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
    except TrainingStopped as stopped:  # --stop-after
        progress.close()
        print(f"{stopped}: continue with  {resume}", file=sys.stderr)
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
