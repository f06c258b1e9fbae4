"""
The Hyper-MORL training loop: warm-up, Bias-HyperInit, Pareto-set learning.

Paper §3.3, Algorithm 1.

Read :meth:`Trainer.run` first; it is the whole algorithm:

1. **Warm-up** (α of the budget): one policy, trained with multi-objective PPO on the equal
   preference (1/m, ..., 1/m).
2. **Bias-HyperInit**: reset the policy's log-std to 0, then start the hypernet with b = that
   policy and W = 0, so θ(ω) is the warm-up policy for every ω.
3. **Pareto-set learning**: each iteration samples K stratified preferences, rolls out the K
   generated policies, and updates the hypernet with the average of their PPO losses.

Every iteration ends with a checkpoint (atomically written), so a run killed at any moment,
even with SIGKILL, continues from its last completed iteration with ``resume=True``.  The
checkpoint holds everything the run carries: the θ network and Adam, the normalizers, every RNG
and the envs mid-episode (their physics states, reset RNGs and step counts), so a resumed run
ends with the model an uninterrupted run of the same seed writes, bit for bit, on the same
machine.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import yaml

from hypermorl_ros.envs import ProblemRef, load_problem, make_env, problem_for
from hypermorl_ros.core.preferences import default_num_prefs
from hypermorl_ros.evaluation.evaluate import (evaluate_model, evaluation_pool,
                                               rollout_deterministic)
from hypermorl_ros.training.hypernet import Hypernet
from hypermorl_ros.core.digest import DIGEST_KEY, content_digest
from hypermorl_ros.core.model_file import MODEL_FILENAME, HyperMORLModel, atomic_write_bytes
from hypermorl_ros.core.normalization import RunningMeanStd
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import initial_theta
from hypermorl_ros.core.training_log import LOG_FIELDS, log_text, read_training_log
from hypermorl_ros.training.config import (ConfigError, TrainConfig, load_config,
                                           training_differences, warmup_differences)
from hypermorl_ros.training.parallel_envs import SimulatorFactory
from hypermorl_ros.training.ppo import SinglePolicy, ppo_update, raw_scale, scalarized_batch
from hypermorl_ros.training.rollout import RolloutCollector, compute_returns
from hypermorl_ros.training.sampler import sample_preferences
from hypermorl_ros.training.scalarization import TchebycheffWeights

CHECKPOINT = "checkpoint.pt"
# The checkpoint of the warm-up's last iteration, kept so that runs differing only in
# Pareto-set-learning options can start from the same warm-up (:func:`start_from_warmup`).
WARMUP_CHECKPOINT = "warmup.pt"
CHECKPOINT_FORMAT = "hypermorl_ros/checkpoint"
STAGES = ("warmup", "psl", "done")


@dataclass
class EnvInfo:
    """What the trainer needs to know of an env before it starts workers."""

    env_id: str
    obs_dim: int
    act_dim: int
    obj_dim: int
    objective_names: list[str]
    # What simulators are built from: the robot (it travels to worker processes and Ray
    # actors), or the gymnasium id of an env without a robot file.
    ref: ProblemRef


def describe_env(ref: ProblemRef) -> EnvInfo:
    env = make_env(ref)
    try:
        reward_space = getattr(env.unwrapped, "reward_space", None)
        if reward_space is None:
            raise ConfigError(f"{ref} has no reward_space: not a multi-objective env")
        obj_dim = int(reward_space.shape[0])
        problem = problem_for(ref)
        names = (list(problem.objective_names) if problem
                 else [f"objective {i}" for i in range(obj_dim)])
        return EnvInfo(problem.env_id if problem else str(ref),
                       int(env.observation_space.shape[0]), int(env.action_space.shape[0]),
                       obj_dim, names, problem.robot if problem else str(ref))
    finally:
        env.close()


def training_problem(config: TrainConfig) -> ProblemRef:
    """Return what a config trains: its robot file (``robot``), else its env id."""
    return load_problem(config.robot).robot if config.robot else config.env_id


class TrainingStopped(Exception):
    """Raised by :meth:`Trainer.run` when ``stop_requested`` said so, right after a checkpoint."""


class Trainer:
    """
    One training run writing into ``out_dir``.

    ``on_iteration`` (optional) is called with each log row, e.g. to drive a progress bar.
    ``stop_requested`` (optional) is asked after each checkpointed iteration; when it returns
    True, :meth:`run` raises :class:`TrainingStopped` and ``--resume`` continues from there.
    ``simulator_factory`` (optional) places the envs' physics elsewhere (Ray actors across a
    cluster: :func:`hypermorl_ros.training.cluster.sharded_simulators`); results are the same.
    ``stop_after_psl`` (optional) stops the run like ``stop_requested`` once that PSL
    iteration is checkpointed and, when one is due there, evaluated: a study compares arms
    at one iteration and resumes the best one later.  The checkpoint keeps it, so a run
    interrupted before it still stops there when resumed without one; once reached, a resume
    trains on past it.
    """

    def __init__(self, config: TrainConfig, out_dir: str | Path, *, resume: bool = False,
                 on_iteration: Callable[[dict[str, Any]], None] | None = None,
                 stop_requested: Callable[[], bool] | None = None,
                 simulator_factory: SimulatorFactory | None = None,
                 stop_after_psl: int | None = None):
        self.out = Path(out_dir)
        self.on_iteration = on_iteration
        self.stop_requested = stop_requested
        self.stop_after_psl = stop_after_psl
        self.simulator_factory = simulator_factory
        self.env = describe_env(training_problem(config))
        config.env_id = self.env.env_id
        config.validate(self.env.obj_dim)
        self.config = config
        self.layout = PolicyLayout(self.env.obs_dim, self.env.act_dim, self.env.obj_dim,
                                   tuple(config.policy_hidden))
        self.warmup_iterations, self.psl_iterations = config.iterations(self.env.obj_dim)
        self.num_prefs = config.num_preferences(self.env.obj_dim)
        self.dtype = getattr(torch, config.update_dtype)

        # Fresh state; replaced by the checkpoint's when resuming.
        self.stage, self.iteration, self.env_steps, self.wall_time = "warmup", 0, 0, 0.0
        self.last_hv: float | None = None
        self.evaluated_at = -1  # the PSL iteration of the last evaluation
        self.torch_rng = torch.Generator().manual_seed(config.seed)
        self.np_rng = np.random.default_rng(config.seed)
        theta = initial_theta(self.layout, self.torch_rng)
        # What maps preferences to θ: one policy in the warm-up, the hypernet in PSL.
        self.theta_net: torch.nn.Module = SinglePolicy(theta.to(self.dtype))
        self.optimizer = self._optimizer(config.warmup_lr)
        self.obs_rms = RunningMeanStd((self.env.obs_dim,))
        self.obj_rms = RunningMeanStd((self.env.obj_dim,))
        self._collector: RolloutCollector | None = None
        self.tchebycheff = (TchebycheffWeights(self.env.obj_dim, config.tchebycheff_temperature)
                            if config.scalarization == "tchebycheff" else None)
        self._pool = None
        self._tensorboard_writer: Any = None
        self._tensorboard_tried = False
        if self.warmup_iterations == 0:
            self._start_psl()
        if resume:
            self._load_checkpoint()

    # -- the algorithm ----------------------------------------------------------------------

    def run(self) -> HyperMORLModel:
        """Train to the end of the budget and write ``model.safetensors``; return the model."""
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.out / "config.yaml",
                           yaml.safe_dump(self.config.to_dict(), sort_keys=False).encode())
        try:
            while self.stage == "warmup" and self.iteration < self.warmup_iterations:
                self._iteration(self._equal_preference(), self._warmup_lr(self.iteration + 1))
                if self.iteration % self.config.eval_interval == 0:
                    self._log_warmup_evaluation()
                self._stop_if_requested()
            if self.stage == "warmup":
                self._save_checkpoint(WARMUP_CHECKPOINT)
                self._start_psl()
                self._save_checkpoint()
            while self.stage == "psl":
                if self._evaluation_due():
                    self._evaluate()
                if self.iteration == self.psl_iterations:
                    break
                if self.stop_after_psl is not None and self.iteration >= self.stop_after_psl:
                    raise TrainingStopped(f"stopped after PSL iteration {self.iteration} "
                                          f"(--stop-after), {self.env_steps} env steps, "
                                          "checkpointed")
                preferences = torch.as_tensor(sample_preferences(
                    self.env.obj_dim, self.config.pref_splits, self.np_rng))
                # lr set before the update, reaching 0 on the last iteration, as the reference.
                lr = self.config.psl_lr * (1.0 - (self.iteration + 1) / self.psl_iterations)
                self._iteration(preferences, lr)
                self._stop_if_requested()
            self.stage = "done"
            self._save_checkpoint()
            model = self.model()
            model.save(self.out / MODEL_FILENAME)
            return model
        finally:
            self.close()

    def _stop_if_requested(self) -> None:
        if self.stop_requested is not None and self.stop_requested():
            raise TrainingStopped(f"stopped at iteration {self.iteration} ({self.stage}), "
                                  f"{self.env_steps} env steps, checkpointed")

    def _iteration(self, preferences: torch.Tensor, lr: float) -> None:
        """Collect K rollouts with θ(ω_k), then one PPO update of the θ network."""
        config = self.config
        collector = self._rollout_collector(len(preferences))
        # One torch thread for the rollout's small policy products: the physics has the cores,
        # and the products' last bits depend on the thread count (a fresh process starts with
        # one per core), so fixing it makes a run the same in and out of any process.
        torch.set_num_threads(1)
        start = time.perf_counter()
        rollout = collector.collect(self._thetas(preferences), self.torch_rng)
        self.obs_rms, self.obj_rms = collector.obs_rms, collector.rewards.rms
        rollout_s = time.perf_counter() - start

        returns = compute_returns(rollout, config.gamma, config.gae_lambda)
        obj_var = torch.as_tensor(self.obj_rms.var)
        weights = preferences
        if self.stage == "psl" and self.tchebycheff is not None:
            # Each slot's return estimate: its discounted returns over the rollout, raw units.
            estimates = (returns * raw_scale(obj_var)).mean((0, 2))
            weights = torch.as_tensor(self.tchebycheff(preferences.numpy(), estimates.numpy()))
        batch = scalarized_batch(rollout, returns, weights, obj_var).to(self.dtype)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        torch.set_num_threads(_update_threads(config.sim_threads))  # the physics idles now
        stats = ppo_update(self.theta_net, self.optimizer, preferences.to(self.dtype),
                           self.layout, batch,
                           epochs=config.ppo_epochs, num_minibatches=config.num_minibatches,
                           clip=config.clip, value_coef=config.value_coef,
                           entropy_coef=config.entropy_coef,
                           max_grad_norm=config.max_grad_norm, rng=self.torch_rng)
        update_s = time.perf_counter() - start - rollout_s

        steps = rollout.log_probs.numel()
        self.iteration += 1
        self.env_steps += steps
        self.wall_time += rollout_s + update_s
        self._log({"lr": lr, "policy_loss": stats.policy_loss, "value_loss": stats.value_loss,
                   "approx_kl": stats.approx_kl, "clip_fraction": stats.clip_fraction,
                   "rollout_s": rollout_s, "update_s": update_s,
                   "step_s": rollout.step_s, "policy_s": rollout.policy_s,
                   "steps_per_s": steps / (rollout_s + update_s),
                   "mean_reward": _vector(rollout.raw_reward_sums.sum(0) / steps)})
        self._save_checkpoint()

    def _start_psl(self) -> None:
        """Bias-HyperInit: b = the warm-up policy (its std set to reset_std, §3.3: 1), W = 0."""
        theta = self.theta_net.theta.detach().clone()
        if self.config.reset_logstd:
            self.layout.split(theta)["log_std"].fill_(math.log(self.config.reset_std))
        # f_μ gets PyTorch's default init, drawn from a seed of the run's own generator so that
        # a run is reproducible without touching the global RNG.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(torch.randint(2**62, (1,), generator=self.torch_rng)))
            hypernet = Hypernet(self.env.obj_dim, self.layout.n, self.config.hypernet_dim,
                                tuple(self.config.hypernet_hidden), dtype=self.dtype)
        with torch.no_grad():
            hypernet.b.copy_(theta)
        self.theta_net = hypernet
        self.optimizer = self._optimizer(self.config.psl_lr)
        self.stage, self.iteration = "psl", 0
        if self._collector is not None and self._collector.num_slots != self.num_prefs:
            self._collector.close()
            self._collector = None

    def _optimizer(self, lr: float) -> torch.optim.Optimizer:
        return torch.optim.Adam(self.theta_net.parameters(), lr=lr, eps=self.config.adam_eps,
                                fused=True)

    def _warmup_lr(self, iteration: int) -> float:
        """
        Return the learning rate of warm-up iteration ``iteration``, as the reference's.

        The reference sets lr after each update to lr0·(1 − (it−1)/W), so iteration it runs
        with lr0·(1 − (it−2)/W) from the second iteration on.
        """
        return self.config.warmup_lr * (1.0 - max(iteration - 2, 0) / self.warmup_iterations)

    @torch.no_grad()
    def _thetas(self, preferences: torch.Tensor) -> torch.Tensor:
        """θ(ω_k) of the current θ network for rollouts: ``(K, m) -> (K, n)``, float64."""
        thetas = self.theta_net(preferences.to(self.dtype))
        return thetas.detach().to(torch.float64, copy=True)

    def _equal_preference(self) -> torch.Tensor:
        m = self.env.obj_dim
        return torch.full((1, m), 1.0 / m, dtype=torch.float64)

    def _rollout_collector(self, num_slots: int) -> RolloutCollector:
        if self._collector is None or self._collector.num_slots != num_slots:
            if self._collector is not None:
                self._collector.close()
            config = self.config
            psl = self.stage == "psl"  # (the warm-up keeps the reference's one set)
            self._collector = RolloutCollector(
                self.env.ref, self.layout, num_slots, config.num_envs, config.num_steps,
                config.gamma, config.reward_clip, config.seed, config.sim_threads,
                self.simulator_factory,
                statistics=config.psl_statistics if psl else "shared",
                shared_noise=psl and config.shared_noise)
            # The shared statistics carry over between stages and across a resume.
            self._collector.obs_rms = self.obs_rms
            self._collector.rewards.rms = self.obj_rms
        return self._collector

    def close(self) -> None:
        if self._collector is not None:
            self._collector.close()
            self._collector = None
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._tensorboard_writer is not None:
            self._tensorboard_writer.close()
            self._tensorboard_writer = None

    # -- the model, evaluation and logs -----------------------------------------------------

    def model(self) -> HyperMORLModel:
        """Return the current hypernet as a model file object (a warm-up policy has W = 0)."""
        if isinstance(self.theta_net, Hypernet):
            hypernet = self.theta_net.weights()  # float64 (float32 weights convert exactly)
        else:
            with torch.no_grad():
                empty = Hypernet(self.env.obj_dim, self.layout.n, self.config.hypernet_dim,
                                 tuple(self.config.hypernet_hidden))
                empty.b.copy_(self.theta_net.theta)
            hypernet = empty.weights()
        return HyperMORLModel(
            env_id=self.env.env_id, objective_names=self.env.objective_names,
            layout=self.layout, hypernet=hypernet, obs_mean=self.obs_rms.mean.copy(),
            obs_var=self.obs_rms.var.copy(), obs_count=self.obs_rms.count,
            obj_var=self.obj_rms.var.copy(), obj_count=self.obj_rms.count,
            source=f"hypermorl_ros trainer ({self.stage}, {self.env_steps} env steps)",
            training_config=self.config.to_dict(), robot=self._robot_record(),
            versions={"torch": str(torch.__version__)})

    def _robot_record(self) -> dict[str, Any] | None:
        robot = self.env.ref
        return None if isinstance(robot, str) else robot.record()

    def _evaluation_due(self) -> bool:
        """
        Tell whether an HV evaluation is due now.

        At PSL iteration 0, every eval_interval iterations and at the end, once each (also
        after a resume that interrupted an evaluation).
        """
        periodic = self.iteration % self.config.eval_interval == 0
        return ((periodic or self.iteration == self.psl_iterations)
                and self.evaluated_at != self.iteration)

    def _evaluate(self) -> None:
        if self._pool is None:
            self._pool = evaluation_pool(self.config.sim_threads or None)
        num_prefs = self.config.eval_num_prefs or default_num_prefs(self.env.obj_dim)
        report = evaluate_model(self.model(), num_prefs=num_prefs, seed=self.config.seed,
                                pool=self._pool)
        self.last_hv, self.evaluated_at = report["hv"], self.iteration
        evaluations = self.out / "evaluations"
        evaluations.mkdir(exist_ok=True)
        name = f"psl_{self.iteration:05d}.json"
        atomic_write_bytes(evaluations / name, json.dumps(report, indent=1).encode())
        self._log({"hv": report["hv"]})
        self._save_checkpoint()

    def _log_warmup_evaluation(self) -> None:
        """Run a deterministic equal-preference episode, as the reference logs in the warm-up."""
        theta = self._thetas(self._equal_preference()).numpy()
        result = rollout_deterministic(self.env.ref, self.layout, theta, self.obs_rms.mean,
                                       self.obs_rms.var, self.config.seed)
        self._log({"eval_objectives": _vector(result.objectives[0])})

    def _log(self, values: dict[str, Any]) -> None:
        row = {"stage": self.stage, "iteration": self.iteration, "env_steps": self.env_steps,
               "wall_time_s": round(self.wall_time, 3), **values}
        path = self.out / "log.csv"
        if not path.exists():  # (created whole with its header: a reader never finds it empty)
            atomic_write_bytes(path, log_text())
        with open(path, "a", newline="") as handle:
            csv.DictWriter(handle, fieldnames=LOG_FIELDS).writerow(row)
        self._tensorboard(row)
        if self.on_iteration is not None:
            self.on_iteration({**row, "last_hv": self.last_hv})

    def _tensorboard(self, row: dict[str, Any]) -> None:
        if not self._tensorboard_tried:
            self._tensorboard_tried = True
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # tensorboard is optional; the CSV has everything
                pass
            else:
                self._tensorboard_writer = SummaryWriter(str(self.out / "tensorboard"),
                                                         purge_step=self.env_steps)
        writer = self._tensorboard_writer
        if writer is None:
            return
        for key, value in row.items():
            if isinstance(value, (int, float)) and key not in ("iteration", "env_steps"):
                writer.add_scalar(f"{row['stage']}/{key}", value, self.env_steps)
        writer.flush()

    # -- checkpoints ------------------------------------------------------------------------

    def _checkpoint_state(self) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT,
            "config": self.config.to_dict(),
            "stage": self.stage,
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "wall_time": self.wall_time,
            "last_hv": self.last_hv,
            "evaluated_at": self.evaluated_at,
            "theta_net": self.theta_net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "obs_rms": _rms_state(self.obs_rms),
            "obj_rms": _rms_state(self.obj_rms),
            "torch_rng": self.torch_rng.get_state(),
            "numpy_rng": self.np_rng.bit_generator.state,
            # The envs mid-episode, so that a resumed run continues exactly as if never
            # stopped (None before the first rollout, or for envs that cannot save a state).
            "collector": self._collector.get_state() if self._collector else None,
            "tchebycheff": self.tchebycheff.state_dict() if self.tchebycheff else None,
            "robot_digest": None if isinstance(self.env.ref, str) else self.env.ref.digest,
            "stop_after_psl": self.stop_after_psl,
        }

    def _save_checkpoint(self, name: str = CHECKPOINT) -> None:
        state = self._checkpoint_state()
        if name == WARMUP_CHECKPOINT:  # a fork from it is a run of its own: not this stop
            state["stop_after_psl"] = None
        state[DIGEST_KEY] = content_digest(state)
        buffer = io.BytesIO()
        torch.save(state, buffer)
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.out / name, buffer.getvalue())

    def _load_checkpoint(self) -> None:
        path = self.out / CHECKPOINT
        if not path.is_file():
            raise ConfigError(f"{path}: no checkpoint to resume from")
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise ConfigError(f"{path}: unreadable checkpoint ({str(exc).splitlines()[0]})") \
                from None
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            raise ConfigError(f"{path}: not a hypermorl_ros checkpoint")
        # (checkpoints written before digests have none; every newer one is checked)
        digest = state.pop(DIGEST_KEY, None)
        if digest is not None and digest != content_digest(state):
            raise ConfigError(f"{path}: corrupt checkpoint (the content does not match its "
                              f"digest); resume from a copy or start the run again")
        # A run still in its warm-up may go on with other Pareto-set-learning options (a fork).
        differences = warmup_differences if state["stage"] == "warmup" else training_differences
        if differences(state["config"], self.config.to_dict()):
            raise ConfigError(f"{path}: the run was started with another config; resume "
                              "without --config/--total-steps/--seed")
        robot = None if isinstance(self.env.ref, str) else self.env.ref
        digest = None if robot is None else robot.digest
        recorded = state.get("robot_digest", digest)
        if recorded != digest and not (robot is not None and robot.has_digest(recorded)):
            raise ConfigError(f"{path}: the robot changed since the run started (its model "
                              f"digest was {str(state['robot_digest'])[:12]}, is "
                              f"{str(digest)[:12]}); "
                              "restore the robot file or start a new run")
        self.stage, self.iteration = state["stage"], state["iteration"]
        self.env_steps, self.wall_time = state["env_steps"], state["wall_time"]
        self.last_hv, self.evaluated_at = state["last_hv"], state["evaluated_at"]
        kept = state.get("stop_after_psl")  # (None in checkpoints from before it was kept)
        if self.stop_after_psl is None and kept is not None and (
                self.stage == "warmup" or self.stage == "psl" and self.iteration < kept):
            self.stop_after_psl = kept
        if self.stage != "warmup":
            self._start_psl()
            self.stage, self.iteration = state["stage"], state["iteration"]
        # ("generator": the key of checkpoints written before it was named theta_net)
        self.theta_net.load_state_dict(state["theta_net"] if "theta_net" in state
                                       else state["generator"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.obs_rms, self.obj_rms = _rms_from(state["obs_rms"]), _rms_from(state["obj_rms"])
        self.torch_rng.set_state(state["torch_rng"])
        self.np_rng.bit_generator.state = state["numpy_rng"]
        if self.tchebycheff is not None:
            self.tchebycheff.load_state_dict(state["tchebycheff"])
        collector = state.get("collector")  # (checkpoints from before exact resume: none)
        if collector is not None and self.stage != "done":
            self._rollout_collector(collector["num_slots"]).set_state(collector)
        self._truncate_log()

    def _truncate_log(self) -> None:
        """Drop log rows written after the checkpoint (work that the resume redoes)."""
        path = self.out / "log.csv"
        if not path.exists():
            return
        rows = read_training_log(path)
        order = STAGES.index(self.stage)
        keep = [row for row in rows
                if (STAGES.index(row["stage"]), int(row["iteration"]))
                <= (order, self.iteration)]
        atomic_write_bytes(path, log_text(keep))

    @property
    def planned_env_steps(self) -> int:
        per_iteration = self.config.steps_per_iteration
        return per_iteration * (self.warmup_iterations + self.psl_iterations * self.num_prefs)


def start_from_warmup(source: str | Path, config: TrainConfig, out: str | Path) -> None:
    """
    Set up ``out`` to continue ``source``'s warm-up as a run of ``config``.

    ``config`` may differ from the source's only in :data:`~hypermorl_ros.training.config.PSL_ONLY`
    options (with the same number of warm-up iterations); ``Trainer(config, out, resume=True)``
    then trains exactly what an uninterrupted run of ``config`` trains, bit for bit on the same
    machine, without repeating the warm-up.
    """
    source, out = Path(source), Path(out)
    warmup = source / WARMUP_CHECKPOINT
    if not warmup.is_file():
        raise ConfigError(f"{source}: no {WARMUP_CHECKPOINT} (its warm-up has not finished, or "
                          "it was trained before warm-up checkpoints were kept)")
    changed = warmup_differences(load_config(source / "config.yaml").to_dict(), config.to_dict())
    if changed:
        raise ConfigError(f"{source}: its warm-up is another run's ({', '.join(changed)} "
                          "differ); only Pareto-set-learning options may change")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / CHECKPOINT, warmup.read_bytes())
    if (source / "log.csv").is_file():  # (the resume drops the source's PSL rows)
        atomic_write_bytes(out / "log.csv", (source / "log.csv").read_bytes())


def _update_threads(sim_threads: int = 0) -> int:
    """
    Return the number of threads for the PPO update.

    Up to 2, but never more than the cores this process may run on (read each time, so
    ``taskset`` takes effect on a running trainer) nor than ``sim_threads`` when set (a sweep
    trial's share of a machine).  More threads than cores makes torch's spinning OpenMP
    threads wait on each other, many times slower.
    """
    cores = len(os.sched_getaffinity(0))
    return max(1, min(2, cores, sim_threads or cores))


def _vector(values: np.ndarray) -> str:
    """Return a vector as one CSV cell: space-separated numbers."""
    return " ".join(f"{x:.6g}" for x in values)


def _rms_state(rms: RunningMeanStd) -> dict[str, Any]:
    return {"mean": torch.as_tensor(rms.mean), "var": torch.as_tensor(rms.var),
            "count": rms.count}


def _rms_from(state: dict[str, Any]) -> RunningMeanStd:
    rms = RunningMeanStd(tuple(state["mean"].shape))
    rms.mean, rms.var, rms.count = state["mean"].numpy(), state["var"].numpy(), state["count"]
    return rms
