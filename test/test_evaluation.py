"""Preference grids, hypervolume and sparsity against hand-computed values, batched rollouts."""

from __future__ import annotations

import os
import signal
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import pytest
import torch

from hypermorl_ros.envs import make_env
from hypermorl_ros.core.preferences import (covering_grid, evaluation_preferences, grid_size,
                                            preference_grid)
from hypermorl_ros.evaluation.metrics import (expected_utility, hypervolume, pareto_front,
                                              sparsity, widest_gap)
from hypermorl_ros.evaluation.evaluate import (EvaluationPool, evaluate_model, evaluate_thetas,
                                               front_report, rollout_deterministic)
from hypermorl_ros.evaluation.protocols import PROTOCOLS
from hypermorl_ros.core.normalization import RunningMeanStd, normalize_observation
from hypermorl_ros.core.policy import DeterministicActor, PolicyLayout
from hypermorl_ros.training.policy_net import initial_theta
from process_helpers import children, still_running


def test_grids() -> None:
    two = evaluation_preferences(2)
    assert two.shape == (200, 2)
    np.testing.assert_allclose(two[0], [0.0, 1.0])
    np.testing.assert_allclose(two[1], [1 / 199, 198 / 199])
    three = evaluation_preferences(3)
    assert three.shape == (406, 3)
    np.testing.assert_allclose(three.sum(1), 1.0)
    assert evaluation_preferences(3, 20100).shape == (20100, 3)
    with pytest.raises(ValueError, match="400 preferences do not form a 3-objective grid"):
        evaluation_preferences(3, 400)
    assert [grid_size(2, 199), grid_size(3, 27), grid_size(3, 199)] == [200, 406, 20100]
    np.testing.assert_array_equal(covering_grid(3, 6), preference_grid(3, 2))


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


def test_widest_gap_by_hand() -> None:
    """The gap is between front neighbours: dominated points and points below ref don't count."""
    points = np.array([[0.0, 10.0], [1.0, 9.0], [5.0, 6.0], [6.0, 0.0], [2.0, 2.0], [-1.0, 12.0]])
    gap, low, high = widest_gap(points, ref=[-0.5, -0.5])
    assert gap == pytest.approx(37 ** 0.5)
    assert low.tolist() == [5.0, 6.0] and high.tolist() == [6.0, 0.0]
    gap, low, high = widest_gap(points[:3])
    assert gap == 5.0 and low.tolist() == [1.0, 9.0]
    with pytest.raises(ValueError, match="needs 2 objectives"):
        widest_gap(np.ones((3, 3)))
    with pytest.raises(ValueError, match="has no gap"):
        widest_gap(points[:1])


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
        actor = DeterministicActor(layout, thetas[k:k + 1])
        total, steps = np.zeros(2), 0
        while True:
            action = actor(normalize_observation(obs, mean, var)[None])[0]
            obs, reward, terminated, truncated, _ = env.step(action)
            total, steps = total + reward, steps + 1
            if terminated or truncated:
                break
        np.testing.assert_array_equal(batched.objectives[k], total)
        assert batched.lengths[k] == steps
    many = np.repeat(thetas, 4, axis=0)
    parallel = evaluate_thetas(env_id, layout, many, mean, var, workers=2)
    np.testing.assert_array_equal(parallel.objectives, np.repeat(batched.objectives, 4, axis=0))


