"""
``hypermorl-steering``: how often the robot falls when its preference changes under way.

    hypermorl-steering [--model PATH|NAME] --out steering.json [--prefs N]
                       [--change-steps S ...] [--ramp-time 0.5] [--stair 0.1 --stair-time 2]
                       [--seed 0] [--workers N] [--quiet]

Runs every ordered pair (a, b) of a grid of ``--prefs`` preferences (a = b included: those are
the evaluation's own episodes) as one deterministic episode per change step: preference a, then at
the change step a linear ramp to b over ``--ramp-time`` sim seconds, as the controller ramps
(``preference_ramp_time``; 0 switches at once).  The change steps default to the quarters of
the episode (0, 125, 250, 375 for 500 steps; 0 is a ramp from the reset state, as in the demo).
``--stair`` steps each change instead, as a user publishing preferences by hand: in the fewest
equal stairs that move no weight by more than the stair, one every ``--stair-time`` seconds,
each ramped over ``--ramp-time`` (at most the stair time); stairs due after the episode's end
never come.
It prints the fall rates (episodes the problem's termination ended before the time limit: the
torso too low or tilted, HalfCheetah flipped over) and writes them and every episode to the
JSON.  Swimmer never terminates, so it cannot fall.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from hypermorl_ros.core.command_line import (deprecated_option, ends_in_one_line, fail, number,
                                             output_folder, strip_ros_args)
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.envs import model_problem
from hypermorl_ros.shipped import add_model_arguments, resolve_model


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-steering", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_model_arguments(parser)
    parser.add_argument("--out", required=True, help="JSON to write")
    parser.add_argument("--prefs", type=number("[2, inf)", int), default=None,
                        help="preferences of the grid whose pairs are steered between (default: "
                             "11, step 0.1, for two objectives; 15, step 0.25, for three: 225 "
                             "pairs per change step, where step 0.1 would give 66 and 4,356)")
    deprecated_option(parser, "--points", "--prefs (the grid's preferences, not its points "
                      "per edge)", dest="points", type=number("[2, inf)", int))
    parser.add_argument("--change-steps", type=number("[0, inf)", int), nargs="+",
                        default=None, help="control steps at which the preference changes "
                        "(default: the quarters of the episode)")
    parser.add_argument("--ramp-time", type=number("[0, inf)"), default=0.5,
                        help="sim seconds of the ramp (default 0.5, the demo's; 0: a jump)")
    parser.add_argument("--stair", type=number("[0, 1]"), default=0.0,
                        help="step each change in stairs of at most this much of any weight "
                             "(default 0: one change)")
    parser.add_argument("--stair-time", type=number("(0, inf)"), default=2.0,
                        help="sim seconds from one stair to the next (default 2)")
    parser.add_argument("--seed", type=number("[0, inf)", int), default=0,
                        help="env seed of every episode (robots with reset noise use it)")
    parser.add_argument("--workers", type=number("[1, inf)", int), default=None,
                        help="processes (default: cores)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _line(label: str, rate: dict) -> str:
    percent = 100.0 * rate["fall_rate"] if rate["episodes"] else 0.0
    return f"  {label}: {rate['falls']} of {rate['episodes']} fell ({percent:.1f} %)"


@ends_in_one_line
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    out = output_folder(Path(args.out).parent) / Path(args.out).name
    if out.is_dir():
        fail(f"--out {out} is a folder: give the file to write, e.g. {out / 'steering.json'}")
    # Imported once the arguments are good: the evaluator and the plots, which --help and a
    # bad argument do without.
    from hypermorl_ros.evaluation.importer import load_model_or_fail
    from hypermorl_ros.evaluation.steering import default_points, steering_report

    path, origin = resolve_model(args.env, args.model)
    model = load_model_or_fail(path)
    problem = model_problem(model)
    if problem is None:
        fail(f"{model.env_id} has no robot file")
    points = args.points or default_points(model.layout.obj_dim)
    if args.prefs is not None:  # the grid's size, as its points per edge (steering_report's)
        try:
            evaluation_preferences(model.layout.obj_dim, args.prefs)  # a grid's size, or why not
        except ValueError as exc:
            fail(f"--prefs: {exc}")
        # two objectives: N points on the edge; three: N = e(e+1)/2 for e points per edge
        points = args.prefs if model.layout.obj_dim == 2 else \
            int(round((math.sqrt(8 * args.prefs + 1) - 1) / 2))
    steps = args.change_steps
    if steps is None:
        steps = [problem.max_episode_steps * i // 4 for i in range(4)]
    try:
        report = steering_report(model, points, steps, args.ramp_time, args.workers,
                                 progress=not args.quiet, seed=args.seed, stair=args.stair,
                                 stair_time=args.stair_time)
    except ValueError as exc:
        fail(str(exc))
    out.write_text(json.dumps(report, indent=1))
    summary = report["summary"]
    stairs = (f", stairs of {args.stair:g} every {args.stair_time:g} s" if args.stair > 0
              else "")
    print(f"{model.env_id} ({origin}), ramp {args.ramp_time:g} s{stairs}, "
          f"{points}-point grid, {report['wall_time_s']:.1f} s -> {out}")
    print(_line("preference changed", summary["changed"]))
    for step, rate in summary["changed_by_step"].items():
        print(_line(f"  changed at step {step}", rate))
    print(_line("preference held (the evaluation's episodes)", summary["held"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
