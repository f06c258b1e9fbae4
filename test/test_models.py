"""
The built-in robot files compile to the same physics as the PGMORL benchmark's own XMLs.

The reference files are PGMORL's (``hopper``, ``walker2d`` and ``swimmer`` in their
local-coordinate conversions, which load in current MuJoCo).  Tolerances: relative 1e-5, because
the converted reference files store joint ranges with 6 significant digits (-2.61799 for -150°);
everything else agrees to machine precision.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hypermorl_ros.envs import make_env, problem_for
from reference_data import reference_path

# The reference file of each built-in problem (Hopper-v3 shares Hopper-v2's robot).
REFERENCE_XML = {
    "MO-Swimmer-v2": "swimmer_local.xml",
    "MO-HalfCheetah-v2": "half_cheetah.xml",
    "MO-Walker2d-v2": "walker2d_local.xml",
    "MO-Ant-v2": "ant.xml",
    "MO-Hopper-v2": "hopper_local.xml",
    "MO-Hopper-v3": "hopper_local.xml",
    "MO-Humanoid-v2": "humanoid.xml",
}

# Compiled-model fields that define the dynamics.  Geom sizes are compared for the robot's own
# geoms only: the floors were enlarged in PGMORL's files and are compared separately.
FIELDS = [
    "opt.timestep", "opt.integrator", "opt.density", "opt.viscosity", "opt.iterations",
    "opt.tolerance", "opt.cone", "opt.solver", "opt.disableflags", "opt.enableflags",
    "opt.gravity", "opt.o_solref", "opt.o_solimp",
    "nq", "nv", "nu", "nbody", "ngeom", "njnt",
    "actuator_gear", "actuator_ctrlrange", "actuator_ctrllimited", "actuator_forcerange",
    "actuator_forcelimited", "actuator_trnid", "actuator_gainprm", "actuator_biasprm",
    "dof_damping", "dof_armature", "dof_frictionloss",
    "jnt_type", "jnt_limited", "jnt_range", "jnt_stiffness", "jnt_margin", "jnt_solref",
    "jnt_solimp", "qpos0", "qpos_spring",
    "body_mass", "body_inertia", "body_parentid",
    "geom_type", "geom_friction", "geom_contype", "geom_conaffinity", "geom_condim",
    "geom_margin", "geom_gap", "geom_solref", "geom_solimp", "geom_solmix", "geom_priority",
    "geom_bodyid",
]


def _field(model: mujoco.MjModel, name: str) -> np.ndarray:
    value = model
    for part in name.split("."):
        value = getattr(value, part)
    return np.atleast_1d(np.asarray(value, dtype=float))


def _reference_model(problem_id: str) -> mujoco.MjModel:
    path = reference_path("pgmorl-assets", REFERENCE_XML[problem_id])
    return mujoco.MjModel.from_xml_path(str(path))


@pytest.mark.parametrize("robot", sorted(REFERENCE_XML))
def test_same_physics_as_reference(robot: str) -> None:
    ours, ref = problem_for(robot).build_model(), _reference_model(robot)
    for name in FIELDS:
        a, b = _field(ours, name), _field(ref, name)
        assert a.shape == b.shape, f"{robot}: {name} shape {a.shape} != {b.shape}"
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-9, err_msg=f"{robot}: {name}")
    robot_geoms = ours.geom_bodyid > 0
    np.testing.assert_allclose(ours.geom_size[robot_geoms], ref.geom_size[robot_geoms],
                               rtol=1e-9, err_msg=f"{robot}: geom_size")
    # Joint names are the benchmark's, so ROS joint states carry the names users know.
    for j in range(ref.njnt):
        assert ours.joint(j).name == ref.joint(j).name


def _rollout_reference(problem_id: str, qpos: np.ndarray, qvel: np.ndarray,
                       actions: np.ndarray) -> np.ndarray:
    """Return qpos after each control step, simulated on the reference XML with raw mujoco."""
    problem = problem_for(problem_id)
    model = _reference_model(problem_id)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    low, high = model.actuator_ctrlrange.T
    trajectory = []
    for action in actions:
        data.ctrl[:] = np.clip(action, low, high) if problem.clip_action else action
        for _ in range(problem.frame_skip):
            mujoco.mj_step(model, data)
        trajectory.append(data.qpos.copy())
    return np.array(trajectory)


# Control steps compared under full-range random actions, to 1e-6 (the reference files round
# joint limits to 6 digits, which shows once a limit is hit).  The legged robots agree well
# past touchdown.  The swimmer is compared until its first joint-limit hit (step 16): the
# reference file rounds the limit to 6 digits (1.74533 for 100°), ours keeps it exact.
STEPS = {"MO-Swimmer-v2": 15, "MO-HalfCheetah-v2": 150, "MO-Walker2d-v2": 150, "MO-Ant-v2": 150,
         "MO-Hopper-v2": 150, "MO-Hopper-v3": 150, "MO-Humanoid-v2": 150}


@pytest.mark.parametrize("problem_id", sorted(STEPS))
def test_same_trajectory_as_reference(problem_id: str) -> None:
    env = make_env(problem_id)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (STEPS[problem_id], env.action_space.shape[0]))
    actions *= env.action_space.high
    env.reset(seed=0)
    data = env.unwrapped.data
    expected = _rollout_reference(problem_id, data.qpos.copy(), data.qvel.copy(), actions)
    for t, action in enumerate(actions):
        _, _, terminated, _, _ = env.step(action)
        np.testing.assert_allclose(data.qpos, expected[t], rtol=1e-6, atol=1e-6,
                                   err_msg=f"{problem_id} step {t}")
        if terminated:
            break
