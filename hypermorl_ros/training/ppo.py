"""
One PPO update of a parameter generator over K preferences (paper §3.3, Algorithm 1).

The generator maps preferences to policy parameter vectors: in the warm-up stage it is a single
learnable θ shared by the one (equal) preference, in the Pareto-set-learning stage it is the
hypernet.  Each Adam step regenerates θ(ω_k) for the K preferences, evaluates the clipped PPO
loss of every preference on its own minibatch, and averages the K losses; backpropagating that
average through the generator is exactly the reference's surrogate ``Σ_k g_k·θ_k(ω)/K``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from hypermorl_ros.core.normalization import EPSILON
from hypermorl_ros.core.policy import PolicyLayout, log_prob, values
from hypermorl_ros.training.rollout import Rollout


class SinglePolicy(nn.Module):
    """The warm-up 'generator': one learnable θ, whatever the preference."""

    def __init__(self, theta: torch.Tensor):
        super().__init__()
        self.theta = nn.Parameter(theta.clone())

    def forward(self, preferences: torch.Tensor) -> torch.Tensor:
        return self.theta.expand(preferences.shape[0], -1)


@dataclass
class Batch:
    """A rollout flattened per preference: every tensor has leading dims (K, B)."""

    obs: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    values: torch.Tensor
    returns: torch.Tensor
    advantages: torch.Tensor


def scalarized_batch(rollout: Rollout, returns: torch.Tensor, preferences: torch.Tensor,
                     obj_var: torch.Tensor) -> Batch:
    """
    Linear scalarization in raw reward units, normalized jointly over the K preferences.

    Returns and values are in scaled units; multiplying by ``sqrt(obj_var + 1e-8)`` undoes the
    reward scaling so that ω weighs the objectives as the user means them.
    """
    T, K, E = rollout.log_probs.shape
    scale = torch.sqrt(obj_var + EPSILON)
    vector_advantage = (returns - rollout.values[:-1]) * scale           # (T, K, E, m)
    advantage = (vector_advantage * preferences[None, :, None, :]).sum(-1)
    advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-5)

    def per_preference(x: torch.Tensor) -> torch.Tensor:
        return x.transpose(0, 1).reshape(K, T * E, *x.shape[3:])

    return Batch(per_preference(rollout.obs), per_preference(rollout.actions),
                 per_preference(rollout.log_probs), per_preference(rollout.values[:-1]),
                 per_preference(returns), per_preference(advantage))


@dataclass
class UpdateStats:
    policy_loss: float
    value_loss: float
    approx_kl: float
    clip_fraction: float


def ppo_losses(layout: PolicyLayout, thetas: torch.Tensor, minibatch: Batch, *, clip: float,
               value_coef: float, entropy_coef: float
               ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """
    Each preference's PPO loss ``(K,)`` on its own minibatch (tensors shaped (K, b, ...)).

    ``L = −mean(min(ρÂ, clip(ρ)Â)) + value_coef · 0.5·mean(max((V−R)², (V_clip−R)²))``, with the
    value loss averaged over samples and objectives, in scaled reward units.
    """
    params = layout.split(thetas)
    new_log_probs = log_prob(layout, params, minibatch.obs, minibatch.actions)
    ratio = torch.exp(new_log_probs - minibatch.log_probs)
    advantages = minibatch.advantages
    surrogate = torch.min(ratio * advantages, ratio.clamp(1.0 - clip, 1.0 + clip) * advantages)
    policy_loss = -surrogate.mean(dim=1)
    new_values = values(layout, params, minibatch.obs)
    old_values, returns = minibatch.values, minibatch.returns
    clipped = old_values + (new_values - old_values).clamp(-clip, clip)
    value_loss = 0.5 * torch.max((new_values - returns).square(),
                                 (clipped - returns).square()).mean(dim=(1, 2))
    entropy = (params["log_std"] + 0.5 * math.log(2.0 * math.pi * math.e)).sum(-1)
    loss = policy_loss + value_coef * value_loss - entropy_coef * entropy
    with torch.no_grad():
        diagnostics = {"policy_loss": policy_loss.mean(), "value_loss": value_loss.mean(),
                       "approx_kl": (minibatch.log_probs - new_log_probs).mean(),
                       "clip_fraction": ((ratio - 1.0).abs() > clip).double().mean()}
    return loss, diagnostics


def ppo_update(generator: nn.Module, optimizer: torch.optim.Optimizer,
               preferences: torch.Tensor, layout: PolicyLayout, batch: Batch, *, epochs: int,
               num_minibatches: int, clip: float, value_coef: float, entropy_coef: float,
               max_grad_norm: float, rng: torch.Generator) -> UpdateStats:
    """``epochs`` x ``num_minibatches`` Adam steps, each on the mean of the K losses."""
    K, B = batch.log_probs.shape
    size = B // num_minibatches
    rows = torch.arange(K)[:, None]
    totals = dict.fromkeys(("policy_loss", "value_loss", "approx_kl", "clip_fraction"), 0.0)
    parameters = [p for p in generator.parameters() if p.requires_grad]
    fields = (batch.obs, batch.actions, batch.log_probs, batch.values, batch.returns,
              batch.advantages)
    for _ in range(epochs):
        # Each preference's samples in a fresh random order; minibatches are then slices.
        order = torch.argsort(torch.rand(K, B, generator=rng, dtype=torch.float64), dim=1)
        shuffled = [x[rows, order] for x in fields]
        for i in range(num_minibatches):
            minibatch = Batch(*(x[:, i * size:(i + 1) * size] for x in shuffled))
            losses, diagnostics = ppo_losses(layout, generator(preferences), minibatch,
                                             clip=clip, value_coef=value_coef,
                                             entropy_coef=entropy_coef)
            optimizer.zero_grad(set_to_none=True)
            losses.mean().backward()
            nn.utils.clip_grad_norm_(parameters, max_grad_norm)
            optimizer.step()
            for key, value in diagnostics.items():
                totals[key] += float(value)
    steps = epochs * num_minibatches
    return UpdateStats(**{key: value / steps for key, value in totals.items()})
