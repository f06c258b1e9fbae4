"""
A multi-objective problem: how a robot is observed, scored and stopped, and one control step.

A :class:`Problem` is what a robot file defines (:mod:`hypermorl_ros.envs.robot_file`; the
seven benchmark problems are robot files too): small functions of ``(model, data)`` for the
observation, the objectives one control step earns and the termination.  The gymnasium env
(:mod:`hypermorl_ros.envs.mo_mujoco_env`), the batched simulator, the evaluator and the ROS
controller all call the same :meth:`Problem.observe`, so a policy sees exactly the same
observation everywhere, and the step helpers below are what the env and the batched simulator
both run around the physics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import mujoco
import numpy as np

from hypermorl_ros.core.robot_layout import CoordinateRead, limit_action
from hypermorl_ros.envs.terms import Data, Model

if TYPE_CHECKING:
    from hypermorl_ros.envs.robot_file import Robot


@dataclass(frozen=True)
class Problem:
    """
    One problem, as its robot file defines it (:meth:`Robot.problem`).

    ``progress`` returns what the objectives compare across a step (the positions whose finite
    difference over ``dt`` is a velocity, the previous controls of an action rate), read before
    the step; ``objectives`` receives it back afterwards.
    """

    env_id: str
    robot: "Robot"
    frame_skip: int
    objective_names: tuple[str, ...]
    observe: Callable[[Model, Data], np.ndarray]
    progress: Callable[[Model, Data], np.ndarray]
    objectives: Callable[[Model, Data, np.ndarray, np.ndarray, float], np.ndarray]
    terminated: Callable[[Model, Data], np.ndarray]
    max_episode_steps: int = 500
    clip_action: bool = True
    reset_noise: float = 0.0
    # Whether the env derives the forward quantities (body positions and inertias, body
    # velocities, actuator forces) of the new state after each step: mj_step leaves those from
    # the state before its last substep.  Where the observation reads them, no controller could
    # rebuild those from a joint state, so the env derives them again (`derive_observed`: it
    # changes no trajectory) and a controller rebuilding the state runs mj_forward
    # (`observe_needs_forward`): both then read the same function of the same state.
    forward_after_step: bool = False
    observe_needs_forward: bool = False
    # The derived fields (outputs of the forward stages) observation and objectives read: the
    # batched simulator has MuJoCo copy these out after every call.
    derived_fields: tuple[str, ...] = ()
    # The name of each observation entry (``qpos:rootz``, ...), in order.
    observation_labels: tuple[str, ...] = ()
    # The observation's parts where all are joint coordinates (what serving reads without
    # MuJoCo: core/robot_layout.py), else None.
    observation_coordinates: tuple[CoordinateRead, ...] | None = None

    @property
    def obj_dim(self) -> int:
        return len(self.objective_names)

    def build_model(self) -> mujoco.MjModel:
        """Return a fresh copy of the robot's compiled model."""
        return self.robot.compile()


def derive_observed(model: Model, data: Data) -> None:
    """
    Recompute the forward quantities observations and objectives read, for the current state.

    That is body positions, orientations and inertias, body velocities and actuator forces
    (Humanoid's observation and centre of mass, say).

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
    """Perturb a reset state in place: uniform noise of ``episode.reset_noise`` (Humanoid's)."""
    noise = problem.reset_noise
    if noise > 0.0:
        qpos[:] += rng.uniform(-noise, noise, model.nq)
        qvel[:] = rng.uniform(-noise, noise, model.nv)


def reset_state(problem: Problem, model: Model, data: mujoco.MjData,
                rng: np.random.Generator) -> np.ndarray:
    """Start an episode in ``data`` (reset noise from ``rng``); return its observation."""
    mujoco.mj_resetData(model, data)
    add_reset_noise(problem, model, data.qpos, data.qvel, rng)
    mujoco.mj_forward(model, data)
    return problem.observe(model, data)


def begin_step(problem: Problem, model: Model, data: Data, action: np.ndarray,
               low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Apply ``action`` as the control; return (the action as applied, ``progress`` before).

    The action is clamped to ``[low, high]`` where the problem clamps (all but Humanoid).
    """
    action = np.asarray(action, dtype=np.float64).reshape(low.shape)
    action = limit_action(problem.clip_action, action, low, high)
    before = problem.progress(model, data)
    data.ctrl[:] = action
    return action, before


def end_step(problem: Problem, model: Model, data: Data, before: np.ndarray,
             action: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (observation, objective vector, terminated) once the physics has stepped.

    Where the problem reads derived quantities, ``data`` must hold them for the new state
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
