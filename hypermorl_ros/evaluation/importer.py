"""
Import a checkpoint of the reference Hyper-MORL implementation into the project's format.

A reference checkpoint is a folder with ``policy.pt`` (a float64 state_dict of the whole
HyperPolicy: ``target_policy.*`` and ``hypernet.*``), ``normalization.pkl`` (its pickled
NormalizationRecorder) and usually ``args.txt`` (the training arguments, which name the env).

``normalization.pkl`` is a pickle of the reference code's own classes, so it is read with a
restricted unpickler: it resolves only the few names the file needs (two record classes, mapped
to inert stand-ins, and numpy's array reconstruction) and refuses everything else, so no code
from the file can run.
"""

from __future__ import annotations

import ast
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from hypermorl_ros.envs import make_env, problem_for
from hypermorl_ros.core.command_line import fail
from hypermorl_ros.core.hypernet import HypernetWeights
from hypermorl_ros.core.model_file import (HyperMORLModel, ModelFileError,
                                           is_reference_checkpoint, load_model)
from hypermorl_ros.core.policy import PolicyLayout

# The reference policy's parameter names, in θ order, next to the project's layout names.
_REFERENCE_NAMES = {
    "actor.0.weight": "base.actor.0.weight", "actor.0.bias": "base.actor.0.bias",
    "actor.1.weight": "base.actor.2.weight", "actor.1.bias": "base.actor.2.bias",
    "critic.0.weight": "base.critic.0.weight", "critic.0.bias": "base.critic.0.bias",
    "critic.1.weight": "base.critic.2.weight", "critic.1.bias": "base.critic.2.bias",
    "critic.head.weight": "base.critic_linear.weight",
    "critic.head.bias": "base.critic_linear.bias",
    "actor.mean.weight": "dist.fc_mean.weight", "actor.mean.bias": "dist.fc_mean.bias",
    "log_std": "dist.logstd._bias",
}


class _Record:
    """Inert stand-in for the reference's NormalizationRecorder and RunningMeanStd."""

    def __setstate__(self, state: dict) -> None:
        if not isinstance(state, dict):
            raise pickle.UnpicklingError("unexpected object state")
        self.__dict__.update(state)


class _RestrictedUnpickler(pickle.Unpickler):
    _ALLOWED = {
        ("utils", "NormalizationRecorder"): _Record,
        ("baselines.common.running_mean_std", "RunningMeanStd"): _Record,
        ("numpy.core.multiarray", "_reconstruct"): np._core.multiarray._reconstruct,
        ("numpy._core.multiarray", "_reconstruct"): np._core.multiarray._reconstruct,
        ("numpy.core.multiarray", "scalar"): np._core.multiarray.scalar,
        ("numpy._core.multiarray", "scalar"): np._core.multiarray.scalar,
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
    }

    def find_class(self, module: str, name: str) -> Any:
        try:
            return self._ALLOWED[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"refused to load {module}.{name}") from None


