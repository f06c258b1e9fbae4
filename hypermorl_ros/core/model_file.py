"""
The one model file format: a trained hypernet with everything needed to use it.

Written by the trainer and ``hypermorl-import``, read by evaluation and the ROS controller.  A
file (``model.safetensors``, format version 3) is a safetensors file: float64 tensors (the
hypernet's weights and the normalization statistics) and, in its header's metadata, the
format, the metadata as JSON (plain str/int/float/list/dict values, validated on load; the
robot it was trained on among them) and a SHA-256 of both (``core/digest.py``)::

    tensors:  hypernet.pref_mlp.0.weight ... hypernet.W, hypernet.b, obs_rms.mean,
              obs_rms.var, obs_rms.count, obj_rms.var, obj_rms.count
    header:   {"format": "hypermorl_ros/hypernet", "format_version": "3",
               "metadata": "{...}", "content_sha256": "..."}

Reading one takes numpy only (this module reads the safetensors layout itself), so a serving
process never loads torch.  Version 2 files (``model.pt``, a ``torch.save`` of the same content)
still load where torch is installed, and ``hypermorl-import`` converts them.  Every way a file
can be wrong (missing, truncated, another format, a digest that does not match its content,
unexpected keys, shapes that do not fit the layout, non-finite values, another env) raises
:class:`ModelFileError` with a one-line message that says what is wrong.  Version 1 files (no
digest) are refused: nothing would tell a corrupt one from an intact one.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hypermorl_ros.core.digest import DIGEST_KEY, content_digest
from hypermorl_ros.core.hypernet import HypernetWeights
from hypermorl_ros.core.normalization import normalize_observation
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.core.robot_layout import LayoutError, RobotLayout

FORMAT = "hypermorl_ros/hypernet"
FORMAT_VERSION = 3
# Versions this package reads: 3 (safetensors) and 2 (torch.save, where torch is installed).
READABLE_VERSIONS = (2, 3)
MODEL_FILENAME = "model.safetensors"
LEGACY_MODEL_FILENAME = "model.pt"  # version 2

_METADATA_TYPES: dict[str, type | tuple[type, ...]] = {
    "env_id": str,
    "objective_names": list,
    "layout": dict,
    "hypernet": dict,
    "source": str,
    "versions": dict,
    "training_config": dict,
}
# Keys a file may have or lack (older files were written without them).
_OPTIONAL_METADATA: dict[str, type] = {"robot": dict}


class ModelFileError(ValueError):
    """A model file that cannot be used; the message is one line and names the file."""


@dataclass
class HyperMORLModel:
    """
    A hypernet plus its policy layout and the statistics its policies were trained with.

    ``obs_mean``/``obs_var`` normalize observations; ``obj_var`` is the variance of the
    discounted return per objective, used during training to scale rewards.  ``robot`` is the
    record of the robot file it was trained on (``Robot.record()``: its text, the model files
    it read and the digest of the compiled model), from which ``hypermorl_ros.envs`` rebuilds
    the problem anywhere, and the robot's layout (:attr:`robot_layout`), from which a
    controller serves without MuJoCo; ``None`` in files written before robot files, which
    name a built-in problem by ``env_id``.
    """

    env_id: str
    objective_names: list[str]
    layout: PolicyLayout
    hypernet: HypernetWeights
    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float = 1e-4
    obj_var: np.ndarray | None = None
    obj_count: float = 1e-4
    source: str = "hypermorl_ros"
    training_config: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    robot: dict[str, Any] | None = None

    @property
    def obj_dim(self) -> int:
        return self.layout.obj_dim

    def generate(self, preferences: np.ndarray) -> np.ndarray:
        """
        Return θ for each preference: ``(P, m) -> (P, n)`` (or ``(m,) -> (n,)``).

        See :meth:`HypernetWeights.generate`: the same bits alone or in a batch, on any CPU.
        """
        return self.hypernet.generate(preferences)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return normalize_observation(obs, self.obs_mean, self.obs_var)

    @property
    def robot_layout(self) -> RobotLayout | None:
        """Return the layout serving reads (``core/robot_layout.py``), where the file has one."""
        if self.robot is None or "layout" not in self.robot:
            return None
        return RobotLayout.from_record(self.robot["layout"], self.robot["name"],
                                       self.robot["digest"])

    # -- save -------------------------------------------------------------------------------

    def to_payload(self) -> dict[str, Any]:
        """Return the file's content: format, metadata, float64 tensors and their digest."""
        tensors = {f"hypernet.{k}": np.array(v, dtype=np.float64)
                   for k, v in self.hypernet.state_dict().items()}
        obj_var = self.obj_var if self.obj_var is not None else np.ones(self.obj_dim)
        tensors.update({
            "obs_rms.mean": np.array(self.obs_mean, dtype=np.float64),
            "obs_rms.var": np.array(self.obs_var, dtype=np.float64),
            "obs_rms.count": np.array(float(self.obs_count)),
            "obj_rms.var": np.array(obj_var, dtype=np.float64),
            "obj_rms.count": np.array(float(self.obj_count)),
        })
        versions = {"hypermorl_ros": _package_version(), "numpy": np.__version__,
                    "python": platform.python_version(), **self.versions}
        metadata = {
            "env_id": self.env_id,
            "objective_names": list(self.objective_names),
            "layout": self.layout.to_dict(),
            "hypernet": {"d": self.hypernet.d, "hidden": list(self.hypernet.hidden)},
            "source": self.source,
            "versions": versions,
            "training_config": self.training_config,
        }
        if self.robot is not None:
            metadata["robot"] = self.robot
        payload = {"format": FORMAT, "format_version": FORMAT_VERSION, "metadata": metadata,
                   "tensors": tensors}
        payload[DIGEST_KEY] = content_digest(payload)
        return payload

    def save(self, path: str | os.PathLike) -> Path:
        """
        Write a version 3 file, atomically (temp file + rename): a crash leaves none half-written.

        A folder gets ``model.safetensors`` inside it.
        """
        path = Path(path)
        if path.is_dir():
            path = path / MODEL_FILENAME
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, payload_bytes(self.to_payload()))
        return path

    # -- load -------------------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | os.PathLike, env_id: str | None = None) -> "HyperMORLModel":
        """Load and validate a model file; ``env_id`` (if given) must match the file's env."""
        path = model_file_path(path)
        if not path.is_file():
            raise ModelFileError(f"model file not found: {path}")
        try:
            payload = read_payload(path)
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
        if payload.get("format_version") not in READABLE_VERSIONS:
            raise ModelFileError(f"format version {payload.get('format_version')!r} is not "
                                 f"supported (this hypermorl_ros reads versions "
                                 f"{', '.join(map(str, READABLE_VERSIONS))}, whose files carry "
                                 "a content digest)")
        _exact_keys("file", payload, {"format", "format_version", "metadata", "tensors",
                                      DIGEST_KEY})
        content = {k: v for k, v in payload.items() if k != DIGEST_KEY}
        if payload[DIGEST_KEY] != content_digest(content):
            raise ModelFileError("corrupt: the content does not match the file's digest "
                                 f"({DIGEST_KEY})")
        meta, tensors = payload["metadata"], payload["tensors"]
        if not isinstance(meta, dict) or not isinstance(tensors, dict):
            raise ModelFileError("'metadata' and 'tensors' must be dicts")
        present = set(_METADATA_TYPES) | (set(meta) & set(_OPTIONAL_METADATA))
        _exact_keys("metadata", meta, present)
        for key in present:
            expected = {**_METADATA_TYPES, **_OPTIONAL_METADATA}[key]
            if not isinstance(meta[key], expected):
                raise ModelFileError(f"metadata {key!r} has type {type(meta[key]).__name__}")
        if "robot" in meta:
            _check_robot_record(meta["robot"])
        layout = _layout_from(meta["layout"])
        hyper = meta["hypernet"]
        _exact_keys("metadata 'hypernet'", hyper, {"d", "hidden"})
        if not (_positive_int(hyper["d"]) and isinstance(hyper["hidden"], list)
                and all(_positive_int(h) for h in hyper["hidden"])):
            raise ModelFileError(f"metadata 'hypernet' is invalid: {hyper}")
        if len(meta["objective_names"]) != layout.obj_dim:
            raise ModelFileError(f"{len(meta['objective_names'])} objective names for "
                                 f"{layout.obj_dim} objectives")
        shapes = HypernetWeights.shapes(layout.obj_dim, layout.n, hyper["d"],
                                        tuple(hyper["hidden"]))
        expected = {f"hypernet.{k}": shape for k, shape in shapes.items()}
        expected.update({"obs_rms.mean": (layout.obs_dim,), "obs_rms.var": (layout.obs_dim,),
                         "obs_rms.count": (), "obj_rms.var": (layout.obj_dim,),
                         "obj_rms.count": ()})
        _exact_keys("tensors", tensors, set(expected))
        arrays = {}
        for name, shape in expected.items():
            array = _as_array(tensors[name])
            if array is None or array.shape != shape:
                got = array.shape if array is not None else type(tensors[name])
                raise ModelFileError(f"tensor {name!r} has shape {got}, the layout needs {shape}")
            if not np.isfinite(array).all():
                raise ModelFileError(f"tensor {name!r} holds non-finite values")
            arrays[name] = array.astype(np.float64)
        if (arrays["obs_rms.var"] < 0).any() or (arrays["obj_rms.var"] < 0).any():
            raise ModelFileError("a normalization variance is negative")
        hypernet = HypernetWeights.from_state_dict(
            {k.removeprefix("hypernet."): v for k, v in arrays.items()
             if k.startswith("hypernet.")})
        return cls(
            env_id=meta["env_id"], objective_names=[str(n) for n in meta["objective_names"]],
            layout=layout, hypernet=hypernet,
            obs_mean=arrays["obs_rms.mean"], obs_var=arrays["obs_rms.var"],
            obs_count=float(arrays["obs_rms.count"]),
            obj_var=arrays["obj_rms.var"], obj_count=float(arrays["obj_rms.count"]),
            source=meta["source"], training_config=meta["training_config"],
            versions={str(k): str(v) for k, v in meta["versions"].items()},
            robot=meta.get("robot"),
        )


