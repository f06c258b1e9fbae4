"""
Collecting on-policy rollouts for K preferences at once, and their GAE returns.

One :class:`RolloutCollector` owns the envs of every preference slot (K x E of them, stepped by
:class:`ParallelEnvs`) and the normalization shared by all preferences: the running statistics
of the raw observations and the per-objective reward scaling by the standard deviation of the
discounted return (as the reference implementation does).  Each control step is one batched
policy forward for all slots.
The envs keep running across iterations, as the reference's collectors do.

By default the shared statistics take in every step of every slot as it happens.  The
reference's collectors instead normalize with per-slot copies during an iteration and fold
their data into the shared set after it, and feed it normalized observations (paper code,
``vec_normalize.py``); ``statistics`` selects either (``TrainConfig.psl_statistics``).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from hypermorl_ros.core.normalization import EPSILON, RunningMeanStd, normalize_observation
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import mlp_forward, mlp_layers, values
from hypermorl_ros.envs import ProblemRef
from hypermorl_ros.training.parallel_envs import ParallelEnvs, SimulatorFactory


@dataclass
class Rollout:
    """``T`` steps of ``K`` slots x ``E`` envs; rewards and values in normalized units."""

    obs: torch.Tensor          # (T, K, E, S) normalized observations the policy saw
    actions: torch.Tensor      # (T, K, E, A)
    log_probs: torch.Tensor    # (T, K, E)
    values: torch.Tensor       # (T + 1, K, E, m), the last row bootstraps
    rewards: torch.Tensor      # (T, K, E, m) scaled rewards
    masks: torch.Tensor        # (T + 1, K, E): 0 where the previous step ended the episode
    bad_masks: torch.Tensor    # (T + 1, K, E): 0 where the previous step hit the time limit
    raw_reward_sums: np.ndarray  # (K, m) raw rewards summed over the rollout, for logging
    step_s: float = 0.0        # wall time in the envs (physics, rewards, resets)
    policy_s: float = 0.0      # wall time in the policy: actions, values, log-probabilities


def compute_returns(rollout: Rollout, gamma: float, gae_lambda: float) -> torch.Tensor:
    """
    Per-objective GAE returns ``(T, K, E, m)`` with the reference's time-limit handling.

    A step that ended in a time-limit truncation gets advantage 0 (its return is its own value):
    the reference's ``use_proper_time_limits`` rule, which neither bootstraps nor penalises it.
    The TD errors δ_t and the decays γλ·mask_{t+1} are computed for all steps at once, and only
    the recursion runs step by step (2,048 steps an iteration), on numpy views of the tensors:
    numpy costs a fraction of torch per small operation, and every element goes through the
    same float64 operations in the same order as in the per-step recursion, so the same bits.
    """
    values, rewards = rollout.values.numpy(), rollout.rewards.numpy()
    masks, bad = rollout.masks.numpy()[1:, ..., None], rollout.bad_masks.numpy()[1:, ..., None]
    deltas = rewards + gamma * values[1:] * masks - values[:-1]
    decays = gamma * gae_lambda * masks
    advantages = np.zeros_like(rewards)
    gae = np.zeros_like(values[0])
    for t in reversed(range(rewards.shape[0])):
        gae = (deltas[t] + decays[t] * gae) * bad[t]
        advantages[t] = gae
    return torch.from_numpy(advantages + values[:-1])


class SlotStatistics:
    """
    Running statistics kept per slot for one iteration: copies of a shared set.

    The reference's PSL collectors each normalize with a copy of the shared statistics that
    they update as they go; after the iteration the shared set takes in what every slot saw
    (:meth:`fold_into`).  Rows are ``(K * E, ...)``, slot-major, as the collector's.
    """

    def __init__(self, shared: RunningMeanStd, num_slots: int, envs_per_slot: int):
        self.slots = [copy.deepcopy(shared) for _ in range(num_slots)]
        self.envs_per_slot = envs_per_slot
        self.seen: list[np.ndarray] = []  # what the shared set takes in, step by step

    def update(self, rows: np.ndarray) -> None:
        for rms, part in zip(self.slots, np.split(rows, len(self.slots))):
            rms.update(part)
        self.seen.append(rows)

    def per_row(self, name: str) -> np.ndarray:
        """Each row's slot's ``mean`` or ``var``, ``(K * E, ...)``."""
        return np.repeat(np.stack([getattr(rms, name) for rms in self.slots]),
                         self.envs_per_slot, axis=0)

    def fold_into(self, shared: RunningMeanStd) -> None:
        shared.update(np.concatenate(self.seen))


class RewardScaler:
    """Divides each objective's reward by the std of its discounted return (no mean shift)."""

    def __init__(self, num_envs: int, obj_dim: int, gamma: float, clip: float):
        self.rms = RunningMeanStd((obj_dim,))
        self.discounted = np.zeros((num_envs, obj_dim))
        self.gamma, self.clip = gamma, clip
        self.slots: SlotStatistics | None = None  # per-slot copies, within an iteration

    def __call__(self, rewards: np.ndarray, done: np.ndarray) -> np.ndarray:
        """Scaled rewards ``(N, m)``; the discounted return restarts where ``done``."""
        self.discounted = self.discounted * self.gamma + rewards
        if self.slots is None:
            self.rms.update(self.discounted)
            var = self.rms.var
        else:
            self.slots.update(self.discounted.copy())  # (zeroed below where done)
            var = self.slots.per_row("var")
        scaled = np.clip(rewards / np.sqrt(var + EPSILON), -self.clip, self.clip)
        self.discounted[done] = 0.0
        return scaled


