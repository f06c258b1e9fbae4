"""
``hypermorl-export``: a model as one ONNX graph, for the stacks robots deploy policies with.

    hypermorl-export --model RUN --onnx policy.onnx [--preference 0.7 0.3] [--dtype float32]

The graph takes ``observation`` (batch, S) and ``preference`` (batch, m) and returns ``action``
(batch, A): the model's normalization, θ(ω) and the generated actor inside it, the preference
normalized to sum 1, the action clamped where the robot file clamps.  ``--preference`` bakes
one preference in (input ``observation`` only).  Its metadata names the robot, each
observation entry (``hypermorl_ros.observation_labels``), the joints the actions drive, the
control period and the action range (``docs/serving.md`` shows how to run it in onnxruntime and
in a ros2_control controller).  ``--dtype float64`` (the default) matches the controller's
actions to about 1e-15; ``float32`` to about 1e-3 of the action range
(``test/test_onnx_export.py``, every shipped model).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hypermorl_ros.core.command_line import fail, output_folder, strip_ros_args


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-export", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="a model file, a run folder, or a "
                        "shipped model's name")
    parser.add_argument("--onnx", required=True, metavar="FILE", help="ONNX file to write")
    parser.add_argument("--preference", type=float, nargs="+", metavar="W",
                        help="bake this preference in (the graph then takes the observation "
                        "only)")
    parser.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                        help="the graph's number type (default float64)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    out = output_folder(Path(args.onnx).parent) / Path(args.onnx).name
    try:
        import onnx  # noqa: F401
    except ImportError:
        fail("the ONNX export needs onnx: pip install 'hypermorl_ros[onnx]'")
    from hypermorl_ros.core.model_file import ModelFileError, load_model
    from hypermorl_ros.core.preferences import PreferenceError
    from hypermorl_ros.envs import model_problem
    from hypermorl_ros.serving.onnx_export import export_onnx
    from hypermorl_ros.shipped import resolve_model

    path, _ = resolve_model(None, args.model)  # (a path, or a shipped model's name)
    try:
        model = load_model(path)
        problem = model_problem(model, args.model)
        if problem is None:
            fail(f"{args.model} is a model of {model.env_id}, which has no robot file")
        path = export_onnx(model, problem, out, args.dtype, args.preference)
    except (ModelFileError, PreferenceError, ValueError) as exc:
        fail(f"--preference: {exc}" if isinstance(exc, PreferenceError) else str(exc))
    inputs = "observation" if args.preference else "observation, preference"
    print(f"{problem.env_id}: ({inputs}) -> action, {args.dtype}, {path.stat().st_size:,} "
          f"bytes -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
