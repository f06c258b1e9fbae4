"""
A robot's layout as serving needs it, in plain numbers: joints, actuators, observation.

The controller turns a joint-state message into the policy's observation and the policy's
action into effort commands.  Both need only the robot's layout: which qpos and qvel entries
each named joint fills, which joint each actuator drives with what gear and control range,
and which coordinates the observation reads.  :class:`RobotLayout` is that layout; a model
file carries it beside its robot (``envs.robot_file.Robot.layout`` derives it from the
compiled model when the file is written), so the controller of a robot whose observation is
made of joint coordinates serves without MuJoCo in its process.  An observation that reads
fields MuJoCo derives (Humanoid's body inertias and velocities) has no layout observation:
serving then rebuilds the full MuJoCo state.

How the numbers travel over ROS follows ros2_control: the sim bridge publishes every named
1-DoF joint (slide or hinge) on ``/joint_states`` with its position, velocity and the actuator
effort applied to it, and a free root body (Ant's, Humanoid's) on ``/odom``; commands are one
value per actuator, in :attr:`JointMap.command_joints` order, in the actuator's control units
(JointGroupEffortController).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable

import numpy as np

# MuJoCo's joint types (mjtJoint), as the compiled model's jnt_type holds them.
FREE_JOINT, BALL_JOINT, SLIDE_JOINT, HINGE_JOINT = 0, 1, 2, 3


class StateError(ValueError):
    """Joint states or odometry that cannot be used (the message says why)."""


class LayoutError(ValueError):
    """A layout record that is not one (a model file's ``robot.layout``)."""


@dataclass(frozen=True)
class Coordinates:
    """The state serving writes a joint-state message into, where MuJoCo is not needed."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray


@dataclass(frozen=True)
class CoordinateRead:
    """
    One observation part made of joint coordinates: ``data.<field>[..., indices]``, clipped.

    The env's observation and the controller's read the same coordinates through
    :attr:`read`, from a ``MjData`` or from :class:`Coordinates` alike.
    """

    field: str                  # "qpos" or "qvel"
    indices: tuple[int, ...]
    clip: float | None = None   # |value| at most this (Hopper's and Walker's velocities)

    @cached_property
    def read(self) -> Callable[[Any], np.ndarray]:
        """Return the reader: a view where the indices are one ascending run, else a copy."""
        index, name, clip = compact_index(list(self.indices)), self.field, self.clip
        if clip is None:
            return lambda data: getattr(data, name)[..., index]
        return lambda data: np.clip(getattr(data, name)[..., index], -clip, clip)

    def to_record(self) -> dict[str, Any]:
        return {"field": self.field, "indices": list(self.indices), "clip": self.clip}

    @classmethod
    def from_record(cls, record: Any) -> "CoordinateRead":
        _exact_keys("an observation part", record, {"field", "indices", "clip"})
        clip = record["clip"]
        if (record["field"] not in ("qpos", "qvel") or not _int_list(record["indices"])
                or not (clip is None or _finite(clip) and clip > 0)):
            raise LayoutError(f"an observation part is invalid: {str(record)[:200]}")
        return cls(record["field"], tuple(record["indices"]),
                   None if clip is None else float(clip))


@dataclass(frozen=True)
class JointMap:
    """Where each named joint and each actuator of a robot sits in its MuJoCo state."""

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
    nq: int = 0                       # the sizes of qpos and qvel
    nv: int = 0

    @classmethod
    def from_model(cls, model: Any) -> "JointMap":
        """Read the layout off a compiled ``mujoco.MjModel``."""
        names, qpos, dof = [], [], []
        free_qpos = free_dof = root_body = None
        for j in range(model.njnt):
            kind = int(model.jnt_type[j])
            if kind == FREE_JOINT:
                free_qpos, free_dof = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
                root_body = model.body(model.jnt_bodyid[j]).name
            elif kind in (HINGE_JOINT, SLIDE_JOINT):
                names.append(model.joint(j).name)
                qpos.append(model.jnt_qposadr[j])
                dof.append(model.jnt_dofadr[j])
            else:
                raise ValueError(f"joint {model.joint(j).name}: ball joints are not supported")
        command = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
        low, high = model.actuator_ctrlrange.T
        return cls(tuple(names), np.array(qpos, dtype=int), np.array(dof, dtype=int), free_qpos,
                   free_dof, root_body, tuple(command),
                   model.actuator_gear[:, 0].copy(), low.copy(), high.copy(),
                   int(model.nq), int(model.nv))

    @cached_property
    def index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.names)}

    def coordinates(self) -> Coordinates:
        """Return a zero state of this robot's size, for :meth:`load` without MuJoCo."""
        return Coordinates(np.zeros(self.nq), np.zeros(self.nv),
                           np.zeros(len(self.command_joints)))

    # -- simulator side ---------------------------------------------------------------------

    def joint_state(self, data: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, velocities, efforts) of :attr:`names`; effort = actuator force on it."""
        return (data.qpos[self.qpos_adr].copy(), data.qvel[self.dof_adr].copy(),
                data.qfrc_actuator[self.dof_adr].copy())

    def odometry(self, data: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Root (position, quaternion xyzw, linear and angular velocity in the body frame)."""
        q, v = self.free_qpos_adr, self.free_dof_adr
        position, quat_wxyz = data.qpos[q:q + 3].copy(), data.qpos[q + 3:q + 7]
        linear_world, angular_body = data.qvel[v:v + 3], data.qvel[v + 3:v + 6].copy()
        linear_body = rotation(quat_wxyz).T @ linear_world
        quat_xyzw = np.array([quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0]])
        return position, quat_xyzw, linear_body, angular_body

    # -- controller side --------------------------------------------------------------------

    def load(self, data: Any, names: list[str], positions, velocities, efforts,
             odometry=None) -> None:
        """
        Write a joint-state message (and odometry) into ``data``: MjData or Coordinates.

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
            data.qvel[v:v + 3] = rotation(quat_wxyz) @ np.asarray(linear_body)
            data.qvel[v + 3:v + 6] = angular_body
        data.ctrl[:] = 0.0
        if len(efforts) == len(names):
            effort = np.asarray(efforts, dtype=np.float64)
            by_joint = {name: effort[i] for name, i in found.items()}
            ctrl = np.array([by_joint[name] for name in self.command_joints]) / self.gear
            if np.isfinite(ctrl).all():
                data.ctrl[:] = ctrl

    # -- in a model file --------------------------------------------------------------------

    def to_record(self) -> dict[str, Any]:
        return {"names": list(self.names), "qpos_adr": self.qpos_adr.tolist(),
                "dof_adr": self.dof_adr.tolist(), "free_qpos_adr": self.free_qpos_adr,
                "free_dof_adr": self.free_dof_adr, "root_body": self.root_body,
                "command_joints": list(self.command_joints), "gear": self.gear.tolist(),
                "ctrl_low": self.ctrl_low.tolist(), "ctrl_high": self.ctrl_high.tolist(),
                "nq": self.nq, "nv": self.nv}

    @classmethod
    def from_record(cls, record: Any) -> "JointMap":
        keys = {"names", "qpos_adr", "dof_adr", "free_qpos_adr", "free_dof_adr", "root_body",
                "command_joints", "gear", "ctrl_low", "ctrl_high", "nq", "nv"}
        _exact_keys("the joints", record, keys)
        names, commands = record["names"], record["command_joints"]
        sizes = record["nq"], record["nv"]
        numbers = [record[k] for k in ("gear", "ctrl_low", "ctrl_high")]
        free = record["free_qpos_adr"], record["free_dof_adr"]
        valid = (_text_list(names) and _text_list(commands) and _int_list(list(sizes))
                 and _int_list(record["qpos_adr"]) and _int_list(record["dof_adr"])
                 and len(record["qpos_adr"]) == len(record["dof_adr"]) == len(names)
                 and max(record["qpos_adr"], default=-1) < sizes[0]
                 and max(record["dof_adr"], default=-1) < sizes[1]
                 and set(commands) <= set(names)
                 and all(isinstance(x, list) and len(x) == len(commands)
                         and all(_finite(v) for v in x) for x in numbers)
                 and all(g != 0 for g in record["gear"])
                 and (free == (None, None) and record["root_body"] is None
                      or _int_list(list(free)) and isinstance(record["root_body"], str)
                      and free[0] + 7 <= sizes[0] and free[1] + 6 <= sizes[1]))
        if not valid:
            raise LayoutError("the joints are invalid: their names, addresses, actuators, gears "
                              "or control ranges do not fit together")
        gear, low, high = (np.array(x, dtype=np.float64) for x in numbers)
        return cls(tuple(names), np.array(record["qpos_adr"], dtype=int),
                   np.array(record["dof_adr"], dtype=int), free[0], free[1],
                   record["root_body"], tuple(commands), gear, low, high, *sizes)


@dataclass(frozen=True)
class RobotLayout:
    """What the controller needs of a robot: its joints, observation and action limits."""

    name: str
    digest: str                       # the compiled model's (``Robot.digest``)
    joints: JointMap
    observation_labels: tuple[str, ...]
    # The observation's parts, where all are joint coordinates; None where it reads fields
    # MuJoCo derives (serving then needs MuJoCo's forward pass).
    observation: tuple[CoordinateRead, ...] | None
    clip_action: bool = True          # whether actions are clamped to the control range

    @cached_property
    def reads(self) -> tuple[Callable[[Any], np.ndarray], ...]:
        return tuple(part.read for part in self.observation or ())

    def observe(self, data: Any) -> np.ndarray:
        """Return the observation of ``data`` (only where :attr:`observation` is not None)."""
        return observe(self.reads, data)

    def limit(self, action: np.ndarray) -> np.ndarray:
        """Clamp ``action`` to the control range where the robot's env does."""
        return limit_action(self.clip_action, action, self.joints.ctrl_low,
                            self.joints.ctrl_high)

    def to_record(self) -> dict[str, Any]:
        observation = (None if self.observation is None
                       else [part.to_record() for part in self.observation])
        return {"joints": self.joints.to_record(),
                "observation_labels": list(self.observation_labels),
                "observation": observation, "clip_action": self.clip_action}

    @classmethod
    def from_record(cls, record: Any, name: str, digest: str) -> "RobotLayout":
        """Rebuild a layout from its record (a model file's ``robot.layout``), checked."""
        _exact_keys("the layout", record,
                    {"joints", "observation_labels", "observation", "clip_action"})
        joints = JointMap.from_record(record["joints"])
        labels, parts = record["observation_labels"], record["observation"]
        if not (_text_list(labels) and isinstance(record["clip_action"], bool)
                and (parts is None or isinstance(parts, list) and parts)):
            raise LayoutError("the layout's observation_labels, observation or clip_action "
                              "are invalid")
        observation = None if parts is None else tuple(map(CoordinateRead.from_record, parts))
        if observation is not None:
            size = {"qpos": joints.nq, "qvel": joints.nv}
            width = sum(len(p.indices) for p in observation)
            if width != len(labels) or any(max(p.indices, default=-1) >= size[p.field]
                                           for p in observation):
                raise LayoutError("the layout's observation does not fit its joints")
        return cls(name, digest, joints, tuple(labels), observation, record["clip_action"])


