"""Models shipped in the package load, fit their problem, and reproduce their published HV."""

from __future__ import annotations

import json

import pytest

from hypermorl_ros.evaluation.evaluate import evaluate_model
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.shipped import (DEFAULT_PROBLEM, MODELS, default_model_path, shipped_model_path,
                                   shipped_problems)

SHIPPED = shipped_problems()


def test_hopper_swimmer_and_halfcheetah_are_shipped_and_hopper_is_the_default() -> None:
    assert {"MO-Hopper-v2", "MO-Swimmer-v2", "MO-HalfCheetah-v2"} <= set(SHIPPED)
    assert DEFAULT_PROBLEM == "MO-Hopper-v2"
    assert default_model_path() == MODELS / "MO-Hopper-v2" / "model.pt"


@pytest.mark.parametrize("problem", SHIPPED)
def test_shipped_model_has_its_papers(problem: str) -> None:
    """Config, log, evaluation, Pareto-front picture and a summary next to every model."""
    folder = MODELS / problem
    for name in ("config.yaml", "log.csv", "results.json", "front.png", "README.md"):
        assert (folder / name).is_file(), name
    results = json.loads((folder / "results.json").read_text())
    assert results["method"] == "Hyper-MORL" and results["protocol"] == "pgmorl"
    config = HyperMORLModel.load(folder / "model.pt").training_config
    # The paper's full budget, as the paper counts it (whole iterations of it).
    assert results["training"]["env_steps"] >= 0.99 * config["total_steps"]


@pytest.mark.parametrize("problem", SHIPPED)
def test_shipped_model_reproduces_its_results(problem: str) -> None:
    path = shipped_model_path(problem)
    model = HyperMORLModel.load(path, env_id=problem)
    published = json.loads((path.parent / "results.json").read_text())
    report = evaluate_model(model, num_prefs=published["num_prefs"], seed=published["seed"])
    # θ(ω) and the actions come from CPU-independent arithmetic (hypermorl_ros.core.reproducible),
    # so the episodes are the published ones bit for bit, whichever x86-64 machine scored them.
    assert report["objectives"] == published["objectives"], (
        f"published on {published['platform']}, evaluated on {report['platform']}")
    assert report["hv"] == published["hv"]
    assert {"cpu", "numpy_simd", "torch_cpu_capability", "mkl", "torch", "numpy",
            "mujoco"} <= set(published["platform"])
    assert model.training_config["total_steps"] >= 12_000_000
