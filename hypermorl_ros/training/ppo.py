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
from collections.abc import Iterator
from dataclasses import dataclass

import torch
from torch import nn

from hypermorl_ros.core.normalization import EPSILON
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import (Layers, Params, layer_names, mlp_forward,
                                               mlp_layers)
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

    def to(self, dtype: torch.dtype) -> "Batch":
        """Return the batch in ``dtype`` (the same tensors where they already are)."""
        return Batch(*(x.to(dtype) for x in (self.obs, self.actions, self.log_probs,
                                             self.values, self.returns, self.advantages)))


def raw_scale(obj_var: torch.Tensor) -> torch.Tensor:
    """Return the factor that turns scaled rewards, values and returns into raw units."""
    return torch.sqrt(obj_var + EPSILON)


def scalarized_batch(rollout: Rollout, returns: torch.Tensor, weights: torch.Tensor,
                     obj_var: torch.Tensor) -> Batch:
    """
    Scalarize the advantages in raw reward units, normalized jointly over the K preferences.

    ``weights`` ``(K, m)`` are the preferences themselves (linear scalarization) or the
    Tchebycheff gradient's weights (:mod:`hypermorl_ros.training.scalarization`).  Returns and
    values are in scaled units; multiplying by ``sqrt(obj_var + 1e-8)`` undoes the reward
    scaling so that the weights weigh the objectives as the user means them.
    """
    T, K, E = rollout.log_probs.shape
    vector_advantage = (returns - rollout.values[:-1]) * raw_scale(obj_var)  # (T, K, E, m)
    advantage = (vector_advantage * weights[None, :, None, :]).sum(-1)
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


DIAGNOSTICS = ("policy_loss", "value_loss", "approx_kl", "clip_fraction")


@dataclass
class _Views:
    """θ of K preferences laid out for the passes: its named views and each trunk's layers."""

    params: Params
    actor: Layers
    critic: Layers


def _views(layout: PolicyLayout, thetas: torch.Tensor) -> _Views:
    params = layout.split(thetas)
    return _Views(params, mlp_layers(layout, params, "actor"),
                  mlp_layers(layout, params, "critic"))