def model_file_path(path: str | os.PathLike) -> Path:
    """Return a model file, or the one a run folder holds (model.safetensors, else model.pt)."""
    path = Path(path)
    if not path.is_dir():
        return path
    legacy = path / LEGACY_MODEL_FILENAME
    return legacy if legacy.is_file() and not (path / MODEL_FILENAME).is_file() \
        else path / MODEL_FILENAME


def is_reference_checkpoint(path: str | os.PathLike) -> bool:
    """Tell whether ``path`` is a checkpoint folder of the reference Hyper-MORL code."""
    path = Path(path)
    return (path.is_dir() and (path / "policy.pt").is_file()
            and (path / "normalization.pkl").is_file())


def load_model(path: str | os.PathLike, env_id: str | None = None) -> HyperMORLModel:
    """
    Return the validated model of a model file or a run folder: what serving loads.

    ``env_id`` (if given) must match the model's.  A checkpoint folder of the reference code is
    refused with a pointer to ``hypermorl-import``, which converts it: reading one takes torch
    and the problem's simulator, which a serving process goes without (the evaluation tools
    read checkpoints as they are: ``evaluation.importer.load_model_or_checkpoint``).
    """
    if is_reference_checkpoint(path):
        raise ModelFileError(f"{path} is a checkpoint of the reference code: convert it with "
                             f"hypermorl-import {path} --out model.safetensors")
    return HyperMORLModel.load(path, env_id)


