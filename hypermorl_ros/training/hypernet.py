"""
The hypernet as a torch module, for training: θ(ω) = f_μ(ω)·W + b (paper §3.2).

The layout is :class:`hypermorl_ros.core.hypernet.HypernetWeights`'s, which every scoring and
serving path uses through its reproducible :meth:`~HypernetWeights.generate`; this module is
the differentiable ``forward`` and converts to those weights (:meth:`weights`).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from hypermorl_ros.core.hypernet import HypernetWeights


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
        # The layers are applied functionally: nn.Module call overhead is most of the cost at
        # this size, and the trainer generates θ for K preferences in every iteration.
        x = preferences
        for layer in self.pref_mlp:
            x = (torch.nn.functional.linear(x, layer.weight, layer.bias)
                 if isinstance(layer, nn.Linear) else torch.relu(x))
        return torch.addmm(self.b, x, self.W) if x.dim() == 2 else x @ self.W + self.b

    @torch.no_grad()
    def weights(self) -> HypernetWeights:
        """Return a float64 copy as :class:`HypernetWeights` (float32 converts exactly)."""
        return HypernetWeights.from_state_dict(
            {k: v.detach().to(torch.float64).numpy().copy() for k, v in self.state_dict().items()})

    def generate(self, preferences: np.ndarray) -> np.ndarray:
        """θ(ω), reproducibly (:meth:`HypernetWeights.generate` of these weights)."""
        return self.weights().generate(preferences)
