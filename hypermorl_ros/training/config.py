"""
Every training option, loadable from YAML, with the paper's defaults.

The Hyper-MORL settings are the paper's (§4.1 and Algorithm 1); the PPO settings are the
reference implementation's.

``config/train/<problem>.yaml`` sets the per-problem values (budget, envs per preference, K);
anything not set there keeps the default below.  A key that is not an option is an error, so a
typo never silently trains with a default.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hypermorl_ros.core.command_line import in_interval
from hypermorl_ros.core.preferences import evaluation_preferences, grid_size
from hypermorl_ros.envs.problems import DISCOUNT
from hypermorl_ros.training.scalarization import SCALARIZATIONS


class ConfigError(ValueError):
    """A configuration that cannot be trained; the message is one line."""


# Options that do not change what a run trains (how fast it goes, how often the trainer
# scores it): a run may resume with others (``hypermorl-train --resume --set eval_interval=50``).
NOT_TRAINING = frozenset({"sim_threads", "eval_interval", "num_workers"})
# Old option names that still load (a config written before the rename), with a warning.
RENAMED = {"num_workers": "sim_threads"}
_WARNED: set[str] = set()

# Options that act only from Bias-HyperInit on (Pareto-set learning), so runs that differ only
# in these share their warm-up bit for bit: a study forks its arms from one warm-up
# (``hypermorl-train --from-warmup``).  The budget and α count too, as long as they give the
# same number of warm-up iterations (:func:`warmup_differences`).
PSL_ONLY = frozenset({"total_steps", "warmup_fraction", "psl_lr", "pref_splits",
                      "hypernet_dim", "hypernet_hidden", "reset_logstd", "reset_std",
                      "scalarization", "tchebycheff_temperature", "psl_statistics", "shared_noise",
                      "eval_num_prefs"})

UPDATE_DTYPES = ("float64", "float32")

# The ways Pareto-set learning can keep its normalization statistics.
PSL_STATISTICS = {
    "shared": "one set for all K x E envs, updated with their raw observations every step",
    "per-slot": "each slot normalizes with its own copy, updated every step, and the shared "
                "set takes in every slot's raw observations after the iteration (the "
                "reference's collectors)",
    "per-slot-normalized": "per-slot, but the shared set takes in the normalized "
                           "observations (the reference's code exactly, bug included)",
}

# The interval each numeric option must lie in; a float must also be finite, so NaN and
# infinity never reach the trainer.
RANGES: dict[str, str] = {
    "total_steps": "[0, inf)",
    "seed": f"[0, {2**64})",  # what torch's generator takes (int vs float compares exactly)
    "num_envs": "[1, inf)",
    "num_steps": "[1, inf)",
    "sim_threads": "[0, inf)",
    "gamma": "(0, 1]",
    "gae_lambda": "[0, 1]",
    "ppo_epochs": "[1, inf)",
    "num_minibatches": "[1, inf)",
    "clip": "(0, inf)",
    "value_coef": "[0, inf)",
    "entropy_coef": "[0, inf)",
    "max_grad_norm": "(0, inf)",
    "adam_eps": "(0, inf)",
    "warmup_lr": "(0, inf)",
    "psl_lr": "(0, inf)",
    "warmup_fraction": "[0, 1)",  # Pareto-set learning needs a share of the budget
    "pref_splits": "[1, inf)",
    "hypernet_dim": "[1, inf)",
    "reward_clip": "(0, inf)",
    "reset_std": "(0, inf)",
    "tchebycheff_temperature": "(0, inf)",
    "eval_interval": "[1, inf)",
    "eval_num_prefs": "[0, inf)",
}

# The options that take one of a few names.
CHOICES: dict[str, tuple[str, ...]] = {"update_dtype": UPDATE_DTYPES,
                                       "scalarization": tuple(SCALARIZATIONS),
                                       "psl_statistics": tuple(PSL_STATISTICS)}


def training_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """
    Return the options (of two ``to_dict`` configs) that make them different runs.

    An option missing from one (a config written before the option existed) counts as its
    default, which is what that run trained with.
    """
    defaults = TrainConfig().to_dict()
    return sorted(key for key in set(a) | set(b)
                  if key not in NOT_TRAINING and a.get(key, defaults.get(key))
                  != b.get(key, defaults.get(key)))


def warmup_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """
    Return what makes the warm-ups of two ``to_dict`` configs different runs.

    The options outside :data:`PSL_ONLY`, plus ``warmup iterations`` when the budgets and α
    give the two runs different warm-up lengths.
    """
    changed = [key for key in training_differences(a, b) if key not in PSL_ONLY]
    defaults = TrainConfig().to_dict()
    # (keys a config of an older version held and this one lacks do not set the length)
    lengths = {from_dict({**defaults, **{k: v for k, v in config.items() if k in defaults}})
               .warmup_iterations for config in (a, b)}
    return changed + (["warmup iterations"] if len(lengths) > 1 else [])


@dataclass
class TrainConfig:
    """Everything a training run needs; ``config/train/<problem>.yaml`` sets the paper's values."""

    env_id: str = ""
    """the problem, e.g. ``MO-Hopper-v2`` (any id :func:`hypermorl_ros.envs.make_env` takes;
    with ``robot``, the robot file's name)"""
    robot: str = ""
    """a robot file to train on (``hypermorl-train --robot FILE``); empty for a built-in
    problem or a gymnasium id"""
    total_steps: int = 0
    """env-step budget of the warm-up and Pareto-set learning together (paper Table 3)"""
    seed: int = 0
    """seed of every random draw of the run: envs, exploration noise, sampler, initialisation"""

    # Rollouts.
    num_envs: int = 4
    """envs per preference (Humanoid: 8)"""
    num_steps: int = 2048
    """steps each env collects per iteration: 8,192 samples per preference (Humanoid 16,384)"""
    sim_threads: int = 0
    """physics threads of the batched simulator (0: one per core), and the processes of the
    trainer's evaluations; changes speed, not results (it was called ``num_workers``; worker
    processes are ``--workers`` on the command line)"""

    # PPO, as the reference's multi-objective PPO (MOPG) runs it.
    gamma: float = DISCOUNT
    """discount γ of every objective"""
    gae_lambda: float = 0.95
    """λ of the per-objective generalized advantage estimates"""
    ppo_epochs: int = 10
    """passes over each iteration's samples"""
    num_minibatches: int = 32
    """minibatches per pass, per preference"""
    clip: float = 0.2
    """PPO's ratio clip ε, also used for the clipped value loss"""
    value_coef: float = 0.5
    """weight of the value loss"""
    entropy_coef: float = 0.0
    """weight of the entropy bonus (the reference uses none)"""
    max_grad_norm: float = 0.5
    """gradient-norm clip of every Adam step"""
    adam_eps: float = 1e-5
    """Adam's ε"""
    warmup_lr: float = 5e-5
    """learning rate of the warm-up, decayed linearly to 0 over it"""
    psl_lr: float = 5e-5
    """learning rate of Pareto-set learning, decayed linearly to 0 over it"""

    # Hyper-MORL (paper §3.3, Algorithm 1).
    warmup_fraction: float = 0.15
    """α: the share of the budget spent on the warm-up's single policy"""
    pref_splits: int = 5
    """k of the stratified sampler: K = k+1 preferences per iteration (m=2), (k+1)(k+2)/2 (m=3)"""
    hypernet_dim: int = 10
    """d: the size of f_μ(ω), the code the linear map W turns into θ (paper §3.2)"""
    hypernet_hidden: list[int] = field(default_factory=lambda: [128, 128])
    """widths of f_μ's hidden ReLU layers"""
    policy_hidden: list[int] = field(default_factory=lambda: [64, 64])
    """widths of the actor's and the critic's hidden tanh layers"""
    update_dtype: str = "float64"
    """precision of the PPO update: the θ network, its Adam state and the minibatches
    (``float64`` or ``float32``); rollouts, statistics and the model file stay float64.  The
    per-problem configs choose float32 (measured: the same HV, a faster update); float64 here
    is what a config written before the option existed trained with"""
    reset_logstd: bool = True
    """Bias-HyperInit resets the warm-up policy's exploration std before PSL, as the reference"""
    reset_std: float = 1.0
    """the std that reset gives every action entry: 1 (log-std 0) is the paper's and the
    reference's; a smaller one perturbs a warm-up gait that a std of 1 fells (the shipped
    MO-Humanoid-v2 uses 0.15: the Humanoid study, ``docs/design/humanoid-study.md``)"""

    # Normalization (observations are always clipped to ±10: the model format relies on it).
    reward_clip: float = 10.0
    """scaled rewards are clipped to ± this"""
    scalarization: str = "linear"
    """how PSL weighs the objectives' advantages for preference ω: "linear" (ω, the paper) or
    "tchebycheff" (the smooth Tchebycheff gradient's weights, which reach concave parts of the
    front; ``hypermorl_ros/training/scalarization.py``)"""
    tchebycheff_temperature: float = 0.1
    """μ of the smooth Tchebycheff scalarization: smaller is closer to the plain max"""
    psl_statistics: str = "shared"
    """how Pareto-set learning keeps the observation and reward statistics, one of
    PSL_STATISTICS (the warm-up always updates its one set every step)"""
    shared_noise: bool = False
    """give the K slots of a PSL iteration one exploration-noise stream, as the reference's
    collectors (all seeded alike) have"""

    # Bookkeeping.
    eval_interval: int = 10
    """PSL iterations between HV evaluations (and warm-up iterations between log evaluations)"""
    eval_num_prefs: int = 0
    """preferences of those evaluations (0: 200 for two objectives, 406 for three)"""

    @property
    def steps_per_iteration(self) -> int:
        """Env steps one policy collects per iteration (P in Algorithm 1)."""
        return self.num_steps * self.num_envs

    def num_preferences(self, obj_dim: int) -> int:
        return grid_size(obj_dim, self.pref_splits)

    @property
    def warmup_iterations(self) -> int:
        """W_it, as the reference computes it (whatever the number of objectives)."""
        return int(self.warmup_fraction * self.total_steps) // self.steps_per_iteration

    def iterations(self, obj_dim: int) -> tuple[int, int]:
        """(warm-up iterations W_it, PSL iterations T), as the reference computes them."""
        psl = int((1.0 - self.warmup_fraction) * self.total_steps) // self.steps_per_iteration
        return self.warmup_iterations, psl // self.num_preferences(obj_dim)

    def check_values(self, source: str = "config") -> None:
        """Refuse a value no run can train with (a typo, a sign, NaN) before any work starts."""
        for name, interval in RANGES.items():
            if not in_interval(getattr(self, name), interval):
                raise ConfigError(f"{source}: {name} must be in {interval}, "
                                  f"not {getattr(self, name)!r}")
        for name in ("hypernet_hidden", "policy_hidden"):
            widths = getattr(self, name)
            if not (isinstance(widths, list) and all(
                    isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in widths)):
                raise ConfigError(f"{source}: {name} must be a list of positive layer "
                                  f"widths, not {widths!r}")
        if not self.policy_hidden:
            raise ConfigError(f"{source}: policy_hidden needs at least one layer")
        if self.num_steps % self.num_minibatches:
            raise ConfigError(f"{source}: num_steps {self.num_steps} is not a multiple of "
                              f"num_minibatches {self.num_minibatches}")
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{source}: {name} must be one of {', '.join(allowed)}, "
                                  f"not {getattr(self, name)!r}")

    def validate(self, obj_dim: int) -> None:
        """Check everything, the budget for this env's number of objectives included."""
        if not self.env_id:
            raise ConfigError("no env id (--problem or env_id in the config)")
        self.check_values()
        if self.eval_num_prefs:
            try:  # (a size the evaluations cannot use, refused before training, not at PSL 0)
                evaluation_preferences(obj_dim, self.eval_num_prefs)
            except ValueError as error:
                raise ConfigError(f"eval_num_prefs: {error}") from None
        _, psl = self.iterations(obj_dim)
        if psl < 1:
            need = int(self.num_preferences(obj_dim) * self.steps_per_iteration
                       / (1.0 - self.warmup_fraction)) + 1
            k, spi = self.num_preferences(obj_dim), self.steps_per_iteration
            raise ConfigError(
                f"a budget of {self.total_steps:,} env steps is too small for one "
                f"Pareto-set-learning iteration: set at least {need:,} (runs train whole "
                f"iterations, {spi:,} steps per warm-up iteration and {k} x {spi:,} = "
                f"{k * spi:,} per PSL iteration, so fewer steps than the budget)")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> "TrainConfig":
        return from_dict({**self.to_dict(), **changes})


