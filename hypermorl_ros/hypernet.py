"""The Hyper-MORL hypernet: θ(ω) = f_μ(ω)·W + b (spec §3).

f_μ is a small MLP from the preference simplex to a d-dimensional code (d = 10); the linear map
W (d x n) with bias b then produces every parameter of the policy, critic and log-std included.
With W = 0 and b = a trained policy (Bias-HyperInit) every preference starts from that policy.
"""

from __future__ import annotations

import torch
from torch import nn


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
