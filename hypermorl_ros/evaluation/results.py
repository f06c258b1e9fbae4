"""
A model's ``results.json``: its evaluation with where the model came from.

``hypermorl-evaluate`` and each trial of ``hypermorl-sweep`` write the same record, so
``hypermorl-report table`` reads either: the evaluation report of
:func:`~hypermorl_ros.evaluation.evaluate.evaluate_model`, plus the model file and its SHA-256
(the report table counts one run per SHA-256), its source, and the training run's env steps
and wall time from the ``log.csv`` beside it.
"""

from __future__ import annotations

import os
from pathlib import Path

from hypermorl_ros.core.model_file import (HyperMORLModel, file_sha256, is_reference_checkpoint,
                                           model_file_path)
from hypermorl_ros.core.training_log import read_training_log


def results_of_run(model_path: str | os.PathLike, model: HyperMORLModel,
                   report: dict) -> dict:
    """Return ``report`` (an evaluation of ``model``) with the model's identity and training."""
    path = Path(model_path)
    identity = ("reference checkpoint" if is_reference_checkpoint(path)
                else file_sha256(model_file_path(path)))
    return {"method": "Hyper-MORL", "model": str(path), "model_sha256": identity,
            "model_source": model.source, "training": training_summary(path), **report}


def training_summary(model_path: Path) -> dict | None:
    """Env steps and wall time of the run that wrote the model, from its log.csv."""
    folder = model_path if model_path.is_dir() else model_path.parent
    try:
        rows = read_training_log(folder)
    except (OSError, ValueError):  # no log beside the model, or not one
        return None
    if not rows:
        return None
    return {"env_steps": int(rows[-1]["env_steps"]),
            "wall_time_s": float(rows[-1]["wall_time_s"])}
