"""
Models shipped with the package: ``hypermorl_ros/shipped/<problem>/model.safetensors``.

``<problem>`` is a built-in problem's id or an example robot's name (``examples/``): the
tools find a shipped model by either.  Finding one imports no robot code (nor MuJoCo), so
that the controller serving a shipped model needs neither.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hypermorl_ros.core.command_line import deprecated_option, fail

DEFAULT_PROBLEM = "MO-Hopper-v2"
MODELS = Path(__file__).resolve().parent


def shipped_model_path(problem: str) -> Path | None:
    from hypermorl_ros.core.model_file import MODEL_FILENAME

    path = MODELS / problem.rsplit("/", 1)[-1] / MODEL_FILENAME  # (hypermorl_ros/NAME: NAME)
    return path if path.is_file() else None


def shipped_problems() -> list[str]:
    """Return the problems this installation ships a model for, in name order."""
    from hypermorl_ros.core.model_file import MODEL_FILENAME

    return sorted(path.parent.name for path in MODELS.glob(f"*/{MODEL_FILENAME}"))


def default_model_path() -> Path | None:
    """Return the model the controller and the demo load when given none (or None)."""
    return shipped_model_path(DEFAULT_PROBLEM)


def add_model_arguments(parser: argparse.ArgumentParser, robot: bool = False) -> None:
    """
    Add ``--model`` (a model file, a run folder or a shipped model's name): resolve_model's.

    With ``robot``, also ``--robot FILE``: the robot file the tool simulates, whose shipped
    model serves when no ``--model`` is given.  ``--problem`` (and ``--env``), the old way to
    name a shipped model, still work with a warning.
    """
    parser.add_argument("--model", help="a model file, a run folder, or a shipped model by its "
                        f"problem or robot name (default: {DEFAULT_PROBLEM}'s)")
    deprecated_option(parser, "--problem", "--model NAME", dest="env")
    deprecated_option(parser, "--env", "--model NAME", dest="env")
    if robot:
        parser.add_argument("--robot", metavar="FILE", help="a robot file to simulate: the "
                            "model's robot (checked), or, without --model, the robot whose "
                            "shipped model serves")


def resolve_model(problem: str | None, model: str | None,
                  robot: str | None = None) -> tuple[Path, str]:
    """
    Return (model path, a line saying where it came from); unknown names exit clearly.

    ``model`` is a path, or a shipped model's name (a built-in problem's id, an example
    robot's name); ``problem`` is that name the old way.  ``robot`` (a robot file) without a
    model picks the model shipped for that robot.
    """
    from hypermorl_ros.envs import load_problem, problem_for

    if problem is not None and model is not None:
        fail("give --model, not --model and --problem")
    name = model or problem
    if name is not None and (Path(name).exists() or "/" in name or name.endswith(
            (".safetensors", ".pt"))):
        return Path(name), f"model {name}"
    if name is None and robot:
        try:
            name = load_problem(robot).env_id
        except ValueError as exc:
            fail(str(exc))
    if name is None:
        name, origin = DEFAULT_PROBLEM, "the default model"
    else:
        known = problem_for(name)  # (an example robot's name is its shipped folder's)
        name = known.env_id if known is not None else name
        origin = f"the shipped {name} model"
    path = shipped_model_path(name)
    if path is None:
        train = f"--robot {robot}" if robot else f"--problem {name}"
        if problem_for(name) is None and not robot:
            fail(f"no model file {name} and no shipped model of that name (shipped: "
                 f"{', '.join(shipped_problems()) or 'none'})")
        fail(f"no shipped model for {name} "
             f"(shipped: {', '.join(shipped_problems()) or 'none'}); "
             f"train one with hypermorl-train {train} --out runs/{name} and pass "
             "--model runs/" + name)
    return path, origin
