"""The one model file format: round trip, and a clear one-line error for every bad file."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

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
    payload = model.to_payload()
    edit(payload)
    torch.save(payload, path)
    return path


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
