"""
The one model file format: round trip, and a clear one-line error for every bad file.

Version 3 (safetensors) is what everything writes; version 2 (``torch.save``) files still load
where torch is installed, and the checks below run on both.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from hypermorl_ros.core.digest import DIGEST_KEY, content_digest
from hypermorl_ros.core.model_file import HyperMORLModel, ModelFileError, payload_bytes


def _error(path: Path, **kwargs) -> str:
    with pytest.raises(ModelFileError) as info:
        HyperMORLModel.load(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    return message


def _save_v2(payload: dict, path: Path) -> Path:
    """Write a payload as version 2 did: torch.save of a dict with torch tensors."""
    torch.save({**payload, "format_version": payload.get("format_version", 2),
                "tensors": {k: torch.as_tensor(v) for k, v in payload["tensors"].items()}},
               path)
    return path


def _v2_payload(model: HyperMORLModel) -> dict:
    payload = model.to_payload()
    payload["format_version"] = 2
    payload[DIGEST_KEY] = content_digest({k: v for k, v in payload.items() if k != DIGEST_KEY})
    return payload


WRITERS = {"v3": lambda payload, path: path.write_bytes(payload_bytes(payload)) and path,
           "v2": _save_v2}


def test_round_trip(tmp_path: Path, hopper_model) -> None:
    model = hopper_model
    path = model.save(tmp_path / "model.safetensors")
    loaded = HyperMORLModel.load(path, env_id="hypermorl_ros/MO-Hopper-v2")
    prefs = np.array([[0.3, 0.7], [1.0, 0.0]])
    np.testing.assert_array_equal(loaded.generate(prefs), model.generate(prefs))
    np.testing.assert_array_equal(loaded.obs_mean, model.obs_mean)
    assert loaded.obj_count == 77.0 and loaded.training_config["ppo"]["clip"] == 0.2
    assert loaded.robot == model.robot and loaded.robot["name"] == "MO-Hopper-v2"
    # A safetensors file: any safetensors reader gets the tensors, the header the metadata.
    from safetensors import safe_open

    with safe_open(str(path), "numpy") as handle:
        assert handle.metadata()["format"] == "hypermorl_ros/hypernet"
        assert handle.metadata()["format_version"] == "3"
        np.testing.assert_array_equal(handle.get_tensor("obs_rms.mean"), model.obs_mean)
    # A folder holding model.safetensors loads too.
    assert HyperMORLModel.load(tmp_path).env_id == "MO-Hopper-v2"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    # Written atomically, yet with the mode open() gives (not the temp file's 0600).
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_version_2_files_load_with_torch_and_convert(tmp_path: Path, hopper_model) -> None:
    """A model.pt of version 2 loads as the same model; hypermorl-import converts it."""
    (tmp_path / "run").mkdir()
    old = _save_v2(_v2_payload(hopper_model), tmp_path / "run" / "model.pt")
    loaded = HyperMORLModel.load(tmp_path / "run")  # a folder with model.pt only
    prefs = np.array([[0.3, 0.7], [1.0, 0.0]])
    np.testing.assert_array_equal(loaded.generate(prefs), hopper_model.generate(prefs))
    np.testing.assert_array_equal(loaded.obs_var, hopper_model.obs_var)
    converted = tmp_path / "model.safetensors"
    done = subprocess.run([str(Path(sys.executable).parent / "hypermorl-import"), str(old),
                           "--out", str(converted)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    again = HyperMORLModel.load(converted)
    np.testing.assert_array_equal(again.generate(prefs), hopper_model.generate(prefs))
    assert again.to_payload()[DIGEST_KEY] == hopper_model.to_payload()[DIGEST_KEY]


def test_import_gives_an_older_file_its_robot_layout(tmp_path: Path, hopper_model) -> None:
    """A file written before robot layouts serves through MuJoCo; imported, it has its layout."""
    robot = {k: v for k, v in hopper_model.robot.items() if k != "layout"}
    older = dataclasses.replace(hopper_model, robot=robot).save(tmp_path / "older.safetensors")
    assert HyperMORLModel.load(older).robot_layout is None
    converted = tmp_path / "model.safetensors"
    done = subprocess.run([str(Path(sys.executable).parent / "hypermorl-import"), str(older),
                           "--out", str(converted)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    again = HyperMORLModel.load(converted)
    assert again.robot_layout.to_record() == hopper_model.robot_layout.to_record()
    assert again.to_payload()[DIGEST_KEY] == hopper_model.to_payload()[DIGEST_KEY]


def test_missing_truncated_and_foreign_files(tmp_path: Path, hopper_model) -> None:
    assert "not found" in _error(tmp_path / "nope.safetensors")
    path = hopper_model.save(tmp_path / "model.safetensors")
    data = path.read_bytes()
    (tmp_path / "cut.safetensors").write_bytes(data[: len(data) // 2])
    assert "truncated or corrupt" in _error(tmp_path / "cut.safetensors")
    (tmp_path / "text.safetensors").write_text("hello")
    assert "truncated or corrupt" in _error(tmp_path / "text.safetensors")
    torch.save({"state_dict": {}}, tmp_path / "other.pt")
    assert "not a hypermorl_ros/hypernet file" in _error(tmp_path / "other.pt")
    from safetensors.numpy import save_file

    save_file({"weight": np.zeros(3)}, str(tmp_path / "foreign.safetensors"))
    assert "not a hypermorl_ros/hypernet file" in _error(tmp_path / "foreign.safetensors")
    v2 = _save_v2(_v2_payload(hopper_model), tmp_path / "model.pt")
    cut = v2.read_bytes()
    (tmp_path / "cut.pt").write_bytes(cut[: len(cut) // 2])
    assert "truncated or corrupt" in _error(tmp_path / "cut.pt")


def test_a_reference_checkpoint_is_named_for_conversion(tmp_path: Path) -> None:
    """Serving's load_model points a reference checkpoint folder to hypermorl-import."""
    from hypermorl_ros.core.model_file import load_model

    (tmp_path / "policy.pt").write_bytes(b"")
    (tmp_path / "normalization.pkl").write_bytes(b"")
    with pytest.raises(ModelFileError, match="checkpoint of the reference code: convert it "
                       f"with hypermorl-import {tmp_path}"):
        load_model(tmp_path)


