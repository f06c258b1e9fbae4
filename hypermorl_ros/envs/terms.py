"""
What a robot file builds its problem from: observation parts, objective terms, health checks.

Each entry is a small function of ``(model, data)`` bound to one compiled model (names resolved
to addresses once), where ``data`` is one ``MjData`` (the env, the controller) or the fields of
a batch of copies (the batched simulator), indexed from the last axis so that both give the
same bits row by row.  A robot file names them (``docs/robots.md`` documents every key):

* observation parts: ``qpos``, ``qvel``, ``cinert``, ``cvel``, ``qfrc_actuator``, ``cfrc_ext``;
* objective terms, summed left to right into each objective: ``velocity``, ``position``,
  ``control_energy``, ``alive``, ``upright``, ``distance``, ``joint_limit``, ``action_rate``
  and ``custom`` (a ``module:function`` of the user's);
* health checks (the episode terminates when one fails): a joint coordinate within bounds, and
  a finite state.

The library's terms compute ``offset + scale * raw`` (the offset only where it is not 0;
``alive`` is a constant, ``custom`` gets them as arguments), so a term
written the way the benchmark's formulas are written gives their bits exactly: Hopper's speed
objective ``1.5·v + (1 − 2e-4·Σa²)`` is ``velocity`` (scale 1.5) plus ``control_energy``
(scale −2e-4, offset 1).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any, Callable, Union

import mujoco
import numpy as np

from hypermorl_ros.core.reproducible import fixed_order_sum
from hypermorl_ros.core.robot_layout import CoordinateRead, compact_index

Model = mujoco.MjModel
# One robot, or the copies of a batch (a mujoco.batch.Batch, or its fields as the batched
# simulator binds them): their fields carry one more (leading) axis.  (The batch named, not
# imported: mujoco.batch's library is 3 MiB of a controller's memory, which never batches.)
Data = Union[mujoco.MjData, "mujoco.batch.Batch", SimpleNamespace]

AXES = {"x": 0, "y": 1, "z": 2}


class RobotFileError(ValueError):
    """A robot file that cannot be used; the message is one line and says where."""


def leading(data: Data) -> tuple[int, ...]:
    """``()`` for one ``MjData``, ``(nsim,)`` for a batch."""
    return data.qpos.shape[:-1]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """
    Return a·b over the last axis: one number for vectors, one per row for batches.

    Rounded products added in a fixed pairwise tree, so an objective has the same bits on every
    CPU and in every batch row.  Not BLAS's dot: OpenBLAS picks its kernel by the CPU, and
    its AVX-512 (Intel) and AVX2 (AMD) kernels round the energy terms differently in the last
    bit (measured: five shipped models' published objectives off by one unit in the last place
    on an AMD EPYC).
    """
    return fixed_order_sum(np.moveaxis(np.multiply(a, b), -1, 0))


# ---------------------------------------------------------------------------------------------
# Names: every joint, body and site a robot file mentions is checked against the model.


def _listing(names: list[str], limit: int = 30) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _object_id(model: Model, kind: str, name: Any, where: str) -> int:
    """Return the id of the model's ``kind`` (joint, body) called ``name``, or say which exist."""
    obj = {"joint": mujoco.mjtObj.mjOBJ_JOINT, "body": mujoco.mjtObj.mjOBJ_BODY}[kind]
    index = mujoco.mj_name2id(model, obj, str(name))
    if index < 0:
        count = {"joint": model.njnt, "body": model.nbody}[kind]
        names = [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(count)]
        plural = {"joint": "joints", "body": "bodies"}[kind]
        raise RobotFileError(f"{where}: the model has no {kind} {name!r}; its {plural} are "
                             f"{_listing(names)}")
    return index


def joint_id(model: Model, name: Any, where: str) -> int:
    return _object_id(model, "joint", name, where)


def body_id(model: Model, name: Any, where: str) -> int:
    return _object_id(model, "body", name, where)


