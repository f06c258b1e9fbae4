"""
A training run's ``log.csv``: its columns, its text, and the one reader every tool uses.

The trainer appends a row per iteration and per evaluation, so a run killed while writing
leaves its last row cut short, without its line end.  :func:`read_training_log` leaves such a
row out, and the trainer's resume goes through it too.  Plain ``csv``, no torch: the report
tools read logs without loading the learning stack.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Iterable

LOG_FIELDS = ["stage", "iteration", "env_steps", "wall_time_s", "lr", "policy_loss",
              "value_loss", "approx_kl", "clip_fraction", "rollout_s", "update_s",
              "step_s", "policy_s", "steps_per_s", "mean_reward", "hv", "eval_objectives"]
# The columns every log has had, old ones included: what makes a file a training log.
REQUIRED_FIELDS = ("stage", "iteration", "env_steps", "wall_time_s")


def log_text(rows: Iterable[dict] = ()) -> bytes:
    """Return a whole ``log.csv``: the header, then ``rows``."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=LOG_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue().encode()


def log_path(run: str | os.PathLike) -> Path:
    """Return the ``log.csv`` of a run folder, or ``run`` itself where it is a file."""
    return Path(run) / "log.csv" if Path(run).is_dir() else Path(run)


def read_training_log(run: str | os.PathLike) -> list[dict[str, str]]:
    """
    Return the complete rows of a run's ``log.csv`` (a run folder or the file itself).

    A row without its line end (cut short by a kill) or with more or fewer fields than the
    header (two writes run together) is left out.  A missing file, or one that is not a
    training log, raises an error that names it.
    """
    path = log_path(run)
    if not path.is_file():
        raise FileNotFoundError(f"{run}: no log.csv (is it a hypermorl-train run folder?)")
    try:
        text = path.read_bytes().decode("utf-8-sig")
        reader = csv.DictReader(io.StringIO(text[:text.rfind("\n") + 1], newline=""))
        rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path}: not a training log ({exc})") from None
    missing = [name for name in REQUIRED_FIELDS if name not in (reader.fieldnames or ())]
    if missing:
        raise ValueError(f"{path}: not a training log (no {', '.join(missing)} column)")
    return [row for row in rows if None not in row and None not in row.values()]
