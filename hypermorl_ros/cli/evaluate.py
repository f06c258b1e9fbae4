"""``hypermorl-evaluate``: the HV of a learned Pareto set on the evaluation preference grid.

    hypermorl-evaluate --model PATH --out results.json [--num-prefs N] [--env ID]

PATH is a model file (or a run folder holding ``model.pt``) or a reference checkpoint folder
(``policy.pt`` + ``normalization.pkl``), which is imported on the fly.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hypermorl_ros.cli.common import fail, strip_ros_args
from hypermorl_ros.evaluation import evaluate_model, evaluation_preferences
from hypermorl_ros.importer import is_reference_checkpoint, load_model
from hypermorl_ros.model_file import ModelFileError, file_sha256


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-evaluate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="model file, run folder or reference "
                        "checkpoint folder")
    parser.add_argument("--out", required=True, help="results JSON to write")
    parser.add_argument("--num-prefs", type=int, default=None,
                        help="grid size (default 200 for 2 objectives, 406 for 3)")
    parser.add_argument("--env", default=None, help="env id (default: the model's own)")
    parser.add_argument("--seed", type=int, default=0, help="env seed of every episode")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    try:
        model = load_model(args.model, args.env)
    except ModelFileError as exc:
        fail(str(exc))
    env_id = args.env or model.env_id
    try:
        prefs = evaluation_preferences(model.obj_dim, args.num_prefs)
    except ValueError as exc:
        fail(str(exc))

    report = evaluate_model(model, env_id, prefs.shape[0], seed=args.seed,
                            workers=args.workers, progress=not args.quiet)
    model_path = Path(args.model)
    identity = ("reference checkpoint" if is_reference_checkpoint(model_path)
                else file_sha256(model_path if model_path.is_file() else model_path / "model.pt"))
    report = {"model": str(model_path), "model_sha256": identity,
              "model_source": model.source, **report}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    print(f"{env_id}: HV {report['hv']:.6g} over {report['num_prefs']} preferences "
          f"({report['num_nondominated']} non-dominated, sparsity {report['sparsity']:.4g}) in "
          f"{report['wall_time_s']:.1f} s -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
