"""
Hyper-MORL against PG-MORL (MORL-Baselines) at one env-step budget, in one run.

    python bench/compare_pgmorl.py [--problem MO-Swimmer-v2] [--total-steps 1000000]
                                   [--seed 470241] [--out runs/compare]

Needs the pgmorl extra (``pip install -e '.[pgmorl]'``).  Both methods train on the same
problem id with the same budget; both are then judged by this project's evaluator with the
PGMORL protocol (deterministic actions, undiscounted returns, HV with reference point 0):
Hyper-MORL on the 200 / 406 preference grid, PG-MORL on every policy of its Pareto archive.
Prints the shared results table and the ratios Hyper-MORL / PG-MORL of HV, training wall time
(the whole training call of each, its periodic evaluations included, as the paper times
them) and the parameters needed to represent the set.  A method whose results are already in
``--out`` is not run again; an interrupted one starts over.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from hypermorl_ros.evaluation.evaluate import evaluate_model
from hypermorl_ros.analysis.pgmorl import run_pgmorl
from hypermorl_ros.analysis.report import results_table
from hypermorl_ros.training.config import default_config_path, load_config
from hypermorl_ros.training.trainer import Trainer
from record import recorded  # (bench/record.py: the docs' data file)


def hyper_morl(env_id: str, total_steps: int, seed: int, out: Path) -> dict:
    results = out / "results.json"
    if results.is_file():
        return json.loads(results.read_text())
    config = load_config(default_config_path(env_id)).replace(total_steps=total_steps,
                                                              seed=seed)
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    trainer = Trainer(config, out)
    model = trainer.run()
    training = {"env_steps": trainer.env_steps, "wall_time_s": time.perf_counter() - start}
    report = {"method": "Hyper-MORL", "model": str(out / "model.safetensors"),
              "training": training,
              **evaluate_model(model)}
    results.write_text(json.dumps(report, indent=1))
    return report


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env", default="MO-Swimmer-v2")
    parser.add_argument("--total-steps", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=470241)
    parser.add_argument("--out", default="runs/compare")
    args = parser.parse_args()
    out = Path(args.out) / f"{args.env}-{args.total_steps}"

    ours = hyper_morl(args.env, args.total_steps, args.seed, out / "hyper-morl")
    print(f"Hyper-MORL: HV {ours['hv']:.6g}", flush=True)
    theirs_file = out / "pgmorl" / "results.json"
    theirs = (json.loads(theirs_file.read_text()) if theirs_file.is_file() else
              run_pgmorl(args.env, args.total_steps, out / "pgmorl", seed=args.seed))
    print(f"PG-MORL: HV {theirs['hv']:.6g}\n", flush=True)

    table = results_table([ours, theirs], paper_rows=False)
    ratios = {
        "HV": ours["hv"] / theirs["hv"] if theirs["hv"] else float("inf"),
        "training wall time": ours["training"]["wall_time_s"]
        / theirs["training"]["wall_time_s"],
        "parameters for the set": ours["num_parameters"]["hypernet"]
        / theirs["num_parameters"]["archive"],
    }
    lines = [table, "", f"Hyper-MORL / PG-MORL at {args.total_steps:,} env steps on "
             f"{args.env} ({ours['num_nondominated']} vs {theirs['num_nondominated']} "
             "non-dominated points):"]
    lines += [f"  {name}: {value:.3f}" for name, value in ratios.items()]
    text = "\n".join(lines)
    print(text)
    (out / "comparison.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
