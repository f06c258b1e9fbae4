"""
PG-MORL (Xu et al., ICML 2020) from MORL-Baselines, on this project's problems.

It is judged by this project's evaluator, so that it shares one table with Hyper-MORL.

    hypermorl-pgmorl --problem MO-Swimmer-v2 --total-steps N --out DIR [--seed S]

Needs the optional extra: ``pip install 'hypermorl_ros[pgmorl]'`` (morl-baselines).

**Training** is MORL-Baselines' ``PGMORL`` on the env id ``hypermorl_ros/MO-…`` (the same
physics and reward vectors as Hyper-MORL trains on), with the PGMORL paper's settings for the
problem (the PGMORL paper's settings: 6 tasks, Δw 0.2, 4 envs x 2048 steps, γ 0.995, α = 1,
lr 3e-4 decaying
linearly) and its warm-up / evolutionary iteration counts scaled to the env-step budget.
MORL-Baselines trains every policy behind one shared vector env whose NormalizeObservation
wrappers hold the observation statistics, but evaluates them on a raw ``eval_env``; here the
eval env normalizes with the training env's current statistics, so that the archive is
chosen on the observations the policies were trained on.

**Evaluation** converts every policy of the final Pareto archive to this project's policy
layout (the same 2x64 tanh actor) and rolls it out deterministically with the observation
statistics that were archived with it (the archive keeps a copy of the envs, wrappers
included), exactly like θ(ω) of a Hyper-MORL model: same env, seed, protocol and metrics.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from hypermorl_ros.envs import canonical_env_id, problem_for, register_problems
from hypermorl_ros.envs.problems import DISCOUNT
from hypermorl_ros.evaluation.evaluate import evaluate_thetas, front_report
from hypermorl_ros.evaluation.protocols import PROTOCOLS
from hypermorl_ros.core.normalization import RunningMeanStd, normalize_observation
from hypermorl_ros.core.policy import PolicyLayout

METHOD = "PG-MORL (morl-baselines)"
# PGMORL paper schedule per problem: (PPO iterations per task, warm-up, update).
PAPER_SCHEDULE = {"MO-Swimmer-v2": (244, 40, 10), "MO-HalfCheetah-v2": (610, 80, 20),
                  "MO-Walker2d-v2": (610, 80, 20), "MO-Ant-v2": (976, 200, 40),
                  "MO-Hopper-v2": (976, 200, 40), "MO-Hopper-v3": (976, 200, 40),
                  "MO-Humanoid-v2": (1220, 200, 40)}
NUM_ENVS, STEPS_PER_ITERATION = 4, 2048


def schedule(env_id: str, total_steps: int, pop_size: int) -> tuple[int, int]:
    """(warm-up iterations, evolutionary iterations) for a budget, in the paper's proportions."""
    per_task, warmup, update = PAPER_SCHEDULE[env_id]
    iterations = total_steps // (NUM_ENVS * STEPS_PER_ITERATION * pop_size)
    if iterations < 2:
        raise ValueError(f"{total_steps} env steps is less than two PGMORL iterations of "
                         f"{pop_size} x {NUM_ENVS * STEPS_PER_ITERATION} steps")
    scaled_warmup = max(1, round(warmup * iterations / per_task))
    return scaled_warmup, max(1, min(iterations - scaled_warmup,
                                     round(update * iterations / per_task)))


def _normalizer_stats(vector_env) -> RunningMeanStd:
    """Return the NormalizeObservation statistics of a vector env's sub-envs, merged into one."""
    import gymnasium

    merged = None
    for env in vector_env.envs:
        while isinstance(env, gymnasium.Wrapper):
            if isinstance(env, gymnasium.wrappers.NormalizeObservation):
                rms = env.obs_rms
                if merged is None:
                    merged = RunningMeanStd(rms.mean.shape, count=rms.count)
                    merged.mean = rms.mean.astype(np.float64)
                    merged.var = rms.var.astype(np.float64)
                else:
                    merged.combine(rms.mean, rms.var, rms.count)
                break
            env = env.env
    if merged is None:
        raise RuntimeError("the PGMORL training env has no NormalizeObservation wrapper")
    return merged


def _normalized_eval_env(env_id: str, source):
    """Return a raw env whose observations are normalized with ``source``'s current statistics."""
    import gymnasium
    import mo_gymnasium

    class FrozenNormalization(gymnasium.ObservationWrapper):
        """Statistics read at each reset: training does not run during an evaluation episode."""

        def reset(self, **kwargs):
            self.stats = _normalizer_stats(source.env)
            return super().reset(**kwargs)

        def observation(self, observation):
            return np.float32(normalize_observation(observation, self.stats.mean,
                                                    self.stats.var))

    return FrozenNormalization(mo_gymnasium.make(env_id))


