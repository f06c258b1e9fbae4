"""
How far a model's actions leave its robot's control range, per preference (the Humanoid study).

    python docs/design/action_range.py MODEL_OR_RUN [MODEL_OR_RUN ...] [--w1 0.5 0.9 1.0]

For each model (a model file, a run folder, a shipped model's folder, a run folder still
training: its ``checkpoint.pt`` is read from a copy, the run is not touched, or a run's
``warmup.pt``: the warm-up policy) and each preference (w1, 1 - w1), one deterministic episode
as the evaluation runs it; printed: the share of action entries beyond the actuators' control
range (MuJoCo clamps the force there, while MO-Humanoid-v2's energy objective reads the
unclamped action), the mean Σa² a step, the exploration std θ(ω) gives (mean over the action
entries, and its range), the objective vector and the episode length.  Give the shipped model
first as the baseline.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np

from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.envs.batched import make_simulator
from hypermorl_ros.evaluation.evaluate import rollout_deterministic
from hypermorl_ros.evaluation.importer import load_model_or_checkpoint


def load(path: Path) -> tuple[HyperMORLModel, str]:
    """Return the model of ``path`` and where it stands (a training run's stage and step)."""
    warmup = path.name == "warmup.pt"  # a run's warm-up checkpoint: the warm-up policy
    training = (path / "checkpoint.pt").is_file() and not (path / "model.safetensors").is_file()
    if warmup or training:
        from hypermorl_ros.training.config import load_config
        from hypermorl_ros.training.trainer import Trainer

        copy = Path(tempfile.mkdtemp()) / "run"  # resuming rewrites the log: never the run's own
        shutil.copytree(path.parent if warmup else path, copy,
                        ignore=shutil.ignore_patterns("tensorboard", "warmup.pt"))
        if warmup:
            shutil.copyfile(path, copy / "checkpoint.pt")
        trainer = Trainer(load_config(copy / "config.yaml"), copy, resume=True)
        try:
            stage = f"{trainer.stage} {trainer.iteration}, {trainer.env_steps} steps"
            return trainer.model(), stage
        finally:
            trainer.close()
            shutil.rmtree(copy.parent)
    return load_model_or_checkpoint(path), "final"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--w1", type=float, nargs="+", default=[0.5, 0.7, 0.8, 0.9, 1.0])
    args = parser.parse_args()
    preferences = np.array([[w, 1.0 - w] for w in args.w1])
    for path in args.models:
        model, stage = load(path)
        joints = model.robot_layout.joints  # (the actuators' control range)
        low, high = joints.ctrl_low, joints.ctrl_high
        steps: list[tuple[np.ndarray, np.ndarray]] = []  # (actions of the live rows, rows)

        def simulator(env_id, count):
            sim = make_simulator(env_id, count, num_threads=1)
            step = sim.step

            def recording_step(actions, alive):
                steps.append((actions[alive], np.flatnonzero(alive)))
                return step(actions, alive)
            sim.step = recording_step
            return sim
        thetas = model.generate(preferences)
        result = rollout_deterministic(model.env_id, model.layout, thetas, model.obs_mean,
                                       model.obs_var, simulator=simulator)
        std = np.exp(model.layout.split(thetas)["log_std"])
        beyond = np.zeros(len(preferences))
        energy = np.zeros(len(preferences))
        for actions, rows in steps:
            beyond[rows] += ((actions < low) | (actions > high)).mean(axis=1)
            energy[rows] += np.square(actions).sum(axis=1)
        print(f"{path} ({stage})")
        for w1, b, e, s, objectives, length in zip(args.w1, beyond, energy, std,
                                                   result.objectives, result.lengths):
            print(f"  w1 = {w1:.2f}: beyond the range {100 * b / length:5.1f} %, "
                  f"Σa² {e / length:6.2f} a step, std {s.mean():.3f} ({s.min():.3f}-"
                  f"{s.max():.3f}), objectives {np.round(objectives)}, {length} steps")


if __name__ == "__main__":
    main()
