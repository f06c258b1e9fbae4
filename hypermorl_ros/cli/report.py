"""
``hypermorl-report``: tables and pictures from evaluations and training runs.

    hypermorl-report table RESULTS... [--out table.md] [--no-paper]
    hypermorl-report gaps RESULTS...
    hypermorl-report summary RUN
    hypermorl-report front RESULTS --out front.png [--svg]
    hypermorl-report tsne --model PATH --out tsne.png [--prefs 2000] [--runs 10]
    hypermorl-report curves [LABEL=]RUN... --out curves.png

RESULTS are ``hypermorl-evaluate`` (or ``bench/compare_pgmorl.py``) JSON files, or run folders
holding a ``results.json``.  ``table`` groups them by problem, method and protocol and prints
HV mean ± std over the runs with the paper's published rows (PGMORL protocol) beside them.
``gaps`` gives each two-objective run's widest front gap (where a linear scalarization leaves
a concave stretch unreached) and the runs' mean ± std.  ``summary`` reads a training run's
``log.csv``: steps, last and peak HV, the trainer's clock, that clock with the slowdowns of a
shared machine taken out, and each stage's median PPO update size (clip fraction, approx. KL).
``curves`` draws HV over env steps from each run's ``log.csv``; runs given the same LABEL are
drawn as their mean ± std.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hypermorl_ros.core.command_line import (deprecated_option, fail, number, output_folder,
                                             strip_ros_args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    table = commands.add_parser("table", help="HV mean ± std per problem and method")
    table.add_argument("results", nargs="+")
    table.add_argument("--out", help="also write the Markdown table here")
    table.add_argument("--no-paper", action="store_true", help="leave out the paper's rows")
    gaps = commands.add_parser("gaps", help="each two-objective front's widest gap")
    gaps.add_argument("results", nargs="+")
    summary = commands.add_parser("summary", help="a training run's steps, HV and clock")
    summary.add_argument("run")
    front = commands.add_parser("front", help="the Pareto front of one results JSON")
    front.add_argument("results")
    front.add_argument("--out", required=True)
    front.add_argument("--svg", action="store_true", help="an SVG beside the PNG")
    tsne = commands.add_parser("tsne", help="t-SNE of θ(ω) over the preference grid")
    tsne.add_argument("--model", required=True, help="a model file, a run folder, or a shipped "
                      "model by its problem or robot name")
    tsne.add_argument("--out", required=True)
    tsne.add_argument("--prefs", type=int, default=None, dest="num_prefs",
                      help="grid size (default 200 / 406; the paper draws 2000 / 20100)")
    deprecated_option(tsne, "--num-prefs", "--prefs", dest="num_prefs", type=int)
    tsne.add_argument("--runs", type=number("[1, inf)", int), default=10,
                      help="t-SNE runs; the lowest KL is kept")
    tsne.add_argument("--seed", type=number("[0, inf)", int), default=0)
    curves = commands.add_parser("curves", help="HV over env steps from training logs")
    curves.add_argument("runs", nargs="+", help="run folders, optionally LABEL=RUN")
    curves.add_argument("--out", required=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    if getattr(args, "out", None):
        output_folder(Path(args.out).parent)
    from hypermorl_ros.analysis.report import (distinct_runs, gap_table, load_results,
                                               results_table, run_summary)

    try:
        if args.command in ("table", "gaps"):
            runs, dropped = distinct_runs([load_results(path) for path in args.results])
            for line in dropped:
                print(line, file=sys.stderr)
            table = (results_table(runs, paper_rows=not args.no_paper)
                     if args.command == "table" else gap_table(runs))
            print(table)
            if getattr(args, "out", None):
                Path(args.out).write_text(table + "\n")
        elif args.command == "summary":
            print(run_summary(args.run))
        else:
            _picture(args)
    except (OSError, ValueError) as exc:
        fail(str(exc))
    return 0


def _picture(args: argparse.Namespace) -> None:
    """Draw the ``front``, ``tsne`` or ``curves`` picture (matplotlib loads only for these)."""
    from hypermorl_ros.analysis import plots
    from hypermorl_ros.analysis.report import load_results

    if args.command == "front":
        written = plots.save(plots.front_figure(load_results(args.results)), args.out,
                             svg=args.svg)
    elif args.command == "tsne":
        from hypermorl_ros.core.preferences import evaluation_preferences
        from hypermorl_ros.evaluation.importer import load_model_or_fail
        from hypermorl_ros.shipped import resolve_model

        model = load_model_or_fail(resolve_model(None, args.model)[0])
        prefs = evaluation_preferences(model.obj_dim, args.num_prefs)
        written = plots.save(plots.tsne_figure(model.generate(prefs), prefs, model.env_id,
                                               seed=args.seed, runs=args.runs), args.out)
    else:
        groups: dict[str, list[str]] = {}
        for item in args.runs:
            label, _, run = item.rpartition("=")
            groups.setdefault(label or Path(run).name, []).append(run)
        written = plots.save(plots.learning_curve_figure(groups), args.out)
    print("wrote " + ", ".join(map(str, written)))


if __name__ == "__main__":
    sys.exit(main())
