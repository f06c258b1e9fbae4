"""Models shipped with the package: ``hypermorl_ros/shipped/<problem>/model.pt``."""

from __future__ import annotations

from pathlib import Path

from hypermorl_ros.core.model_file import MODEL_FILENAME
from hypermorl_ros.envs import NAMESPACE

DEFAULT_PROBLEM = "MO-Hopper-v2"
MODELS = Path(__file__).resolve().parent


def shipped_model_path(problem: str) -> Path | None:
    path = MODELS / problem.removeprefix(f"{NAMESPACE}/") / MODEL_FILENAME
    return path if path.is_file() else None


def shipped_problems() -> list[str]:
    """Return the problems this installation ships a model for, in name order."""
    return sorted(path.parent.name for path in MODELS.glob(f"*/{MODEL_FILENAME}"))


def default_model_path() -> Path | None:
    """Return the model the controller and the demo load when given none (or None)."""
    return shipped_model_path(DEFAULT_PROBLEM)
