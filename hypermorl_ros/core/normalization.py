"""
Observation normalization shared by training, evaluation and the ROS controller.

Statistics are a running mean/variance (the parallel-variance update of OpenAI baselines, with
initial count 1e-4) of the *raw* observations; a policy sees
``clip((o - mean) / sqrt(var + 1e-8), -10, 10)`` (the reference implementation).
"""

from __future__ import annotations

import numpy as np

OBS_CLIP = 10.0
EPSILON = 1e-8


class RunningMeanStd:
    """Running mean and variance of a stream of vectors of a fixed shape."""

    def __init__(self, shape: tuple[int, ...], count: float = 1e-4):
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = float(count)

    def update(self, batch: np.ndarray) -> None:
        """Fold in a batch of shape ``(N, *shape)``."""
        batch = np.asarray(batch, dtype=np.float64)
        batch_count = batch.shape[0]
        # (sums instead of .mean/.var: this runs every env step on small arrays)
        batch_mean = batch.sum(0) / batch_count
        centred = batch - batch_mean
        batch_var = np.einsum("ij,ij->j", centred, centred) / batch_count
        self.combine(batch_mean, batch_var, batch_count)

    def combine(self, mean: np.ndarray, var: np.ndarray, count: float) -> None:
        """Fold in the statistics of another stream (the parallel-variance formula)."""
        delta = mean - self.mean
        total = self.count + count
        m2 = self.var * self.count + var * count
        m2 += np.square(delta) * self.count * count / total
        self.mean = self.mean + delta * count / total
        self.var = m2 / total
        self.count = total


def normalize_observation(obs: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Return what the policy sees of a raw observation (any leading batch dims)."""
    return np.clip((obs - mean) / np.sqrt(var + EPSILON), -OBS_CLIP, OBS_CLIP)
