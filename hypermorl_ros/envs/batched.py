"""
Many copies of one problem, stepped together: the physics on MuJoCo's C threads, the rest batched.

The gym env spends most of a step outside MuJoCo (the wrapper chain, argument checks, a dozen
small numpy calls), and a list of envs steps one after the other.  :class:`BatchedSimulator`
keeps the copies in one :class:`mujoco.batch.Batch`: each copy is a row of
``mjSTATE_INTEGRATION`` state, a control step is one call that runs ``mj_step`` for every copy
on a pool of C threads (no GIL, no worker process, no pipe; bit-identical at any thread count),
and the problem's observation, objective and termination functions then run once for the whole
batch on its ``(copies, ...)`` fields.  Those are the functions the gym env runs on its one
``MjData``, so a copy's trajectory is the env's bit for bit: observations, objectives,
terminations, the time limit and resets included (``test/test_batched.py``, every built-in
problem and the example robots).  Any other env id (MO-Gymnasium's, say) gets
:class:`SequentialEnvs`, the same interface over gym envs stepped one after the other;
:func:`make_simulator` picks.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

import mujoco
import mujoco.batch
import numpy as np
from gymnasium.utils import seeding

from hypermorl_ros.core.robot_layout import limit_action
from hypermorl_ros.envs import ProblemRef, make_env, name_of, problem_for
from hypermorl_ros.envs.problems import add_reset_noise, end_step

# What a copy's state row holds: all mj_step needs to continue exactly, the constraint solver's
# warm start included (mjSTATE_FULLPHYSICS leaves it out, and a copy in contact then steps
# differently in the last bits).  The batch keeps its rows in this layout.
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class BatchedSimulator:
    """``num_envs`` copies of one problem (a robot file) behind one ``step`` (see the module)."""

    def __init__(self, ref: ProblemRef, num_envs: int, num_threads: int | None = None):
        problem = problem_for(ref)
        if problem is None:
            raise ValueError(f"{name_of(ref)} is not a robot file's problem")
        self.problem, self.num_envs = problem, num_envs
        self.model = problem.build_model()
        threads = min(num_threads or len(os.sched_getaffinity(0)), num_envs)
        self.batch = mujoco.batch.Batch(self.model, num_envs, nthread=threads)
        # The fields the problems read, bound once (derived ones are copied out from the first
        # call on): making a state field's view costs ~3 µs, and a control step reads a dozen.
        self.fields = SimpleNamespace(**{name: self.batch.bind(name) for name in
                                         ("qpos", "qvel", "ctrl", *problem.derived_fields)})
        self.dt = float(self.model.opt.timestep * problem.frame_skip)
        self.low, self.high = self.model.actuator_ctrlrange.T.copy()
        self.obs_dim = problem.observe(self.model, mujoco.MjData(self.model)).shape[0]
        self.rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.episode_steps = np.zeros(num_envs, dtype=np.int64)
        # Each copy's `progress` (the positions its velocities are differences of), as the last
        # call left it.  Where they are derived fields (Ant's torso, Humanoid's centre of mass)
        # no state row holds them, so the simulator keeps them to save them with the state.
        self.progress = np.zeros((num_envs, len(problem.progress(self.model, self.fields)[0])))
        # Derived quantities of the new state (Humanoid's): one mj_forward after each step.
        self._stage = (mujoco.mjtStage.mjSTAGE_ACC if problem.forward_after_step
                       else mujoco.mjtStage.mjSTAGE_NONE)

    def reset(self, index: int, seed: int | None = None) -> np.ndarray:
        """Start a new episode in copy ``index``; ``seed`` reseeds it (as ``env.reset``)."""
        if seed is not None:
            self.rngs[index] = seeding.np_random(seed)[0]
        self.episode_steps[index] = 0
        fields, ids = self.fields, [index]
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        add_reset_noise(self.problem, self.model, fields.qpos[index], fields.qvel[index],
                        self.rngs[index])
        self.batch.forward(ids)
        self.progress[index] = self.problem.progress(self.model, fields)[index]
        return self.problem.observe(self.model, fields)[index]

    def step(self, actions: np.ndarray, active: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        Advance the copies where ``active`` (default all) by one control step.

        Returns (observations, objectives, terminated, truncated) for all copies; inactive
        rows are zero/False.  ``truncated`` is the time limit, as gymnasium's ``TimeLimit``.
        """
        problem, fields = self.problem, self.fields
        ids = None if active is None else np.flatnonzero(active)
        applied = limit_action(problem.clip_action, np.asarray(actions, dtype=np.float64),
                               self.low, self.high)
        if ids is None:
            fields.ctrl[:] = applied
        else:
            fields.ctrl[ids] = applied[ids]
        self.batch.step(ids, nstep=problem.frame_skip, stage=self._stage)
        obs, objectives, terminated = end_step(problem, self.model, fields, self.progress,
                                               applied, self.dt)
        progress = problem.progress(self.model, fields)
        if ids is None:
            self.progress[:] = progress
            self.episode_steps += 1
        else:
            idle = np.ones(self.num_envs, dtype=bool)
            idle[ids] = False
            obs[idle], objectives[idle], terminated[idle] = 0.0, 0.0, False
            self.progress[ids] = progress[ids]
            self.episode_steps[ids] += 1
        truncated = self.episode_steps >= problem.max_episode_steps
        if ids is not None:
            truncated[idle] = False
        return obs, objectives, terminated, truncated

    def get_state(self) -> dict:
        """
        Return everything the copies carry from step to step, for an exact resume.

        Each copy's ``mjSTATE_INTEGRATION`` row (time, positions, velocities, activations,
        controls and the solver's warm start), its progress, reset RNG and episode step count.
        :meth:`set_state` continues bit for bit from there.
        """
        return {"physics": self.batch.state.copy(), "progress": self.progress.copy(),
                "episode_steps": self.episode_steps.copy(),
                "rngs": [rng.bit_generator.state for rng in self.rngs]}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` of a simulator of the same problem and size."""
        physics = np.asarray(state["physics"], dtype=np.float64)
        # Checkpoints written before the warm start was saved hold FULLPHYSICS states.
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        sizes = (mujoco.mj_stateSize(self.model, _STATE), mujoco.mj_stateSize(self.model, full))
        if physics.ndim != 2 or len(physics) != self.num_envs or physics.shape[1] not in sizes:
            raise ValueError(f"a simulator state of shape {physics.shape} does not fit "
                             f"{self.num_envs} copies of {self.problem.env_id}")
        if physics.shape[1] == sizes[0]:
            self.batch.state[:] = physics
        else:
            data = mujoco.MjData(self.model)
            for i, row in enumerate(physics):
                mujoco.mj_resetData(self.model, data)
                mujoco.mj_setState(self.model, data, row, full)
                mujoco.mj_getState(self.model, data, self.batch.state[i], _STATE)
        for rng, saved in zip(self.rngs, state["rngs"]):
            rng.bit_generator.state = saved
        self.episode_steps[:] = np.asarray(state["episode_steps"])
        self.batch.forward()  # the derived fields of the restored states
        if "progress" in state:
            self.progress[:] = np.asarray(state["progress"])
        else:  # (older checkpoints: the progress of the state itself, close but not exact)
            self.progress[:] = self.problem.progress(self.model, self.fields)

    def close(self) -> None:
        """Nothing to release: the batch's threads end with it."""


class SequentialEnvs:
    """The :class:`BatchedSimulator` interface over gym envs, for ids without a robot file."""

    def __init__(self, env_id: str, num_envs: int):
        self.envs = [make_env(env_id) for _ in range(num_envs)]
        self.num_envs = num_envs
        space = self.envs[0].action_space
        self.low, self.high = space.low.astype(np.float64), space.high.astype(np.float64)
        self.obs_dim = self.envs[0].observation_space.shape[0]
        self.obj_dim = self.envs[0].unwrapped.reward_space.shape[0]

    def reset(self, index: int, seed: int | None = None) -> np.ndarray:
        return np.asarray(self.envs[index].reset(seed=seed)[0], dtype=np.float64)

    def get_state(self) -> None:
        """Gym envs expose no state to save: a resume starts their episodes afresh."""
        return None

    def step(self, actions: np.ndarray, active: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        obs = np.zeros((self.num_envs, self.obs_dim))
        objectives = np.zeros((self.num_envs, self.obj_dim))
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        indices = np.arange(self.num_envs) if active is None else np.flatnonzero(active)
        for i in indices:
            o, r, terminated[i], truncated[i], _ = self.envs[i].step(actions[i])
            obs[i], objectives[i] = o, r
        return obs, objectives, terminated, truncated

    def close(self) -> None:
        for env in self.envs:
            env.close()


def make_simulator(ref: ProblemRef, num_envs: int,
                   num_threads: int | None = None) -> BatchedSimulator | SequentialEnvs:
    """Return a :class:`BatchedSimulator` for a robot file's problem, else SequentialEnvs."""
    if problem_for(ref) is not None:
        return BatchedSimulator(ref, num_envs, num_threads)
    return SequentialEnvs(name_of(ref), num_envs)