def payload_bytes(payload: dict[str, Any]) -> bytes:
    """Serialize a payload as a version 3 file (safetensors)."""
    header = {"format": payload["format"], "format_version": str(payload["format_version"]),
              "metadata": json.dumps(payload["metadata"], sort_keys=True),
              DIGEST_KEY: payload[DIGEST_KEY]}
    return safetensors_bytes(payload["tensors"], header)


def read_payload(path: Path) -> dict[str, Any]:
    """Read a file's payload (version 3, or version 2 where torch is installed), unchecked."""
    data = path.read_bytes()
    if data[:4] == b"PK\x03\x04":  # a zip archive: torch.save, format version 2
        return _read_torch_payload(path)
    tensors, meta = read_safetensors(data)
    try:
        version = int(meta.get("format_version", "0"))
        metadata = json.loads(meta.get("metadata", "null"))
    except ValueError as exc:
        raise ModelFileError(f"not a readable model file, truncated or corrupt ({exc})") \
            from None
    payload = {"format": meta.get("format"), "format_version": version, "metadata": metadata,
               "tensors": tensors}
    if DIGEST_KEY in meta:
        payload[DIGEST_KEY] = meta[DIGEST_KEY]
    return payload


# -- the safetensors container -----------------------------------------------------------------
#
# Written and read here, not by the safetensors package: its writer orders the header's
# metadata by a hash map, so two saves of one model would differ in their bytes, and a run's
# model file must be the same bytes however the run went (resumed or not).  The layout is
# safetensors' own (an 8-byte little-endian header length, a JSON header naming each tensor's
# dtype, shape and byte range, then the data), so any safetensors reader opens these files.

