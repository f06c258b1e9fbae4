"""The one model file format: round trip, and a clear one-line error for every bad file."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import zipfile

import numpy as np
import pytest
import torch

from hypermorl_ros.core.digest import DIGEST_KEY, content_digest
from hypermorl_ros.core.model_file import HyperMORLModel, ModelFileError


def _error(path: Path, **kwargs) -> str:
    with pytest.raises(ModelFileError) as info:
        HyperMORLModel.load(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_round_trip(tmp_path: Path, hopper_model) -> None:
    model = hopper_model
    path = model.save(tmp_path / "model.pt")
    loaded = HyperMORLModel.load(path, env_id="hypermorl_ros/MO-Hopper-v2")
    prefs = np.array([[0.3, 0.7], [1.0, 0.0]])
    np.testing.assert_array_equal(loaded.generate(prefs), model.generate(prefs))
    np.testing.assert_array_equal(loaded.obs_mean, model.obs_mean)
    assert loaded.obj_count == 77.0 and loaded.training_config["ppo"]["clip"] == 0.2
    assert loaded.versions["torch"] == str(torch.__version__)
    # The file is plain data: the strict loader reads it without allowing any global.
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == "hypermorl_ros/hypernet"
    # A folder holding model.pt loads too.
    assert HyperMORLModel.load(tmp_path).env_id == "MO-Hopper-v2"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    # Written atomically, yet with the mode open() gives (not the temp file's 0600).
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_missing_truncated_and_foreign_files(tmp_path: Path, hopper_model) -> None:
    assert "not found" in _error(tmp_path / "nope.pt")
    path = hopper_model.save(tmp_path / "model.pt")
    data = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    assert "truncated or corrupt" in _error(tmp_path / "cut.pt")
    (tmp_path / "text.pt").write_text("hello")
    assert "truncated or corrupt" in _error(tmp_path / "text.pt")
    torch.save({"state_dict": {}}, tmp_path / "other.pt")
    assert "not a hypermorl_ros/hypernet file" in _error(tmp_path / "other.pt")


def test_wrong_env(tmp_path: Path, hopper_model) -> None:
    path = hopper_model.save(tmp_path / "model.pt")
    assert "is for MO-Hopper-v2, not MO-Walker2d-v2" in _error(path, env_id="MO-Walker2d-v2")


def _save_payload(model: HyperMORLModel, path: Path, edit) -> Path:
    """Save an edited payload with a digest that matches it, so the other checks are reached."""
    payload = model.to_payload()
    edit(payload)
    payload[DIGEST_KEY] = content_digest({k: v for k, v in payload.items() if k != DIGEST_KEY})
    torch.save(payload, path)
    return path


def _member_spans(path: Path) -> dict[str, tuple[int, int]]:
    """(start, end) byte offsets of each zip member's stored data in a torch.save file."""
    spans = {}
    data = path.read_bytes()
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            assert info.compress_type == zipfile.ZIP_STORED
            header = info.header_offset
            name_len = int.from_bytes(data[header + 26:header + 28], "little")
            extra_len = int.from_bytes(data[header + 28:header + 30], "little")
            start = header + 30 + name_len + extra_len
            spans[info.filename] = (start, start + info.file_size)
    return spans


