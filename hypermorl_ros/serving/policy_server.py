"""
Serving a learned Pareto set: preference in, policy out, joint states in, efforts out.

:class:`PolicyServer` is the controller without ROS: it generates θ(ω) once per preference
(not per step; :func:`hypermorl_ros.core.preferences.validate_preference` checks them first),
rebuilds the policy observation from joint states with the problem's one observation function,
and returns efforts that are always finite and inside the actuator ranges wherever the training
env clamps (Humanoid leaves that to the actuator, as its env does).  The ROS ``controller``
node is a thin layer over it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hypermorl_ros.envs import model_problem
from hypermorl_ros.envs.problems import limit_action
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.core.policy import DeterministicActor
from hypermorl_ros.serving.joints import JointMap


class PolicyServer:
    """A model, bound to the MuJoCo model of the robot it was trained on."""

    def __init__(self, model: HyperMORLModel):
        self.model = model
        self.problem = model_problem(model)
        if self.problem is None:
            raise ValueError(f"{model.env_id} has no robot file; the controller serves models "
                             "of robot files (it needs their joint layout)")
        self.mj_model = self.problem.build_model()
        self.mj_data = mujoco.MjData(self.mj_model)
        self.joints = JointMap.from_model(self.mj_model)
        self.low, self.high = self.joints.ctrl_low, self.joints.ctrl_high
        self.set_preference(np.full(model.obj_dim, 1.0 / model.obj_dim))

    def set_preference(self, preference: np.ndarray) -> None:
        """Generate θ(ω) for an already-validated preference (the same bits evaluation uses)."""
        self.preference = np.asarray(preference, dtype=np.float64)
        self._actor = DeterministicActor(self.model.layout,
                                         self.model.generate(self.preference[None]))

    def observation(self, names, positions, velocities, efforts, odometry=None) -> np.ndarray:
        self.joints.load(self.mj_model, self.mj_data, names, positions, velocities, efforts,
                         odometry, forward=self.problem.observe_needs_forward)
        return self.problem.observe(self.mj_model, self.mj_data)

    def act(self, names, positions, velocities, efforts, odometry=None) -> np.ndarray:
        """
        Efforts for one joint state (the deterministic action), clamped as the env clamps.

        Raises :class:`StateError` for a state that cannot be used; never returns non-finite
        values (a non-finite policy output becomes zeros).
        """
        obs = self.observation(names, positions, velocities, efforts, odometry)
        action = self._actor(self.model.normalize(obs)[None])[0]
        if not np.isfinite(action).all():
            return np.zeros_like(action)
        # Clamped as the env clamps: Humanoid's env scores energy on the control as sent.
        return limit_action(self.problem, action, self.low, self.high)