def archive_thetas(agents, layout: PolicyLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(θ, obs mean, obs var) per archived policy, in this project's layout."""
    depth = len(layout.hidden)
    thetas, means, variances = [], [], []
    for agent in agents:
        state = agent.networks.state_dict()
        parts = {"log_std": state["actor_logstd"].reshape(-1)}
        for trunk, prefix in (("actor", "actor_mean"), ("critic", "critic")):
            for i in range(depth):
                parts[f"{trunk}.{i}.weight"] = state[f"{prefix}.{2 * i}.weight"]
                parts[f"{trunk}.{i}.bias"] = state[f"{prefix}.{2 * i}.bias"]
        head = 2 * depth
        parts["actor.mean.weight"], parts["actor.mean.bias"] = (
            state[f"actor_mean.{head}.weight"], state[f"actor_mean.{head}.bias"])
        parts["critic.head.weight"], parts["critic.head.bias"] = (
            state[f"critic.{head}.weight"], state[f"critic.{head}.bias"])
        for name, shape in layout.entries:
            if tuple(parts[name].shape) != shape:
                raise RuntimeError(f"PGMORL policy {name} is {tuple(parts[name].shape)}, "
                                   f"expected {shape}")
        thetas.append(torch.cat([parts[name].reshape(-1).double().cpu()
                                 for name, _ in layout.entries]).numpy())
        stats = _normalizer_stats(agent.envs)
        means.append(stats.mean)
        variances.append(stats.var)
    return np.stack(thetas), np.stack(means), np.stack(variances)


def run_pgmorl(env_id: str, total_steps: int, out: Path, seed: int = 0,
               workers: int | None = None) -> dict:
    """Train PGMORL for ``total_steps`` env steps, evaluate its archive, write results.json."""
    try:
        from morl_baselines.multi_policy.pgmorl.pgmorl import PGMORL
    except ImportError:
        raise RuntimeError("PG-MORL needs morl-baselines: pip install "
                           "'hypermorl_ros[pgmorl]'") from None
    problem = problem_for(env_id)
    if problem is None:
        raise ValueError(f"unknown problem {env_id!r}")
    register_problems()
    full_id = canonical_env_id(problem.env_id)
    pop_size = 6 if problem.obj_dim == 2 else 15
    warmup, evolutionary = schedule(problem.env_id, total_steps, pop_size)
    torch.manual_seed(seed)
    # One thread: its tiny per-step forwards slow down badly when torch's threads contend
    # for the cores with the envs (or anything else running).
    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    agent = PGMORL(full_id, origin=np.zeros(problem.obj_dim), num_envs=NUM_ENVS,
                   pop_size=pop_size, warmup_iterations=warmup,
                   steps_per_iteration=STEPS_PER_ITERATION,
                   evolutionary_iterations=evolutionary,
                   delta_weight=0.2 if problem.obj_dim == 2 else 0.25, gamma=DISCOUNT,
                   learning_rate=3e-4, anneal_lr=True, seed=seed, log=False, device="cpu")
    eval_env = _normalized_eval_env(full_id, agent)
    agent.train(total_timesteps=total_steps, eval_env=eval_env,
                ref_point=np.zeros(problem.obj_dim))
    train_s = time.perf_counter() - start

    layout = PolicyLayout(agent.observation_shape[0], agent.action_space.shape[0],
                          problem.obj_dim)
    thetas, means, variances = archive_thetas(agent.archive.individuals, layout)
    np.savez(out / "archive.npz", thetas=thetas, obs_mean=means, obs_var=variances)
    eval_start = time.perf_counter()
    result = evaluate_thetas(problem.env_id, layout, thetas, means, variances, seed=0,
                             workers=workers)
    report = {
        "method": METHOD, "env_id": problem.env_id,
        **front_report(result.objectives, None, PROTOCOLS["pgmorl"]),
        "num_policies": len(thetas), "seed": 0, "training_seed": seed,
        "training": {"env_steps": int(agent.global_step), "wall_time_s": train_s},
        "settings": {"pop_size": pop_size, "warmup_iterations": warmup,
                     "evolutionary_iterations": evolutionary, "num_envs": NUM_ENVS,
                     "steps_per_iteration": STEPS_PER_ITERATION},
        "num_parameters": {"policy": int(layout.n),
                           "archive": int(layout.n * len(thetas))},
        "objective_names": list(problem.objective_names),
        "objectives": result.objectives.tolist(),
        "episode_lengths": result.lengths.tolist(),
        "wall_time_s": time.perf_counter() - eval_start,
    }
    (out / "results.json").write_text(json.dumps(report, indent=1))
    return report