def read_normalization(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """``{'ob_rms': {mean, var, count}, 'obj_rms': {...}}`` from a reference pickle."""
    try:
        with open(path, "rb") as handle:
            recorder = _RestrictedUnpickler(handle).load()
        stats = {}
        for key in ("ob_rms", "obj_rms"):
            rms = recorder.norm[key]
            stats[key] = {"mean": np.asarray(rms.mean, dtype=np.float64),
                          "var": np.asarray(rms.var, dtype=np.float64),
                          "count": float(rms.count)}
    except (pickle.UnpicklingError, AttributeError, KeyError, TypeError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a reference normalization record ({exc})") from None
    return stats


def read_env_name(folder: Path) -> str | None:
    """Return the ``--env-name`` argument from ``args.txt`` (a Python list literal), if present."""
    args_file = folder / "args.txt"
    if not args_file.is_file():
        return None
    try:
        args = ast.literal_eval(args_file.read_text().strip())
        return str(args[args.index("--env-name") + 1])
    except (ValueError, SyntaxError, IndexError):
        return None


def import_reference(folder: str | Path, env_id: str | None = None) -> HyperMORLModel:
    """Build a :class:`HyperMORLModel` from a reference checkpoint folder (needs torch)."""
    try:
        import torch
    except ImportError:
        raise ModelFileError(f"{folder}: reading the authors' checkpoints needs torch; convert "
                             "it where torch is installed (hypermorl-import)") from None
    folder = Path(folder)
    if not is_reference_checkpoint(folder):
        raise ModelFileError(f"{folder}: not a reference checkpoint (needs policy.pt and "
                             "normalization.pkl)")
    recorded = read_env_name(folder)
    env_id = env_id or recorded
    if env_id is None:
        raise ModelFileError(f"{folder}: no args.txt naming the env; pass the env id")
    problem = problem_for(env_id)
    if problem is None:
        raise ModelFileError(f"{folder}: {env_id!r} is not one of the built-in problems")
    if recorded is not None and problem_for(recorded) is not problem:
        raise ModelFileError(f"{folder}: the checkpoint is for {recorded}, not {env_id}")
    try:
        state = torch.load(folder / "policy.pt", map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ModelFileError(f"{folder / 'policy.pt'}: unreadable ({str(exc)[:160]})") from None

    first = state.get("target_policy.base.actor.0.weight")
    mean_w = state.get("target_policy.dist.fc_mean.weight")
    head_w = state.get("target_policy.base.critic_linear.weight")
    if first is None or mean_w is None or head_w is None:
        raise ModelFileError(f"{folder / 'policy.pt'}: not a reference HyperPolicy state_dict")
    second = state.get("target_policy.base.actor.2.weight")
    if second is None:
        raise ModelFileError(f"{folder / 'policy.pt'}: not a 2-layer reference policy")
    layout = PolicyLayout(obs_dim=first.shape[1], act_dim=mean_w.shape[0],
                          obj_dim=head_w.shape[0], hidden=(first.shape[0], second.shape[0]))
    env = make_env(problem.env_id)
    dims = (env.observation_space.shape[0], env.action_space.shape[0], problem.obj_dim)
    env.close()
    if (layout.obs_dim, layout.act_dim, layout.obj_dim) != dims:
        raise ModelFileError(f"{folder}: the policy has (obs, action, objective) dims "
                             f"{(layout.obs_dim, layout.act_dim, layout.obj_dim)}, "
                             f"{problem.env_id} has {dims}")
    for name, shape in layout.entries:
        ref = state.get(f"target_policy.{_REFERENCE_NAMES[name]}")
        if ref is None or ref.numel() != int(np.prod(shape)):
            raise ModelFileError(f"{folder}: reference parameter {_REFERENCE_NAMES[name]} does "
                                 f"not fit the layout ({shape})")

    weights = {k.removeprefix("hypernet."): v.to(torch.float64).numpy()
               for k, v in state.items() if k.startswith("hypernet.")}
    hidden = tuple(weights[k].shape[0] for k in sorted(weights)
                   if k.startswith("pref_mlp.") and k.endswith("weight"))[:-1]
    expected = HypernetWeights.shapes(layout.obj_dim, layout.n, int(weights["W"].shape[0])
                                      if "W" in weights else 0, hidden)
    if {k: tuple(v.shape) for k, v in weights.items()} != expected:
        raise ModelFileError(f"{folder}: the hypernet does not fit the layout (needs "
                             f"{expected})")
    hypernet = HypernetWeights.from_state_dict(weights)

    stats = read_normalization(folder / "normalization.pkl")
    ob, obj = stats["ob_rms"], stats["obj_rms"]
    if ob["mean"].shape != (layout.obs_dim,):
        raise ModelFileError(f"{folder}: observation statistics of shape {ob['mean'].shape}, "
                             f"the policy takes {layout.obs_dim}")
    return HyperMORLModel(
        env_id=problem.env_id, objective_names=list(problem.objective_names), layout=layout,
        hypernet=hypernet, obs_mean=ob["mean"], obs_var=ob["var"],
        obs_count=ob["count"],
        obj_var=np.broadcast_to(obj["var"], (layout.obj_dim,)).copy(), obj_count=obj["count"],
        source=f"imported from reference checkpoint {folder.name}",
        training_config={"reference_args": (folder / "args.txt").read_text().strip()
                         if (folder / "args.txt").is_file() else ""},
        robot=problem.robot.record(),
    )


def load_model_or_checkpoint(path: str | Path, env_id: str | None = None) -> HyperMORLModel:
    """Return a model file or run folder, or a reference checkpoint folder imported on the fly."""
    if is_reference_checkpoint(path):
        return import_reference(path, env_id)
    return load_model(path, env_id)


def load_model_or_fail(path, env_id: str | None = None):
    """Return a model file, run folder or reference checkpoint, or a one-line error and exit 2."""
    try:
        return load_model_or_checkpoint(path, env_id)
    except ModelFileError as exc:
        fail(str(exc))
