"""
The policy network of Hyper-MORL as a function of a flat parameter vector θ.

The hypernet generates θ, so the policy is not an ``nn.Module`` with its own parameters: it is
a layout of θ (:class:`PolicyLayout`) and functions of ``(θ, obs)``.  The torch functions of
training (:mod:`hypermorl_ros.training.policy_net`) run the θ of K preferences against their
own observations in one call (``theta: (K, n)``, ``obs: (K, E, S)``).  Wherever a policy is
scored or served (evaluation, the ROS controller, the demo) :class:`DeterministicActor`
computes its action with :mod:`hypermorl_ros.core.reproducible`'s arithmetic, whose bits do
not depend on the CPU; this module needs numpy only.

Architecture (the reference implementation's MOMLPBase): a 2x64 tanh actor with a linear mean
head, a separate 2x64 tanh critic with one value per objective, and a state-independent log-
std.  The order of θ is the reference implementation's ``named_parameters()`` order, so its
checkpoints import without reshuffling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from hypermorl_ros.core import reproducible


@dataclass(frozen=True)
class PolicyLayout:
    """Where each weight lives inside θ.  Weights are (out, in), flattened row-major."""

    obs_dim: int
    act_dim: int
    obj_dim: int
    hidden: tuple[int, ...] = (64, 64)

    @cached_property
    def entries(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        entries: list[tuple[str, tuple[int, ...]]] = []
        for trunk in ("actor", "critic"):
            fan_in = self.obs_dim
            for i, width in enumerate(self.hidden):
                entries += [(f"{trunk}.{i}.weight", (width, fan_in)),
                            (f"{trunk}.{i}.bias", (width,))]
                fan_in = width
        last = self.hidden[-1]
        entries += [
            ("critic.head.weight", (self.obj_dim, last)),
            ("critic.head.bias", (self.obj_dim,)),
            ("actor.mean.weight", (self.act_dim, last)),
            ("actor.mean.bias", (self.act_dim,)),
            ("log_std", (self.act_dim,)),
        ]
        return tuple(entries)

    @cached_property
    def n(self) -> int:
        """Return the number of policy parameters the hypernet generates (all of them)."""
        return sum(math.prod(shape) for _, shape in self.entries)

    @cached_property
    def sizes(self) -> tuple[int, ...]:
        return tuple(math.prod(shape) for _, shape in self.entries)

    def split(self, theta: Any) -> dict[str, Any]:
        """Split θ ``(..., n)`` (torch or numpy) into named views ``(..., *entry_shape)``."""
        if theta.shape[-1] != self.n:
            raise ValueError(f"theta has {theta.shape[-1]} entries, the layout needs {self.n}")
        batch = tuple(theta.shape[:-1])
        parts, start = {}, 0
        for (name, shape), size in zip(self.entries, self.sizes):
            parts[name] = theta[..., start:start + size].reshape(*batch, *shape)
            start += size
        return parts

    def to_dict(self) -> dict:
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "obj_dim": self.obj_dim,
                "hidden": list(self.hidden)}


class DeterministicActor:
    """
    The deterministic action (the Gaussian mean) of P policies, reproducible bit for bit.

    Built once per set of θ (evaluation: per grid chunk; the controller: per preference), it
    holds the actor's weights transposed for :func:`reproducible.linear`.  Rows never mix, so
    row i's action is the same whichever other policies are computed with it.
    """

    def __init__(self, layout: PolicyLayout, thetas: np.ndarray):
        thetas = np.asarray(thetas, dtype=np.float64)
        if thetas.ndim != 2:
            raise ValueError(f"thetas must be (P, n), got shape {thetas.shape}")
        params = layout.split(thetas)
        names = [f"actor.{i}" for i in range(len(layout.hidden))] + ["actor.mean"]
        self.layers = [(np.ascontiguousarray(params[f"{name}.weight"].transpose(2, 0, 1)),
                        np.ascontiguousarray(params[f"{name}.bias"])) for name in names]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Map normalized observations ``(P, S)`` to actions ``(P, A)``."""
        x = np.asarray(obs, dtype=np.float64)
        for weight_t, bias in self.layers[:-1]:
            x = reproducible.tanh(reproducible.linear(x, weight_t, bias))
        weight_t, bias = self.layers[-1]
        return reproducible.linear(x, weight_t, bias)
