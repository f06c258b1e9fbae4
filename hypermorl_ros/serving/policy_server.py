"""
Serving a learned Pareto set: preference in, policy out, joint states in, efforts out.

:class:`PolicyServer` is the controller without ROS: it generates θ(ω) once per preference
(not per step; :func:`hypermorl_ros.core.preferences.validate_preference` checks them first),
rebuilds the policy observation from joint states with the robot's one observation function,
and returns efforts that are always finite and inside the actuator ranges wherever the training
env clamps (Humanoid leaves that to the actuator, as its env does).  The ROS ``controller``
node is a thin layer over it.

A model file records its robot's layout (``core/robot_layout.py``): where the observation is
made of joint coordinates, the server reads it from them and never imports MuJoCo (22 MiB of a
robot computer's memory, and its start).  An observation of fields MuJoCo derives (Humanoid's
body inertias and velocities), or a model file older than layouts, is served from a MuJoCo
state of the robot, after MuJoCo's forward pass where the observation needs it.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.core.policy import DeterministicActor


class PolicyServer:
    """A model, bound to the layout of the robot it was trained on."""

    def __init__(self, model: HyperMORLModel):
        self.model = model
        layout = model.robot_layout
        if layout is not None and layout.observation is not None:
            self.layout, self.state = layout, layout.joints.coordinates()
            self._observe: Callable[[], np.ndarray] = lambda: layout.observe(self.state)
            self._forward: Callable[[], None] | None = None
        else:
            self._bind_mujoco()
        self.joints = self.layout.joints
        self.low, self.high = self.joints.ctrl_low, self.joints.ctrl_high
        self.set_preference(np.full(model.obj_dim, 1.0 / model.obj_dim))

    def _bind_mujoco(self) -> None:
        """Serve from a MuJoCo state of the robot (imports MuJoCo: see the module's docstring)."""
        import mujoco

        from hypermorl_ros.envs import model_problem

        problem = model_problem(self.model)
        if problem is None:
            raise ValueError(f"{self.model.env_id} has no robot file; the controller serves "
                             "models of robot files (it needs their joint layout)")
        if problem.robot.layout is None:
            raise ValueError(f"robot {problem.env_id} has a ball joint, which no ROS joint "
                             "state carries: the controller cannot serve it")
        model = problem.build_model()
        self.layout, self.state = problem.robot.layout, mujoco.MjData(model)
        self._observe = lambda: problem.observe(model, self.state)
        self._forward = ((lambda: mujoco.mj_forward(model, self.state))
                         if problem.observe_needs_forward else None)

    def set_preference(self, preference: np.ndarray) -> None:
        """Generate θ(ω) for an already-validated preference (the same bits evaluation uses)."""
        self.preference = np.asarray(preference, dtype=np.float64)
        self._actor = DeterministicActor(self.model.layout,
                                         self.model.generate(self.preference[None]))

    def observation(self, names, positions, velocities, efforts,
                    odometry: Any = None) -> np.ndarray:
        self.joints.load(self.state, names, positions, velocities, efforts, odometry)
        if self._forward is not None:
            self._forward()
        return self._observe()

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
        return self.layout.limit(action)