def _axis(params: dict, where: str, default: str | None = None) -> int:
    axis = params.get("axis", default)
    if axis not in AXES:
        raise RobotFileError(f"{where}: axis must be x, y or z, not {axis!r}")
    return AXES[axis]


def coordinate_address(model: Model, params: dict, where: str) -> int:
    """
    Return the qpos address of ``joint`` (slide, hinge), or of a free joint's ``axis`` (x, y, z).

    A free joint's position coordinates are its first three qpos entries.
    """
    j = joint_id(model, params.get("joint"), where)
    kind = mujoco.mjtJoint(int(model.jnt_type[j]))
    address = int(model.jnt_qposadr[j])
    if kind == mujoco.mjtJoint.mjJNT_FREE:
        if "axis" not in params:
            raise RobotFileError(f"{where}: joint {params['joint']!r} is a free joint: give "
                                 "its axis (x, y or z)")
        return address + _axis(params, where)
    if kind == mujoco.mjtJoint.mjJNT_BALL:
        raise RobotFileError(f"{where}: joint {params['joint']!r} is a ball joint; name a "
                             "slide, hinge or free joint")
    if "axis" in params:
        raise RobotFileError(f"{where}: joint {params['joint']!r} has one coordinate; axis "
                             "is for free joints")
    return address


