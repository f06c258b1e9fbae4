"""Importing the reference implementation's checkpoints, and its restricted unpickler."""

from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from hypermorl_ros.evaluation.importer import import_reference, load_model, read_normalization
from hypermorl_ros.core.model_file import HyperMORLModel, ModelFileError
from reference_data import reference_path


class _Exploit:
    def __reduce__(self):
        return (os.system, ("touch /tmp/hypermorl_pwned_pkl",))


def test_normalization_pickle_with_code_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "normalization.pkl"
    with open(path, "wb") as handle:
        pickle.dump(_Exploit(), handle)
    marker = Path("/tmp/hypermorl_pwned_pkl")
    marker.unlink(missing_ok=True)
    with pytest.raises(ModelFileError, match="refused to load posix.system"):
        read_normalization(path)
    assert not marker.exists()


def test_not_a_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="not a reference checkpoint"):
        import_reference(tmp_path)


# The reference's return statistics count every env step of the run: its budget in whole
# iterations (12M and 30M, as the paper's Table 3 counts them) plus the initial 1e-4.
@pytest.mark.parametrize("env_id,n,env_steps", [("MO-Swimmer-v2", 9734, 11_968_512),
                                                ("MO-Walker2d-v2", 11150, 29_958_144)])
def test_import_reference_checkpoint(tmp_path: Path, env_id: str, n: int,
                                     env_steps: int) -> None:
    folder = reference_path("upstream-checkpoints", env_id)
    model = import_reference(folder)
    assert model.env_id == env_id and model.layout.n == n and model.hypernet.d == 10
    state = torch.load(folder / "policy.pt", weights_only=True)
    # θ(ω) = f(ω)·W + b with the reference tensors, computed by hand.
    w = torch.tensor([[0.25, 0.75]], dtype=torch.float64)
    h = torch.relu(w @ state["hypernet.pref_mlp.0.weight"].T + state["hypernet.pref_mlp.0.bias"])
    h = torch.relu(h @ state["hypernet.pref_mlp.2.weight"].T + state["hypernet.pref_mlp.2.bias"])
    code = h @ state["hypernet.pref_mlp.4.weight"].T + state["hypernet.pref_mlp.4.bias"]
    np.testing.assert_allclose(model.generate(w.numpy()),
                               (code @ state["hypernet.W"] + state["hypernet.b"]).numpy(),
                               rtol=1e-12, atol=1e-12)
    # The whole file count is what the reference recorded (its env-step budget).
    assert model.obj_count == pytest.approx(env_steps + 1e-4, rel=1e-12)
    saved = HyperMORLModel.load(model.save(tmp_path / "model.safetensors"), env_id=env_id)
    np.testing.assert_array_equal(saved.obs_var, model.obs_var)
    # Without args.txt the env must be named.
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("policy.pt", "normalization.pkl"):
        shutil.copy(folder / name, bare / name)
    with pytest.raises(ModelFileError, match="no args.txt"):
        import_reference(bare)
    with pytest.raises(ModelFileError, match="not one of the built-in problems"):
        import_reference(bare, "mo-hopper-v5")
    other = "MO-Hopper-v3" if env_id == "MO-Swimmer-v2" else "MO-Swimmer-v2"
    with pytest.raises(ModelFileError):
        load_model(folder, other)
