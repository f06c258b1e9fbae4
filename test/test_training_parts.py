"""The trainer's parts in isolation: sampler, GAE, reward scaling, the PPO gradients."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from hypermorl_ros.training.hypernet import Hypernet
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import initial_theta
from hypermorl_ros.training.config import (ConfigError, TrainConfig, from_dict,
                                           training_differences)
from hypermorl_ros.training.ppo import (Batch, ClippedAdamStep, SinglePolicy, minibatches,
                                        ppo_losses, ppo_update)
from hypermorl_ros.core.normalization import normalize_observation
from hypermorl_ros.training.rollout import (Rollout, RolloutCollector, RewardScaler,
                                            compute_returns)
from hypermorl_ros.training.sampler import sample_preferences
from hypermorl_ros.training.scalarization import TchebycheffWeights


def test_sampler_statistics_two_objectives() -> None:
    rng = np.random.default_rng(0)
    samples = np.array([sample_preferences(2, 5, rng) for _ in range(3000)])
    assert samples.shape == (3000, 6, 2)
    np.testing.assert_allclose(samples.sum(-1), 1.0)
    assert (samples >= 0).all()
    # End slots are exactly the vertices about half of the time (spec §4.4) ...
    assert abs((samples[:, 0, 0] == 0.0).mean() - 0.5) < 0.05
    assert abs((samples[:, 5, 0] == 1.0).mean() - 0.5) < 0.05
    # ... and inner slots are uniform within ±0.1 of their grid point.
    for slot in range(1, 5):
        w = samples[:, slot, 0]
        assert w.min() >= slot / 5 - 0.1 - 1e-9 and w.max() <= slot / 5 + 0.1 + 1e-9
        hist, _ = np.histogram(w, bins=4, range=(slot / 5 - 0.1, slot / 5 + 0.1))
        assert hist.min() > 0.8 * hist.mean()


def test_sampler_three_objectives() -> None:
    rng = np.random.default_rng(1)
    samples = np.array([sample_preferences(3, 4, rng) for _ in range(300)])
    assert samples.shape == (300, 15, 3)
    np.testing.assert_allclose(samples.sum(-1), 1.0)
    assert (samples >= -1e-12).all()
    # Every slot stays near its own grid point (cell half-width 1/8 per coordinate, +projection).
    from hypermorl_ros.core.preferences import preference_grid
    grid = preference_grid(3, 4)
    assert np.abs(samples - grid).max() < 0.25


def _rollout(rewards, values, masks, bad_masks) -> Rollout:
    def t(x):
        return torch.tensor(x, dtype=torch.float64).reshape(len(x), 1, 1, -1).squeeze(-1)
    r = torch.tensor(rewards, dtype=torch.float64).reshape(-1, 1, 1, 1)
    v = torch.tensor(values, dtype=torch.float64).reshape(-1, 1, 1, 1)
    T = r.shape[0]
    return Rollout(torch.zeros(T, 1, 1, 1), torch.zeros(T, 1, 1, 1), torch.zeros(T, 1, 1), v, r,
                   t(masks), t(bad_masks), np.zeros((1, 1)))


def test_gae_by_hand_with_termination_and_truncation() -> None:
    gamma, lam = 0.9, 0.5
    # Steps 0-1: an episode that terminates at step 1; step 2 hits the time limit; step 3 runs.
    rollout = _rollout(rewards=[1.0, 2.0, 3.0, 4.0], values=[0.5, 0.4, 0.3, 0.2, 0.1],
                       masks=[1, 1, 0, 0, 1], bad_masks=[1, 1, 1, 0, 1])
    returns = compute_returns(rollout, gamma, lam)[:, 0, 0, 0]
    a3 = 4.0 + gamma * 0.1 - 0.2
    a2 = 0.0                       # truncation: no bootstrap, advantage 0 (proper time limits)
    a1 = 2.0 - 0.4                 # terminal: no bootstrap
    a0 = (1.0 + gamma * 0.4 - 0.5) + gamma * lam * a1
    expected = torch.tensor([a0 + 0.5, a1 + 0.4, a2 + 0.3, a3 + 0.2], dtype=torch.float64)
    torch.testing.assert_close(returns, expected)


def test_reward_scaling_divides_by_return_std() -> None:
    scaler = RewardScaler(num_envs=2, obj_dim=2, gamma=0.5, clip=10.0)
    rewards = np.array([[1.0, 10.0], [1.0, 10.0]])
    for _ in range(50):
        scaled = scaler(rewards, np.array([False, False]))
    # The discounted return converges to r / (1 - γ) = 2r: std shrinks, and both objectives
    # get the same scaled value although their raw scales differ 10x.
    assert scaled[0, 0] == pytest.approx(scaled[0, 1], rel=1e-4)  # (up to the prior var 1)
    scaler(rewards, np.array([True, False]))
    np.testing.assert_array_equal(scaler.discounted[0], 0.0)


def _swimmer_collector(**options) -> tuple[RolloutCollector, list[np.ndarray]]:
    """Return a 2-slot x 2-env Swimmer collector and the list its envs' step results go to."""
    collector = RolloutCollector("MO-Swimmer-v2", PolicyLayout(8, 2, 2), num_slots=2,
                                 envs_per_slot=2, num_steps=16, gamma=0.995, reward_clip=10.0,
                                 seed=0, **options)
    seen, step = [], collector.envs.step

    def recording(actions: np.ndarray):
        result = step(actions)
        seen.append(result.obs.copy())
        return result

    collector.envs.step = recording
    return collector, seen