def test_every_corrupted_copy_is_refused(tmp_path: Path, hopper_model) -> None:
    """
    Refuse every copy with flipped bytes, in the tensor data, the metadata or anywhere.

    torch.load checks no checksum of the archive's members, so before the content digest most
    such copies loaded silently as other weights.
    """
    path = hopper_model.save(tmp_path / "model.pt")
    data = path.read_bytes()
    spans = _member_spans(path)
    tensor_spans = [s for name, s in spans.items() if "/data/" in name and s[1] > s[0]]
    pickle_span = next(s for name, s in spans.items() if name.endswith("data.pkl"))
    rng = np.random.default_rng(0)

    def flipped(regions: list[tuple[int, int]], flips: int) -> bytes:
        copy = bytearray(data)
        for _ in range(flips):
            start, end = regions[rng.integers(len(regions))]
            at = int(rng.integers(start, end))
            copy[at] ^= int(rng.integers(1, 256))
        return bytes(copy)

    cases = ([("tensors", flipped(tensor_spans, 20)) for _ in range(12)]
             + [("one tensor byte", flipped(tensor_spans, 1)) for _ in range(12)]
             + [("metadata", flipped([pickle_span], 1)) for _ in range(12)]
             + [("anywhere", flipped([(0, len(data))], 20)) for _ in range(12)])
    for i, (where, corrupt) in enumerate(cases):
        copy = tmp_path / f"corrupt_{i}.pt"
        copy.write_bytes(corrupt)
        message = _error(copy)
        assert str(copy) in message, (where, message)
    # The digest covers the metadata's values, not only the tensors.
    renamed = hopper_model.to_payload()
    renamed["metadata"]["env_id"] = "MO-Walker2d-v2"
    torch.save(renamed, tmp_path / "renamed.pt")
    assert "does not match the file's digest" in _error(tmp_path / "renamed.pt")
    old = hopper_model.to_payload()
    old["format_version"] = 1
    del old[DIGEST_KEY]
    torch.save(old, tmp_path / "v1.pt")
    assert "format version 1 is not supported" in _error(tmp_path / "v1.pt")


def test_unexpected_keys_shapes_and_values(tmp_path: Path, hopper_model) -> None:
    extra = _save_payload(hopper_model, tmp_path / "a.pt",
                          lambda p: p["tensors"].update(extra=torch.zeros(1)))
    assert "unexpected ['extra']" in _error(extra)
    missing = _save_payload(hopper_model, tmp_path / "b.pt",
                            lambda p: p["tensors"].pop("obs_rms.var"))
    assert "missing ['obs_rms.var']" in _error(missing)
    meta = _save_payload(hopper_model, tmp_path / "c.pt",
                         lambda p: p["metadata"].update(surprise=1))
    assert "metadata keys" in _error(meta)
    shape = _save_payload(hopper_model, tmp_path / "d.pt",
                          lambda p: p["tensors"].update({"hypernet.b": torch.zeros(5)}))
    assert "'hypernet.b' has shape (5,)" in _error(shape)

    def nan(p):
        p["tensors"]["hypernet.W"][0, 0] = float("nan")
    assert "non-finite" in _error(_save_payload(hopper_model, tmp_path / "e.pt", nan))
    version = _save_payload(hopper_model, tmp_path / "f.pt", lambda p: p.update(format_version=99))
    assert "format version 99" in _error(version)


class _Exploit:
    def __reduce__(self):
        return (os.system, ("touch /tmp/hypermorl_pwned",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_pickled_code_never_runs(tmp_path: Path, hopper_model) -> None:
    path = tmp_path / "evil.pt"
    payload = hopper_model.to_payload()
    payload["metadata"]["training_config"] = {"x": _Exploit()}
    torch.save(payload, path)
    marker = Path("/tmp/hypermorl_pwned")
    marker.unlink(missing_ok=True)
    assert "refused: the file holds pickled objects" in _error(path)
    assert not marker.exists()
    with open(tmp_path / "plain.pkl", "wb") as handle:
        pickle.dump(_Exploit(), handle)
    _error(tmp_path / "plain.pkl")
    assert not marker.exists()


def test_theta_is_the_same_alone_or_in_a_batch(hopper_model) -> None:
    """
    Generate the same θ(ω) for one preference as for a whole grid, bit for bit.

    The controller generates θ(ω) for one preference, evaluation for a whole grid: they must
    be the same policy bit for bit, since chaotic gaits amplify even round-off.
    """
    model = hopper_model
    grid = np.stack([np.linspace(0, 1, 201), 1 - np.linspace(0, 1, 201)], axis=1)
    batch = model.generate(grid)
    for i in range(201):
        assert np.array_equal(batch[i], model.generate(grid[i][None])[0])
        assert np.array_equal(batch[i], model.generate(grid[i]))
    assert model.generate(np.zeros((0, 2))).shape == (0, model.layout.n)
