"""
``hypermorl-import``: convert a reference checkpoint or an older model file into a model file.

    hypermorl-import SOURCE --out model.safetensors [--problem MO-Swimmer-v2]

SOURCE is a reference Hyper-MORL checkpoint folder (the authors' ``policy.pt`` and
``normalization.pkl``), or a model file of this project's format version 2 (``model.pt``,
written by ``torch.save``; reading it needs torch), or a run folder holding one.  The output is
the current format (version 3, safetensors), which serving reads without torch; the model is
the same, bit for bit.  A model written before robot files gets the robot file of its
built-in problem; one written before robot layouts gets its robot's layout, from which the
controller serves without MuJoCo.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from hypermorl_ros.core.command_line import deprecated_option, fail, output_folder, strip_ros_args


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hypermorl-import", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", metavar="SOURCE", help="a reference checkpoint folder "
                        "(policy.pt and normalization.pkl), a model.pt of version 2, or an "
                        "older model file")
    parser.add_argument("--out", required=True, help="model file to write")
    parser.add_argument("--problem", dest="env", default=None,
                        help="the problem, if a checkpoint's args.txt is missing")
    deprecated_option(parser, "--env", "--problem", dest="env")
    args = parser.parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    output_folder(Path(args.out).parent)
    from hypermorl_ros.core.model_file import ModelFileError
    from hypermorl_ros.evaluation.importer import load_model_or_checkpoint

    try:
        model = load_model_or_checkpoint(args.checkpoint, args.env)
    except ModelFileError as exc:
        fail(str(exc))
    from hypermorl_ros.envs import model_problem

    try:  # the robot, rebuilt and checked: its record as written today, with its layout
        problem = model_problem(model, args.checkpoint)
    except ValueError as exc:
        fail(str(exc))
    if problem is not None:
        model = dataclasses.replace(model, robot=problem.robot.record())
    path = model.save(args.out)
    print(f"imported {model.env_id} ({model.layout.n} policy parameters, d={model.hypernet.d}) "
          f"-> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