def _check_keys(params: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise RobotFileError(f"{where}: unknown key(s) {', '.join(unknown)}; it takes "
                             f"{', '.join(sorted(allowed)) or 'none'}")


def finite_number(params: dict, key: str, where: str,
                  default: float | None = None) -> float | None:
    """Return ``params[key]`` (or ``default``) as a float, or say where it is not a number."""
    value = params.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise RobotFileError(f"{where}: {key} must be a finite number, not {value!r}")
    return float(value)


# ---------------------------------------------------------------------------------------------
# Observation parts.


@dataclass(frozen=True)
class Part:
    """
    One part of the observation: ``read(data) -> (..., k)``, its entries' names, the fields.

    ``labels`` name the k entries (``qpos:rootz``, ``qvel:root:wx``, ``cinert:torso:3``): the
    layout an ONNX export records, so another stack can build the same vector.  ``fields`` are
    the derived fields it reads.  A part of joint coordinates (qpos, qvel) reads through its
    ``coordinates``, which a model file records so that serving reads the same without MuJoCo.
    """

    read: Callable[[Data], np.ndarray]
    labels: tuple[str, ...]
    fields: tuple[str, ...] = ()
    coordinates: CoordinateRead | None = None  # a part of joint coordinates (what it reads)


# A free joint's qpos and qvel entries, and a ball joint's, by their meaning.
_FREE_QPOS = ("x", "y", "z", "qw", "qx", "qy", "qz")
_FREE_QVEL = ("vx", "vy", "vz", "wx", "wy", "wz")
_BALL_QPOS, _BALL_QVEL = ("qw", "qx", "qy", "qz"), ("wx", "wy", "wz")


def coordinate_labels(model: Model, velocity: bool) -> list[str]:
    """Name every qpos (or qvel) entry of the model: ``rootz``, or ``root:qw`` for free joints."""
    labels = []
    for j in range(model.njnt):
        name = model.joint(j).name or f"joint{j}"
        kind = mujoco.mjtJoint(int(model.jnt_type[j]))
        suffixes = {mujoco.mjtJoint.mjJNT_FREE: _FREE_QVEL if velocity else _FREE_QPOS,
                    mujoco.mjtJoint.mjJNT_BALL: _BALL_QVEL if velocity else _BALL_QPOS}.get(kind)
        labels += [name] if suffixes is None else [f"{name}:{s}" for s in suffixes]
    return labels


def _joint_coordinates(model: Model, params: dict, where: str, velocity: bool) -> list[int]:
    """Return the qpos (or dof) addresses of the named joints (default: all), in model order."""
    names = params.get("joints")
    if names is None:
        joints = list(range(model.njnt))
    elif isinstance(names, list) and names:
        joints = sorted(joint_id(model, name, where) for name in names)
    else:
        raise RobotFileError(f"{where}: joints must be a list of joint names")
    width = {mujoco.mjtJoint.mjJNT_FREE: (7, 6), mujoco.mjtJoint.mjJNT_BALL: (4, 3),
             mujoco.mjtJoint.mjJNT_SLIDE: (1, 1), mujoco.mjtJoint.mjJNT_HINGE: (1, 1)}
    addresses = []
    for j in joints:
        start = int(model.jnt_dofadr[j] if velocity else model.jnt_qposadr[j])
        count = width[mujoco.mjtJoint(int(model.jnt_type[j]))][1 if velocity else 0]
        addresses += range(start, start + count)
    return addresses


def root_coordinates(model: Model, axes: list[str], where: str) -> list[int]:
    """
    Return the qpos addresses of the root's world position along ``axes``.

    The root is the first body with joints: a free joint's x/y/z entries, or the slide joints
    of that body along world x/y/z (the planar robots' ``rootx``, the swimmer's sliders).
    """
    if not isinstance(axes, list) or any(a not in AXES for a in axes):
        raise RobotFileError(f"{where}: exclude_root must be a list of axes (x, y, z)")
    if model.njnt == 0:
        raise RobotFileError(f"{where}: the model has no joints")
    root = int(model.jnt_bodyid[0])
    found = {}
    for j in np.flatnonzero(model.jnt_bodyid == root):
        kind = mujoco.mjtJoint(int(model.jnt_type[j]))
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            for axis, offset in AXES.items():
                found[axis] = int(model.jnt_qposadr[j]) + offset
        elif kind == mujoco.mjtJoint.mjJNT_SLIDE:
            direction = np.abs(model.jnt_axis[j]) / np.linalg.norm(model.jnt_axis[j])
            for axis, offset in AXES.items():
                if direction[offset] == 1.0:
                    found[axis] = int(model.jnt_qposadr[j])
    missing = [a for a in axes if a not in found]
    if missing:
        raise RobotFileError(f"{where}: the root body {model.body(root).name!r} has no "
                             f"position coordinate along {', '.join(missing)}")
    return [found[a] for a in axes]


def part_qpos(model: Model, params: dict, where: str) -> Part:
    _check_keys(params, {"joints", "exclude_root"}, where)
    excluded = set(root_coordinates(model, params.get("exclude_root", []), where))
    kept = [a for a in _joint_coordinates(model, params, where, False) if a not in excluded]
    names = coordinate_labels(model, False)
    return _coordinate_part(CoordinateRead("qpos", tuple(kept)),
                            tuple(f"qpos:{names[a]}" for a in kept))


def part_qvel(model: Model, params: dict, where: str) -> Part:
    _check_keys(params, {"joints", "clip"}, where)
    kept = _joint_coordinates(model, params, where, True)
    names = coordinate_labels(model, True)
    clip = finite_number(params, "clip", where)
    if clip is not None and clip <= 0:
        raise RobotFileError(f"{where}: clip must be > 0, not {clip:g}")
    return _coordinate_part(CoordinateRead("qvel", tuple(kept), clip),
                            tuple(f"qvel:{names[a]}" for a in kept))


def _coordinate_part(coordinates: CoordinateRead, labels: tuple[str, ...]) -> Part:
    return Part(coordinates.read, labels, coordinates=coordinates)


def _whole(name: str) -> Callable[[Model, dict, str], Part]:
    def build(model: Model, params: dict, where: str) -> Part:
        _check_keys(params, set(), where)
        if name == "qfrc_actuator":
            labels = tuple(f"qfrc_actuator:{n}" for n in coordinate_labels(model, True))
            return Part(lambda data: data.qfrc_actuator, labels, (name,))
        width = {"cinert": 10, "cvel": 6}[name]
        labels = tuple(f"{name}:{model.body(b).name or b}:{k}" for b in range(model.nbody)
                       for k in range(width))
        return Part(lambda data: getattr(data, name).reshape(*leading(data), -1), labels,
                    (name,))
    return build


def part_cfrc_ext(model: Model, params: dict, where: str) -> Part:
    """
    External contact forces on every body; only as zeros, the benchmark's Humanoid.

    MuJoCo 2 (mujoco-py) never computed them after a step, so the original benchmark always
    saw zeros there (gym issue #1541); nothing after ``mj_step`` computes them here either.
    """
    _check_keys(params, {"zeros"}, where)
    if params.get("zeros") is not True:
        raise RobotFileError(f"{where}: cfrc_ext is supported only as zeros: true (contact "
                             "forces are not computed after a step)")
    labels = tuple(f"cfrc_ext:{model.body(b).name or b}:{k} (zero)" for b in range(model.nbody)
                   for k in range(6))
    return Part(lambda data: np.zeros((*leading(data), len(labels))), labels)


OBSERVATION_PARTS: dict[str, Callable[[Model, dict, str], Part]] = {
    "qpos": part_qpos,
    "qvel": part_qvel,
    "cinert": _whole("cinert"),
    "cvel": _whole("cvel"),
    "qfrc_actuator": _whole("qfrc_actuator"),
    "cfrc_ext": part_cfrc_ext,
}


# ---------------------------------------------------------------------------------------------
# Objective terms.


@dataclass
class Tracked:
    """
    What the terms read before a control step, one column each (a term's ``progress``).

    Velocities are differences of a position over the step, an action rate is a difference of
    controls: the env reads these before the step and hands them back afterwards.  Columns
    are shared between terms that read the same quantity.
    """

    readers: list[Callable[[Data], np.ndarray]] = field(default_factory=list)
    keys: list[Any] = field(default_factory=list)

    def track(self, key: Any, reader: Callable[[Data], np.ndarray]) -> int:
        if key not in self.keys:
            self.keys.append(key)
            self.readers.append(reader)
        return self.keys.index(key)

    def progress(self) -> Callable[[Model, Data], np.ndarray]:
        """
        Return the reader of every column, copied (the step overwrites ``data``).

        Call it once the terms are built.  Columns of one field are one gather (a single
        env's step is mostly such small numpy calls, a microsecond each).
        """
        if not self.keys:
            return lambda model, data: np.zeros((*leading(data), 0))
        kinds = {key[0] for key in self.keys}
        if kinds in ({"qpos"}, {"ctrl"}):
            index = compact_index([key[1] for key in self.keys])
            if kinds == {"qpos"}:
                return lambda model, data: data.qpos[..., index].copy()
            return lambda model, data: data.ctrl[..., index].copy()
        readers = list(self.readers)
        return lambda model, data: np.stack([reader(data) for reader in readers], axis=-1)


# A term: value(data, before, action, dt) -> one number per copy (shape ``leading(data)``).
TermValue = Callable[[Data, np.ndarray, np.ndarray, float], np.ndarray]


@dataclass(frozen=True)
class Term:
    value: TermValue
    fields: tuple[str, ...] = ()  # the derived fields it reads
    constant: float | None = None  # the value of a term that is one number (alive)


def _affine(raw: TermValue, params: dict, where: str, scale: float = 1.0) -> TermValue:
    """``offset + scale * raw`` with the term's ``scale`` and ``offset`` (skipped at 1 and 0)."""
    scale = finite_number(params, "scale", where, scale)
    offset = finite_number(params, "offset", where, 0.0)
    if scale == 1.0 and offset == 0.0:
        return raw
    if offset == 0.0:
        return lambda *args: scale * raw(*args)
    return lambda *args: offset + scale * raw(*args)


def _position_reader(model: Model, params: dict, where: str
                     ) -> tuple[Any, Callable[[Data], np.ndarray], tuple[str, ...]]:
    """Return (a key, a reader of the position a term follows, the derived fields it reads)."""
    sources = [key for key in ("joint", "body", "center_of_mass") if key in params]
    if len(sources) != 1:
        raise RobotFileError(f"{where}: give one of joint, body or center_of_mass")
    if "joint" in params:
        address = coordinate_address(model, params, where)
        return ("qpos", address), lambda data: data.qpos[..., address], ()
    axis = _axis(params, where)
    if "body" in params:
        body = body_id(model, params["body"], where)
        return ("xpos", body, axis), lambda data: data.xpos[..., body, axis], ("xpos",)
    if params["center_of_mass"] is not True:
        raise RobotFileError(f"{where}: center_of_mass must be true")
    mass = model.body_mass.copy()
    total = mass.sum()

    def center_of_mass(data: Data) -> np.ndarray:
        """Return the mass-weighted mean of the bodies' centres of mass (``xipos``)."""
        return dot(data.xipos[..., axis], mass) / total
    return ("com", axis), center_of_mass, ("xipos",)


def term_velocity(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Score the velocity of a joint coordinate, a body or the centre of mass over one step."""
    _check_keys(params, {"term", "joint", "body", "center_of_mass", "axis", "scale", "offset",
                         "max"}, where)
    key, read, fields = _position_reader(model, params, where)
    column = tracked.track(key, read)
    cap = finite_number(params, "max", where)

    def velocity(data: Data, before: np.ndarray, action: np.ndarray, dt: float) -> np.ndarray:
        return (read(data) - before[..., column]) / dt

    def capped(data: Data, before: np.ndarray, action: np.ndarray, dt: float) -> np.ndarray:
        return np.minimum(cap, velocity(data, before, action, dt))
    return Term(_affine(velocity if cap is None else capped, params, where), fields)


def term_position(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Score a joint coordinate or a body's position, optionally relative to the reference pose."""
    _check_keys(params, {"term", "joint", "body", "center_of_mass", "axis", "relative",
                         "scale", "offset"}, where)
    _, read, fields = _position_reader(model, params, where)
    if params.get("relative", False) is not True:
        return Term(_affine(lambda data, *_: read(data), params, where), fields)
    reference = mujoco.MjData(model)
    mujoco.mj_kinematics(model, reference)  # the position at qpos0
    origin = float(read(reference))
    return Term(_affine(lambda data, *_: read(data) - origin, params, where), fields)


def term_control_energy(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Σa² of the action the robot received (scale −1 by default: a cost)."""
    _check_keys(params, {"term", "scale", "offset"}, where)
    return Term(_affine(lambda data, before, action, dt: dot(action, action), params, where,
                        scale=-1.0))


def term_alive(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Score a constant bonus each step the episode lasts."""
    _check_keys(params, {"term", "value"}, where)
    value = finite_number(params, "value", where)
    if value is None:
        raise RobotFileError(f"{where}: alive needs a value")
    return Term(lambda data, *_: np.full(leading(data), value), constant=value)


def term_upright(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Score the cosine of a body's tilt: its z axis against the world's (1 upright)."""
    _check_keys(params, {"term", "body", "scale", "offset"}, where)
    body = body_id(model, params.get("body"), where)
    return Term(_affine(lambda data, *_: data.xmat[..., body, 8], params, where), ("xmat",))


def term_distance(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Score the distance of a body from a fixed target point (scale −1 by default: precision)."""
    _check_keys(params, {"term", "body", "target", "scale", "offset"}, where)
    body = body_id(model, params.get("body"), where)
    target = params.get("target")
    if not (isinstance(target, list) and len(target) == 3
            and all(finite_number({"t": t}, "t", where) is not None for t in target)):
        raise RobotFileError(f"{where}: target must be a point [x, y, z]")
    point = np.asarray(target, dtype=np.float64)

    def distance(data: Data, *_: Any) -> np.ndarray:
        offset = data.xpos[..., body, :] - point
        return np.sqrt(dot(offset, offset))
    return Term(_affine(distance, params, where, scale=-1.0), ("xpos",))


def term_joint_limit(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """How far the limited 1-DoF joints are beyond their range, summed (scale −1: a penalty)."""
    _check_keys(params, {"term", "scale", "offset"}, where)
    hinge_or_slide = (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) | \
        (model.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)
    joints = np.flatnonzero(model.jnt_limited.astype(bool) & hinge_or_slide)
    if not len(joints):
        raise RobotFileError(f"{where}: the model has no limited slide or hinge joint")
    address = model.jnt_qposadr[joints]
    low, high = model.jnt_range[joints].T.copy()

    def excess(data: Data, *_: Any) -> np.ndarray:
        q = data.qpos[..., address]
        beyond = np.maximum(low - q, 0.0) + np.maximum(q - high, 0.0)
        return fixed_order_sum(np.moveaxis(beyond, -1, 0).copy())
    return Term(_affine(excess, params, where, scale=-1.0))


def term_action_rate(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """Σ(a − a_prev)², the change of the controls over one step (scale −1: smoothness)."""
    _check_keys(params, {"term", "scale", "offset"}, where)
    columns = [tracked.track(("ctrl", i), lambda data, i=i: data.ctrl[..., i])
               for i in range(model.nu)]

    def rate(data: Data, before: np.ndarray, action: np.ndarray, dt: float) -> np.ndarray:
        change = action - before[..., columns]
        return dot(change, change)
    return Term(_affine(rate, params, where, scale=-1.0))


def _custom_spec(params: dict, where: str) -> tuple[str, str]:
    spec = params.get("function")
    module_name, _, name = str(spec).partition(":")
    if not module_name or not name:
        raise RobotFileError(f"{where}: function must be 'module:function', not {spec!r}")
    return module_name, name


def custom_function(params: dict, where: str) -> Callable[..., Any]:
    """Import a custom term's ``function: "module:name"``, or say in one line why not."""
    module_name, name = _custom_spec(params, where)
    try:
        return getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as exc:
        raise RobotFileError(f"{where}: cannot import {module_name}:{name}: {exc}") from None


def term_custom(model: Model, params: dict, where: str, tracked: Tracked) -> Term:
    """
    Score with ``function: "module:name"``, called as ``name(model, data, action, **params)``.

    It returns one number per copy (a scalar for one ``MjData``); the other keys of the term
    are its keyword arguments.  It may read ``qpos``, ``qvel``, ``ctrl``, ``xpos``, ``xipos``
    and ``xmat`` of ``data`` (what the batched simulator binds).  The module is imported when
    the term first scores, not when the robot is built: a model file that names one runs none
    of that code until its objectives are computed (serving never computes them), while a
    robot file read from disk checks the import at once (:func:`load_robot`).
    """
    spec = ":".join(_custom_spec(params, where))
    kwargs = {k: v for k, v in params.items() if k not in ("term", "function")}
    imported: list[Callable[..., Any]] = []

    def custom(data: Data, before: np.ndarray, action: np.ndarray, dt: float) -> np.ndarray:
        if not imported:
            imported.append(custom_function(params, where))
        value = np.asarray(imported[0](model, data, action, **kwargs), dtype=np.float64)
        if value.shape != leading(data):
            raise RobotFileError(f"{where}: {spec} returned shape {value.shape}, one number "
                                 f"per copy needs {leading(data)}")
        return value
    return Term(custom, ("xpos", "xipos", "xmat"))


OBJECTIVE_TERMS: dict[str, Callable[[Model, dict, str, Tracked], Term]] = {
    "velocity": term_velocity,
    "position": term_position,
    "control_energy": term_control_energy,
    "alive": term_alive,
    "upright": term_upright,
    "distance": term_distance,
    "joint_limit": term_joint_limit,
    "action_rate": term_action_rate,
    "custom": term_custom,
}


def objective_sums(unique: list[Term], objectives: list[list[int]]
                   ) -> Callable[[Data, np.ndarray, np.ndarray, float], list[np.ndarray]]:
    """
    Return a function of one step that sums each objective's terms, left to right.

    ``objectives`` lists, per objective, indices into ``unique``: a term that several
    objectives share with the same parameters (Hopper's energy, in both) is computed once a
    step, and a constant term (alive) is added as the number it is.  Both give the bits of
    computing every term as an array and adding them in order (tested), a few microseconds
    sooner: a single env's step is mostly such small numpy calls.
    """
    computed = [i for i, term in enumerate(unique) if term.constant is None]
    constants = [term.constant for term in unique]

    def sums(data: Data, before: np.ndarray, action: np.ndarray, dt: float) -> list[np.ndarray]:
        values = list(constants)
        for i in computed:
            values[i] = unique[i].value(data, before, action, dt)
        totals = []
        for indices in objectives:
            total = values[indices[0]]
            for i in indices[1:]:
                total = total + values[i]
            totals.append(np.full(leading(data), total) if isinstance(total, float) else total)
        return totals
    return sums


# ---------------------------------------------------------------------------------------------
# Health checks: the episode terminates as soon as one fails.  Written as "healthy" tests so
# that a NaN state, which fails every comparison, terminates.


@dataclass(frozen=True)
class HealthyRange:
    """A joint coordinate the episode ends outside of: ``low < x < high`` (``<=`` if inclusive)."""

    address: int
    low: float | None
    high: float | None
    inclusive: bool


def health_check(model: Model, params: dict, where: str) -> HealthyRange:
    """Read a joint coordinate's healthy range (``min``/``max``, strict unless ``inclusive``)."""
    _check_keys(params, {"joint", "axis", "min", "max", "inclusive", "degrees"}, where)
    address = coordinate_address(model, params, where)
    low, high = finite_number(params, "min", where), finite_number(params, "max", where)
    if low is None and high is None:
        raise RobotFileError(f"{where}: give min, max or both")
    if params.get("degrees", False) is True:
        low = None if low is None else float(np.deg2rad(low))
        high = None if high is None else float(np.deg2rad(high))
    return HealthyRange(address, low, high, params.get("inclusive", False) is True)


def finite_state(data: Data) -> np.ndarray:
    return np.isfinite(data.qpos).all(-1) & np.isfinite(data.qvel).all(-1)


def termination(ranges: list[HealthyRange], finite: bool = False
                ) -> Callable[[Model, Data], np.ndarray]:
    """
    Return ``terminated(model, data)``: whether a coordinate left its range.

    Or, with ``finite``, whether the state is not finite; never, without either.  The ranges
    are checked together, each bound written inclusive: a strict ``b < x`` is exactly
    ``nextafter(b, +inf) <= x`` for every x (NaN fails both; the bounds are finite), and a
    missing bound is ``-inf <= x`` (or ``x <= inf``), true for every x but NaN, which fails
    the range's other bound anyway.  One env's few coordinates are compared in Python, a
    batch's in two numpy comparisons.
    """
    def bound(value: float | None, inclusive: bool, outward: float) -> float:
        if value is None:
            return outward
        return value if inclusive else float(np.nextafter(value, -outward))

    at = np.array([r.address for r in ranges], dtype=int)
    low = np.array([bound(r.low, r.inclusive, -np.inf) for r in ranges])
    high = np.array([bound(r.high, r.inclusive, np.inf) for r in ranges])
    bounds = list(zip(at.tolist(), low.tolist(), high.tolist()))

    def out_of_range(data: Data) -> np.ndarray:
        qpos = data.qpos
        if qpos.ndim == 1:  # one env: Python compares its few floats sooner than numpy calls
            return np.bool_(not all(lo <= qpos[i] <= hi for i, lo, hi in bounds))
        if len(bounds) == 1:  # (no gather, no reduction)
            (i, lo, hi), = bounds
            x = qpos[..., i]
            return ~((lo <= x) & (x <= hi))
        x = qpos[..., at]
        return ~((low <= x) & (x <= high)).all(-1)

    if not ranges:
        if not finite:
            return lambda model, data: np.zeros(leading(data), dtype=bool)
        return lambda model, data: ~finite_state(data)
    if not finite:
        return lambda model, data: out_of_range(data)
    return lambda model, data: out_of_range(data) | ~finite_state(data)
