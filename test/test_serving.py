"""
The controller's view of the robot is the training env's, for all seven problems.

The controller rebuilds the observation from a joint state (and, for a free root, odometry)
and acts with the reproducible actor; the bridge steps the training env with that command.
So in lockstep the loop is the evaluator's rollout, provided (1) the rebuilt observation is
the env's, and (2) the command is the action the env would take, clamped as the env clamps.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hypermorl_ros.envs import make_env, problem_for
from hypermorl_ros.envs import BUILTIN_PROBLEMS
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.core.policy import DeterministicActor
from hypermorl_ros.core.robot_layout import rotation
from hypermorl_ros.serving.policy_server import PolicyServer

# The free root's linear velocity crosses ROS in the body frame (REP-105 odometry) and is
# rotated back: the only part of the state that does not cross bit for bit.
ROUND_TRIP = {"MO-Ant-v2": 1e-12, "MO-Humanoid-v2": 1e-12}


@pytest.mark.parametrize("problem_id", sorted(BUILTIN_PROBLEMS))
def test_rebuilt_observation_and_command_are_the_envs(problem_id: str,
                                                      untrained_model_file) -> None:
    model = HyperMORLModel.load(untrained_model_file(problem_id))
    server = PolicyServer(model)
    preference = np.full(model.obj_dim, 1.0 / model.obj_dim)
    actor = DeterministicActor(model.layout, model.generate(preference[None]))
    env = make_env(problem_id)
    sim, problem = env.unwrapped, problem_for(problem_id)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    unclamped = 0
    for _ in range(120):
        names = list(server.joints.names)
        positions, velocities, efforts = server.joints.joint_state(sim.data)
        odometry = (server.joints.odometry(sim.data)
                    if server.joints.free_qpos_adr is not None else None)
        rebuilt = server.observation(names, positions, velocities, efforts, odometry)
        tolerance = ROUND_TRIP.get(problem_id, 0.0)
        np.testing.assert_allclose(rebuilt, obs, rtol=0, atol=tolerance)
        command = server.act(names, positions, velocities, efforts, odometry)
        expected = actor(model.normalize(rebuilt)[None])[0]
        if problem.clip_action:
            expected = np.clip(expected, *sim.model.actuator_ctrlrange.T)
        else:
            unclamped += int((np.abs(expected) > sim.model.actuator_ctrlrange[:, 1]).any())
        assert np.array_equal(command, expected)
        # Random actions as well, so that every state region is visited (and Humanoid's
        # commands beyond the control range, which its env scores unclamped).
        action = command if rng.random() < 0.5 else rng.uniform(-2, 2, command.shape)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset(seed=0)
    if not problem.clip_action:
        assert unclamped > 0  # the pass-through was exercised


@pytest.mark.parametrize("problem_id", sorted(BUILTIN_PROBLEMS))
def test_the_recorded_layout_serves_the_bits_of_a_mujoco_state(problem_id: str,
                                                               untrained_model_file) -> None:
    """
    A model file's layout serves what a MuJoCo state of its robot serves, bit for bit.

    The layout (joints, observation coordinates) is how the controller serves without MuJoCo;
    a file without one (written before layouts) is served from a MuJoCo state, as Humanoid's
    is, whose observation reads fields MuJoCo derives.
    """
    model = HyperMORLModel.load(untrained_model_file(problem_id))
    robot = problem_for(problem_id).robot
    assert model.robot_layout.to_record() == robot.layout.to_record()
    assert (model.robot_layout.observation is None) == (problem_id == "MO-Humanoid-v2")
    without = {key: value for key, value in model.robot.items() if key != "layout"}
    servers = PolicyServer(model), PolicyServer(dataclasses.replace(model, robot=without))
    assert isinstance(servers[1].state, mujoco.MjData)
    assert isinstance(servers[0].state, mujoco.MjData) == (problem_id == "MO-Humanoid-v2")
    env = make_env(problem_id)
    sim = env.unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    joints = servers[0].joints
    for _ in range(50):
        state = (list(joints.names), *joints.joint_state(sim.data),
                 joints.odometry(sim.data) if joints.free_qpos_adr is not None else None)
        first, second = (server.act(*state) for server in servers)
        assert np.array_equal(first, second)
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, first.shape))
        if terminated or truncated:
            env.reset(seed=1)


def test_the_root_rotation_is_mujocos_to_rounding() -> None:
    """The free root's rotation (numpy, serving without MuJoCo) is mju_quat2Mat's, normalized."""
    rng = np.random.default_rng(0)
    for quat in [*rng.normal(size=(1000, 4)), np.zeros(4), np.array([2.0, 0, 0, 0])]:
        unit = quat.copy()
        mujoco.mju_normalize4(unit)
        expected = np.zeros(9)
        mujoco.mju_quat2Mat(expected, unit)
        # (a few ulps of 1: MuJoCo's build may fuse multiply-adds, on x86-64 and aarch64 alike)
        np.testing.assert_allclose(rotation(quat).ravel(), expected, rtol=0, atol=1e-14)


def test_humanoid_observation_is_of_the_state_it_reports() -> None:
    """
    Observe Humanoid's inertias and body velocities of the state the env reports.

    mj_step leaves them from the state before its last substep; the env derives them for the
    state it reports, which is what a controller can rebuild.
    """
    env = make_env("MO-Humanoid-v2").unwrapped
    env.reset(seed=0)
    obs, *_ = env.step(np.full(17, 0.3))
    fresh = mujoco.MjData(env.model)
    fresh.qpos[:], fresh.qvel[:], fresh.ctrl[:] = env.data.qpos, env.data.qvel, env.data.ctrl
    mujoco.mj_forward(env.model, fresh)
    assert np.array_equal(obs, problem_for("MO-Humanoid-v2").observe(env.model, fresh))


def test_the_extra_forward_changes_no_trajectory() -> None:
    """
    Leave trajectories unchanged by the env's extra derivation after mj_step.

    It recomputes derived quantities only: a trajectory with it is bit for bit the trajectory
    without it.
    """
    env = make_env("MO-Humanoid-v2").unwrapped
    env.reset(seed=1)
    plain = mujoco.MjData(env.model)
    plain.qpos[:], plain.qvel[:] = env.data.qpos, env.data.qvel
    mujoco.mj_forward(env.model, plain)
    rng = np.random.default_rng(0)
    for _ in range(50):
        action = rng.uniform(-0.4, 0.4, 17)
        env.step(action)
        plain.ctrl[:] = action
        mujoco.mj_step(env.model, plain, nstep=5)
        assert np.array_equal(env.data.qpos, plain.qpos)
        assert np.array_equal(env.data.qvel, plain.qvel)