def ppo_losses(layout: PolicyLayout, thetas: torch.Tensor, minibatch: Batch, *, clip: float,
               value_coef: float, entropy_coef: float
               ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """
    Each preference's PPO loss ``(K,)`` on its own minibatch (tensors shaped (K, b, ...)).

    ``L = −mean(min(ρÂ, clip(ρ)Â)) + value_coef · 0.5·mean(max((V−R)², (V_clip−R)²))
    − entropy_coef · H``, with the value loss averaged over samples and objectives, in scaled
    reward units.  Differentiable in ``thetas``: :class:`_PPOLoss` computes its gradient by
    hand, the derivative autograd would take (``test/test_training_parts.py`` checks the two
    against each other and against finite differences) in fewer, larger tensor operations.
    """
    loss, diagnostics = _PPOLoss.apply(thetas, layout, minibatch, clip, value_coef,
                                       entropy_coef)
    return loss, dict(zip(DIAGNOSTICS, diagnostics))


def _loss_gradient(layout: PolicyLayout, views: _Views, minibatch: Batch, *, clip: float,
                   value_coef: float, entropy_coef: float, loss_weights: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Return the :data:`DIAGNOSTICS` ``(4,)`` and the gradient ``(K, n)`` of ``Σ_k w_k · L_k``.

    ``w`` is ``loss_weights``.  The same forward and backward passes as :func:`ppo_losses`
    followed by autograd's ``backward``, bit for bit, but called directly: :func:`ppo_update`
    runs them 320 times an iteration, and skips autograd's bookkeeping around them (the
    function's context, the graph of the mean, θ split twice).
    """
    with torch.no_grad():
        _, diagnostics, saved = _loss_forward(layout, views, minibatch, clip, value_coef,
                                              entropy_coef)
        return diagnostics, _loss_backward(layout, views, saved, loss_weights)


@dataclass
class _Saved:
    """What the backward pass needs from the forward pass (shapes (K, b, ...))."""

    actor_inputs: list[torch.Tensor]
    critic_inputs: list[torch.Tensor]
    z: torch.Tensor
    inv_std: torch.Tensor
    ratio: torch.Tensor
    advantages: torch.Tensor
    weight: torch.Tensor
    value_direction: torch.Tensor
    value_coef: float
    entropy_coef: float


def _loss_forward(layout: PolicyLayout, views: _Views, mb: Batch, clip: float,
                  value_coef: float, entropy_coef: float
                  ) -> tuple[torch.Tensor, torch.Tensor, _Saved]:
    """Return the K losses, the diagnostics and what :func:`_loss_backward` needs."""
    actor_inputs: list[torch.Tensor] = []
    mean = mlp_forward(views.actor, mb.obs, actor_inputs)
    log_std = views.params["log_std"]                                         # (K, A)
    inv_std = torch.exp(-log_std).unsqueeze(1)
    z = (mb.actions - mean) * inv_std                                         # (K, b, A)
    new_log_probs = (-0.5 * z.square().sum(-1) - log_std.sum(-1, keepdim=True)
                     - 0.5 * layout.act_dim * math.log(2.0 * math.pi))
    ratio = torch.exp(new_log_probs - mb.log_probs)
    clipped_ratio = ratio.clamp(1.0 - clip, 1.0 + clip)
    surrogate, surrogate_clipped = ratio * mb.advantages, clipped_ratio * mb.advantages
    policy_loss = -torch.minimum(surrogate, surrogate_clipped).mean(1)
    # d min(ρÂ, clip(ρ)Â)/dρ = Â·weight: the clip passes the gradient inside its range.
    to_plain = _tie_split(surrogate, surrogate_clipped, smaller=True)
    in_range = (ratio >= 1.0 - clip) & (ratio <= 1.0 + clip)
    weight = to_plain + (1.0 - to_plain) * in_range

    critic_inputs: list[torch.Tensor] = []
    new_values = mlp_forward(views.critic, mb.obs, critic_inputs)
    delta = new_values - mb.values
    delta_clipped = delta.clamp(-clip, clip)
    error, error_clipped = new_values - mb.returns, mb.values + delta_clipped - mb.returns
    squared, squared_clipped = error.square(), error_clipped.square()
    value_loss = 0.5 * torch.maximum(squared, squared_clipped).mean((1, 2))
    # ½ d max(e², e_clip²)/dV, e_clip through the clamp (which passes inside its range).
    to_plain = _tie_split(squared, squared_clipped, smaller=False)
    value_direction = (to_plain * error
                       + (1.0 - to_plain) * (delta.abs() <= clip) * error_clipped)
    entropy = (log_std + 0.5 * math.log(2.0 * math.pi * math.e)).sum(-1)
    loss = policy_loss + value_coef * value_loss - entropy_coef * entropy

    diagnostics = torch.stack([policy_loss.mean(), value_loss.mean(),
                               (mb.log_probs - new_log_probs).mean(),
                               ((ratio - 1.0).abs() > clip).to(ratio.dtype).mean()])
    saved = _Saved(actor_inputs, critic_inputs, z, inv_std, ratio, mb.advantages, weight,
                   value_direction, value_coef, entropy_coef)
    return loss, diagnostics, saved


def _loss_backward(layout: PolicyLayout, views: _Views, saved: _Saved,
                   grad_loss: torch.Tensor) -> torch.Tensor:
    """Return the gradient in θ ``(K, n)`` of ``Σ_k grad_loss_k · L_k``."""
    value_coef, entropy_coef = saved.value_coef, saved.entropy_coef
    z, inv_std, ratio = saved.z, saved.inv_std, saved.ratio
    b = ratio.shape[1]
    g = grad_loss.unsqueeze(1)                                                # (K, 1)

    # Policy: d/dρ of −mean(min(ρÂ, clip(ρ)Â)), then through ρ = exp(log π − log π_old).
    grad_log_prob = -(g / b) * saved.advantages * saved.weight * ratio        # (K, b)
    grad_mean = grad_log_prob.unsqueeze(-1) * z * inv_std                     # (K, b, A)
    grad_log_std = ((grad_log_prob.unsqueeze(-1) * (z.square() - 1.0)).sum(1)
                    - entropy_coef * g)                                       # (K, A)

    # Value: d/dV of value_coef · 0.5·mean(max(e², e_clip²)).
    m = saved.value_direction.shape[2]
    grad_values = g.unsqueeze(-1) * (value_coef / (b * m)) * saved.value_direction

    grads: dict[str, torch.Tensor] = {"log_std": grad_log_std}
    _mlp_backward(views.params, layer_names(layout, "actor"), saved.actor_inputs, grad_mean,
                  grads)
    _mlp_backward(views.params, layer_names(layout, "critic"), saved.critic_inputs, grad_values,
                  grads)
    K = ratio.shape[0]
    return torch.cat([grads[name].reshape(K, -1) for name, _ in layout.entries], 1)


def _mlp_backward(params: Params, names: list[str], inputs: list[torch.Tensor],
                  grad_out: torch.Tensor, grads: dict[str, torch.Tensor]) -> None:
    """Backpropagate ``grad_out`` through :func:`mlp_forward`, filling ``grads`` by name."""
    grad = grad_out
    for i in reversed(range(len(names))):
        grads[f"{names[i]}.weight"] = torch.bmm(grad.transpose(1, 2), inputs[i])
        grads[f"{names[i]}.bias"] = grad.sum(1)
        if i > 0:
            grad = torch.ops.aten.tanh_backward(torch.bmm(grad, params[f"{names[i]}.weight"]),
                                                inputs[i])


class _PPOLoss(torch.autograd.Function):
    """
    :func:`ppo_losses` with a hand-written backward pass.

    The update runs 320 Adam steps of a small batched MLP per iteration, and autograd gives
    every slice of θ, every view and every broadcast its own backward node (each slice's
    gradient a zero-filled θ-sized tensor).  The derivative here is written out once, layer
    by layer, and θ's gradient is one concatenation.  Ties in min/max split the gradient in
    halves, as torch's own ``minimum``/``maximum`` backward does.
    """

    @staticmethod
    def forward(ctx, thetas: torch.Tensor, layout: PolicyLayout, mb: Batch, clip: float,
                value_coef: float, entropy_coef: float):
        ctx.layout, ctx.views = layout, _views(layout, thetas)
        loss, diagnostics, ctx.saved = _loss_forward(layout, ctx.views, mb, clip, value_coef,
                                                     entropy_coef)
        ctx.mark_non_differentiable(diagnostics)
        return loss, diagnostics

    @staticmethod
    def backward(ctx, grad_loss: torch.Tensor, _grad_diagnostics: torch.Tensor):
        grad_thetas = _loss_backward(ctx.layout, ctx.views, ctx.saved, grad_loss)
        return grad_thetas, None, None, None, None, None


def _tie_split(a: torch.Tensor, b: torch.Tensor, *, smaller: bool) -> torch.Tensor:
    """Return the share of min(a, b)'s (or max's) gradient that goes to ``a``: 1, ½ or 0."""
    wins = a < b if smaller else a > b
    return wins.to(a.dtype) + 0.5 * (a == b).to(a.dtype)


def minibatches(batch: Batch, *, epochs: int, num_minibatches: int,
                rng: torch.Generator) -> Iterator[Batch]:
    """
    Yield ``epochs`` x ``num_minibatches`` minibatches ``(K, B // num_minibatches, ...)``.

    Each epoch shuffles every preference's samples into a fresh random order of its own; the
    minibatches are then consecutive slices, so each sample is in at most one minibatch per
    epoch (the last ``B % num_minibatches`` of each order in none).
    """
    K, B = batch.log_probs.shape
    size = B // num_minibatches
    rows = torch.arange(K)[:, None]
    fields = (batch.obs, batch.actions, batch.log_probs, batch.values, batch.returns,
              batch.advantages)
    for _ in range(epochs):
        order = torch.argsort(torch.rand(K, B, generator=rng, dtype=torch.float64), dim=1)
        shuffled = [x[rows, order] for x in fields]
        for i in range(num_minibatches):
            yield Batch(*(x[:, i * size:(i + 1) * size] for x in shuffled))


def ppo_update(generator: nn.Module, optimizer: torch.optim.Optimizer,
               preferences: torch.Tensor, layout: PolicyLayout, batch: Batch, *, epochs: int,
               num_minibatches: int, clip: float, value_coef: float, entropy_coef: float,
               max_grad_norm: float, rng: torch.Generator) -> UpdateStats:
    """``epochs`` x ``num_minibatches`` Adam steps, each on the mean of the K losses."""
    totals = torch.zeros(len(DIAGNOSTICS), dtype=torch.float64)
    K = len(preferences)
    # d mean_k(L_k)/dL_k, computed as the backward pass of mean() computes it.
    loss_weights = torch.ones(K, dtype=batch.advantages.dtype) / K
    step = ClippedAdamStep(optimizer, max_grad_norm)
    # The warm-up's θ is the parameter itself, which Adam changes in place: its views are laid
    # out once, and its gradient is the K = 1 row (what autograd's sum over the row gives).
    leaf = generator.theta if isinstance(generator, SinglePolicy) else None
    views = _views(layout, leaf.detach().unsqueeze(0)) if leaf is not None else None
    for minibatch in minibatches(batch, epochs=epochs, num_minibatches=num_minibatches,
                                 rng=rng):
        thetas = None
        if leaf is None:
            thetas = generator(preferences)
            views = _views(layout, thetas.detach())
        diagnostics, grad_thetas = _loss_gradient(
            layout, views, minibatch, clip=clip, value_coef=value_coef,
            entropy_coef=entropy_coef, loss_weights=loss_weights)
        if thetas is None:
            leaf.grad = grad_thetas[0]
        else:
            optimizer.zero_grad(set_to_none=True)
            thetas.backward(grad_thetas)
        step()
        totals += diagnostics.double()
    means = (totals / (epochs * num_minibatches)).tolist()
    return UpdateStats(**dict(zip(DIAGNOSTICS, means)))


class ClippedAdamStep:
    """
    ``clip_grad_norm_(params, max_norm)`` then a fused ``Adam.step()``, without their Python.

    The same kernels in the same order as torch 2.13's own functions (``_foreach_norm``, the
    norm of the norms, ``_foreach_mul_`` by ``min(max_norm / (norm + 1e-6), 1)``, then
    ``_foreach_add_`` of the steps and ``_fused_adam_``), so the bits are theirs
    (``test/test_training_parts.py`` checks it against them); what is skipped is their Python
    around the kernels: about 0.35 ms of a warm-up Adam step's 2.5 ms on the development
    machine.  The optimizer's state stays the optimizer's, so checkpoints are unchanged.  Any
    optimizer other than the trainer's (fused Adam, one parameter group, no AMSGrad, weight
    decay or maximizing) takes torch's own path.
    """

    def __init__(self, optimizer: torch.optim.Optimizer, max_grad_norm: float):
        self.optimizer, self.max_norm = optimizer, float(max_grad_norm)
        groups = optimizer.param_groups
        self.group = group = groups[0]
        self.params = [p for g in groups for p in g["params"] if p.requires_grad]
        self.direct = (isinstance(optimizer, torch.optim.Adam) and len(groups) == 1
                       and group["fused"]
                       and not (group["amsgrad"] or group["maximize"] or group["weight_decay"]
                                or group["capturable"] or group["differentiable"]
                                or group.get("decoupled_weight_decay")))
        self.state: tuple[list[torch.Tensor], ...] | None = None

    def __call__(self) -> None:
        grads = [p.grad for p in self.params]
        if (not self.direct or any(g is None for g in grads)
                or self.state is None and not self._read_state()):
            nn.utils.clip_grad_norm_(self.params, self.max_norm)
            self.optimizer.step()  # (the first step lays out Adam's state)
            return
        norm = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
        torch._foreach_mul_(grads, torch.clamp(self.max_norm / (norm + 1e-6), max=1.0))
        steps, exp_avgs, exp_avg_sqs = self.state
        torch._foreach_add_(steps, 1)
        beta1, beta2 = self.group["betas"]
        torch._fused_adam_(self.params, grads, exp_avgs, exp_avg_sqs, [], steps,
                           amsgrad=False, lr=self.group["lr"], beta1=beta1, beta2=beta2,
                           weight_decay=0.0, eps=self.group["eps"], maximize=False,
                           grad_scale=None, found_inf=None)

    def _read_state(self) -> bool:
        """Hold the optimizer's state tensors once it has them (they change in place)."""
        states = [self.optimizer.state.get(p) for p in self.params]
        if not all(states):
            return False
        self.state = tuple([state[key] for state in states]
                           for key in ("step", "exp_avg", "exp_avg_sq"))
        return True
