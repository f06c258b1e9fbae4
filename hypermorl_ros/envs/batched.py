"""
Many copies of one problem, stepped together: the physics in C threads, the rest shared.

The gym env spends most of a step outside MuJoCo (the wrapper chain, argument checks), and a
list of envs steps one after the other.  :class:`BatchedSimulator` keeps one ``MjData`` per
copy and runs each control step in three parts: the problem's :func:`begin_step` for every
copy, ``mj_step`` for every copy (in threads, one per core, where that is measured faster:
MuJoCo releases the GIL while it steps), and the problem's :func:`end_step` for every copy.
Those are the functions the gym env runs around its own ``mj_step``, on the same data, so a
copy's trajectory is the env's bit for bit: observations, objectives, terminations, the time
limit and resets included (``test/test_batched.py``, all seven problems).  Any other env id
(MO-Gymnasium's, say) gets :class:`SequentialEnvs`, the same interface over gym envs stepped
one after the other; :func:`make_simulator` picks.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from gymnasium.utils import seeding

from hypermorl_ros.envs import make_env, problem_for
from hypermorl_ros.envs.problems import begin_step, end_step, reset_state
from hypermorl_ros.envs.robots import build_model

# What a copy's saved state holds: all mj_step needs to continue exactly (see get_state).
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class BatchedSimulator:
    """``num_envs`` copies of one benchmark problem behind one ``step`` (see the module)."""

    def __init__(self, env_id: str, num_envs: int, num_threads: int | None = None):
        problem = problem_for(env_id)
        if problem is None:
            raise ValueError(f"{env_id} is not one of the benchmark problems")
        self.problem, self.num_envs = problem, num_envs
        self.model = build_model(problem.robot)
        self.datas = [mujoco.MjData(self.model) for _ in range(num_envs)]
        self.dt = float(self.model.opt.timestep * problem.frame_skip)
        self.low, self.high = self.model.actuator_ctrlrange.T.copy()
        self.obs_dim = problem.observe(self.model, self.datas[0]).shape[0]
        self.rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.episode_steps = np.zeros(num_envs, dtype=np.int64)
        threads = min(num_threads or os.cpu_count() or 1, num_envs)
        self._pool = ThreadPoolExecutor(threads - 1) if threads > 1 else None
        self._threads = threads
        if num_threads is None and self._pool is not None and not self._threads_pay():
            self.close()
            self._pool, self._threads = None, 1

    def reset(self, index: int, seed: int | None = None) -> np.ndarray:
        """Start a new episode in copy ``index``; ``seed`` reseeds it (as ``env.reset``)."""
        if seed is not None:
            self.rngs[index] = seeding.np_random(seed)[0]
        self.episode_steps[index] = 0
        return reset_state(self.problem, self.model, self.datas[index], self.rngs[index])

    def step(self, actions: np.ndarray, active: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        Advance the copies where ``active`` (default all) by one control step.

        Returns (observations, objectives, terminated, truncated) for all copies; inactive
        rows are zero/False.  ``truncated`` is the time limit, as gymnasium's ``TimeLimit``.
        """
        indices = np.arange(self.num_envs) if active is None else np.flatnonzero(active)
        applied = {}
        for i in indices:
            applied[i] = begin_step(self.problem, self.model, self.datas[i], actions[i],
                                    self.low, self.high)
        self._physics(indices)
        obs = np.zeros((self.num_envs, self.obs_dim))
        objectives = np.zeros((self.num_envs, self.problem.obj_dim))
        terminated = np.zeros(self.num_envs, dtype=bool)
        for i in indices:
            action, before = applied[i]
            obs[i], objectives[i], terminated[i] = end_step(
                self.problem, self.model, self.datas[i], before, action, self.dt)
        self.episode_steps[indices] += 1
        truncated = np.zeros(self.num_envs, dtype=bool)
        truncated[indices] = self.episode_steps[indices] >= self.problem.max_episode_steps
        return obs, objectives, terminated, truncated

    def get_state(self) -> dict:
        """
        Return everything the copies carry from step to step, for an exact resume.

        Each copy's ``mj_getState`` under ``mjSTATE_INTEGRATION``: time, positions,
        velocities, activations and the constraint solver's warm start (the accelerations
        it starts from; ``mjSTATE_FULLPHYSICS`` leaves it out, and a copy in contact then
        steps differently in the last bits), plus its reset RNG and episode step count.
        :meth:`set_state` continues bit for bit from there.
        """
        physics = np.zeros((self.num_envs, mujoco.mj_stateSize(self.model, _STATE)))
        for i, data in enumerate(self.datas):
            mujoco.mj_getState(self.model, data, physics[i], _STATE)
        return {"physics": physics, "episode_steps": self.episode_steps.copy(),
                "rngs": [rng.bit_generator.state for rng in self.rngs]}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` of a simulator of the same problem and size."""
        physics = np.asarray(state["physics"], dtype=np.float64)
        # (checkpoints written before the warm start was saved hold FULLPHYSICS states)
        specs = {mujoco.mj_stateSize(self.model, spec): spec
                 for spec in (_STATE, mujoco.mjtState.mjSTATE_FULLPHYSICS)}
        if physics.ndim != 2 or len(physics) != self.num_envs or physics.shape[1] not in specs:
            raise ValueError(f"a simulator state of shape {physics.shape} does not fit "
                             f"{self.num_envs} copies of {self.problem.env_id}")
        for i, data in enumerate(self.datas):
            mujoco.mj_setState(self.model, data, physics[i], specs[physics.shape[1]])
            self.rngs[i].bit_generator.state = state["rngs"][i]
        self.episode_steps[:] = np.asarray(state["episode_steps"])

    def _physics(self, indices: np.ndarray, datas: list | None = None) -> None:
        datas = self.datas if datas is None else datas

        def run(part: np.ndarray) -> None:
            for i in part:
                mujoco.mj_step(self.model, datas[i], nstep=self.problem.frame_skip)

        if self._pool is None or len(indices) < 2:
            run(indices)
            return
        # The calling thread steps the first part itself: one hand-off fewer per step.
        first, *rest = [p for p in np.array_split(indices, self._threads) if len(p)]
        futures = [self._pool.submit(run, part) for part in rest]
        run(first)
        for future in futures:
            future.result()

    def _threads_pay(self, rounds: int = 3, sample_s: float = 0.02) -> bool:
        """
        Tell whether stepping in threads beats one thread here, timing both on scratch copies.

        Handing work to a thread and back costs tens to hundreds of microseconds (more on a
        loaded VM), and the worker's bookkeeping takes the GIL from the policy and the
        statistics between steps, a cost this timing does not see; so threads must be 10 %
        faster to be chosen.  A few cheap copies (the warm-up's 4 Swimmers) then step in one
        thread and many heavy ones (Humanoids) in several; which side a problem and batch
        fall on depends on the machine.  The copies start from the model's initial state, so
        the measurement touches no copy's trajectory; either choice gives the same results.
        """
        scratch = [mujoco.MjData(self.model) for _ in range(self.num_envs)]
        indices = np.arange(self.num_envs)
        threads, best = self._threads, {1: np.inf, self._threads: np.inf}
        started = time.perf_counter()
        self._threads = 1
        self._physics(indices, scratch)
        steps = int(np.clip(sample_s / (time.perf_counter() - started), 3, 50))
        for _ in range(rounds):
            for count in best:
                self._threads = count
                started = time.perf_counter()
                for _ in range(steps):
                    self._physics(indices, scratch)
                best[count] = min(best[count], time.perf_counter() - started)
        self._threads = threads
        return best[threads] < 0.9 * best[1]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()


class SequentialEnvs:
    """The :class:`BatchedSimulator` interface over gym envs, for ids outside the benchmark."""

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


def make_simulator(env_id: str, num_envs: int,
                   num_threads: int | None = None) -> BatchedSimulator | SequentialEnvs:
    """Return a :class:`BatchedSimulator` for a benchmark problem, else :class:`SequentialEnvs`."""
    if problem_for(env_id) is not None:
        return BatchedSimulator(env_id, num_envs, num_threads)
    return SequentialEnvs(env_id, num_envs)
