"""Preference grids, hypervolume and sparsity against hand-computed values, batched rollouts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hypermorl_ros.envs import make_env
from hypermorl_ros.evaluation import (evaluate_thetas, evaluation_preferences, hypervolume,
                                      pareto_front, rollout_deterministic, sparsity)
from hypermorl_ros.normalization import RunningMeanStd, normalize_observation
from hypermorl_ros.policy import PolicyLayout, action_mean, initial_theta


def test_grids() -> None:
    two = evaluation_preferences(2)
    assert two.shape == (200, 2)
    np.testing.assert_allclose(two[0], [0.0, 1.0])
    np.testing.assert_allclose(two[1], [1 / 199, 198 / 199])
    three = evaluation_preferences(3)
    assert three.shape == (406, 3)
    np.testing.assert_allclose(three.sum(1), 1.0)
    assert evaluation_preferences(3, 20100).shape == (20100, 3)
    with pytest.raises(ValueError, match="triangular|do not form"):
        evaluation_preferences(3, 400)


def test_hypervolume_2d_by_hand() -> None:
    points = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [1.0, 1.0], [-1.0, 5.0]])
    # Staircase: 1*3 + (2-1)*2 + (3-2)*1 = 6; (1,1) is dominated, (-1,5) is negative.
    assert hypervolume(points) == pytest.approx(6.0)
    assert hypervolume(points, ref=[0.5, 0.5]) == pytest.approx(
        0.5 * 2.5 + 1.0 * 1.5 + 1.0 * 0.5)
    assert len(pareto_front(points)) == 4


def test_hypervolume_3d_by_hand() -> None:
    points = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0], [1.0, 1.0, 2.0]])
    # Union of three 2x1x1 boxes overlapping in the unit cube: 3*2 - 3*1 + 1 = 4.
    assert hypervolume(points) == pytest.approx(4.0)
    assert hypervolume(np.array([[1.0, 2.0, 3.0]])) == pytest.approx(6.0)


def test_empty_front_warns_and_is_zero() -> None:
    with pytest.warns(UserWarning, match="empty front"):
        assert hypervolume(np.array([[-1.0, 2.0], [3.0, -0.5]])) == 0.0


def test_sparsity_by_hand() -> None:
    points = np.array([[0.0, 4.0], [1.0, 2.0], [3.0, 0.0]])
    # Sorted gaps: objective 1 (1, 2), objective 2 (2, 2): (1 + 4 + 4 + 4) / 2
    assert sparsity(points) == pytest.approx(6.5)
    assert sparsity(points[:1]) == 0.0


def test_running_mean_std_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, (1000, 4))
    rms = RunningMeanStd((4,), count=0.0)
    for chunk in np.split(data, 10):
        rms.update(chunk)
    np.testing.assert_allclose(rms.mean, data.mean(0))
    np.testing.assert_allclose(rms.var, data.var(0))
    assert normalize_observation(np.full(4, 1e9), rms.mean, rms.var).max() == 10.0


def test_lockstep_rollout_equals_a_plain_loop() -> None:
    """The batched evaluator gives exactly what a one-env loop gives, and workers agree."""
    env_id = "MO-Hopper-v2"
    layout = PolicyLayout(11, 3, 2)
    gen = torch.Generator().manual_seed(0)
    thetas = torch.stack([initial_theta(layout, gen) for _ in range(3)]).numpy()
    mean, var = np.zeros(11), np.ones(11)
    batched = rollout_deterministic(env_id, layout, thetas, mean, var)
    env = make_env(env_id)
    for k in range(3):
        obs, _ = env.reset(seed=0)
        params = layout.split(torch.as_tensor(thetas[k]))
        total, steps = np.zeros(2), 0
        while True:
            x = torch.as_tensor(normalize_observation(obs, mean, var))[None]
            action = action_mean(layout, params, x)[0].detach().numpy()
            obs, reward, terminated, truncated, _ = env.step(action)
            total, steps = total + reward, steps + 1
            if terminated or truncated:
                break
        np.testing.assert_allclose(batched.objectives[k], total)
        assert batched.lengths[k] == steps
    many = np.repeat(thetas, 4, axis=0)
    parallel = evaluate_thetas(env_id, layout, many, mean, var, workers=2)
    np.testing.assert_allclose(parallel.objectives, np.repeat(batched.objectives, 4, axis=0))
