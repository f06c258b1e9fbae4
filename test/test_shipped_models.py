"""Models shipped in the package load, fit their problem, and reproduce their published HV."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hypermorl_ros.analysis.targets import CACHE_NAME, DENSE_SIZE
from hypermorl_ros.core.model_file import HyperMORLModel, file_sha256
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.core.reproducible import platform_record
from hypermorl_ros.evaluation.evaluate import evaluate_thetas, evaluation_pool, front_report
from hypermorl_ros.evaluation.protocols import PROTOCOLS
from hypermorl_ros.shipped import DEFAULT_PROBLEM, MODELS, default_model_path, shipped_problems

SHIPPED = shipped_problems()
# Every shipped model folder: one per problem, and alternatives inside a problem's folder
# (MO-Hopper-v2/seed52016) that are not the problem's default.
FOLDERS = sorted(str(path.parent.relative_to(MODELS)) for path in MODELS.glob("**/model.pt"))


def test_the_trained_problems_are_shipped_and_hopper_is_the_default() -> None:
    assert set(SHIPPED) == {"MO-Hopper-v2", "MO-Swimmer-v2", "MO-HalfCheetah-v2",
                            "MO-Walker2d-v2", "MO-Ant-v2", "MO-Hopper-v3", "MO-Humanoid-v2"}
    assert DEFAULT_PROBLEM == "MO-Hopper-v2"
    assert default_model_path() == MODELS / "MO-Hopper-v2" / "model.pt"


def test_alternatives_are_not_problems() -> None:
    assert "MO-Hopper-v2/seed52016" in FOLDERS and set(SHIPPED) < set(FOLDERS)


@pytest.mark.parametrize("name", FOLDERS)
def test_shipped_model_has_its_papers(name: str) -> None:
    """Config, log, evaluation, Pareto-front picture and a summary next to every model."""
    folder = MODELS / name
    for paper in ("config.yaml", "log.csv", "results.json", "front.png", "README.md"):
        assert (folder / paper).is_file(), paper
    results = json.loads((folder / "results.json").read_text())
    assert results["method"] == "Hyper-MORL" and results["protocol"] == "pgmorl"
    config = HyperMORLModel.load(folder / "model.pt").training_config
    # The paper's full budget, as the paper counts it (whole iterations of it).
    assert results["training"]["env_steps"] >= 0.99 * config["total_steps"]


# Every fourth preference of the published evaluation (and the last) is rolled out again: a
# last-bit difference anywhere (θ(ω), an action, the physics) grows into another episode on
# these chaotic gaits, so a quarter of the episodes catches it as surely as all of them, in a
# quarter of the time (the full evaluation, ``hypermorl-evaluate``, is what shipped them).
STRIDE = 4


@pytest.fixture(scope="module")
def pool():
    """One pair of evaluation workers for every model (spawning them takes seconds)."""
    with evaluation_pool(2) as workers:
        yield workers


@pytest.mark.parametrize("name", FOLDERS)
def test_shipped_model_reproduces_its_results(name: str, pool) -> None:
    path = MODELS / name / "model.pt"
    model = HyperMORLModel.load(path)
    assert model.env_id == name.split("/")[0]  # MO-Hopper-v2/seed52016 is a Hopper too
    published = json.loads((path.parent / "results.json").read_text())
    prefs = evaluation_preferences(model.obj_dim, published["num_prefs"])
    assert prefs.tolist() == published["preferences"]
    # The metrics are those of the published objective vectors: HV (moocore's C) to the last
    # bit; sparsity and EU end in numpy reductions, whose summation order may follow the CPU's
    # vector width, so to within a few ulps.
    report = front_report(np.array(published["objectives"]), prefs,
                          PROTOCOLS[published["protocol"]])
    assert (report["hv"], report["num_nondominated"]) == (published["hv"],
                                                          published["num_nondominated"])
    for key in ("sparsity", "eu"):
        assert report[key] == pytest.approx(published[key], rel=1e-12, abs=0.0), key
    # θ(ω) and the actions come from CPU-independent arithmetic (hypermorl_ros.core.reproducible),
    # so the episodes are the published ones bit for bit, whichever x86-64 machine scored them.
    rows = np.unique(np.r_[np.arange(0, len(prefs), STRIDE), len(prefs) - 1])
    result = evaluate_thetas(model.env_id, model.layout, model.generate(prefs[rows]),
                             model.obs_mean, model.obs_var, seed=published["seed"], workers=2,
                             pool=pool)
    objectives = [published["objectives"][i] for i in rows]
    assert result.objectives.tolist() == objectives, (
        f"published on {published['platform']}, evaluated on {platform_record()}")
    assert result.lengths.tolist() == [published["episode_lengths"][i] for i in rows]
    assert {"cpu", "numpy_simd", "torch_cpu_capability", "mkl", "torch", "numpy",
            "mujoco"} <= set(published["platform"])
    assert model.training_config["total_steps"] >= 12_000_000


@pytest.mark.parametrize("name", FOLDERS)
def test_shipped_dense_front_is_the_models(name: str) -> None:
    """The cached dense front ``hypermorl-query`` answers from is this model's, bit for bit."""
    path = MODELS / name / "model.pt"
    front = json.loads((path.parent / CACHE_NAME).read_text())
    assert front["model_sha256"] == file_sha256(path)
    model = HyperMORLModel.load(path)
    assert front["num_prefs"] == DENSE_SIZE[model.obj_dim] == len(front["objectives"])
    rows = np.linspace(0, front["num_prefs"] - 1, 5).astype(int)
    prefs = np.array(front["preferences"])[rows]
    result = evaluate_thetas(model.env_id, model.layout, model.generate(prefs), model.obs_mean,
                             model.obs_var, workers=1)
    assert result.objectives.tolist() == [front["objectives"][i] for i in rows]
