"""
The one model file format: a trained hypernet with everything needed to use it.

Written by the trainer and the reference importer, read by evaluation and the ROS controller.
A file is a ``torch.save`` of a plain dict, so it loads with ``torch.load(weights_only=True)``
and no pickled code ever runs::

    {"format": "hypermorl_ros/hypernet", "format_version": 2,
     "metadata": {...},          # plain str/int/float/list/dict values, validated on load
     "tensors": {...},           # hypernet weights and normalization statistics, float64
     "content_sha256": "..."}    # digest of format, metadata and tensors (core/digest.py)

Every way a file can be wrong (missing, truncated, another format, a digest that does not match
its content, unexpected keys, shapes that do not fit the layout, non-finite values, another
env) raises :class:`ModelFileError` with a one-line message that says what is wrong.  Version 1
files (no digest) are refused: nothing would tell a corrupt one from an intact one.
"""

from __future__ import annotations

import hashlib
import io
import os
import platform
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypermorl_ros.core.digest import DIGEST_KEY, content_digest
from hypermorl_ros.core.hypernet import Hypernet
from hypermorl_ros.core.normalization import normalize_observation
from hypermorl_ros.core.policy import PolicyLayout

FORMAT = "hypermorl_ros/hypernet"
FORMAT_VERSION = 2
MODEL_FILENAME = "model.pt"

_METADATA_TYPES: dict[str, type | tuple[type, ...]] = {
    "env_id": str,
    "objective_names": list,
    "layout": dict,
    "hypernet": dict,
    "source": str,
    "versions": dict,
    "training_config": dict,
}


class ModelFileError(ValueError):
    """A model file that cannot be used; the message is one line and names the file."""


@dataclass
class HyperMORLModel:
    """
    A hypernet plus its policy layout and the statistics its policies were trained with.

    ``obs_mean``/``obs_var`` normalize observations; ``obj_var`` is the variance of the
    discounted return per objective, used during training to scale rewards.
    """

    env_id: str
    objective_names: list[str]
    layout: PolicyLayout
    hypernet: Hypernet
    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float = 1e-4
    obj_var: np.ndarray | None = None
    obj_count: float = 1e-4
    source: str = "hypermorl_ros"
    training_config: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)

    @property
    def obj_dim(self) -> int:
        return self.layout.obj_dim

    def generate(self, preferences: np.ndarray) -> np.ndarray:
        """
        Return θ for each preference: ``(P, m) -> (P, n)`` (or ``(m,) -> (n,)``).

        See :meth:`Hypernet.generate`: the same bits alone or in a batch, on any CPU.
        """
        return self.hypernet.generate(preferences)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return normalize_observation(obs, self.obs_mean, self.obs_var)

    # -- save -------------------------------------------------------------------------------

    def to_payload(self) -> dict[str, Any]:
        tensors = {f"hypernet.{k}": v.detach().clone()
                   for k, v in self.hypernet.state_dict().items()}
        obj_var = self.obj_var if self.obj_var is not None else np.ones(self.obj_dim)
        tensors.update({
            "obs_rms.mean": torch.as_tensor(np.asarray(self.obs_mean, dtype=np.float64)),
            "obs_rms.var": torch.as_tensor(np.asarray(self.obs_var, dtype=np.float64)),
            "obs_rms.count": torch.tensor(float(self.obs_count), dtype=torch.float64),
            "obj_rms.var": torch.as_tensor(np.asarray(obj_var, dtype=np.float64)),
            "obj_rms.count": torch.tensor(float(self.obj_count), dtype=torch.float64),
        })
        versions = {"hypermorl_ros": _package_version(), "torch": str(torch.__version__),
                    "numpy": np.__version__, "python": platform.python_version(),
                    **self.versions}
        metadata = {
            "env_id": self.env_id,
            "objective_names": list(self.objective_names),
            "layout": self.layout.to_dict(),
            "hypernet": {"d": self.hypernet.d, "hidden": list(self.hypernet.hidden)},
            "source": self.source,
            "versions": versions,
            "training_config": self.training_config,
        }
        payload = {"format": FORMAT, "format_version": FORMAT_VERSION, "metadata": metadata,
                   "tensors": tensors}
        payload[DIGEST_KEY] = content_digest(payload)
        return payload

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (temp file + rename), so a crash never leaves a half-written file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        torch.save(self.to_payload(), buffer)
        atomic_write_bytes(path, buffer.getvalue())
        return path

    # -- load -------------------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | os.PathLike, env_id: str | None = None) -> "HyperMORLModel":
        """Load and validate a model file; ``env_id`` (if given) must match the file's env."""
        path = Path(path)
        if path.is_dir():
            path = path / MODEL_FILENAME
        if not path.is_file():
            raise ModelFileError(f"model file not found: {path}")
        try:
            with warnings.catch_warnings():  # a corrupt pickle header warns before it fails
                warnings.simplefilter("ignore")
                payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several types for corrupt or foreign files
            raise ModelFileError(f"{path}: {_load_failure(exc)}") from None
        try:
            model = cls.from_payload(payload)
        except ModelFileError as exc:
            raise ModelFileError(f"{path}: {exc}") from None
        if env_id is not None and not same_env(env_id, model.env_id):
            raise ModelFileError(f"{path}: the model is for {model.env_id}, not {env_id}")
        return model

    @classmethod
    def from_payload(cls, payload: Any) -> "HyperMORLModel":
        if not isinstance(payload, dict) or payload.get("format") != FORMAT:
            raise ModelFileError(f"not a {FORMAT} file (no 'format': {FORMAT!r} entry)")
        if payload.get("format_version") != FORMAT_VERSION:
            raise ModelFileError(f"format version {payload.get('format_version')!r} is not "
                                 f"supported (this hypermorl_ros reads version {FORMAT_VERSION}"
                                 ", whose files carry a content digest)")
        _exact_keys("file", payload, {"format", "format_version", "metadata", "tensors",
                                      DIGEST_KEY})
        content = {k: v for k, v in payload.items() if k != DIGEST_KEY}
        if payload[DIGEST_KEY] != content_digest(content):
            raise ModelFileError("corrupt: the content does not match the file's digest "
                                 f"({DIGEST_KEY})")
        meta, tensors = payload["metadata"], payload["tensors"]
        if not isinstance(meta, dict) or not isinstance(tensors, dict):
            raise ModelFileError("'metadata' and 'tensors' must be dicts")
        _exact_keys("metadata", meta, set(_METADATA_TYPES))
        for key, expected in _METADATA_TYPES.items():
            if not isinstance(meta[key], expected):
                raise ModelFileError(f"metadata {key!r} has type {type(meta[key]).__name__}")
        layout = _layout_from(meta["layout"])
        hyper = meta["hypernet"]
        _exact_keys("metadata 'hypernet'", hyper, {"d", "hidden"})
        if not (_positive_int(hyper["d"]) and isinstance(hyper["hidden"], list)
                and all(_positive_int(h) for h in hyper["hidden"])):
            raise ModelFileError(f"metadata 'hypernet' is invalid: {hyper}")
        if len(meta["objective_names"]) != layout.obj_dim:
            raise ModelFileError(f"{len(meta['objective_names'])} objective names for "
                                 f"{layout.obj_dim} objectives")
        hypernet = Hypernet(layout.obj_dim, layout.n, hyper["d"], tuple(hyper["hidden"]))
        expected = {f"hypernet.{k}": tuple(v.shape) for k, v in hypernet.state_dict().items()}
        expected.update({"obs_rms.mean": (layout.obs_dim,), "obs_rms.var": (layout.obs_dim,),
                         "obs_rms.count": (), "obj_rms.var": (layout.obj_dim,),
                         "obj_rms.count": ()})
        _exact_keys("tensors", tensors, set(expected))
        for name, shape in expected.items():
            tensor = tensors[name]
            if not isinstance(tensor, torch.Tensor) or tuple(tensor.shape) != shape:
                got = tuple(tensor.shape) if isinstance(tensor, torch.Tensor) else type(tensor)
                raise ModelFileError(f"tensor {name!r} has shape {got}, the layout needs {shape}")
            if not torch.isfinite(tensor).all():
                raise ModelFileError(f"tensor {name!r} holds non-finite values")
        if (tensors["obs_rms.var"] < 0).any() or (tensors["obj_rms.var"] < 0).any():
            raise ModelFileError("a normalization variance is negative")
        hypernet.load_state_dict({k.removeprefix("hypernet."): tensors[k].to(torch.float64)
                                  for k in expected if k.startswith("hypernet.")})
        return cls(
            env_id=meta["env_id"], objective_names=[str(n) for n in meta["objective_names"]],
            layout=layout, hypernet=hypernet,
            obs_mean=tensors["obs_rms.mean"].double().numpy(),
            obs_var=tensors["obs_rms.var"].double().numpy(),
            obs_count=float(tensors["obs_rms.count"]),
            obj_var=tensors["obj_rms.var"].double().numpy(),
            obj_count=float(tensors["obj_rms.count"]),
            source=meta["source"], training_config=meta["training_config"],
            versions={str(k): str(v) for k, v in meta["versions"].items()},
        )


