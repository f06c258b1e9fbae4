"""``hypermorl-evaluate``: the HV of a learned Pareto set on the evaluation preference grid.

    hypermorl-evaluate --model PATH --out results.json [--num-prefs N] [--env ID]

PATH is a model file (or a run folder holding ``model.pt``) or a reference checkpoint folder
(``policy.pt`` + ``normalization.pkl``), which is imported on the fly.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from hypermorl_ros.cli.common import fail, strip_ros_args
from hypermorl_ros.envs import problem_for
from hypermorl_ros.evaluation import (evaluate_thetas, evaluation_preferences, hypervolume,
                                      pareto_front, sparsity)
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
    if args.env is not None and problem_for(args.env) is None and problem_for(model.env_id):
        fail(f"the model is for {model.env_id}, not {args.env}")
    try:
        prefs = evaluation_preferences(model.obj_dim, args.num_prefs)
    except ValueError as exc:
        fail(str(exc))

    start = time.perf_counter()
    thetas = model.generate(prefs).numpy()
    result = evaluate_thetas(env_id, model.layout, thetas, model.obs_mean, model.obs_var,
                             seed=args.seed, workers=args.workers, progress=not args.quiet)
    elapsed = time.perf_counter() - start
    hv = hypervolume(result.objectives)
    front = pareto_front(result.objectives)
    model_path = Path(args.model)
    identity = ("reference checkpoint" if is_reference_checkpoint(model_path)
                else file_sha256(model_path if model_path.is_file() else model_path / "model.pt"))
    report = {
        "env_id": env_id,
        "model": str(model_path),
        "model_sha256": identity,
        "model_source": model.source,
        "protocol": "pgmorl: one deterministic episode per preference, undiscounted raw "
                    "objective sums, HV of the non-dominated non-negative points, ref point 0",
        "hv": hv,
        "ref_point": [0.0] * model.obj_dim,
        "sparsity": sparsity(result.objectives),
        "num_prefs": len(prefs),
        "num_nondominated": int(len(front)),
        "seed": args.seed,
        "objective_names": model.objective_names,
        "preferences": prefs.tolist(),
        "objectives": result.objectives.tolist(),
        "episode_lengths": result.lengths.tolist(),
        "wall_time_s": elapsed,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    print(f"{env_id}: HV {hv:.6g} over {len(prefs)} preferences "
          f"({len(front)} non-dominated, sparsity {report['sparsity']:.4g}) in {elapsed:.1f} s "
          f"-> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