def _thetas(layout: PolicyLayout, count: int) -> torch.Tensor:
    return initial_theta(layout, torch.Generator().manual_seed(1)).repeat(count, 1)


@pytest.mark.parametrize("statistics", ["per-slot", "per-slot-normalized"])
def test_per_slot_statistics_are_the_reference_collectors(statistics: str) -> None:
    """
    Each slot normalizes with its own copy; the shared set takes in the iteration afterwards.

    The expected values are rebuilt here step by step from the observations the envs returned:
    slot k's copy of the shared statistics takes in slot k's rows at each step, and the shared
    set then takes in every row, raw or (the reference's bug) as normalized.
    """
    collector, seen = _swimmer_collector(statistics=statistics)
    prior = copy.deepcopy(collector.obs_rms)
    rollout = collector.collect(_thetas(collector.layout, 2), torch.Generator().manual_seed(0))
    copies = [copy.deepcopy(prior) for _ in range(2)]
    normalized = []
    for raw in seen:
        rows = []
        for k, rms in enumerate(copies):
            rms.update(raw[2 * k:2 * k + 2])
            rows.append(normalize_observation(raw[2 * k:2 * k + 2], rms.mean, rms.var))
        normalized.append(np.concatenate(rows))
    # What the policy saw from step 1 on is each slot's own normalization, bit for bit.
    np.testing.assert_array_equal(rollout.obs[1:].reshape(15, 4, 8).numpy(),
                                  np.stack(normalized[:15]))
    assert not np.array_equal(copies[0].mean, copies[1].mean)  # the slots did drift apart
    expected = copy.deepcopy(prior)
    expected.update(np.concatenate(normalized if statistics == "per-slot-normalized" else seen))
    assert collector.obs_rms.count == expected.count == prior.count + 16 * 4
    np.testing.assert_allclose(collector.obs_rms.mean, expected.mean, rtol=1e-12)
    np.testing.assert_allclose(collector.obs_rms.var, expected.var, rtol=1e-12)
    assert collector.rewards.rms.count == pytest.approx(1e-4 + 16 * 4)


@pytest.mark.parametrize("shared", [True, False])
def test_shared_noise_gives_every_slot_the_same_exploration(shared: bool) -> None:
    # Swimmer resets deterministically: equal θ and equal noise keep two slots in lockstep.
    collector, _ = _swimmer_collector(shared_noise=shared)
    rollout = collector.collect(_thetas(collector.layout, 2), torch.Generator().manual_seed(0))
    assert torch.equal(rollout.actions[:, 0], rollout.actions[:, 1]) == shared
    assert torch.equal(rollout.log_probs[:, 0], rollout.log_probs[:, 1]) == shared