def compact_index(indices: list[int]) -> slice | np.ndarray:
    """Return a slice where the indices are one ascending run (numpy returns a view), else them."""
    if indices and indices == list(range(indices[0], indices[-1] + 1)):
        return slice(indices[0], indices[-1] + 1)
    return np.asarray(indices, dtype=int)


def observe(reads: tuple[Callable[[Any], np.ndarray], ...], data: Any) -> np.ndarray:
    """Concatenate the observation parts ``reads`` read from ``data`` (the one observation)."""
    return np.concatenate([read(data) for read in reads], axis=-1)


def limit_action(clip: bool, action: np.ndarray, low: np.ndarray,
                 high: np.ndarray) -> np.ndarray:
    """Clamp ``action`` to ``[low, high]`` if ``clip`` (a robot file's ``control.clip_action``)."""
    if not clip:  # Humanoid: MuJoCo's ctrlrange clamps the force, not the control
        return action
    return np.minimum(np.maximum(action, low), high)  # (faster than np.clip on 3-vectors)


def rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    """
    Return the body-to-world rotation of a root quaternion, normalized first.

    A reset adds noise to the quaternion itself, and an unnormalized one would not rotate back
    what it rotated.  MuJoCo's ``mju_normalize4`` and ``mju_quat2Mat``, in numpy.
    """
    q = np.array(quat_wxyz, dtype=np.float64)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if norm < 1e-15:  # (mjMINVAL)
        q = np.array([1.0, 0.0, 0.0, 0.0])
    elif abs(norm - 1.0) > 1e-15:
        q = q * (1.0 / norm)
    w, x, y, z = q
    ww, wx, wy, wz = w * w, w * x, w * y, w * z
    xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
    return np.array([[ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy)],
                     [2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx)],
                     [2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz]])


def _exact_keys(what: str, record: Any, keys: set[str]) -> None:
    if not isinstance(record, dict) or set(record) != keys:
        found = sorted(record) if isinstance(record, dict) else type(record).__name__
        raise LayoutError(f"{what} record has {found}, not {sorted(keys)}")


def _finite(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _int_list(values: Any) -> bool:
    return isinstance(values, list) and all(
        isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in values)


def _text_list(values: Any) -> bool:
    return isinstance(values, list) and all(isinstance(v, str) for v in values)
