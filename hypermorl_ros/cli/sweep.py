"""
``hypermorl-sweep``: train problems x seeds on Ray, each trial an ordinary run folder.

    hypermorl-sweep --problem MO-Swimmer-v2 [--problem ID ...] (--seeds N | --seed S ...)
                    --out DIR [--total-steps N] [--set K=V ...]
                    [--ray auto|HOST:PORT] [--cpus-per-trial C]

Trial (problem, seed) trains into ``DIR/<problem>/seed=<seed>/`` with the problem's paper
config and the overrides, then evaluates itself into ``results.json`` there: the files of
``hypermorl-train`` plus ``hypermorl-evaluate``'s, so every other tool reads a trial.  Without
``--ray`` a local Ray instance on this machine runs the trials (bound to loopback); with
one, the sweep joins that cluster.  The same command again resumes unfinished trials and skips
finished ones.  A failing trial is reported and the others go on (exit status 1 at the end);
Ctrl-C stops every trial after its next checkpoint.  At the end it prints the
``hypermorl-report table`` of every finished trial (HV mean ± std per problem).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

from hypermorl_ros.core.command_line import (deprecated_option, fail, number, output_folder,
                                             strip_ros_args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-sweep", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="envs", action="append",
                        help="a problem to train (repeatable; required)")
    deprecated_option(parser, "--env", "--problem", dest="envs", append=True)
    seeds = parser.add_mutually_exclusive_group(required=True)
    seeds.add_argument("--seeds", type=number("[1, inf)", int), help="seeds 0 .. N-1")
    seeds.add_argument("--seed", type=number("[0, inf)", int), action="append",
                       help="one seed (repeatable)")
    parser.add_argument("--out", required=True, help="sweep folder")
    parser.add_argument("--total-steps", type=number("[1, inf)", int),
                        help="env-step budget of every trial")
    parser.add_argument("--set", action="append", default=[], metavar="K=V", dest="overrides",
                        help="change one config key of every trial, as hypermorl-train's "
                        "--set (V is YAML); repeatable")
    parser.add_argument("--ray", dest="address", metavar="ADDRESS",
                        help="join this Ray cluster (auto or HOST:PORT)")
    deprecated_option(parser, "--address", "--ray", dest="address")
    parser.add_argument("--cpus-per-trial", type=number("[1, inf)", int), default=1,
                        help="cores each trial holds (and its simulation threads)")
    parser.add_argument("--progress-every", type=number("(0, inf)"), default=30.0, metavar="S",
                        help="seconds between a trial's progress lines")
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        return sweep(argv)
    except KeyboardInterrupt:  # before the trials started (while connecting): nothing to stop
        print("interrupted", file=sys.stderr)
        return 130


def sweep(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    if not args.envs:
        fail("give the problems to train: --problem ID (repeatable)")
    from hypermorl_ros.training.cluster import ClusterError, connect, run_trials
    from hypermorl_ros.training.config import ConfigError, parse_overrides
    from hypermorl_ros.training.sweep import plan_trials, trial_state

    seeds = list(range(args.seeds)) if args.seeds is not None else args.seed
    output_folder(args.out)
    try:
        trials = plan_trials(args.envs, seeds, args.out, args.total_steps,
                             parse_overrides(args.overrides, "--set"), args.cpus_per_trial)
        states = {trial.name: trial_state(trial) for trial in trials}
    except ConfigError as exc:
        fail(str(exc).splitlines()[0])
    todo = [trial for trial in trials if states[trial.name] != "done"]
    for trial in trials:
        state = states[trial.name]
        print(f"[{trial.name}] {'finished: skipped' if state == 'done' else state} "
              f"-> {trial.folder}", flush=True)
    failed = stopped = 0
    started = time.monotonic()
    if todo:
        try:
            ray = connect(args.address)
        except ClusterError as exc:
            fail(str(exc))
        resources = ray.cluster_resources()
        print(f"ray: {len(ray.nodes())} node(s), {resources.get('CPU', 0):g} CPUs; "
              f"{len(todo)} trial(s) of {args.cpus_per_trial} CPU(s)", flush=True)
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        outcomes = run_trials(ray, todo, args.cpus_per_trial,
                              lambda line: print(line, flush=True), stop, args.progress_every)
        failed = sum(outcome.status == "failed" for outcome in outcomes)
        stopped = sum(outcome.status == "stopped" for outcome in outcomes)
        ray.shutdown()
    print(f"sweep: {len(trials) - failed - stopped} of {len(trials)} trials finished, "
          f"{failed} failed, {stopped} stopped, {time.monotonic() - started:.0f} s", flush=True)
    print_table(trials)
    if stopped:
        return 130
    return 1 if failed else 0


def print_table(trials) -> None:
    """Print ``hypermorl-report table`` over the finished trials."""
    from hypermorl_ros.analysis.report import distinct_runs, load_results, results_table
    from hypermorl_ros.training.sweep import RESULTS

    found = [load_results(trial.folder / RESULTS) for trial in trials
             if (trial.folder / RESULTS).is_file()]
    if found:
        runs, _ = distinct_runs(found)
        print("\n" + results_table(runs))


if __name__ == "__main__":
    sys.exit(main())