def from_dict(values: dict[str, Any], source: str = "config") -> TrainConfig:
    for old, new in RENAMED.items():
        if old in values:
            values = dict(values)
            value = values.pop(old)
            if new not in values:  # (a config with both spellings keeps the new one)
                if source not in _WARNED:
                    _WARNED.add(source)
                    print(f"warning: {source}: {old} is now called {new}", file=sys.stderr)
                values[new] = value
    known = {f.name: f for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ConfigError(f"{source}: unknown option(s) {', '.join(unknown)}")
    config = TrainConfig()
    for name, value in values.items():
        default = getattr(config, name)
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ConfigError(f"{source}: {name} must be true or false, not {value!r}")
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{source}: {name} must be a number, not {value!r}")
            value = type(default)(value) if isinstance(default, float) else value
            if isinstance(default, int) and not float(value).is_integer():
                raise ConfigError(f"{source}: {name} must be an integer, not {value!r}")
            value = int(value) if isinstance(default, int) else value
        setattr(config, name, value)
    config.check_values(source)
    return config


def load_config(path: str | os.PathLike) -> TrainConfig:
    path = Path(path)
    try:
        values = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read config ({str(exc).splitlines()[0]})") from None
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: a config is a mapping of option: value")
    return from_dict(values, str(path))


def parse_overrides(items: list[str], option: str = "--config") -> dict[str, Any]:
    """Parse ``K=V`` options (V is YAML: ``ppo_epochs=5``, ``policy_hidden=[64,64]``)."""
    overrides = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{option} {item!r} is not KEY=VALUE (e.g. ppo_epochs=5)")
        try:
            overrides[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"{option} {item!r}: the value is not YAML") from None
    return overrides


def robot_defaults(obj_dim: int, act_dim: int) -> dict[str, Any]:
    """
    Trainer settings for a robot of your own, before its robot file's ``training`` section.

    The paper's settings where they do not depend on the robot, K from the number of
    objectives (6 for two, 15 for three, as the paper), and a budget that grows with the
    actuators as the paper's seven do (about 6M env steps per actuator: Swimmer 12M for 2,
    Walker2d 30M for 6, Ant 48M for 8, Humanoid 120M for 17), clamped to [12M, 120M].  A
    starting point: small robots often learn their front with far less (``--total-steps``).
    """
    return {"pref_splits": {2: 5, 3: 4}.get(obj_dim, 3), "num_envs": 4,
            "total_steps": int(min(max(6_000_000 * act_dim, 12_000_000), 120_000_000)),
            "update_dtype": "float32"}


def default_config_path(env_id: str) -> Path | None:
    """
    ``config/train/<problem>.yaml`` for a benchmark problem, wherever the package lives.

    Looked up in the install prefix's share folder (pip, colcon) and next to the sources (an
    editable install or a checkout).
    """
    name = f"{env_id.removeprefix('hypermorl_ros/')}.yaml"
    candidates = [Path(sys.prefix) / "share" / "hypermorl_ros" / "config" / "train" / name,
                  Path(__file__).resolve().parents[2] / "config" / "train" / name]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / "hypermorl_ros" / "config" / "train" / name)
    return next((path for path in candidates if path.is_file()), None)