def test_expected_utility_by_hand() -> None:
    points = np.array([[4.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    weights = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    # best per weight: 4 (first point), 2 (first point: 2 vs 1 vs 1), 2 (second point)
    assert expected_utility(points, weights) == pytest.approx((4 + 2 + 2) / 3)
    assert expected_utility(np.zeros((0, 2)), weights) == 0.0


def test_front_report_with_a_reference_point() -> None:
    points = np.array([[-50.0, 10.0], [10.0, -50.0], [-200.0, 30.0]])
    with pytest.warns(UserWarning, match="empty front"):
        pgmorl = front_report(points, None, PROTOCOLS["pgmorl"])
    assert pgmorl["hv"] == 0.0 and pgmorl["protocol"] == "pgmorl"
    baselines = front_report(points, None, PROTOCOLS["morl-baselines"])
    assert baselines["ref_point"] == [-100.0, -100.0] and baselines["gamma"] == 0.995
    # (-200, 30) lies below the reference in objective 1: two boxes of 50x110 and 110x50,
    # overlapping in 50x50.
    assert baselines["hv"] == pytest.approx(2 * 50 * 110 - 50 * 50)
    with pytest.raises(ValueError, match="needs 2 values"):
        front_report(points, None, PROTOCOLS["pgmorl"], ref_point=[0.0])


def test_per_policy_statistics_and_discounting() -> None:
    """An archive of separate policies: each θ with its own normalization, as one call."""
    env_id, layout = "MO-Swimmer-v2", PolicyLayout(8, 2, 2)
    gen = torch.Generator().manual_seed(1)
    thetas = torch.stack([initial_theta(layout, gen) for _ in range(2)]).numpy()
    means = np.array([np.zeros(8), np.full(8, 0.3)])
    variances = np.array([np.ones(8), np.full(8, 2.0)])
    together = rollout_deterministic(env_id, layout, thetas, means, variances)
    for k in range(2):
        alone = rollout_deterministic(env_id, layout, thetas[k:k + 1], means[k], variances[k])
        np.testing.assert_allclose(together.objectives[k], alone.objectives[0])
    discounted = rollout_deterministic(env_id, layout, thetas, means, variances, gamma=0.9)
    # Swimmer's energy objective is positive at every step, so discounting shrinks it.
    assert (discounted.objectives[:, 1] < together.objectives[:, 1]).all()
    parallel = evaluate_thetas(env_id, layout, np.repeat(thetas, 4, axis=0),
                               np.repeat(means, 4, axis=0), np.repeat(variances, 4, axis=0),
                               workers=2)
    np.testing.assert_allclose(parallel.objectives, np.repeat(together.objectives, 4, axis=0))


def test_evaluate_model_reports_protocol_and_sizes(hopper_model) -> None:

    model = hopper_model
    report = evaluate_model(model, num_prefs=4, workers=1, protocol="morl-baselines",
                            gamma=0.99)
    assert report["protocol"] == "morl-baselines" and report["gamma"] == 0.99
    sizes = report["num_parameters"]
    assert sizes["policy"] == model.layout.n
    assert sizes["hypernet"] == model.hypernet.num_parameters
    assert sizes["separate_policies_for_the_front"] == (model.layout.n
                                                        * report["num_nondominated"])
    assert {"hv", "sparsity", "eu", "seed", "preferences", "objectives"} <= set(report)


def test_a_worker_killed_while_the_pool_starts_stops_every_worker() -> None:
    """
    Every worker starts in the first submit, so one killed then leaves none running.

    Started one per submit, the second worker could start after the first one's death had
    broken the pool: nothing stopped it, and the process waited for it at exit for ever.
    """
    others = set(children(os.getpid(), "spawn_main"))  # (any other test's pool)
    pool = EvaluationPool(2)
    pidfds: list[int] = []
    try:
        future = pool.submit(os.getpid)
        started = set(children(os.getpid(), "spawn_main")) - others
        pidfds = [os.pidfd_open(pid) for pid in started]
        assert len(pidfds) == 2  # (both, before the pool watches either)
        signal.pidfd_send_signal(pidfds[0], signal.SIGKILL)
        with pytest.raises(BrokenProcessPool):
            future.result(timeout=60)
            pool.submit(os.getpid).result(timeout=60)
    finally:
        pool.shutdown()
    assert not still_running(pidfds, 10)
    for pidfd in pidfds:
        os.close(pidfd)
