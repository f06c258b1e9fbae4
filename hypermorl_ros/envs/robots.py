"""
MuJoCo models of the seven PGMORL problems, built from gymnasium's bundled assets.

PGMORL shipped its own XML files (MuJoCo 2, partly ``coordinate="global"``) that current
MuJoCo refuses to load.  Gymnasium ships local-coordinate versions of the same robots, so each
builder here loads gymnasium's file with :class:`mujoco.MjSpec` and re-applies exactly the edits
PGMORL made (paper §4.1).  ``test/test_models.py`` compiles these models next to the
reference XMLs and checks the physics is the same.
"""

from __future__ import annotations

import copy
import functools
import os
from typing import Callable

import gymnasium
import mujoco

_ASSETS = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets")


def _load(filename: str) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(os.path.join(_ASSETS, filename))


def _actuated_joints(spec: mujoco.MjSpec) -> list:
    return [spec.joint(actuator.target) for actuator in spec.actuators]


def _set_floor_size(spec: mujoco.MjSpec, half_x: float, half_y: float, z: float) -> None:
    spec.geom("floor").size = [half_x, half_y, z]


def swimmer_spec() -> mujoco.MjSpec:
    """Swimmer: gear 300 on both motors (gym 150); joint names as in PGMORL's XML."""
    spec = _load("swimmer.xml")
    renames = {"free_body_rot": "rot", "motor1_rot": "rot2", "motor2_rot": "rot3"}
    for old, new in renames.items():
        spec.joint(old).name = new
    for actuator in spec.actuators:
        actuator.target = renames[actuator.target]
        actuator.gear[0] = 300.0
    return spec


def half_cheetah_spec() -> mujoco.MjSpec:
    """
    HalfCheetah: only the floor is larger (80 instead of 40); physics is gym's.

    gym's file scales the robot to 14 kg with the compiler's ``settotalmass``, which MuJoCo 4
    deprecates; :func:`_compiled` applies the same scaling with ``mj_setTotalmass`` instead.
    """
    spec = _load("half_cheetah.xml")
    _set_floor_size(spec, 80.0, 80.0, 80.0)
    spec.compiler.settotalmass = -1.0
    return spec


def walker2d_spec() -> mujoco.MjSpec:
    """
    Walker2d: joint damping 3 (gym 0.1), geom density 1500 (gym 1000), right foot friction 0.9.

    Gymnasium's v5 model gives both feet friction 1.9; PGMORL (like gym 0.15) has 0.9 on the right.
    """
    spec = _load("walker2d_v5.xml")
    for joint in _actuated_joints(spec):
        joint.damping[0] = 3.0
    for geom in spec.geoms:
        geom.density = 1500.0
    spec.geom("foot_geom").friction[0] = 0.9
    return spec


def ant_spec() -> mujoco.MjSpec:
    """Ant: gear 100 on all eight motors (gym 150), floor 300 x 300."""
    spec = _load("ant.xml")
    for actuator in spec.actuators:
        actuator.gear[0] = 100.0
    _set_floor_size(spec, 300.0, 300.0, 300.0)
    return spec


def hopper_spec() -> mujoco.MjSpec:
    """Hopper: damping 40, unlimited leg joints, ctrlrange +-2/+-2/+-4 and gear 200/200/300."""
    spec = _load("hopper.xml")
    for joint in _actuated_joints(spec):
        joint.damping[0] = 40.0
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.range = [0.0, 0.0]
    for actuator, ctrl, gear in zip(spec.actuators, (2.0, 2.0, 4.0), (200.0, 200.0, 300.0)):
        actuator.ctrlrange = [-ctrl, ctrl]
        actuator.gear[0] = gear
    _set_floor_size(spec, 80.0, 80.0, 80.0)
    return spec


def humanoid_spec() -> mujoco.MjSpec:
    """Humanoid: physics identical to gym's; only the floor is 100 x 100."""
    spec = _load("humanoid.xml")
    floor = spec.geom("floor")
    floor.size = [100.0, 100.0, floor.size[2]]
    return spec


SPEC_BUILDERS: dict[str, Callable[[], mujoco.MjSpec]] = {
    "swimmer": swimmer_spec,
    "half_cheetah": half_cheetah_spec,
    "walker2d": walker2d_spec,
    "ant": ant_spec,
    "hopper": hopper_spec,
    "humanoid": humanoid_spec,
}


# Robots whose original file rescales every body to a total mass (kg).
TOTAL_MASS = {"half_cheetah": 14.0}


@functools.lru_cache(maxsize=None)
def _compiled(robot: str) -> mujoco.MjModel:
    model = SPEC_BUILDERS[robot]().compile()
    if robot in TOTAL_MASS:
        mujoco.mj_setTotalmass(model, TOTAL_MASS[robot])
        mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def build_model(robot: str) -> mujoco.MjModel:
    """
    Return a fresh :class:`mujoco.MjModel` of one robot (``swimmer``, ``hopper``, ...).

    The compiled model is cached and copied, so envs that change a model never affect others.
    """
    if robot not in SPEC_BUILDERS:
        raise KeyError(f"unknown robot {robot!r}; known: {', '.join(SPEC_BUILDERS)}")
    return copy.deepcopy(_compiled(robot))