def same_env(a: str, b: str) -> bool:
    """Whether two env ids name the same env (the ``hypermorl_ros/`` namespace is optional)."""
    return a.removeprefix("hypermorl_ros/") == b.removeprefix("hypermorl_ros/")


def file_sha256(path: str | os.PathLike) -> str:
    """Return the identity of a model file, recorded with evaluations and ROS recordings."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """
    Write ``data`` to ``path`` via a temp file in the same folder, fsync and rename.

    The file gets the mode ``open()`` would give it (0644 under the usual umask), not the
    temp file's private 0600.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _load_failure(exc: Exception) -> str:
    """One line saying why ``torch.load(weights_only=True)`` failed (its text is paragraphs)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if lines and lines[0].startswith("Weights only load failed"):
        detail = next((line for line in lines if "GLOBAL" in line or "global" in line), "")
        return f"refused: the file holds pickled objects, not plain data ({detail[:160]})"
    reason = (lines[0] if lines else type(exc).__name__)[:160]
    return f"not a readable model file, truncated or corrupt ({reason})"


def _exact_keys(what: str, mapping: dict, expected: set[str]) -> None:
    missing, unexpected = expected - set(mapping), set(mapping) - expected
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"missing {sorted(missing)}")
        if unexpected:
            parts.append(f"unexpected {sorted(map(str, unexpected))}")
        raise ModelFileError(f"{what} keys: {'; '.join(parts)}")


def _positive_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def _layout_from(raw: dict) -> PolicyLayout:
    _exact_keys("metadata 'layout'", raw, {"obs_dim", "act_dim", "obj_dim", "hidden"})
    dims = [raw["obs_dim"], raw["act_dim"], raw["obj_dim"]]
    hidden = raw["hidden"]
    if not (all(map(_positive_int, dims)) and isinstance(hidden, list) and hidden
            and all(map(_positive_int, hidden))):
        raise ModelFileError(f"metadata 'layout' is invalid: {raw}")
    return PolicyLayout(*dims, hidden=tuple(hidden))


def _package_version() -> str:
    from hypermorl_ros import __version__
    return __version__
