"""
The training envs: one batch of actions in, one batch of results out, finished episodes reset.

The trainer keeps every env of an iteration (K preferences x E envs) in one flat batch so that
the policy forward is one batched call.  The envs are the copies of one
:class:`~hypermorl_ros.envs.batched.BatchedSimulator`, whose physics runs in threads inside
this process (MuJoCo releases the GIL while it steps), so no worker process and no pipe sits
between the policy and the physics.  A finished episode is reset at once: the next
observation of a finished env is its reset observation, as in the reference's vector env.
Env i is seeded with ``seed + i`` at the first reset (robots with reset noise use it: Humanoid,
a robot file's ``episode.reset_noise``).

(Overlapping inference with stepping, two env groups taking turns, was measured slower on two
cores: the machine is CPU-bound, and the extra calls cost more than the idle time saved.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from hypermorl_ros.envs import ProblemRef
from hypermorl_ros.envs.batched import make_simulator

# (problem, number of copies) -> a simulator with BatchedSimulator's interface; the default
# runs in this process, ``hypermorl_ros.training.cluster.sharded_simulators`` on Ray actors.
SimulatorFactory = Callable[[ProblemRef, int], object]


@dataclass
class StepResult:
    obs: np.ndarray         # (N, S) next observations (reset observations where done)
    rewards: np.ndarray     # (N, m) raw reward vectors
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray   # (N,) bool: time limit reached without termination


class ParallelEnvs:
    """``num_envs`` auto-resetting copies of one problem (``sim_threads`` threads, 0: auto)."""

    def __init__(self, env_id: ProblemRef, num_envs: int, seed: int, sim_threads: int = 0,
                 simulator_factory: SimulatorFactory | None = None):
        if simulator_factory is None:
            self.sim = make_simulator(env_id, num_envs, num_threads=sim_threads or None)
        else:
            self.sim = simulator_factory(env_id, num_envs)
        self.num_envs, self.seed = num_envs, seed

    def reset(self) -> np.ndarray:
        return np.stack([self.sim.reset(i, seed=self.seed + i) for i in range(self.num_envs)])

    def step(self, actions: np.ndarray) -> StepResult:
        obs, rewards, terminated, truncated = self.sim.step(actions)
        truncated &= ~terminated
        for i in np.flatnonzero(terminated | truncated):
            obs[i] = self.sim.reset(i)
        return StepResult(obs, rewards, terminated, truncated)

    def get_state(self) -> dict | None:
        return self.sim.get_state()

    def set_state(self, state: dict) -> None:
        self.sim.set_state(state)

    def close(self) -> None:
        self.sim.close()
