"""
The model's front for the page: what it shows, and the dense grid target queries search.

The dense grid (2,000 preferences for two objectives) comes from ``dense_front.json`` beside
the model when it is cached there (every shipped model has it).  Otherwise ``hypermorl-query``
evaluates and caches it in a child process (a few minutes on two cores, at low priority: the
running robot needs the cores more; Ctrl-C ends it with the explorer), while the page already
shows the model's ``results.json`` front when there is one.  Target queries wait for the grid.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from hypermorl_ros.evaluation.targets import (Constraint, DENSE_SIZE, TargetAnswer,
                                              best_preference, cached_dense_front, predicted_at)
from hypermorl_ros.core.model_file import HyperMORLModel, file_sha256


class FrontNotReady(RuntimeError):
    """The dense grid is still being evaluated; the text says for how long."""


class FrontFailed(RuntimeError):
    """The dense grid's evaluation failed (and no other front is known); the text says why."""


class FrontStore:
    """The evaluated front of one model, the dense grid filled in by a background thread."""

    def __init__(self, model: HyperMORLModel, model_file: Path, num_prefs: int | None = None):
        self.model_file = model_file
        self.num_prefs = num_prefs or DENSE_SIZE[model.obj_dim]
        self.evaluated = _read_json(model_file.parent / "results.json")
        if self.evaluated and self.evaluated.get("model_sha256") != file_sha256(model_file):
            self.evaluated = None  # an evaluation of an earlier model in this folder
        self.dense: dict | None = cached_dense_front(model_file, self.num_prefs)
        self.error: str | None = None
        self.started = time.monotonic()
        self._child: subprocess.Popen | None = None
        if self.dense is None:
            self._child = subprocess.Popen(
                [sys.executable, "-m", "hypermorl_ros.cli.query", "--model", str(model_file),
                 "--prefs", str(self.num_prefs), "--json"],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                start_new_session=True)
            try:  # low priority before it spawns its workers (seconds later, after imports)
                os.setpriority(os.PRIO_PROCESS, self._child.pid, 10)
            except ProcessLookupError:
                pass  # it failed at once: _wait reports why
            threading.Thread(target=self._wait, name="dense-front", daemon=True).start()

    def _wait(self) -> None:
        _, errors = self._child.communicate()
        if self._child.returncode == 0:
            self.dense = cached_dense_front(self.model_file, self.num_prefs)
        if self.dense is None:
            lines = (errors or "").strip().splitlines()
            self.error = ("evaluating the dense grid failed: "
                          + (lines[-1] if lines else f"status {self._child.returncode}"))

    def close(self) -> None:
        """Stop an evaluation still running (and its worker processes)."""
        if self._child is not None and self._child.poll() is None:
            os.killpg(self._child.pid, signal.SIGTERM)
            try:
                self._child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self._child.pid, signal.SIGKILL)
                self._child.wait()

    def status(self) -> dict:
        return {"num_prefs": self.num_prefs, "ready": self.dense is not None,
                "error": self.error}

    def front(self) -> dict:
        """Return the front to draw: the dense grid when ready, the evaluation until then."""
        report = self.dense or self.evaluated
        if report is None:
            raise FrontFailed(self.error) if self.error else FrontNotReady(self._waiting())
        return {"grid": "dense" if self.dense else "evaluation",
                "objective_names": report["objective_names"],
                "preferences": report["preferences"], "objectives": report["objectives"],
                "hv": report.get("hv")}

    def predicted(self, preference) -> dict[str, float] | None:
        """Return the model's objectives at ``preference`` (None before any front is known)."""
        report = self.dense or self.evaluated
        return None if report is None or preference is None else predicted_at(report, preference)

    def target(self, constraints: list[Constraint], maximize: str | None) -> TargetAnswer:
        if self.dense is None:
            raise FrontFailed(self.error) if self.error else FrontNotReady(self._waiting())
        return best_preference(self.dense, constraints, maximize)

    def _waiting(self) -> str:
        return (f"the dense grid of {self.num_prefs} preferences is still being evaluated "
                f"({time.monotonic() - self.started:.0f} s so far)")


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None
