"""
``hypermorl-import``: convert a reference Hyper-MORL checkpoint into the project's model file.

    hypermorl-import CHECKPOINT_DIR --out model.pt [--env MO-Swimmer-v2]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hypermorl_ros.core.command_line import fail, output_folder, strip_ros_args


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hypermorl-import", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="folder with policy.pt and normalization.pkl")
    parser.add_argument("--out", required=True, help="model file to write")
    parser.add_argument("--env", "--problem", dest="env",
                        default=None, help="env id, if args.txt is missing")
    args = parser.parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    output_folder(Path(args.out).parent)
    # Imported once the arguments are good: they load torch, which --help and a bad argument
    # do not need.
    from hypermorl_ros.core.model_file import ModelFileError
    from hypermorl_ros.evaluation.importer import import_reference

    try:
        model = import_reference(args.checkpoint, args.env)
    except ModelFileError as exc:
        fail(str(exc))
    path = model.save(args.out)
    print(f"imported {model.env_id} ({model.layout.n} policy parameters, d={model.hypernet.d}) "
          f"-> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