class RolloutCollector:
    """The K x E envs of a training run and the normalization state they share."""

    def __init__(self, env_id: ProblemRef, layout: PolicyLayout, num_slots: int,
                 envs_per_slot: int, num_steps: int, gamma: float, reward_clip: float, seed: int,
                 sim_threads: int = 0, simulator_factory: SimulatorFactory | None = None,
                 statistics: str = "shared", shared_noise: bool = False):
        self.layout, self.num_steps = layout, num_steps
        self.num_slots, self.envs_per_slot = num_slots, envs_per_slot
        self.num_envs = num_slots * envs_per_slot
        # How the statistics are kept (``TrainConfig.psl_statistics``) and whether the slots
        # share one noise stream (``TrainConfig.shared_noise``).
        self.statistics, self.shared_noise = statistics, shared_noise
        self.envs = ParallelEnvs(env_id, self.num_envs, seed, sim_threads, simulator_factory)
        self.obs_rms = RunningMeanStd((layout.obs_dim,))
        self.rewards = RewardScaler(self.num_envs, layout.obj_dim, gamma, reward_clip)
        self._obs_slots: SlotStatistics | None = None
        self._raw_obs = self.envs.reset()  # also waits until every worker is up

    def _observe(self, raw: np.ndarray, first: bool = False) -> np.ndarray:
        """
        Fold raw observations into the running statistics, then normalize them.

        ``first``: the iteration's first observations, which the last step of the previous
        iteration saw.  Shared statistics take them in again (as they always have); per-slot
        ones only normalize them, with the shared set the slots start from.
        """
        slots = self._obs_slots
        if slots is None:
            self.obs_rms.update(raw)
            return normalize_observation(raw, self.obs_rms.mean, self.obs_rms.var)
        if first:
            return normalize_observation(raw, self.obs_rms.mean, self.obs_rms.var)
        slots.update(raw)
        normalized = normalize_observation(raw, slots.per_row("mean"), slots.per_row("var"))
        if self.statistics == "per-slot-normalized":  # the reference's bug: normalized in
            slots.seen[-1] = normalized
        return normalized

    def _begin_statistics(self) -> None:
        if self.statistics != "shared":
            K, E = self.num_slots, self.envs_per_slot
            self._obs_slots = SlotStatistics(self.obs_rms, K, E)
            self.rewards.slots = SlotStatistics(self.rewards.rms, K, E)

    def _end_statistics(self) -> None:
        if self._obs_slots is not None:
            self._obs_slots.fold_into(self.obs_rms)
            self.rewards.slots.fold_into(self.rewards.rms)
            self._obs_slots = self.rewards.slots = None

    @torch.no_grad()
    def collect(self, thetas: torch.Tensor, generator: torch.Generator) -> Rollout:
        """Roll out ``thetas[k]`` (shape ``(K, n)``) in slot k's envs for ``num_steps`` steps."""
        T, K, E = self.num_steps, self.num_slots, self.envs_per_slot
        S, A, m = self.layout.obs_dim, self.layout.act_dim, self.layout.obj_dim
        params = self.layout.split(thetas)
        log_std = params["log_std"].unsqueeze(1)                        # (K, 1, A)
        std = log_std.exp()
        log_norm = (log_std + 0.5 * math.log(2.0 * math.pi)).sum(-1)    # (K, 1)
        # numpy buffers: a control step writes a few small rows, and numpy's indexing costs a
        # fraction of torch's; the tensors returned share their memory.
        obs_buf = np.zeros((T + 1, K, E, S))
        act_buf = np.zeros((T, K, E, A))
        reward_buf = np.zeros((T, K, E, m))
        masks = np.ones((T + 1, K, E))
        bad_masks = np.ones((T + 1, K, E))
        # All exploration noise at once: one call instead of one per step.
        slots = 1 if self.shared_noise else K
        noise = torch.randn(T, slots, E, A, generator=generator,
                            dtype=torch.float64).expand(T, K, E, A)
        exploration = (std * noise).numpy()
        raw_sums = np.zeros((K, m))

        obs_t = torch.from_numpy(obs_buf)
        actor = mlp_layers(self.layout, params, "actor")
        self._begin_statistics()
        obs_buf[0] = self._observe(self._raw_obs, first=True).reshape(K, E, S)
        step_s = policy_s = 0.0
        for t in range(T):
            started = time.perf_counter()
            actions = mlp_forward(actor, obs_t[t]).numpy() + exploration[t]
            act_buf[t] = actions
            stepping = time.perf_counter()
            result = self.envs.step(actions.reshape(K * E, A))
            policy_s += stepping - started
            step_s += time.perf_counter() - stepping
            done = result.terminated | result.truncated
            reward_buf[t] = self.rewards(result.rewards, done).reshape(K, E, m)
            masks[t + 1] = ~done.reshape(K, E)
            bad_masks[t + 1] = ~result.truncated.reshape(K, E)
            raw_sums += result.rewards.reshape(K, E, m).sum(axis=1)
            self._raw_obs = result.obs
            obs_buf[t + 1] = self._observe(result.obs).reshape(K, E, S)
        self._end_statistics()

        # Values do not influence the actions, so they are computed once for the whole rollout
        # (including the bootstrap row), in one batched forward per preference.
        started = time.perf_counter()
        flat = obs_t.transpose(0, 1).reshape(K, (T + 1) * E, S)
        value_buf = values(self.layout, params, flat).reshape(K, T + 1, E, m).transpose(0, 1)
        logp_buf = -0.5 * noise.square().sum(-1) - log_norm              # log π(a|s), exactly
        policy_s += time.perf_counter() - started
        return Rollout(obs_t[:T], torch.from_numpy(act_buf), logp_buf, value_buf.contiguous(),
                       torch.from_numpy(reward_buf), torch.from_numpy(masks),
                       torch.from_numpy(bad_masks), raw_sums, step_s, policy_s)

    def get_state(self) -> dict | None:
        """
        Return what the collector carries between iterations (None: its envs cannot say).

        The envs' states, the last raw observations and the discounted returns of the reward
        scaling; the running statistics themselves are the trainer's to save.
        """
        envs = self.envs.get_state()
        if envs is None:
            return None
        # Arrays as tensors: what a weights-only torch.load reads back.
        envs = {key: torch.as_tensor(value) if isinstance(value, np.ndarray) else value
                for key, value in envs.items()}
        return {"num_slots": self.num_slots, "envs": envs,
                "raw_obs": torch.as_tensor(self._raw_obs),
                "discounted": torch.as_tensor(self.rewards.discounted)}

    def set_state(self, state: dict) -> None:
        self.envs.set_state(state["envs"])
        self._raw_obs = state["raw_obs"].numpy().copy()
        self.rewards.discounted = state["discounted"].numpy().copy()

    def close(self) -> None:
        self.envs.close()
