"""
How a robot's MuJoCo state travels over ROS: joint states, odometry and effort commands.

The sim bridge publishes every named 1-DoF joint (slide or hinge) on ``/joint_states`` with its
position, velocity and the actuator effort applied to it, and a free root body (Ant's,
Humanoid's) on ``/odom``.  The controller puts those numbers back into a ``MjData`` of the same
model, so that the problem's one observation function (``Problem.observe``) sees exactly what
the simulator has.  Commands follow ros2_control's JointGroupEffortController: one value per
actuator, in :attr:`JointMap.command_joints` order, in the actuator's control units.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from hypermorl_ros.envs import known_problems, problem_for


class StateError(ValueError):
    """Joint states or odometry that cannot be used (the message says why)."""


@dataclass(frozen=True)
class JointMap:
    names: tuple[str, ...]            # the named 1-DoF joints, in model order
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    free_qpos_adr: int | None         # the free root joint, if any (Ant, Humanoid)
    free_dof_adr: int | None
    root_body: str | None
    command_joints: tuple[str, ...]   # the joint each actuator drives, in actuator order
    gear: np.ndarray
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "JointMap":
        names, qpos, dof = [], [], []
        free_qpos = free_dof = root_body = None
        for j in range(model.njnt):
            kind = int(model.jnt_type[j])
            if kind == int(mujoco.mjtJoint.mjJNT_FREE):
                free_qpos, free_dof = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
                root_body = model.body(model.jnt_bodyid[j]).name
            elif kind in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                names.append(model.joint(j).name)
                qpos.append(model.jnt_qposadr[j])
                dof.append(model.jnt_dofadr[j])
            else:
                raise ValueError(f"joint {model.joint(j).name}: ball joints are not supported")
        command = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
        low, high = model.actuator_ctrlrange.T
        return cls(tuple(names), np.array(qpos, dtype=int), np.array(dof, dtype=int), free_qpos,
                   free_dof, root_body, tuple(command),
                   model.actuator_gear[:, 0].copy(), low.copy(), high.copy())

    @cached_property
    def index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.names)}

    # -- simulator side ---------------------------------------------------------------------

    def joint_state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, velocities, efforts) of :attr:`names`; effort = actuator force on it."""
        return (data.qpos[self.qpos_adr].copy(), data.qvel[self.dof_adr].copy(),
                data.qfrc_actuator[self.dof_adr].copy())

    def odometry(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
        """Root (position, quaternion xyzw, linear and angular velocity in the body frame)."""
        q, v = self.free_qpos_adr, self.free_dof_adr
        position, quat_wxyz = data.qpos[q:q + 3].copy(), data.qpos[q + 3:q + 7]
        linear_world, angular_body = data.qvel[v:v + 3], data.qvel[v + 3:v + 6].copy()
        linear_body = _rotation(quat_wxyz).T @ linear_world
        quat_xyzw = np.array([quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0]])
        return position, quat_xyzw, linear_body, angular_body

    # -- controller side --------------------------------------------------------------------

    def load(self, model: mujoco.MjModel, data: mujoco.MjData, names: list[str],
             positions, velocities, efforts, odometry=None, forward: bool = True) -> None:
        """
        Write a joint-state message (and odometry) into ``data``; ``mj_forward`` if asked.

        Joints are matched by name, in any order; every joint of the model must be present
        and finite.  Efforts become the actuator controls (effort / gear), which is what the
        Humanoid observation reads back as ``qfrc_actuator`` after ``mj_forward``.
        """
        if len(positions) != len(names) or len(velocities) != len(names):
            raise StateError(f"{len(names)} names but {len(positions)} positions and "
                             f"{len(velocities)} velocities")
        if tuple(names) == self.names:  # the usual case: our own bridge's order
            found = {name: i for i, name in enumerate(names)}
            pos = np.asarray(positions, dtype=np.float64)
            vel = np.asarray(velocities, dtype=np.float64)
        else:
            index = self.index
            found = {name: i for i, name in enumerate(names) if name in index}
            missing = [name for name in self.names if name not in found]
            if missing:
                raise StateError(f"joint state lacks joint(s) {', '.join(missing)}")
            order = np.array([found[name] for name in self.names], dtype=int)
            pos = np.asarray(positions, dtype=np.float64)[order]
            vel = np.asarray(velocities, dtype=np.float64)[order]
        if not (np.isfinite(pos).all() and np.isfinite(vel).all()):
            raise StateError("joint state holds non-finite values")
        data.qpos[self.qpos_adr], data.qvel[self.dof_adr] = pos, vel
        if self.free_qpos_adr is not None:
            if odometry is None:
                raise StateError(f"no odometry of the root body {self.root_body} yet")
            position, quat_xyzw, linear_body, angular_body = odometry
            values = np.concatenate([position, quat_xyzw, linear_body, angular_body])
            if not np.isfinite(values).all():
                raise StateError("odometry holds non-finite values")
            q, v = self.free_qpos_adr, self.free_dof_adr
            quat_wxyz = np.array([quat_xyzw[3], quat_xyzw[0], quat_xyzw[1], quat_xyzw[2]])
            data.qpos[q:q + 3], data.qpos[q + 3:q + 7] = position, quat_wxyz
            data.qvel[v:v + 3] = _rotation(quat_wxyz) @ np.asarray(linear_body)
            data.qvel[v + 3:v + 6] = angular_body
        data.ctrl[:] = 0.0
        if len(efforts) == len(names):
            effort = np.asarray(efforts, dtype=np.float64)
            by_joint = {name: effort[i] for name, i in found.items()}
            ctrl = np.array([by_joint[name] for name in self.command_joints]) / self.gear
            if np.isfinite(ctrl).all():
                data.ctrl[:] = ctrl
        if forward:
            mujoco.mj_forward(model, data)


def _rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    """
    Return the body-to-world rotation of a root quaternion, normalized first.

    A reset adds noise to the quaternion itself, and an unnormalized one would not rotate back
    what it rotated.
    """
    unit = np.array(quat_wxyz, dtype=np.float64)
    mujoco.mju_normalize4(unit)
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, unit)
    return rotation.reshape(3, 3)


_JOINT_MAPS: dict[str, JointMap] = {}


def _problem_joint_maps() -> dict[str, JointMap]:
    """Return the joint map of every problem known here (built in, or a robot loaded so far)."""
    for name in known_problems():
        if name not in _JOINT_MAPS:
            _JOINT_MAPS[name] = JointMap.from_model(problem_for(name).build_model())
    return _JOINT_MAPS


def problems_with_joints(names) -> list[str]:
    """Return the problems whose robot has exactly these named joints (to name a mismatch)."""
    wanted = set(names)
    return [env_id for env_id, joints in _problem_joint_maps().items()
            if set(joints.names) == wanted]


def other_problems(names, model_problem: str) -> list[str]:
    """Return the problems other than ``model_problem`` whose robot has exactly these joints."""
    return [env_id for env_id in problems_with_joints(names) if env_id != model_problem]


def joint_source(names, model_problem: str) -> str:
    """Say where joint states with these names come from, for an error about ``model_problem``."""
    others = other_problems(names, model_problem)
    source = f"come from {' or '.join(others)}" if others else "name other joints"
    return f"the model is for {model_problem}, but the joint states {source}"


def problems_with_actuators(count: int) -> list[str]:
    """Return the problems whose robot takes ``count`` effort commands (to name a mismatch)."""
    return [env_id for env_id, joints in _problem_joint_maps().items()
            if len(joints.command_joints) == count]
