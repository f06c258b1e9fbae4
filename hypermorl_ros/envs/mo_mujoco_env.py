"""
A gymnasium env for one problem (a robot file), following the MO-Gymnasium convention.

``step()`` returns the reward *vector* (one entry per objective) and the env has a
``reward_space``.  The env is written on the ``mujoco`` bindings directly rather than on
gymnasium's ``MujocoEnv`` because the benchmark's semantics differ from it in ways that matter:
gymnasium calls ``mj_rnePostConstraint`` after every step (filling Humanoid's ``cfrc_ext``) and
adds reset noise, the original never did.  The time limit is gymnasium's ``TimeLimit`` wrapper,
added at registration (the robot file's ``episode.max_steps``).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import mujoco
import numpy as np

from hypermorl_ros.envs.problems import (Problem, begin_step, derive_observed, end_step,
                                         reset_state)


class MOMujocoEnv(gymnasium.Env):
    """One problem; ``problem`` is its name, e.g. ``"MO-Hopper-v2"`` (registered by ``envs``)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, problem: str, render_mode: str | None = None,
                 width: int = 480, height: int = 480, shadows: bool = True):
        from hypermorl_ros.envs import problem_for  # (the package imports this module)
        found = problem_for(problem)
        if found is None:
            raise ValueError(f"unknown problem {problem!r}")
        self.problem: Problem = found
        self.model = found.build_model()
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep * self.problem.frame_skip)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        low, high = self.model.actuator_ctrlrange.T.copy()
        self.action_space = gymnasium.spaces.Box(low.astype(np.float32), high.astype(np.float32))
        obs_dim = self.problem.observe(self.model, self.data).shape[0]
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float64)
        self.reward_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.problem.obj_dim,),
                                                 np.float64)
        self.reward_dim = self.problem.obj_dim
        self._ctrl_low, self._ctrl_high = low, high

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._render_size = (height, width)
        # Shadows and reflections cost five times the rest of a frame in software GL
        # (bench/live_frames.py): a live view at 10+ frames a second goes without them.
        self._shadows = shadows
        self._renderer: mujoco.Renderer | None = None

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return reset_state(self.problem, self.model, self.data, self.np_random), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        action, before = begin_step(self.problem, self.model, self.data, action,
                                    self._ctrl_low, self._ctrl_high)
        mujoco.mj_step(self.model, self.data, nstep=self.problem.frame_skip)
        if self.problem.forward_after_step:  # derived quantities of this state, not the last
            derive_observed(self.model, self.data)
        obs, objectives, terminated = end_step(self.problem, self.model, self.data, before,
                                               action, self.dt)
        return obs, objectives, bool(terminated), False, {"obj": objectives}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            height, width = self._render_size
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
            flags = self._renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = \
                self._shadows
        camera = "track" if self.model.ncam > 0 else -1
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
