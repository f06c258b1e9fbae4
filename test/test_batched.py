"""The batched simulator is the gym env, bit for bit, for all seven problems."""

from __future__ import annotations

import numpy as np
import pytest

from hypermorl_ros.envs import make_env
from hypermorl_ros.envs.batched import BatchedSimulator, make_simulator
from hypermorl_ros.envs import BUILTIN_PROBLEMS

SEEDS = [0, 1, 2]


@pytest.mark.parametrize("problem_id", sorted(BUILTIN_PROBLEMS))
@pytest.mark.parametrize("threads", [1, 2])
def test_trajectories_terminations_and_resets_equal_the_env(problem_id: str,
                                                            threads: int) -> None:
    envs = [make_env(problem_id) for _ in SEEDS]
    sim = BatchedSimulator(problem_id, len(SEEDS), num_threads=threads)
    expected = np.stack([env.reset(seed=s)[0] for env, s in zip(envs, SEEDS)])
    got = np.stack([sim.reset(i, seed=s) for i, s in enumerate(SEEDS)])
    assert np.array_equal(got, expected)
    rng = np.random.default_rng(0)
    low, high = sim.low, sim.high
    ends = 0
    for step in range(520):  # past the 500-step limit of all but Humanoid
        # Beyond the control range at times: the clamp (or Humanoid's lack of one) counts too.
        actions = rng.uniform(1.5 * low, 1.5 * high, (len(SEEDS), len(low)))
        active = np.array([True, step % 3 != 0, True])  # an idle copy must stay put
        obs, objectives, terminated, truncated = sim.step(actions, active)
        for i, env in enumerate(envs):
            if not active[i]:
                continue
            o, r, term, trunc, _ = env.step(actions[i])
            assert np.array_equal(obs[i], o) and np.array_equal(objectives[i], r), (step, i)
            assert (terminated[i], truncated[i]) == (term, trunc), (step, i)
            if term or trunc:
                ends += 1
                assert np.array_equal(sim.reset(i), env.reset()[0])  # the seeded stream goes on
    assert ends > 0
    sim.close()


def test_other_env_ids_get_gym_envs_behind_the_same_interface() -> None:
    """MO-Gymnasium ids train and evaluate as before: gym envs, stepped one after the other."""
    pytest.importorskip("mo_gymnasium")
    sim = make_simulator("mo-hopper-v5", 2)
    env = make_env("mo-hopper-v5")
    assert np.array_equal(sim.reset(0, seed=3), env.reset(seed=3)[0])
    sim.reset(1, seed=4)
    actions = np.zeros((2, 3))
    obs, objectives, terminated, truncated = sim.step(actions, np.array([True, False]))
    o, r, *_ = env.step(actions[0])
    assert np.array_equal(obs[0], o) and np.array_equal(objectives[0], r)
    assert not obs[1].any() and objectives.shape == (2, sim.obj_dim)
    sim.close()