_DTYPES = {"F64": np.dtype("<f8")}


def safetensors_bytes(tensors: dict[str, np.ndarray], metadata: dict[str, str]) -> bytes:
    """Return a safetensors file of float64 ``tensors`` (sorted by name) and ``metadata``."""
    header: dict[str, Any] = {"__metadata__": dict(sorted(metadata.items()))}
    chunks, offset = [], 0
    for name in sorted(tensors):
        array = np.asarray(tensors[name], dtype="<f8")
        data = array.tobytes(order="C")
        header[name] = {"dtype": "F64", "shape": list(array.shape),
                        "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)  # the data starts 8-byte aligned
    return len(text).to_bytes(8, "little") + text + b"".join(chunks)


def read_safetensors(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Return (tensors, metadata) of a safetensors file; ModelFileError for a malformed one."""
    def bad(why: str) -> ModelFileError:
        return ModelFileError(f"not a readable model file, truncated or corrupt ({why})")

    if len(data) < 8:
        raise bad("too short")
    size = int.from_bytes(data[:8], "little")
    if not 2 <= size <= len(data) - 8:
        raise bad("neither a safetensors nor a torch file")
    try:
        header = json.loads(data[8:8 + size])
    except (ValueError, UnicodeDecodeError):
        raise bad("its header is not JSON") from None
    if not isinstance(header, dict):
        raise bad("its header is not a mapping")
    metadata = header.pop("__metadata__", {}) or {}
    if not (isinstance(metadata, dict) and all(isinstance(v, str) for v in metadata.values())):
        raise bad("its metadata is not text")
    entries = []
    for name, entry in header.items():
        try:
            dtype = _DTYPES[entry["dtype"]]
            shape = [int(n) for n in entry["shape"]]
            begin, end = (int(n) for n in entry["data_offsets"])
        except (KeyError, TypeError, ValueError):
            raise bad(f"tensor {name!r}: a dtype other than F64, or a malformed entry") \
                from None
        entries.append((begin, end, name, dtype, shape))
    buffer, tensors, covered = data[8 + size:], {}, 0
    for begin, end, name, dtype, shape in sorted(entries):
        if (begin != covered or end > len(buffer) or min(shape, default=1) < 0
                or end - begin != dtype.itemsize * int(np.prod(shape, dtype=np.int64))):
            raise bad(f"tensor {name!r} does not fit the file")
        tensors[name] = np.frombuffer(buffer, dtype, count=(end - begin) // dtype.itemsize,
                                      offset=begin).reshape(shape).astype(np.float64)
        covered = end
    if covered != len(buffer):
        raise bad("the data does not match the header")
    return tensors, metadata


def _read_torch_payload(path: Path) -> dict[str, Any]:
    try:
        import torch
    except ImportError:
        raise ModelFileError("a version 2 model file (torch.save) needs torch to read; convert "
                             "it where torch is installed: hypermorl-import FILE --out "
                             "model.safetensors") from None
    try:
        with warnings.catch_warnings():  # a corrupt pickle header warns before it fails
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt or foreign files
        raise ModelFileError(_load_failure(exc)) from None


def _as_array(value: Any) -> np.ndarray | None:
    """Return a tensor's values as numpy (a torch tensor of a version 2 file, or an array)."""
    if isinstance(value, np.ndarray):
        return value
    if hasattr(value, "detach") and hasattr(value, "numpy"):  # torch, without importing it
        return value.detach().cpu().numpy()
    return None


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


def _check_robot_record(record: dict) -> None:
    """Check the robot record's shape (``envs.robot_file`` checks its content on rebuilding)."""
    keys = {"name", "text", "digest", "assets"}
    _exact_keys("metadata 'robot'", record, keys | ({"layout"} & set(record)))
    assets = record["assets"]
    if not (all(isinstance(record[k], str) for k in ("name", "text", "digest"))
            and isinstance(assets, dict)
            and all(isinstance(k, str) and isinstance(v, str) for k, v in assets.items())):
        raise ModelFileError("metadata 'robot' is invalid: name, text and digest are text, "
                             "assets maps file names to hex")
    if "layout" in record:
        try:
            RobotLayout.from_record(record["layout"], record["name"], record["digest"])
        except LayoutError as exc:
            raise ModelFileError(f"metadata 'robot': {exc}") from None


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