def test_tchebycheff_weights_reach_a_concave_front_where_linear_weights_cannot() -> None:
    """
    Gradient ascent on the front J(t) = (t², (1 − t)²), which bends towards the origin.

    ω·J is convex in t, so linear scalarization drives every preference to an end of the
    front; the Tchebycheff weights hold each one inside it, in the preferences' order.
    """
    prefs = np.array([[0.4, 0.6], [0.5, 0.5], [0.6, 0.4]])

    def front(t: np.ndarray) -> np.ndarray:
        return np.stack([t ** 2, (1 - t) ** 2], -1)

    def slope(t: np.ndarray) -> np.ndarray:
        return np.stack([2 * t, -2 * (1 - t)], -1)

    ends = {}
    for name in ("linear", "tchebycheff"):
        t, tchebycheff = np.array([0.45, 0.45, 0.55]), TchebycheffWeights(2, 0.1)
        for _ in range(3000):
            weights = prefs if name == "linear" else tchebycheff(prefs, front(t))
            np.testing.assert_allclose(weights.sum(1), 1.0)
            t = np.clip(t + 0.01 * (weights * slope(t)).sum(-1), 0.0, 1.0)
        ends[name] = t
    np.testing.assert_array_equal(ends["linear"], [0.0, 0.0, 1.0])
    t = ends["tchebycheff"]
    assert 0.1 < t[0] < t[1] < t[2] < 0.9
    # An end preference keeps its one objective, as ω does.
    np.testing.assert_array_equal(tchebycheff(np.array([[1.0, 0.0]]), front(t[:1])), [[1, 0]])
    restored = TchebycheffWeights(2, 0.1)
    restored.load_state_dict(tchebycheff.state_dict())
    np.testing.assert_array_equal(restored.best, tchebycheff.best)


def test_hypernet_gradient_is_the_average_of_per_preference_gradients() -> None:
    """Backprop of mean_k L_k(θ(ω_k)) equals the reference's surrogate Σ_k g_k·θ(ω_k) / K."""
    torch.manual_seed(0)
    layout = PolicyLayout(5, 2, 2, hidden=(8, 8))
    hypernet = Hypernet(2, layout.n, d=4, hidden=(16, 16))
    with torch.no_grad():
        hypernet.b.copy_(initial_theta(layout))
        hypernet.W.normal_(0.0, 0.05)
    K, B = 3, 16
    prefs = torch.tensor([[0.0, 1.0], [0.3, 0.7], [1.0, 0.0]], dtype=torch.float64)
    d = torch.float64
    batch = Batch(torch.randn(K, B, 5, dtype=d), torch.randn(K, B, 2, dtype=d),
                  torch.randn(K, B, dtype=d) - 2.0, torch.randn(K, B, 2, dtype=d),
                  torch.randn(K, B, 2, dtype=d), torch.randn(K, B, dtype=d))
    kwargs = dict(clip=0.2, value_coef=0.5, entropy_coef=0.01)

    hypernet.zero_grad()
    losses, _ = ppo_losses(layout, hypernet(prefs), batch, **kwargs)
    losses.mean().backward()
    direct = [p.grad.clone() for p in hypernet.parameters()]

    hypernet.zero_grad()
    per_pref = []
    for k in range(K):
        theta = hypernet(prefs[k:k + 1]).detach().requires_grad_()
        one = Batch(*(x[k:k + 1] for x in (batch.obs, batch.actions, batch.log_probs,
                                           batch.values, batch.returns, batch.advantages)))
        loss, _ = ppo_losses(layout, theta, one, **kwargs)
        (grad,) = torch.autograd.grad(loss.sum(), theta)
        per_pref.append(grad)
    surrogate = (torch.cat(per_pref) * hypernet(prefs)).sum() / K
    surrogate.backward()
    for a, p in zip(direct, hypernet.parameters()):
        torch.testing.assert_close(a, p.grad)
    assert any(g.abs().sum() > 0 for g in direct)


def _random_batch(K: int, B: int, S: int, A: int, m: int, dtype=torch.float64) -> Batch:
    r = lambda *shape: torch.randn(*shape, dtype=dtype)  # noqa: E731
    return Batch(r(K, B, S), r(K, B, A), r(K, B) - 2.0, r(K, B, m), r(K, B, m), r(K, B))


def _textbook_losses(layout: PolicyLayout, thetas: torch.Tensor, mb: Batch, clip: float,
                     value_coef: float, entropy_coef: float) -> torch.Tensor:
    """Compute the clipped PPO loss plainly with torch.distributions, for autograd."""
    params = layout.split(thetas)

    def mlp(name: str, head: str) -> torch.Tensor:
        x = mb.obs
        for i in range(len(layout.hidden)):
            x = torch.tanh(x @ params[f"{name}.{i}.weight"].transpose(1, 2)
                           + params[f"{name}.{i}.bias"][:, None])
        return x @ params[f"{head}.weight"].transpose(1, 2) + params[f"{head}.bias"][:, None]

    dist = torch.distributions.Normal(mlp("actor", "actor.mean"),
                                      params["log_std"].exp()[:, None])
    ratio = torch.exp(dist.log_prob(mb.actions).sum(-1) - mb.log_probs)
    policy = -torch.min(ratio * mb.advantages,
                        ratio.clamp(1 - clip, 1 + clip) * mb.advantages).mean(1)
    v = mlp("critic", "critic.head")
    v_clipped = mb.values + (v - mb.values).clamp(-clip, clip)
    value = 0.5 * torch.max((v - mb.returns) ** 2, (v_clipped - mb.returns) ** 2).mean((1, 2))
    return policy + value_coef * value - entropy_coef * dist.entropy().sum(-1)[:, 0]


