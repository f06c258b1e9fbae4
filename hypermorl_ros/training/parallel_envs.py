"""
Many envs stepped in worker processes: one batch of actions in, one batch of results out.

The trainer keeps every env of an iteration (K preferences x E envs) in one flat batch so that
the policy forward is one batched call; the envs themselves are split over ``num_workers``
processes, one per core, which step their share sequentially and auto-reset finished episodes
(the next observation of a finished env is its reset observation, as in the reference's vector
env).  Messages are raw float64 bytes, not pickles, to keep the per-step overhead small.

(Overlapping inference with stepping, two env groups taking turns, was measured slower on two
cores: the machine is CPU-bound, and the extra calls cost more than the idle time saved.)
"""

from __future__ import annotations

import os
import signal
from dataclasses import dataclass
from multiprocessing import get_context
from multiprocessing.connection import Connection

import numpy as np


@dataclass
class StepResult:
    obs: np.ndarray         # (N, S) next observations (reset observations where done)
    rewards: np.ndarray     # (N, m) raw reward vectors
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray   # (N,) bool: time limit reached without termination


def _worker(conn: Connection, env_id: str, seeds: list[int]) -> None:
    # Ctrl-C is the trainer's to handle (it saves a checkpoint); workers just go on.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import torch

    torch.set_num_threads(1)
    from hypermorl_ros.envs import make_env

    envs = [make_env(env_id) for _ in seeds]
    act_dim = envs[0].action_space.shape[0]
    try:
        while True:
            try:
                command = conn.recv_bytes()
            except EOFError:  # the trainer is gone (even SIGKILLed): stop quietly
                break
            if command == b"reset":
                obs = [env.reset(seed=seed)[0] for env, seed in zip(envs, seeds)]
                conn.send_bytes(np.asarray(obs, dtype=np.float64).tobytes())
            elif command == b"close":
                break
            else:
                actions = np.frombuffer(command, dtype=np.float64).reshape(len(envs), act_dim)
                rows = []
                for env, action in zip(envs, actions):
                    obs, reward, terminated, truncated, _ = env.step(action)
                    truncated = truncated and not terminated
                    if terminated or truncated:
                        obs, _ = env.reset()
                    rows.append(np.concatenate([obs, reward, [terminated, truncated]]))
                conn.send_bytes(np.asarray(rows, dtype=np.float64).tobytes())
    finally:
        for env in envs:
            env.close()
        conn.close()


class ParallelEnvs:
    """
    ``num_envs`` copies of one env, stepped in ``num_workers`` processes (0: one per core).

    Env i is seeded with ``seed + i`` (only Humanoid's reset noise uses it).
    """

    def __init__(self, env_id: str, num_envs: int, obs_dim: int, obj_dim: int, act_dim: int,
                 seed: int, num_workers: int = 0):
        num_workers = max(1, min(num_workers or os.cpu_count() or 1, num_envs))
        self.num_envs, self.obs_dim = num_envs, obs_dim
        self.obj_dim, self.act_dim = obj_dim, act_dim
        self._slices = np.array_split(np.arange(num_envs), num_workers)
        context = get_context("spawn")
        self._conns, self._processes = [], []
        for indices in self._slices:
            parent, child = context.Pipe()
            process = context.Process(target=_worker, daemon=True,
                                      args=(child, env_id, [seed + int(i) for i in indices]))
            process.start()
            child.close()
            self._conns.append(parent)
            self._processes.append(process)

    def reset(self) -> np.ndarray:
        for conn in self._conns:
            conn.send_bytes(b"reset")
        return np.concatenate([np.frombuffer(conn.recv_bytes()).reshape(-1, self.obs_dim)
                               for conn in self._conns])

    def step(self, actions: np.ndarray) -> StepResult:
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        for conn, indices in zip(self._conns, self._slices):
            conn.send_bytes(actions[indices].tobytes())
        width = self.obs_dim + self.obj_dim + 2
        rows = np.concatenate([np.frombuffer(conn.recv_bytes()).reshape(-1, width)
                               for conn in self._conns])
        s, m = self.obs_dim, self.obj_dim
        return StepResult(rows[:, :s], rows[:, s:s + m], rows[:, s + m] > 0.5,
                          rows[:, s + m + 1] > 0.5)

    def close(self) -> None:
        for conn in self._conns:
            try:
                conn.send_bytes(b"close")
            except (BrokenPipeError, OSError):
                pass
        for process in self._processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
