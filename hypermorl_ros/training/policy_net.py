"""
The policy network as torch functions of a flat parameter vector θ, for training.

The layout is :class:`hypermorl_ros.core.policy.PolicyLayout`'s.  Every function broadcasts
over leading batch dimensions, so the θ of K preferences run against their own observations in
one call::

    theta: (K, n)   obs: (K, E, S)   ->   action_mean: (K, E, A)
"""

from __future__ import annotations

import math

import torch

from hypermorl_ros.core.policy import PolicyLayout

Params = dict[str, torch.Tensor]
Layers = list[tuple[torch.Tensor, torch.Tensor]]


def layer_names(layout: PolicyLayout, trunk: str) -> list[str]:
    """Return the names of the ``"actor"``'s or the ``"critic"``'s layers, input to head."""
    head = "actor.mean" if trunk == "actor" else "critic.head"
    return [f"{trunk}.{i}" for i in range(len(layout.hidden))] + [head]


def mlp_layers(layout: PolicyLayout, params: Params, trunk: str) -> Layers:
    """
    Return the ``(bias, weightᵀ)`` of each layer of the ``"actor"`` or the ``"critic"``.

    Laid out once per θ, they serve every step of a rollout; the products are unchanged.
    """
    return [(params[f"{name}.bias"].unsqueeze(-2), params[f"{name}.weight"].transpose(-1, -2))
            for name in layer_names(layout, trunk)]


def mlp_forward(layers: Layers, x: torch.Tensor,
                inputs: list[torch.Tensor] | None = None) -> torch.Tensor:
    """Run tanh layers and a linear head; ``inputs`` (if given) collects each layer's input."""
    for i, (bias, weight_t) in enumerate(layers):
        if inputs is not None:
            inputs.append(x)
        if x.dim() == 3 and weight_t.dim() == 3:  # the training case (K, E, S): one kernel
            x = torch.baddbmm(bias, x, weight_t)
        else:
            x = x @ weight_t + bias
        if i < len(layers) - 1:
            x = torch.tanh(x)
    return x


def action_mean(layout: PolicyLayout, params: Params, obs: torch.Tensor) -> torch.Tensor:
    """Return the Gaussian mean, i.e. the deterministic action: ``(..., E, S) -> (..., E, A)``."""
    return mlp_forward(mlp_layers(layout, params, "actor"), obs)


def values(layout: PolicyLayout, params: Params, obs: torch.Tensor) -> torch.Tensor:
    """Return the vector critic, one value per objective: ``(..., E, S) -> (..., E, m)``."""
    return mlp_forward(mlp_layers(layout, params, "critic"), obs)


def initial_theta(layout: PolicyLayout, generator: torch.Generator | None = None,
                  dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """
    Return a fresh policy: orthogonal weights, zero biases, log-std 0 (as the reference).

    Gains: √2 for hidden layers and the critic head (the reference's MOMLPBase), 1 for the mean.
    """
    theta = torch.zeros(layout.n, dtype=dtype)
    params = layout.split(theta)
    gains = {"critic.head.weight": math.sqrt(2.0), "actor.mean.weight": 1.0}
    for name, tensor in params.items():
        if name.endswith("weight"):
            weight = torch.empty(tensor.shape, dtype=dtype)
            torch.nn.init.orthogonal_(weight, gain=gains.get(name, math.sqrt(2.0)),
                                      generator=generator)
            tensor.copy_(weight)
    return theta
