"""
``hypermorl-query``: the preference that gives the behaviour you ask for.

    hypermorl-query --model M --min speed=3000 --maximize "jump height"
    hypermorl-query --model MO-Hopper-v2 --max "jump height"=4000 --maximize speed --json

Constraints (``--min NAME=V``, ``--max NAME=V``, repeatable) and one objective to maximise
select a point of the model's front evaluated on a dense preference grid (2,000 preferences
for two objectives, 2,016 for three; computed once, a few minutes, then cached beside the
model).  It prints the preference and the objectives the model achieves there, or
"infeasible" with the closest point.  Apply the answer with ``hypermorl-preference``.
"""

from __future__ import annotations

import argparse
import json
import sys

from hypermorl_ros.core.command_line import (deprecated_option, ends_in_one_line, fail, number,
                                             strip_ros_args)
from hypermorl_ros.shipped import add_model_arguments, resolve_model


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-query", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_model_arguments(parser)
    parser.add_argument("--min", action="append", default=[], metavar="NAME=V",
                        help="objective NAME at least V (repeatable)")
    parser.add_argument("--max", action="append", default=[], metavar="NAME=V",
                        help="objective NAME at most V (repeatable)")
    parser.add_argument("--maximize", metavar="NAME", help="the objective to make largest")
    parser.add_argument("--json", action="store_true", help="print the answer as JSON")
    parser.add_argument("--prefs", type=int, default=None, dest="num_prefs",
                        help="grid size (default 2,000 / 2,016); each size is cached apart")
    deprecated_option(parser, "--num-prefs", "--prefs", dest="num_prefs", type=int)
    parser.add_argument("--workers", type=number("[1, inf)", int), default=None,
                        help="evaluation processes for the first query (default: cores)")
    return parser


@ends_in_one_line
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    # Imported once the arguments are good: the evaluator and the plots, which --help and a
    # bad argument do without.
    from hypermorl_ros.evaluation.targets import (Constraint, best_preference, dense_front,
                                                  parse_bound)
    from hypermorl_ros.core.model_file import ModelFileError

    model, _ = resolve_model(args.env, args.model)
    try:
        bounds = [Constraint(name, min=value) for name, value in map(parse_bound, args.min)]
        bounds += [Constraint(name, max=value) for name, value in map(parse_bound, args.max)]
        front = dense_front(model, args.num_prefs, args.workers, progress=not args.json)
        answer = best_preference(front, bounds, args.maximize)
    except (ModelFileError, ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    if args.json:
        print(json.dumps(answer.to_dict()))
        return 0
    preference = "(" + ", ".join(f"{w:.4f}" for w in answer.preference) + ")"
    predicted = ", ".join(f"{name} {value:.1f}" for name, value in answer.predicted.items())
    verdict = "feasible" if answer.feasible else "infeasible; the closest point"
    print(f"{verdict}: preference {preference} -> {predicted}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
