"""The policy network as a function of θ, and the hypernet that generates θ."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from hypermorl_ros.core import reproducible
from hypermorl_ros.training.hypernet import Hypernet
from hypermorl_ros.core.policy import DeterministicActor, PolicyLayout
from hypermorl_ros.training.policy_net import action_mean, initial_theta, values

# Spec §2.2: n per problem, and the hypernet's trainable parameters for d = 10.
N = {(8, 2, 2): 9734, (17, 6, 2): 11150, (27, 8, 2): 12562, (11, 3, 2): 10184,
     (11, 3, 3): 10249, (376, 17, 2): 57828}


@pytest.mark.parametrize("dims", sorted(N))
def test_parameter_counts(dims: tuple[int, int, int]) -> None:
    layout = PolicyLayout(*dims)
    assert layout.n == N[dims]
    m = dims[2]
    hypernet = Hypernet(m, layout.n, d=10)
    expected = (18_186 if m == 2 else 18_314) + 11 * layout.n
    assert sum(p.numel() for p in hypernet.parameters()) == expected


def _reference_forward(layout: PolicyLayout, theta: torch.Tensor, obs: torch.Tensor):
    """Return the same network written with nn.Linear layers, for one θ."""
    p = layout.split(theta)

    def linear(name, x):
        layer = torch.nn.Linear(p[f"{name}.weight"].shape[1], p[f"{name}.weight"].shape[0],
                                dtype=torch.float64)
        with torch.no_grad():
            layer.weight.copy_(p[f"{name}.weight"])
            layer.bias.copy_(p[f"{name}.bias"])
        return layer(x)

    a = torch.tanh(linear("actor.1", torch.tanh(linear("actor.0", obs))))
    c = torch.tanh(linear("critic.1", torch.tanh(linear("critic.0", obs))))
    return linear("actor.mean", a), linear("critic.head", c)


def test_batched_forward_equals_one_theta_at_a_time() -> None:
    layout = PolicyLayout(11, 3, 2)
    g = torch.Generator().manual_seed(0)
    thetas = torch.randn(5, layout.n, generator=g, dtype=torch.float64) * 0.1
    obs = torch.randn(5, 7, 11, generator=g, dtype=torch.float64)
    params = layout.split(thetas)
    mean, value = action_mean(layout, params, obs), values(layout, params, obs)
    assert mean.shape == (5, 7, 3) and value.shape == (5, 7, 2)
    for k in range(5):
        ref_mean, ref_value = _reference_forward(layout, thetas[k], obs[k])
        torch.testing.assert_close(mean[k], ref_mean)
        torch.testing.assert_close(value[k], ref_value)


def test_initialisation_is_orthogonal_with_the_reference_gains() -> None:
    layout = PolicyLayout(17, 6, 2)
    params = layout.split(initial_theta(layout, torch.Generator().manual_seed(0)))
    w = params["actor.1.weight"]
    torch.testing.assert_close(w @ w.T, 2.0 * torch.eye(64, dtype=torch.float64))
    mean = params["actor.mean.weight"]  # 6 x 64: orthonormal rows, gain 1
    torch.testing.assert_close(mean @ mean.T, torch.eye(6, dtype=torch.float64))
    head = params["critic.head.weight"]
    torch.testing.assert_close(head @ head.T, 2.0 * torch.eye(2, dtype=torch.float64))
    for name, tensor in params.items():
        if name.endswith("bias") or name == "log_std":
            assert torch.count_nonzero(tensor) == 0


def test_hypernet_is_linear_in_its_code() -> None:
    hypernet = Hypernet(2, 50, d=10)
    with torch.no_grad():
        hypernet.b.copy_(torch.arange(50, dtype=torch.float64))
    prefs = torch.tensor([[0.2, 0.8], [1.0, 0.0]], dtype=torch.float64)
    # W = 0 (Bias-HyperInit): every preference gets b.
    torch.testing.assert_close(hypernet(prefs), hypernet.b.expand(2, 50))
    with torch.no_grad():
        hypernet.W.normal_()
    code = hypernet.pref_mlp(prefs)
    torch.testing.assert_close(hypernet(prefs), code @ hypernet.W + hypernet.b)
    assert math.prod(hypernet(prefs).shape) == 100


def test_deterministic_actor_is_the_torch_action_mean_to_round_off() -> None:
    """The reproducible forward (evaluation, controller) is the training network's mean."""
    layout = PolicyLayout(17, 6, 2)
    g = torch.Generator().manual_seed(2)
    thetas = torch.stack([initial_theta(layout, g) for _ in range(4)])
    thetas += 0.05 * torch.randn(thetas.shape, generator=g, dtype=torch.float64)
    obs = torch.randn(4, 17, generator=g, dtype=torch.float64)
    expected = action_mean(layout, layout.split(thetas), obs[:, None, :])[:, 0, :].numpy()
    actor = DeterministicActor(layout, thetas.numpy())
    np.testing.assert_allclose(actor(obs.numpy()), expected, rtol=0, atol=1e-12)
    # Row i's action does not depend on which other rows are computed with it.
    for i in range(4):
        alone = DeterministicActor(layout, thetas[i:i + 1].numpy())(obs[i:i + 1].numpy())
        assert np.array_equal(alone[0], actor(obs.numpy())[i])


def test_generate_is_the_hypernet_forward_to_round_off() -> None:
    hypernet = Hypernet(3, 70, d=4, hidden=(16, 16))
    with torch.no_grad():
        hypernet.W.normal_()
        hypernet.b.normal_()
    prefs = torch.tensor([[0.2, 0.5, 0.3], [1.0, 0.0, 0.0]], dtype=torch.float64)
    np.testing.assert_allclose(hypernet.generate(prefs.numpy()),
                               hypernet(prefs).detach().numpy(), rtol=0, atol=1e-12)


def test_fixed_order_sum_is_exact_addition_in_a_fixed_tree() -> None:
    t = np.random.default_rng(0).normal(size=8) * 10.0 ** np.arange(8)
    tree = ((t[0] + t[4]) + (t[2] + t[6])) + ((t[1] + t[5]) + (t[3] + t[7]))
    assert reproducible.fixed_order_sum(t.copy()) == tree  # bit for bit, in this order
    for n in range(1, 40):
        values = np.random.default_rng(n).normal(size=(n, 3))
        np.testing.assert_allclose(reproducible.fixed_order_sum(values.copy()), values.sum(0))
