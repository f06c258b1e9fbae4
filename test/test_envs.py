"""The seven problems behave as the spec says: ids, dimensions, rewards, terminations, resets."""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest

import hypermorl_ros.envs  # noqa: F401  (registers the ids)
from hypermorl_ros.envs import make_env
from hypermorl_ros.envs import BUILTIN_PROBLEMS

# Spec §1.3: S, A, m, frame_skip, dt, T_max
DIMENSIONS = {
    "MO-Swimmer-v2": (8, 2, 2, 4, 0.04, 500),
    "MO-HalfCheetah-v2": (17, 6, 2, 5, 0.05, 500),
    "MO-Walker2d-v2": (17, 6, 2, 4, 0.008, 500),
    "MO-Ant-v2": (27, 8, 2, 5, 0.05, 500),
    "MO-Hopper-v2": (11, 3, 2, 5, 0.01, 500),
    "MO-Hopper-v3": (11, 3, 3, 5, 0.01, 500),
    "MO-Humanoid-v2": (376, 17, 2, 5, 0.015, 1000),
}


@pytest.mark.parametrize("env_id", sorted(DIMENSIONS))
def test_registered_ids_and_dimensions(env_id: str) -> None:
    S, A, m, frame_skip, dt, t_max = DIMENSIONS[env_id]
    env = gymnasium.make(f"hypermorl_ros/{env_id}")
    assert env.spec.max_episode_steps == t_max
    assert env.observation_space.shape == (S,)
    assert env.action_space.shape == (A,)
    assert env.unwrapped.reward_space.shape == (m,)
    assert env.unwrapped.problem.frame_skip == frame_skip
    assert env.unwrapped.dt == pytest.approx(dt)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (S,)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, np.ndarray) and reward.shape == (m,)
    np.testing.assert_array_equal(info["obj"], reward)
    # The observation is the problem's one observation function of (model, data).
    inner = env.unwrapped
    np.testing.assert_array_equal(obs, inner.problem.observe(inner.model, inner.data))


def test_action_bounds() -> None:
    hopper = make_env("MO-Hopper-v2")
    np.testing.assert_array_equal(hopper.action_space.low, [-2, -2, -4])
    np.testing.assert_array_equal(hopper.action_space.high, [2, 2, 4])
    assert make_env("MO-Humanoid-v2").action_space.high[0] == pytest.approx(0.4)


def test_hopper_clips_actions_and_scores_the_clipped_action() -> None:
    env = make_env("MO-Hopper-v2")
    env.reset(seed=0)
    data = env.unwrapped.data
    _, reward, *_ = env.step(np.array([10.0, -10.0, 10.0]))
    np.testing.assert_array_equal(data.ctrl, [2.0, -2.0, 4.0])
    height = data.qpos[1] - 1.25
    assert reward[1] == pytest.approx(12.0 * height + 1.0 - 2e-4 * 24.0)


def test_humanoid_energy_uses_the_unclipped_action() -> None:
    env = make_env("MO-Humanoid-v2")
    env.reset(seed=0)
    action = np.full(17, 1.0)  # beyond +-0.4: MuJoCo clamps the force, data.ctrl keeps 1.0
    _, reward, *_ = env.step(action)
    np.testing.assert_array_equal(env.unwrapped.data.ctrl, action)
    assert reward[1] == pytest.approx(6.0 - 4.0 * 17.0)


def test_swimmer_objectives_by_hand() -> None:
    env = make_env("MO-Swimmer-v2")
    env.reset(seed=0)
    data = env.unwrapped.data
    x_before = data.qpos[0]
    action = np.array([0.5, -0.25])
    _, reward, *_ = env.step(action)
    assert reward[0] == pytest.approx((data.qpos[0] - x_before) / 0.04)
    assert reward[1] == pytest.approx(0.3 - 0.15 * (0.25 + 0.0625))


def test_ant_objectives_use_torso_frame_velocity() -> None:
    env = make_env("MO-Ant-v2")
    env.reset(seed=0)
    model, data = env.unwrapped.model, env.unwrapped.data
    torso = model.body("torso").id
    before = data.xpos[torso, :2].copy()
    action = np.full(8, 0.5)
    _, reward, *_ = env.step(action)
    velocity = (data.xpos[torso, :2] - before) / 0.05
    np.testing.assert_allclose(reward, velocity + 1.0 - 0.5 * 8 * 0.25)


def test_resets_are_deterministic_except_humanoid() -> None:
    for env_id in ("MO-Hopper-v2", "MO-Ant-v2"):
        env = make_env(env_id)
        a, _ = env.reset(seed=1)
        b, _ = env.reset(seed=2)
        np.testing.assert_array_equal(a, b)
    env = make_env("MO-Humanoid-v2")
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    c, _ = env.reset(seed=1)
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    qpos0 = env.unwrapped.model.qpos0
    assert np.abs(env.unwrapped.data.qpos - qpos0).max() <= 0.01


def test_humanoid_cfrc_ext_is_zero_and_others_are_not() -> None:
    env = make_env("MO-Humanoid-v2")
    env.reset(seed=0)
    data = env.unwrapped.data
    for _ in range(200):  # until a foot touches the floor
        obs, *_ = env.step(np.zeros(17))
        if data.ncon > 0:
            break
    assert data.ncon > 0
    np.testing.assert_array_equal(obs[292:], 0.0)
    assert np.abs(obs[45:185]).sum() > 0  # cinert is real
    mujoco.mj_rnePostConstraint(env.unwrapped.model, env.unwrapped.data)
    assert np.abs(env.unwrapped.data.cfrc_ext).sum() > 0  # the zeros are deliberate


def test_half_cheetah_terminates_when_flipped() -> None:
    env = make_env("MO-HalfCheetah-v2")
    env.reset(seed=0)
    data = env.unwrapped.data
    data.qpos[2] = np.deg2rad(60)
    *_, terminated, truncated, _ = env.step(np.zeros(6))
    assert terminated and not truncated


def test_hopper_terminates_on_fall_and_ant_never() -> None:
    env = make_env("MO-Hopper-v2")
    env.reset(seed=0)
    terminated = False
    for _ in range(500):
        _, _, terminated, truncated, _ = env.step(np.zeros(3))
        if terminated or truncated:
            break
    assert terminated  # a passive hopper falls over
    ant = make_env("MO-Ant-v2")
    ant.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, _ = ant.step(np.ones(8))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == 500


def test_unknown_and_mo_gymnasium_ids() -> None:
    with pytest.raises(ValueError, match="unknown problem 'MO-Nope-v0'"):
        make_env("MO-Nope-v0")
    try:
        import mo_gymnasium  # noqa: F401
    except ImportError:
        with pytest.raises(ValueError, match=r"hypermorl_ros\[mo-gymnasium\]"):
            make_env("mo-hopper-v5")
    else:
        env = make_env("mo-hopper-v5")
        _, reward, *_ = env.step(env.action_space.sample()) if env.reset(seed=0) else None
        assert np.asarray(reward).shape == (3,)


def test_all_problems_listed() -> None:
    assert set(BUILTIN_PROBLEMS) == set(DIMENSIONS)