def test_hand_written_ppo_gradient_equals_autograd_and_finite_differences() -> None:
    """The update's backward pass is the derivative of the textbook loss, clipping included."""
    torch.manual_seed(1)
    layout = PolicyLayout(5, 2, 3, hidden=(8, 6, 7))
    K = 3
    thetas = initial_theta(layout).expand(K, -1).clone()
    thetas += 0.3 * torch.randn_like(thetas)  # ratios far from 1: every clip branch taken
    batch = _random_batch(K, 20, 5, 2, 3)
    kwargs = dict(clip=0.2, value_coef=0.5, entropy_coef=0.01)
    weights = torch.rand(K, dtype=torch.float64)  # unequal weights of the K losses

    a = thetas.clone().requires_grad_()
    losses, diagnostics = ppo_losses(layout, a, batch, **kwargs)
    (losses * weights).sum().backward()
    b = thetas.clone().requires_grad_()
    expected = _textbook_losses(layout, b, batch, **kwargs)
    (expected * weights).sum().backward()
    torch.testing.assert_close(losses, expected, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(a.grad, b.grad, rtol=1e-10, atol=1e-12)
    assert 0.0 < float(diagnostics["clip_fraction"]) < 1.0
    assert torch.autograd.gradcheck(
        lambda t: ppo_losses(layout, t, batch, **kwargs)[0], (thetas.clone().requires_grad_(),))

    # float32 (the update_dtype option) computes the same derivative to its precision.
    c = thetas.float().requires_grad_()
    losses32, _ = ppo_losses(layout, c, batch.to(torch.float32), **kwargs)
    (losses32 * weights.float()).sum().backward()
    assert c.grad.dtype == torch.float32
    torch.testing.assert_close(c.grad.double(), b.grad, rtol=1e-3, atol=1e-5)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("K", [1, 3])
def test_update_calls_the_passes_directly_with_autograds_bits(K: int, dtype) -> None:
    """ppo_update's direct gradient trains the same bits as the loss through autograd."""
    torch.manual_seed(2)
    layout = PolicyLayout(5, 2, 2, hidden=(8, 8))
    theta = initial_theta(layout, dtype=dtype)
    if K == 1:
        net = SinglePolicy(theta)
    else:
        net = Hypernet(2, layout.n, d=4, hidden=(16, 16), dtype=dtype)
        with torch.no_grad():
            net.b.copy_(theta)
    prefs = torch.rand(K, 2, dtype=dtype)
    batch = _random_batch(K, 64, 5, 2, 2, dtype=dtype)
    settings = dict(clip=0.2, value_coef=0.5, entropy_coef=0.01)
    shuffle = dict(epochs=3, num_minibatches=4)
    nets = [net, copy.deepcopy(net)]
    optimizers = [torch.optim.Adam(n.parameters(), lr=3e-3, fused=True) for n in nets]

    stats = ppo_update(nets[0], optimizers[0], prefs, layout, batch, **shuffle, **settings,
                       max_grad_norm=0.5, rng=torch.Generator().manual_seed(3))
    totals = []
    for mb in minibatches(batch, **shuffle, rng=torch.Generator().manual_seed(3)):
        losses, diagnostics = ppo_losses(layout, nets[1](prefs), mb, **settings)
        optimizers[1].zero_grad()
        losses.mean().backward()
        torch.nn.utils.clip_grad_norm_(list(nets[1].parameters()), 0.5)
        optimizers[1].step()
        totals.append(float(diagnostics["approx_kl"]))
    for a, b in zip(*(n.parameters() for n in nets)):
        assert torch.equal(a, b)
    assert not torch.equal(nets[0](prefs), theta.expand(K, -1))  # it did train
    assert stats.approx_kl == sum(totals) / len(totals)


@pytest.mark.parametrize("fused", [True, False])
def test_clipped_adam_step_has_torchs_bits(fused: bool) -> None:
    """The direct clip and Adam step are clip_grad_norm_ and Adam.step(), bit for bit."""
    torch.manual_seed(4)
    nets = [torch.nn.Sequential(torch.nn.Linear(6, 5), torch.nn.Tanh(), torch.nn.Linear(5, 3))]
    nets.append(copy.deepcopy(nets[0]))
    optimizers = [torch.optim.Adam(n.parameters(), lr=1e-2, eps=1e-5, fused=fused)
                  for n in nets]
    ours = ClippedAdamStep(optimizers[0], max_grad_norm=0.5)
    assert ours.direct == fused  # (unfused: torch's own path, which must agree as well)
    clipped = []
    for i in range(6):
        x, scale = torch.randn(16, 6), 1e-4 if i % 2 else 10.0  # 1e-4: the norm stays < 0.5
        for net in nets:
            net.zero_grad(set_to_none=True)
            (scale * net(x).square().sum()).backward()
        norm = torch.nn.utils.clip_grad_norm_(list(nets[1].parameters()), 0.5)
        clipped.append(bool(norm > 0.5))
        optimizers[1].step()
        ours()
        for a, b in zip(nets[0].parameters(), nets[1].parameters()):
            assert torch.equal(a, b) and torch.equal(a.grad, b.grad)
    assert True in clipped and False in clipped
    state = [optimizers[0].state[p] for p in nets[0].parameters()]
    assert all(int(s["step"]) == 6 for s in state)


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="unknown option"):
        from_dict({"env_id": "MO-Hopper-v2", "learning_rate": 1.0})
    with pytest.raises(ConfigError, match="must be a number"):
        from_dict({"total_steps": "lots"})
    with pytest.raises(ConfigError, match="update_dtype must be one of float64, float32"):
        TrainConfig(env_id="x", total_steps=10**7, update_dtype="half").validate(obj_dim=2)
    with pytest.raises(ConfigError, match="scalarization must be one of linear, tchebycheff"):
        TrainConfig(env_id="x", total_steps=10**7, scalarization="pd").validate(obj_dim=2)
    with pytest.raises(ConfigError, match="eval_num_prefs: 2 preferences do not form a 3-obj"):
        TrainConfig(env_id="x", total_steps=10**8, eval_num_prefs=2).validate(obj_dim=3)
    with pytest.raises(ConfigError, match="psl_statistics must be one of shared, per-slot"):
        TrainConfig(env_id="x", total_steps=10**7, psl_statistics="own").validate(obj_dim=2)
    # Values no run can train with are refused where a config is built, not mid-run.
    for change, message in [({"gamma": 1.5}, r"gamma must be in \(0, 1\], not 1.5"),
                            ({"warmup_fraction": 1}, r"warmup_fraction must be in \[0, 1\)"),
                            ({"psl_lr": float("inf")}, r"psl_lr must be in \(0, inf\)"),
                            ({"seed": -1}, r"seed must be in \[0, "),
                            ({"seed": 2**64}, r"seed must be in \[0, "),
                            ({"num_minibatches": 0}, r"num_minibatches must be in \[1, inf\)"),
                            ({"policy_hidden": []}, "policy_hidden needs at least one layer"),
                            ({"hypernet_hidden": [128, 0]}, "list of positive layer widths")]:
        with pytest.raises(ConfigError, match=message):
            from_dict({"env_id": "MO-Hopper-v2", **change})
    assert from_dict({"seed": 2**64 - 1, "warmup_fraction": 0, "entropy_coef": 0}).seed == \
        2**64 - 1
    # A checkpoint's config from before an option existed trained with its default.
    current = TrainConfig(env_id="x").to_dict()
    older = {k: v for k, v in current.items() if k != "update_dtype"}
    assert training_differences(older, current) == []
    assert training_differences(older, {**current, "update_dtype": "float32"}) == \
        ["update_dtype"]
    config = TrainConfig(env_id="MO-Hopper-v2", total_steps=10_000)
    with pytest.raises(ConfigError, match="too small for one"):
        config.validate(obj_dim=2)
    assert TrainConfig(env_id="x", total_steps=48_000_000).iterations(2) == (878, 830)
    assert TrainConfig(env_id="x", total_steps=120_000_000, pref_splits=4).iterations(3) == \
        (2197, 830)
