"""
The Hyper-MORL hypernet: θ(ω) = f_μ(ω)·W + b (paper §3.2).

f_μ is a small MLP from the preference simplex to a d-dimensional code (d = 10); the linear map
W (d x n) with bias b then produces every parameter of the policy, critic and log-std included.
With W = 0 and b = a trained policy (Bias-HyperInit, paper §3.3) every preference starts from
that policy.

Two ways through it: ``forward`` (torch, differentiable) for training, and :meth:`generate`,
the one θ(ω) generation everything that scores or serves a policy uses (evaluation, the ROS
controller, the demo, the pictures): CPU-independent arithmetic (:mod:`reproducible`), so the
same preference gives the same θ bit for bit on any machine, alone or in a batch.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from hypermorl_ros.core import reproducible

# Preferences per chunk in generate(): bounds the (d, chunk, n) product array to ~64 MB.
_GENERATE_ELEMENTS = 8_000_000


class Hypernet(nn.Module):
    """Maps preferences ``(..., m)`` to policy parameter vectors ``(..., n)``."""

    def __init__(self, obj_dim: int, n: int, d: int = 10, hidden: tuple[int, ...] = (128, 128),
                 dtype: torch.dtype = torch.float64):
        super().__init__()
        layers: list[nn.Module] = []
        fan_in = obj_dim
        for width in hidden:
            layers += [nn.Linear(fan_in, width, dtype=dtype), nn.ReLU()]
            fan_in = width
        layers.append(nn.Linear(fan_in, d, dtype=dtype))
        self.pref_mlp = nn.Sequential(*layers)
        self.W = nn.Parameter(torch.zeros(d, n, dtype=dtype))
        self.b = nn.Parameter(torch.zeros(n, dtype=dtype))
        self.obj_dim, self.n, self.d, self.hidden = obj_dim, n, d, tuple(hidden)

    def forward(self, preferences: torch.Tensor) -> torch.Tensor:
        # The layers are applied functionally: a preference change in the ROS controller must
        # be cheap, and nn.Module call overhead is most of the cost at this size.
        x = preferences
        for layer in self.pref_mlp:
            x = (torch.nn.functional.linear(x, layer.weight, layer.bias)
                 if isinstance(layer, nn.Linear) else torch.relu(x))
        return torch.addmm(self.b, x, self.W) if x.dim() == 2 else x @ self.W + self.b

    @torch.no_grad()
    def generate(self, preferences: np.ndarray) -> np.ndarray:
        """θ(ω) for each preference, reproducibly: ``(P, m) -> (P, n)`` (or ``(m,) -> (n,)``)."""
        prefs = np.asarray(preferences, dtype=np.float64)
        if prefs.ndim == 1:
            return self.generate(prefs[None])[0]
        layers = [(layer.weight.detach().numpy().T, layer.bias.detach().numpy())
                  for layer in self.pref_mlp if isinstance(layer, nn.Linear)]
        W, b = self.W.detach().numpy(), self.b.detach().numpy()
        chunk = max(1, _GENERATE_ELEMENTS // (self.d * self.n))
        thetas = np.empty((len(prefs), self.n))
        for start in range(0, len(prefs), chunk):
            x = prefs[start:start + chunk]
            for i, (weight_t, bias) in enumerate(layers):
                x = reproducible.linear(x, weight_t, bias)
                if i < len(layers) - 1:
                    x = reproducible.relu(x)
            thetas[start:start + chunk] = reproducible.linear(x, W, b)
        return thetas
