"""
The seven multi-objective problems of the PGMORL benchmark, one :class:`Problem` each.

A problem is pure data plus small functions of ``(model, data)``: how the policy observes the
robot, which objectives one control step earns, and when an episode terminates.  The gymnasium
env (:mod:`hypermorl_ros.envs.mo_mujoco_env`), the evaluator and the ROS controller all call the
same :meth:`Problem.observe`, so a policy sees exactly the same observation everywhere.

Every constant here is from the spec (``hypermorl-spec.md`` §1.2), including the deliberate
differences from standard gym (§8.5): 500-step episodes, deterministic resets except Humanoid,
Hopper's frame skip 5, no contact forces in Ant's observation, HalfCheetah's pitch termination.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable

import mujoco
import mujoco.batch
import numpy as np

from hypermorl_ros.core.reproducible import fixed_order_sum

Model = mujoco.MjModel
# One robot, or the copies of a batch (a mujoco.batch.Batch, or its fields as the batched
# simulator binds them): their fields carry one more (leading) axis.
Data = mujoco.MjData | mujoco.batch.Batch | SimpleNamespace


@dataclass(frozen=True)
class Problem:
    """
    One benchmark problem.

    ``progress`` is the position whose finite difference over ``dt`` is the speed objective
    (``qpos[0]``, the Ant torso's x/y, or Humanoid's centre of mass); ``objectives`` receives its
    value from before the step.
    """

    env_id: str
    robot: str
    frame_skip: int
    objective_names: tuple[str, ...]
    observe: Callable[[Model, Data], np.ndarray]
    progress: Callable[[Model, Data], np.ndarray]
    objectives: Callable[[Model, Data, np.ndarray, np.ndarray, float], np.ndarray]
    terminated: Callable[[Model, Data], np.ndarray]
    max_episode_steps: int = 500
    clip_action: bool = True
    reset_noise: float = 0.0
    # Whether `observe` reads quantities that mj_forward derives (inertias, velocities of
    # bodies, actuator forces), not just qpos/qvel.  mj_step leaves those from the state before
    # its last substep, which no controller can rebuild from a joint state, so the env derives
    # them again after each step (`derive_observed`: it changes no trajectory) and a controller
    # rebuilding the state runs mj_forward: both then read the same function of the same state.
    observe_needs_forward: bool = False

    @property
    def obj_dim(self) -> int:
        return len(self.objective_names)


def _qpos0(model: Model, data: Data) -> np.ndarray:
    return data.qpos[..., :1].copy()


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """
    Return a·b over the last axis: one number for vectors, one per row for batches.

    Rounded products added in a fixed pairwise tree, so an objective has the same bits on every
    CPU and in every batch row.  Not BLAS's dot: OpenBLAS picks its kernel by the CPU, and
    its AVX-512 (Intel) and AVX2 (AMD) kernels round the energy terms differently in the last
    bit (measured: five shipped models' published objectives off by one unit in the last place
    on an AMD EPYC).
    """
    return fixed_order_sum(np.moveaxis(np.multiply(a, b), -1, 0))


def _energy(action: np.ndarray) -> np.ndarray:
    """Σa² over the last axis."""
    return _dot(action, action)


def _leading(data: Data) -> tuple[int, ...]:
    """``()`` for one ``MjData``, ``(nsim,)`` for a :class:`mujoco.batch.Batch`."""
    return data.qpos.shape[:-1]


# ---------------------------------------------------------------------------------------------
# Observations: written once, used by training, evaluation and the ROS controller.
#
# Every function here reads ``data`` through its fields only, indexed from the last axis, so
# ``data`` is one ``MjData`` (the env, the controller) or a ``mujoco.batch.Batch`` whose fields
# carry one row per copy (the batched simulator): the same code, the same bits, row by row.


def observe_swimmer(model: Model, data: Data) -> np.ndarray:
    return np.concatenate([data.qpos[..., 2:], data.qvel], axis=-1)


def observe_half_cheetah(model: Model, data: Data) -> np.ndarray:
    return np.concatenate([data.qpos[..., 1:], data.qvel], axis=-1)


def observe_planar_legged(model: Model, data: Data) -> np.ndarray:
    """Hopper and Walker2d: everything but the x position, velocities clipped to +-10."""
    return np.concatenate([data.qpos[..., 1:], np.clip(data.qvel, -10.0, 10.0)], axis=-1)


def observe_ant(model: Model, data: Data) -> np.ndarray:
    """Ant without contact forces (gym's Ant-v2 adds 84 clipped ``cfrc_ext`` entries)."""
    return np.concatenate([data.qpos[..., 2:], data.qvel], axis=-1)


def observe_humanoid(model: Model, data: Data) -> np.ndarray:
    """
    Humanoid's 376 entries; ``cfrc_ext`` is written as zeros.

    Under MuJoCo 2 / mujoco-py ``cfrc_ext`` was never computed, so the original benchmark (and
    the statistics of its pretrained models) always saw zeros there (gym issue #1541).
    """
    lead = _leading(data)
    return np.concatenate(
        [
            data.qpos[..., 2:],
            data.qvel,
            data.cinert.reshape(*lead, -1),
            data.cvel.reshape(*lead, -1),
            data.qfrc_actuator,
            np.zeros((*lead, model.nbody * 6)),
        ],
        axis=-1,
    )


# The derived fields (outputs of the forward stages) the problems read; the batched simulator
# has MuJoCo copy these out after every call.
DERIVED_FIELDS = ("xpos", "xipos", "cinert", "cvel", "qfrc_actuator")


def derive_observed(model: Model, data: Data) -> None:
    """
    Recompute what Humanoid's observation and speed read, for the current qpos/qvel/ctrl.

    That is body positions and inertias, body velocities and actuator forces.

    The same bits as a full ``mj_forward`` (tested), at 6.7 µs instead of 16.7 µs: only the
    stages those quantities depend on run (no collision, no constraint solver).  The next
    ``mj_step`` recomputes everything from the state, so the trajectory is unchanged.
    """
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_tendon(model, data)
    mujoco.mj_transmission(model, data)
    mujoco.mj_comVel(model, data)
    mujoco.mj_fwdActuation(model, data)


# ---------------------------------------------------------------------------------------------
# One control step, around the physics: what the env and the batched simulator both run.


def add_reset_noise(problem: Problem, model: Model, qpos: np.ndarray, qvel: np.ndarray,
                    rng: np.random.Generator) -> None:
    """Perturb a reset state in place (Humanoid only: the others reset deterministically)."""
    noise = problem.reset_noise
    if noise > 0.0:
        qpos[:] += rng.uniform(-noise, noise, model.nq)
        qvel[:] = rng.uniform(-noise, noise, model.nv)


def reset_state(problem: Problem, model: Model, data: mujoco.MjData,
                rng: np.random.Generator) -> np.ndarray:
    """Start an episode in ``data`` (noise from ``rng``, Humanoid only); return its observation."""
    mujoco.mj_resetData(model, data)
    add_reset_noise(problem, model, data.qpos, data.qvel, rng)
    mujoco.mj_forward(model, data)
    return problem.observe(model, data)


def limit_action(problem: Problem, action: np.ndarray, low: np.ndarray,
                 high: np.ndarray) -> np.ndarray:
    """Clamp ``action`` to ``[low, high]`` where the problem does (all but Humanoid)."""
    if not problem.clip_action:  # Humanoid: MuJoCo's ctrlrange clamps the force, not the control
        return action
    return np.minimum(np.maximum(action, low), high)  # (faster than np.clip on 3-vectors)


def begin_step(problem: Problem, model: Model, data: Data, action: np.ndarray,
               low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Apply ``action`` as the control; return (the action as applied, ``progress`` before).

    The action is clamped to ``[low, high]`` where the problem clamps (all but Humanoid).
    """
    action = limit_action(problem, np.asarray(action, dtype=np.float64).reshape(low.shape),
                          low, high)
    before = problem.progress(model, data)
    data.ctrl[:] = action
    return action, before


def end_step(problem: Problem, model: Model, data: Data, before: np.ndarray,
             action: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (observation, objective vector, terminated) once the physics has stepped.

    Where the problem observes derived quantities, ``data`` must hold them for the new state
    (``derive_observed``, or the batch's forward stage).
    """
    return (problem.observe(model, data), problem.objectives(model, data, before, action, dt),
            problem.terminated(model, data))


# The discount of the benchmark's returns (paper Table 2): PPO's γ, and the γ of the
# MORL-Baselines evaluation protocol.
DISCOUNT = 0.995


def control_period_ns(dt: float) -> int:
    """Return a control period in whole nanoseconds, as the bridge's sim clock counts it."""
    return int(round(dt * 1e9))


# ---------------------------------------------------------------------------------------------
# Objectives.  `before` is `progress` before the step, `a` the action the robot received.


def objectives_swimmer(model: Model, data: Data, before: np.ndarray, a: np.ndarray, dt: float):
    speed = (data.qpos[..., 0] - before[..., 0]) / dt
    return np.stack([speed, 0.3 - 0.15 * _energy(a)], axis=-1)


def objectives_half_cheetah(model: Model, data: Data, before: np.ndarray, a: np.ndarray,
                            dt: float):
    speed = (data.qpos[..., 0] - before[..., 0]) / dt
    return np.stack([np.minimum(4.0, speed) + 1.0, 4.0 - _energy(a) + 1.0], axis=-1)


def objectives_walker2d(model: Model, data: Data, before: np.ndarray, a: np.ndarray, dt: float):
    speed = (data.qpos[..., 0] - before[..., 0]) / dt
    return np.stack([speed + 1.0, 4.0 - _energy(a) + 1.0], axis=-1)


def _torso_xy(model: Model, data: Data) -> np.ndarray:
    return data.xpos[..., model.body("torso").id, :2].copy()


def objectives_ant(model: Model, data: Data, before: np.ndarray, a: np.ndarray, dt: float):
    velocity = (_torso_xy(model, data) - before) / dt
    common = 1.0 - 0.5 * _energy(a)
    return velocity + np.expand_dims(common, -1)


def objectives_hopper_v2(model: Model, data: Data, before: np.ndarray, a: np.ndarray, dt: float):
    speed = (data.qpos[..., 0] - before[..., 0]) / dt
    other = 1.0 - 2e-4 * _energy(a)
    height = data.qpos[..., 1] - model.qpos0[1]
    return np.stack([1.5 * speed + other, 12.0 * height + other], axis=-1)


def objectives_hopper_v3(model: Model, data: Data, before: np.ndarray, a: np.ndarray, dt: float):
    speed = (data.qpos[..., 0] - before[..., 0]) / dt
    height = data.qpos[..., 1] - model.qpos0[1]
    return np.stack([1.5 * speed + 1.0, 12.0 * height + 1.0, 4.0 - _energy(a) + 1.0], axis=-1)


def _mass_center_x(model: Model, data: Data) -> np.ndarray:
    mass = model.body_mass
    return np.expand_dims(_dot(data.xipos[..., 0], mass) / mass.sum(), -1)


def objectives_humanoid(model: Model, data: Data, before: np.ndarray, a: np.ndarray, dt: float):
    """Energy on ``data.ctrl``, the unclipped action: MuJoCo clamps the force, not the control."""
    speed = (_mass_center_x(model, data)[..., 0] - before[..., 0]) / dt
    return np.stack([1.25 * speed + 3.0, 3.0 - 4.0 * _energy(data.ctrl) + 3.0], axis=-1)


# ---------------------------------------------------------------------------------------------
# Terminations: a bool, or one per copy.  Written as `~(x < bound)` throughout so that a NaN
# state terminates.


def _never(model: Model, data: Data) -> np.ndarray:
    return np.zeros(_leading(data), dtype=bool)


_MAX_PITCH = float(np.deg2rad(50))
_MAX_HOPPER_ANGLE = float(np.deg2rad(90))


def terminated_half_cheetah(model: Model, data: Data) -> np.ndarray:
    return ~(np.abs(data.qpos[..., 2]) < _MAX_PITCH)


def terminated_walker2d(model: Model, data: Data) -> np.ndarray:
    height, angle = data.qpos[..., 1], data.qpos[..., 2]
    return ~((0.8 < height) & (height < 2.0) & (-1.0 < angle) & (angle < 1.0))


def terminated_ant(model: Model, data: Data) -> np.ndarray:
    return ~(np.isfinite(data.qpos).all(-1) & np.isfinite(data.qvel).all(-1))


def terminated_hopper(model: Model, data: Data) -> np.ndarray:
    upright = np.abs(data.qpos[..., 2:6]).max(-1) < _MAX_HOPPER_ANGLE
    return ~((data.qpos[..., 1] > 0.4) & upright)


def terminated_humanoid(model: Model, data: Data) -> np.ndarray:
    height = data.qpos[..., 2]
    return ~((1.0 <= height) & (height <= 2.0))


_SPEED_ENERGY = ("speed", "energy efficiency")

PROBLEMS: dict[str, Problem] = {
    p.env_id: p
    for p in (
        Problem("MO-Swimmer-v2", "swimmer", 4, _SPEED_ENERGY, observe_swimmer, _qpos0,
                objectives_swimmer, _never),
        Problem("MO-HalfCheetah-v2", "half_cheetah", 5, _SPEED_ENERGY, observe_half_cheetah,
                _qpos0, objectives_half_cheetah, terminated_half_cheetah),
        Problem("MO-Walker2d-v2", "walker2d", 4, _SPEED_ENERGY, observe_planar_legged, _qpos0,
                objectives_walker2d, terminated_walker2d),
        Problem("MO-Ant-v2", "ant", 5, ("x velocity", "y velocity"), observe_ant, _torso_xy,
                objectives_ant, terminated_ant),
        Problem("MO-Hopper-v2", "hopper", 5, ("speed", "jump height"), observe_planar_legged,
                _qpos0, objectives_hopper_v2, terminated_hopper),
        Problem("MO-Humanoid-v2", "humanoid", 5, _SPEED_ENERGY, observe_humanoid,
                _mass_center_x, objectives_humanoid, terminated_humanoid,
                max_episode_steps=1000, clip_action=False, reset_noise=0.01,
                observe_needs_forward=True),
        Problem("MO-Hopper-v3", "hopper", 5, ("speed", "jump height", "energy efficiency"),
                observe_planar_legged, _qpos0, objectives_hopper_v3, terminated_hopper),
    )
}