def test_wrong_env(tmp_path: Path, hopper_model) -> None:
    path = hopper_model.save(tmp_path / "model.safetensors")
    assert "is for MO-Hopper-v2, not MO-Walker2d-v2" in _error(path, env_id="MO-Walker2d-v2")


def _save_payload(model: HyperMORLModel, path: Path, edit, version: str = "v3") -> Path:
    """Save an edited payload with a digest that matches it, so the other checks are reached."""
    payload = model.to_payload() if version == "v3" else _v2_payload(model)
    edit(payload)
    payload[DIGEST_KEY] = content_digest({k: v for k, v in payload.items() if k != DIGEST_KEY})
    WRITERS[version](payload, path)
    return path


def test_every_corrupted_copy_is_refused(tmp_path: Path, hopper_model) -> None:
    """
    Refuse every copy with flipped bytes, in the tensor data, the header or anywhere.

    Neither safetensors nor torch.load checks a checksum, so without the content digest most
    such copies load silently as other weights.
    """
    path = hopper_model.save(tmp_path / "model.safetensors")
    data = path.read_bytes()
    header_end = 8 + int.from_bytes(data[:8], "little")
    rng = np.random.default_rng(0)

    def flipped(start: int, end: int, flips: int) -> bytes:
        copy = bytearray(data)
        for _ in range(flips):
            at = int(rng.integers(start, end))
            copy[at] ^= int(rng.integers(1, 256))
        return bytes(copy)

    cases = ([("tensors", flipped(header_end, len(data), 20)) for _ in range(12)]
             + [("one tensor byte", flipped(header_end, len(data), 1)) for _ in range(12)]
             + [("header", flipped(8, header_end, 1)) for _ in range(12)]
             + [("anywhere", flipped(0, len(data), 20)) for _ in range(12)])
    for i, (where, corrupt) in enumerate(cases):
        copy = tmp_path / f"corrupt_{i}.safetensors"
        copy.write_bytes(corrupt)
        message = _error(copy)
        assert str(copy) in message, (where, message)
    # The digest covers the metadata's values, not only the tensors.
    header = json.loads(data[8:header_end])
    meta = json.loads(header["__metadata__"]["metadata"])
    meta["env_id"] = "MO-Walker2d-v2"
    renamed = hopper_model.to_payload()
    renamed["metadata"] = meta
    (tmp_path / "renamed.safetensors").write_bytes(payload_bytes(renamed))
    assert "does not match the file's digest" in _error(tmp_path / "renamed.safetensors")
    old = hopper_model.to_payload()
    old["format_version"] = 1
    del old[DIGEST_KEY]
    _save_v2(old, tmp_path / "v1.pt")
    assert "format version 1 is not supported" in _error(tmp_path / "v1.pt")


