"""Models shipped with the package: ``hypermorl_ros/shipped/<problem>/model.pt``."""

from __future__ import annotations

import argparse
from pathlib import Path

from hypermorl_ros.core.command_line import fail
from hypermorl_ros.envs import NAMESPACE, problem_for
from hypermorl_ros.envs.problems import PROBLEMS

DEFAULT_PROBLEM = "MO-Hopper-v2"
MODELS = Path(__file__).resolve().parent


# model_file is imported where a model is looked for, not above: it loads torch (seconds), and
# the command-line tools add --problem/--model and answer --help without it.


def shipped_model_path(problem: str) -> Path | None:
    from hypermorl_ros.core.model_file import MODEL_FILENAME

    path = MODELS / problem.removeprefix(f"{NAMESPACE}/") / MODEL_FILENAME
    return path if path.is_file() else None


def shipped_problems() -> list[str]:
    """Return the problems this installation ships a model for, in name order."""
    from hypermorl_ros.core.model_file import MODEL_FILENAME

    return sorted(path.parent.name for path in MODELS.glob(f"*/{MODEL_FILENAME}"))


def default_model_path() -> Path | None:
    """Return the model the controller and the demo load when given none (or None)."""
    return shipped_model_path(DEFAULT_PROBLEM)


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--problem`` (a shipped model) or ``--model PATH``, read by :func:`resolve_model`."""
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--env", "--problem", dest="env",
                        help=f"a shipped model's problem (default {DEFAULT_PROBLEM})")
    source.add_argument("--model", help="a model file or run folder instead of a shipped one")


def resolve_model(problem: str | None, model: str | None) -> tuple[Path, str]:
    """(model path, a line saying where it came from); unknown or missing ones exit clearly."""
    if model:
        return Path(model), f"model {model}"
    if problem is not None and problem_for(problem) is None:
        fail(f"unknown problem {problem!r}; the problems are {', '.join(PROBLEMS)}")
    if problem is None:
        problem, origin = DEFAULT_PROBLEM, "the default model"
    else:
        problem = problem_for(problem).env_id
        origin = f"the shipped {problem} model"
    path = shipped_model_path(problem)
    if path is None:
        fail(f"no shipped model for {problem} "
             f"(shipped: {', '.join(shipped_problems()) or 'none'}); "
             f"train one with hypermorl-train --env {problem} --out runs/{problem} and pass "
             "--model runs/" + problem)
    return path, origin
