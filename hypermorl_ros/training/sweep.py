"""
A sweep: training runs over problems and seeds, each an ordinary run folder.

Trial ``(problem, seed)`` trains into ``OUT/<problem>/seed=<seed>/`` with the problem's paper
config (``config/train/<problem>.yaml``), the seed, the budget and any ``K=V`` overrides, so
the folder holds exactly what ``hypermorl-train`` writes, plus the ``results.json`` that
``hypermorl-evaluate`` would write; every existing tool reads it.  A trial is *done* when its
``results.json`` is there, *partial* when it has a config (``--resume`` continues it) and *new*
otherwise.  This module knows nothing of Ray: :mod:`hypermorl_ros.training.cluster` places the
trials, :func:`run_trial` is what each one runs.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from hypermorl_ros.core.model_file import atomic_write_bytes
from hypermorl_ros.envs import problem_for
from hypermorl_ros.evaluation.evaluate import evaluate_model
from hypermorl_ros.evaluation.results import results_of_run
from hypermorl_ros.training.config import (ConfigError, TrainConfig, default_config_path,
                                           from_dict, load_config, training_differences)
from hypermorl_ros.training.trainer import CHECKPOINT, Trainer, TrainingStopped

RESULTS = "results.json"


@dataclass(frozen=True)
class Trial:
    """One training run of a sweep: its problem, seed, folder and full config."""

    env_id: str
    seed: int
    folder: Path
    config: dict[str, Any]

    @property
    def name(self) -> str:
        return f"{self.env_id}/seed={self.seed}"


def plan_trials(env_ids: list[str], seeds: list[int], out: str | Path,
                total_steps: int | None = None, overrides: dict[str, Any] | None = None,
                cpus_per_trial: int = 1) -> list[Trial]:
    """Return the trials of a sweep, each config complete and checked (ConfigError if not)."""
    trials = []
    for env_id in env_ids:
        problem = problem_for(env_id)
        if problem is None:
            raise ConfigError(f"unknown problem {env_id!r}")
        path = default_config_path(problem.env_id)
        base = (load_config(path) if path else TrainConfig()).to_dict()
        for seed in seeds:
            values = {**base, "env_id": problem.env_id, "seed": seed,
                      "sim_threads": cpus_per_trial, **(overrides or {})}
            if total_steps is not None:
                values["total_steps"] = total_steps
            config = from_dict(values, "--set")
            if config.total_steps <= 0:
                raise ConfigError(f"no budget for {problem.env_id}: pass --total-steps")
            config.validate(problem.obj_dim)  # a budget too small for one iteration, say
            folder = Path(out) / problem.env_id / f"seed={seed}"
            trial = Trial(problem.env_id, seed, folder, config.to_dict())
            if trial.name not in {t.name for t in trials}:  # --seed 0 --seed 0: one trial
                trials.append(trial)
    return trials


def trial_state(trial: Trial) -> str:
    """
    Return ``done``, ``partial`` or ``new``; a folder of another config is a ConfigError.

    Partial means there is a checkpoint to resume; a folder with a config but no checkpoint
    (the run died in its first iteration) starts afresh.
    """
    saved = trial.folder / "config.yaml"
    if not saved.is_file():
        if trial.folder.exists() and any(trial.folder.iterdir()):
            raise ConfigError(f"{trial.folder} holds files but no config.yaml; move it away")
        return "new"
    changed = training_differences(load_config(saved).to_dict(), trial.config)
    if changed:
        raise ConfigError(f"{trial.folder} was started with another config ({', '.join(changed)}"
                          " differ); give the sweep another --out or the same options")
    if (trial.folder / RESULTS).is_file():
        return "done"
    return "partial" if (trial.folder / CHECKPOINT).is_file() else "new"


def run_trial(trial: Trial, on_row: Callable[[dict], None] | None = None,
              stop_requested: Callable[[], bool] | None = None) -> dict[str, Any]:
    """
    Train (or resume) one trial, then evaluate it into ``results.json``; return a summary.

    ``stop_requested`` is asked after every checkpointed iteration: the run then raises
    :class:`~hypermorl_ros.training.trainer.TrainingStopped` and the next sweep resumes it.
    """
    config = from_dict(trial.config, trial.name)
    state = trial_state(trial)
    if stop_requested is not None and stop_requested():  # stopped while waiting for cores
        raise TrainingStopped("stopped before it started")
    if state == "new" and trial.folder.exists():
        shutil.rmtree(trial.folder)  # a run that died before its first checkpoint
    if state != "done":
        trainer = Trainer(config, trial.folder, resume=state == "partial",
                          on_iteration=on_row, stop_requested=stop_requested)
        model = trainer.run()
        # The paper's protocol on the evaluation grid, as hypermorl-evaluate runs it.
        report = evaluate_model(model, num_prefs=config.eval_num_prefs or None,
                                workers=config.sim_threads or None)
        results = results_of_run(trial.folder, model, report)
        atomic_write_bytes(trial.folder / RESULTS, json.dumps(results, indent=1).encode())
    results = json.loads((trial.folder / RESULTS).read_text())
    return {"hv": results["hv"], "env_steps": (results.get("training") or {}).get("env_steps"),
            "wall_time_s": (results.get("training") or {}).get("wall_time_s")}