@pytest.mark.parametrize("version", sorted(WRITERS))
def test_unexpected_keys_shapes_and_values(tmp_path: Path, hopper_model, version: str) -> None:
    def save(name: str, edit) -> Path:
        return _save_payload(hopper_model, tmp_path / name, edit, version)

    assert "unexpected ['extra']" in _error(save("a", lambda p: p["tensors"].update(
        extra=np.zeros(1))))
    assert "missing ['obs_rms.var']" in _error(save("b", lambda p: p["tensors"].pop(
        "obs_rms.var")))
    assert "metadata keys" in _error(save("c", lambda p: p["metadata"].update(surprise=1)))
    assert "'hypernet.b' has shape (5,)" in _error(save("d", lambda p: p["tensors"].update(
        {"hypernet.b": np.zeros(5)})))

    def nan(p):
        p["tensors"]["hypernet.W"] = p["tensors"]["hypernet.W"].copy()
        p["tensors"]["hypernet.W"][0, 0] = float("nan")
    assert "non-finite" in _error(save("e", nan))
    assert "format version 99" in _error(save("f", lambda p: p.update(format_version=99)))


def test_a_broken_robot_layout_is_refused(tmp_path: Path, hopper_model) -> None:
    """The layout serving reads (joints, observation) is checked on load, and against its robot."""
    from hypermorl_ros.envs import model_problem
    from hypermorl_ros.envs.robot_file import RobotFileError

    def layout_edit(change):
        def edit(payload):
            robot = payload["metadata"]["robot"] = copy.deepcopy(payload["metadata"]["robot"])
            change(robot["layout"])
        return edit

    def beyond_qpos(layout):
        layout["joints"]["qpos_adr"][-1] = 99
    assert "the joints are invalid" in _error(_save_payload(
        hopper_model, tmp_path / "a", layout_edit(beyond_qpos)))

    def no_clip_key(layout):
        del layout["observation"][1]["clip"]
    assert "an observation part record has" in _error(_save_payload(
        hopper_model, tmp_path / "b", layout_edit(no_clip_key)))

    def wider(layout):
        layout["observation"][0]["indices"].append(0)
    assert "does not fit its joints" in _error(_save_payload(
        hopper_model, tmp_path / "c", layout_edit(wider)))

    def other_gear(layout):  # well-formed, but not the robot's: refused where it is rebuilt
        layout["joints"]["gear"][0] = 1.0
    model = HyperMORLModel.load(_save_payload(hopper_model, tmp_path / "d",
                                              layout_edit(other_gear)))
    with pytest.raises(RobotFileError, match="recorded layout of robot MO-Hopper-v2"):
        model_problem(model)


class _Exploit:
    def __reduce__(self):
        return (os.system, ("touch /tmp/hypermorl_pwned",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_pickled_code_never_runs(tmp_path: Path, hopper_model) -> None:
    path = tmp_path / "evil.pt"
    payload = _v2_payload(hopper_model)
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


def test_serving_reads_a_model_without_torch(tmp_path: Path, hopper_model) -> None:
    """The model file (here a run folder's), θ(ω), the action and serving need numpy alone."""
    hopper_model.save(tmp_path / "model.safetensors")
    code = f"""
import sys
sys.modules["torch"] = sys.modules["mujoco"] = None  # importing either now fails
from hypermorl_ros.core.model_file import load_model
from hypermorl_ros.core.policy import DeterministicActor
from hypermorl_ros.serving.policy_server import PolicyServer
model = load_model({str(tmp_path)!r})
theta = model.generate([[0.3, 0.7]])
print(DeterministicActor(model.layout, theta)(model.normalize([[0.1] * 11])).tolist())
server = PolicyServer(model)  # (from the robot layout the file records)
server.set_preference([0.3, 0.7])
print(server.act(list(server.joints.names), [0.1] * 6, [0.2] * 6, [0.0] * 6).tolist())
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    from hypermorl_ros.core.policy import DeterministicActor

    expected = DeterministicActor(hopper_model.layout, hopper_model.generate([[0.3, 0.7]]))(
        hopper_model.normalize([[0.1] * 11]))
    actions, served = map(json.loads, done.stdout.splitlines())
    assert actions == expected.tolist()
    from hypermorl_ros.serving.policy_server import PolicyServer

    server = PolicyServer(hopper_model)
    server.set_preference(np.array([0.3, 0.7]))
    names = list(server.joints.names)
    assert served == server.act(names, [0.1] * 6, [0.2] * 6, [0.0] * 6).tolist()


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
