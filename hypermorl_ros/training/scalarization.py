"""
Scalarization: the weights that turn Pareto-set learning's per-objective advantages into one.

Linear scalarization (paper §3.1) weighs objective i's advantage by ω_i: the policy gradient of
ω·J, where J is the vector of expected returns.  Its optimum for any ω lies on the convex hull
of the front, so it cannot reach a flat or concave stretch: the weakness the paper names for
MO-HalfCheetah-v2 (§4.3; its front jumps from speeds ~500 to ~2,340) and leaves to future work
(§6).  The paper's reason for linear, that a non-linear scalarization of returns breaks the
Bellman equation's additivity (§3.1), does not bite here: each objective has its own critic,
and the chain rule makes the policy gradient of any g(J) a weighted sum of the per-objective
gradients, with weights ∂g/∂J_i at the current J.

The Tchebycheff scalarization can: minimizing ``max_i ω_i (z_i − J_i) / s_i``, with z an ideal
point beyond every return seen and s the range of each objective, lands where the ray from z
in the direction 1/ω meets the front, concave or not.  Its smooth form (Lin et al., "Smooth
Tchebycheff Scalarization", ICML 2024)

    g(J) = μ log Σ_i exp(ω_i (z_i − J_i) / (s_i μ))

has the gradient ∂(−g)/∂J_i = σ_i ω_i / s_i, σ = softmax_i(ω_i (z_i − J_i) / (s_i μ)).  So its
policy gradient is a linear scalarization's with weights that follow where each preference's
policy stands: an objective further below the ideal point (weighted by ω) gets more of the
weight.  :class:`TchebycheffWeights` computes those weights per preference every iteration,
from the slot's current return estimate; z and s come from the best and worst estimates
tracked over the run.  The weights sum to 1, as ω does, so the advantage keeps its scale.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

SCALARIZATIONS = ("linear", "tchebycheff")

# z is the best estimate seen plus this share of the range: strictly beyond every estimate.
_IDEAL_MARGIN = 0.1


class TchebycheffWeights:
    """The smooth Tchebycheff gradient's weights; tracks the ideal and worst points it uses."""

    def __init__(self, obj_dim: int, temperature: float):
        self.temperature = temperature
        self.best = np.full(obj_dim, -np.inf)
        self.worst = np.full(obj_dim, np.inf)

    def __call__(self, preferences: np.ndarray, estimates: np.ndarray) -> np.ndarray:
        """
        Return the weights ``(K, m)`` for preferences ``(K, m)`` at return estimates ``(K, m)``.

        The estimates (raw units) also extend the tracked best and worst points.
        """
        self.best = np.maximum(self.best, estimates.max(0))
        self.worst = np.minimum(self.worst, estimates.min(0))
        # A floor on the range: right after Bias-HyperInit every θ(ω) is the same policy.
        span = np.maximum(self.best - self.worst,
                          1e-3 * np.maximum(np.abs(self.best), np.abs(self.worst)) + 1e-8)
        ideal = self.best + _IDEAL_MARGIN * span
        scores = preferences * (ideal - estimates) / (span * self.temperature)
        soft = np.exp(scores - scores.max(1, keepdims=True))
        soft /= soft.sum(1, keepdims=True)
        weights = soft * preferences / span
        return weights / weights.sum(1, keepdims=True)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Return the tracked points as tensors (what a weights-only checkpoint load reads)."""
        import torch  # here, not at the top: the training config's checks load without torch

        return {"best": torch.as_tensor(self.best), "worst": torch.as_tensor(self.worst)}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.best = state["best"].numpy().copy()
        self.worst = state["worst"].numpy().copy()
