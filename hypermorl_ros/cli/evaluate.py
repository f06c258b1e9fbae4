"""
``hypermorl-evaluate``: judge a learned Pareto set on the evaluation preference grid.

    hypermorl-evaluate --model PATH --out results.json [--prefs N] [--problem ID] [--robot FILE]
                       [--protocol pgmorl|morl-baselines] [--ref-point R ...] [--gamma G]
                       [--plots DIR]

PATH is a model file (or a run folder holding one) or a reference checkpoint folder
(``policy.pt`` + ``normalization.pkl``), which is imported on the fly.  The JSON holds HV,
sparsity, expected utility, the non-dominated count, the parameter counts (hypernet vs. one
policy per front point), every preference with its objectives, the seed and the protocol.
``--plots DIR`` also draws the front (PNG + SVG) and the t-SNE of the generated θ (PNG); use
``--prefs 2000`` (or 20100 for three objectives) for the paper's dense pictures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hypermorl_ros.core.command_line import (deprecated_option, ends_in_one_line, fail, number,
                                             output_folder, strip_ros_args)
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.envs.problems import DISCOUNT
from hypermorl_ros.evaluation.protocols import PROTOCOLS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-evaluate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="a model file, a run folder, a reference "
                        "checkpoint folder, or a shipped model by its problem or robot name")
    parser.add_argument("--out", required=True, help="results JSON to write")
    parser.add_argument("--prefs", type=int, default=None, dest="num_prefs",
                        help="preferences of the grid (default 200 for 2 objectives, 406 for 3)")
    deprecated_option(parser, "--num-prefs", "--prefs", dest="num_prefs", type=int)
    parser.add_argument("--problem", dest="env", default=None,
                        help="refuse a model of another problem (an id)")
    deprecated_option(parser, "--env", "--problem", dest="env")
    parser.add_argument("--robot", metavar="FILE", help="check that the model was trained on "
                        "this robot file (refused if the file was edited since)")
    parser.add_argument("--seed", type=number("[0, inf)", int), default=0,
                        help="env seed of every episode")
    parser.add_argument("--workers", type=number("[1, inf)", int), default=None,
                        help="processes (default: cores)")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="pgmorl",
                        help="pgmorl (the paper's, default) or morl-baselines")
    parser.add_argument("--ref-point", type=number(), nargs="+", default=None,
                        help="HV reference point (default: the protocol's)")
    parser.add_argument("--gamma", type=float, default=None,
                        help=f"discount of the morl-baselines protocol (default {DISCOUNT})")
    parser.add_argument("--plots", metavar="DIR", help="also write front.png/.svg, tsne.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


@ends_in_one_line
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    out = output_folder(Path(args.out).parent) / Path(args.out).name
    if out.is_dir():
        fail(f"--out {out} is a folder: give the results file, e.g. {out / 'results.json'}")
    if args.plots:
        output_folder(args.plots)
    # Imported once the arguments are good: the evaluator and the plots, which --help and a
    # bad argument do without.
    from hypermorl_ros.evaluation.evaluate import evaluate_model
    from hypermorl_ros.evaluation.importer import load_model_or_fail
    from hypermorl_ros.evaluation.results import results_of_run

    from hypermorl_ros.envs import check_robot_file, name_of, problem_ref
    from hypermorl_ros.shipped import resolve_model

    path, _ = resolve_model(None, args.model)
    model = load_model_or_fail(path, args.env)
    if args.robot:
        try:
            check_robot_file(model, args.robot, args.model)
        except ValueError as exc:
            fail(str(exc))
    env_id = args.env or problem_ref(model)
    try:
        prefs = evaluation_preferences(model.obj_dim, args.num_prefs)
    except ValueError as exc:
        fail(str(exc))

    if args.gamma is not None and not 0.0 < args.gamma <= 1.0:
        fail("--gamma must be in (0, 1]")
    try:
        report = evaluate_model(model, env_id, prefs.shape[0], seed=args.seed,
                                workers=args.workers, progress=not args.quiet,
                                protocol=args.protocol, ref_point=args.ref_point,
                                gamma=args.gamma)
    except ValueError as exc:
        fail(str(exc))
    report = results_of_run(path, model, report)
    out.write_text(json.dumps(report, indent=1))
    print(f"{name_of(env_id)}: HV {report['hv']:.6g} ({report['protocol']} protocol) over "
          f"{report['num_prefs']} preferences ({report['num_nondominated']} non-dominated, "
          f"sparsity {report['sparsity']:.4g}, EU {report['eu']:.4g}) in "
          f"{report['wall_time_s']:.1f} s -> {out}")
    if args.plots:
        from hypermorl_ros.analysis.plots import front_figure, save, tsne_figure

        folder = Path(args.plots)
        written = save(front_figure(report), folder / "front.png", svg=True)
        written += save(tsne_figure(model.generate(prefs), prefs, name_of(env_id),
                                    seed=args.seed), folder / "tsne.png")
        print("plots: " + ", ".join(str(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
