"""Models shipped in the package load, fit their problem, and reproduce their published HV."""

from __future__ import annotations

import json

import pytest

from hypermorl_ros.evaluation import evaluate_model
from hypermorl_ros.model_file import HyperMORLModel
from hypermorl_ros.models import MODELS, shipped_model_path

SHIPPED = sorted(p.name for p in MODELS.iterdir() if (p / "model.pt").is_file())


def test_something_is_shipped() -> None:
    assert "MO-Swimmer-v2" in SHIPPED


@pytest.mark.parametrize("problem", SHIPPED)
def test_shipped_model_reproduces_its_results(problem: str) -> None:
    path = shipped_model_path(problem)
    model = HyperMORLModel.load(path, env_id=problem)
    published = json.loads((path.parent / "results.json").read_text())
    report = evaluate_model(model, num_prefs=published["num_prefs"], seed=published["seed"])
    # Deterministic episodes on the same physics: the same HV, up to float round-off.
    assert report["hv"] == pytest.approx(published["hv"], rel=1e-6)
    assert model.training_config["total_steps"] >= 12_000_000
