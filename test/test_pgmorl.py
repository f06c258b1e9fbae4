"""PG-MORL from MORL-Baselines: its policies, converted, act exactly as they do there."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hypermorl_ros.analysis.pgmorl import archive_thetas, schedule
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import action_mean, values


def test_schedule_keeps_the_paper_proportions() -> None:
    per_iteration = 6 * 4 * 2048
    assert schedule("MO-Swimmer-v2", 244 * per_iteration, 6) == (40, 10)  # the paper's budget
    assert schedule("MO-Swimmer-v2", 24 * per_iteration, 6) == (4, 1)
    with pytest.raises(ValueError, match="less than two PGMORL iterations"):
        schedule("MO-Swimmer-v2", per_iteration, 6)


def test_archived_policy_converts_with_its_own_normalization() -> None:
    pytest.importorskip("morl_baselines", reason="the pgmorl extra is not installed")
    import mo_gymnasium
    from morl_baselines.single_policy.ser.mo_ppo import MOPPO, MOPPONet, make_env

    from hypermorl_ros.envs import register_problems
    from hypermorl_ros.analysis.pgmorl import _normalizer_stats

    register_problems()
    env_id = "hypermorl_ros/MO-Swimmer-v2"
    envs = mo_gymnasium.wrappers.vector.MOSyncVectorEnv(
        [make_env(env_id, seed, seed, "test", 0.995) for seed in range(2)])
    envs.reset(seed=0)
    for _ in range(50):  # give the NormalizeObservation wrappers real statistics
        envs.step(envs.action_space.sample())
    torch.manual_seed(0)
    networks = MOPPONet((8,), (2,), 2, [64, 64])
    with torch.no_grad():
        networks.actor_logstd.fill_(-0.5)
    agent = MOPPO(0, networks, np.array([0.5, 0.5]), envs, device="cpu", seed=0)

    layout = PolicyLayout(8, 2, 2)
    thetas, means, variances = archive_thetas([agent], layout)
    stats = _normalizer_stats(envs)
    np.testing.assert_allclose(means[0], stats.mean)
    assert not np.allclose(means[0], 0.0) and stats.count > 100

    obs = np.random.default_rng(0).normal(size=(5, 8))
    params = layout.split(torch.as_tensor(thetas[0]))
    ours = action_mean(layout, params, torch.as_tensor(obs)[None])[0]
    with torch.no_grad():
        theirs = networks.actor_mean(torch.as_tensor(obs, dtype=torch.float32))
        their_values = networks.critic(torch.as_tensor(obs, dtype=torch.float32))
    np.testing.assert_allclose(ours.numpy(), theirs.numpy(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(values(layout, params, torch.as_tensor(obs)[None])[0].numpy(),
                               their_values.numpy(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(params["log_std"].numpy(), -0.5)
    envs.close()
