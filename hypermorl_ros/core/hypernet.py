"""
The Hyper-MORL hypernet's weights and the one θ(ω) generation: θ(ω) = f_μ(ω)·W + b (paper §3.2).

f_μ is a small MLP from the preference simplex to a d-dimensional code (d = 10); the linear map
W (d x n) with bias b then produces every parameter of the policy, critic and log-std included.
With W = 0 and b = a trained policy (Bias-HyperInit, paper §3.3) every preference starts from
that policy.

:class:`HypernetWeights` holds them as numpy arrays and :meth:`HypernetWeights.generate` is the
θ(ω) everything that scores or serves a policy uses (evaluation, the ROS controller, the demo,
the pictures, the ONNX export's check): CPU-independent arithmetic (:mod:`reproducible`), so
the same preference gives the same θ bit for bit on any x86-64 machine, alone or in a batch.
Training differentiates through the torch module of the same layout
(:class:`hypermorl_ros.training.hypernet.Hypernet`), which converts to and from these weights;
serving needs no torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hypermorl_ros.core import reproducible

# Preferences per chunk in generate(): bounds the (d, chunk, n) product array to ~64 MB.
_GENERATE_ELEMENTS = 8_000_000


@dataclass(frozen=True, eq=False)  # (arrays: identity, not ==)
class HypernetWeights:
    """
    f_μ's linear layers (weight ``(out, in)``, bias) with ReLU between them, then W and b.

    ``state_dict`` names them as the torch module does (``pref_mlp.0.weight``, ..., ``W``,
    ``b``): the model file's tensor names.
    """

    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    W: np.ndarray
    b: np.ndarray

    @property
    def obj_dim(self) -> int:
        return int(self.layers[0][0].shape[1])

    @property
    def d(self) -> int:
        return int(self.W.shape[0])

    @property
    def n(self) -> int:
        return int(self.W.shape[1])

    @property
    def hidden(self) -> tuple[int, ...]:
        return tuple(int(weight.shape[0]) for weight, _ in self.layers[:-1])

    @property
    def num_parameters(self) -> int:
        return int(sum(w.size + b.size for w, b in self.layers) + self.W.size + self.b.size)

    @staticmethod
    def shapes(obj_dim: int, n: int, d: int, hidden: tuple[int, ...]) -> dict[str, tuple]:
        """Return the ``state_dict`` names and shapes of a hypernet of this size."""
        shapes, fan_in = {}, obj_dim
        for i, width in enumerate((*hidden, d)):
            shapes[f"pref_mlp.{2 * i}.weight"] = (width, fan_in)
            shapes[f"pref_mlp.{2 * i}.bias"] = (width,)
            fan_in = width
        return {**shapes, "W": (d, n), "b": (n,)}

    @classmethod
    def from_state_dict(cls, state: dict[str, np.ndarray]) -> "HypernetWeights":
        """Build from ``state_dict``-named float64 arrays (checked by the model file's reader)."""
        count = len([k for k in state if k.startswith("pref_mlp.") and k.endswith(".weight")])
        layers = tuple((np.asarray(state[f"pref_mlp.{2 * i}.weight"], dtype=np.float64),
                        np.asarray(state[f"pref_mlp.{2 * i}.bias"], dtype=np.float64))
                       for i in range(count))
        return cls(layers, np.asarray(state["W"], dtype=np.float64),
                   np.asarray(state["b"], dtype=np.float64))

    def state_dict(self) -> dict[str, np.ndarray]:
        state = {}
        for i, (weight, bias) in enumerate(self.layers):
            state[f"pref_mlp.{2 * i}.weight"], state[f"pref_mlp.{2 * i}.bias"] = weight, bias
        return {**state, "W": self.W, "b": self.b}

    def generate(self, preferences: np.ndarray) -> np.ndarray:
        """θ(ω) for each preference, reproducibly: ``(P, m) -> (P, n)`` (or ``(m,) -> (n,)``)."""
        prefs = np.asarray(preferences, dtype=np.float64)
        if prefs.ndim == 1:
            return self.generate(prefs[None])[0]
        layers = [(weight.T, bias) for weight, bias in self.layers]
        chunk = max(1, _GENERATE_ELEMENTS // (self.d * self.n))
        thetas = np.empty((len(prefs), self.n))
        for start in range(0, len(prefs), chunk):
            x = prefs[start:start + chunk]
            for i, (weight_t, bias) in enumerate(layers):
                x = reproducible.linear(x, weight_t, bias)
                if i < len(layers) - 1:
                    x = reproducible.relu(x)
            thetas[start:start + chunk] = reproducible.linear(x, self.W, self.b)
        return thetas
