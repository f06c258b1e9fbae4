"""``hypermorl-ablation``: the command line of :mod:`hypermorl_ros.analysis.ablation`."""

from __future__ import annotations

import argparse
import sys
from concurrent.futures.process import BrokenProcessPool

from hypermorl_ros.analysis import ablation
from hypermorl_ros.analysis.ablation import STUDIES, run_folder, summarize, train_one
from hypermorl_ros.core.command_line import (deprecated_option, fail, number, output_folder,
                                             strip_ros_args)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hypermorl-ablation", description=ablation.__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", choices=sorted(STUDIES), required=True)
    parser.add_argument("--problem", dest="env", help="problem, e.g. MO-Swimmer-v2 (required)")
    deprecated_option(parser, "--env", "--problem", dest="env")
    parser.add_argument("--total-steps", type=number("[1, inf)", int), required=True,
                        help="budget of every run")
    parser.add_argument("--out", required=True)
    parser.add_argument("--values", type=number(), nargs="+", help="default: the paper's")
    parser.add_argument("--seeds", type=number("[1, inf)", int), nargs="+",
                        help="seeds 0 .. N-1 (default: the reference's first seed, 470241)")
    parser.add_argument("--seed", type=number("[0, inf)", int), action="append",
                        help="one seed (repeatable)")
    parser.add_argument("--prefs", type=int, default=None, dest="eval_num_prefs",
                        help="preferences of the trainer's evaluations (default 200 / 406)")
    deprecated_option(parser, "--eval-num-prefs", "--prefs", dest="eval_num_prefs", type=int)
    parser.add_argument("--quiet", action="store_true", help="log lines instead of bars")
    args = parser.parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    if not args.env:
        fail("give the problem: --problem ID")
    args.seeds = _seeds(args.seeds, args.seed)

    from hypermorl_ros.training.config import ConfigError, default_config_path, load_config

    field, paper_values, _ = STUDIES[args.study]
    values = args.values or paper_values
    path = default_config_path(args.env)
    if path is None:
        fail(f"no paper config for {args.env!r}")
    out = output_folder(args.out)
    hv: dict[float, list[float]] = {}
    try:
        for value in values:
            setting = int(value) if field == "hypernet_dim" else float(value)
            if field == "hypernet_dim" and (setting != value or setting < 1):
                raise ConfigError(f"d must be a positive integer, not {value:g}")
            for seed in args.seeds:
                config = load_config(path).replace(total_steps=args.total_steps, seed=seed,
                                                   eval_num_prefs=args.eval_num_prefs or 0,
                                                   **{field: setting})
                folder = run_folder(out, args.study, value, seed)
                print(f"== {args.study}={value:g} seed={seed} -> {folder}", flush=True)
                hv.setdefault(value, []).append(train_one(config, folder, args.quiet))
    except (ConfigError, ValueError) as exc:
        fail(str(exc).splitlines()[0])
    except KeyboardInterrupt:
        print(f"interrupted: run the same command again to continue ({out})", file=sys.stderr)
        return 130
    except BrokenProcessPool:  # an evaluation worker killed (out of memory, a stray kill)
        fail(f"an evaluation worker process died; run the same command again to continue "
             f"({out})")
    table, xs, means, stds = summarize(args.study, hv)
    print(f"\n{args.env}, {args.total_steps:,} env steps per run\n\n{table}")
    (out / "ablation.md").write_text(f"{args.env}, {args.total_steps:,} env steps per run\n\n"
                                     f"{table}\n")
    from hypermorl_ros.analysis.plots import ablation_figure, save

    save(ablation_figure(args.study, xs, means, stds, args.env), out / "ablation.png")
    return 0


def _seeds(count: list[int] | None, listed: list[int] | None) -> list[int]:
    """Return the seeds: ``--seed S`` as given, ``--seeds N`` as 0..N-1 (the sweep's meaning)."""
    if count and listed:
        fail("give --seeds N or --seed S ..., not both")
    if listed:
        return listed
    if not count:
        return [470241]
    if len(count) > 1 or count[0] >= 100:  # the list --seeds took before it meant a count
        print(f"warning: --seeds {' '.join(map(str, count))} lists seeds, as it did before; "
              "--seeds now takes a count: use --seed S for each", file=sys.stderr)
        return count
    return list(range(count[0]))


if __name__ == "__main__":
    sys.exit(main())
