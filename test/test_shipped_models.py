"""Models shipped in the package load, fit their problem, and reproduce their published HV."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hypermorl_ros.evaluation.targets import CACHE_NAME, DENSE_SIZE
from hypermorl_ros.core.model_file import HyperMORLModel, file_sha256
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.core.reproducible import platform_record
from hypermorl_ros.evaluation.evaluate import evaluate_thetas, evaluation_pool, front_report
from hypermorl_ros.envs import BUILTIN_PROBLEMS, problem_ref
from hypermorl_ros.evaluation.protocols import PROTOCOLS
from hypermorl_ros.training.config import TrainConfig
from paths import EXAMPLES
from platform_bits import EXACT_BITS, HV_TOLERANCE, REASON
from hypermorl_ros.shipped import DEFAULT_PROBLEM, MODELS, default_model_path, shipped_problems

SHIPPED = shipped_problems()
# Every shipped model folder: one per problem, and alternatives inside a problem's folder
# (MO-Hopper-v2/seed52016) that are not the problem's default.
FOLDERS = sorted(str(path.parent.relative_to(MODELS))
                 for path in MODELS.glob("**/model.safetensors"))


def test_the_trained_problems_are_shipped_and_hopper_is_the_default() -> None:
    """The seven built-in problems and the example robots (examples/), each with a model."""
    assert set(SHIPPED) >= {"MO-Hopper-v2", "MO-Swimmer-v2", "MO-HalfCheetah-v2",
                            "MO-Walker2d-v2", "MO-Ant-v2", "MO-Hopper-v3", "MO-Humanoid-v2"}
    examples = {path.parent.name for path in EXAMPLES.glob("*/*.yaml")}
    assert set(SHIPPED) - set(BUILTIN_PROBLEMS) == examples
    assert DEFAULT_PROBLEM == "MO-Hopper-v2"
    assert default_model_path() == MODELS / "MO-Hopper-v2" / "model.safetensors"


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
    model = HyperMORLModel.load(folder / "model.safetensors")
    # The whole budget (the paper's, for the seven), in whole iterations as the paper counts.
    config = TrainConfig().replace(**model.training_config)
    warmup, psl = config.iterations(model.obj_dim)
    planned = config.steps_per_iteration * (warmup + psl * config.num_preferences(model.obj_dim))
    assert results["training"]["env_steps"] == planned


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


@pytest.mark.parametrize("name", [  # (Humanoid's 200 episodes of 1,000 steps: the slow tier)
    pytest.param(name, marks=pytest.mark.slow) if name == "MO-Humanoid-v2" else name
    for name in FOLDERS])
def test_shipped_model_reproduces_its_results(name: str, pool) -> None:
    path = MODELS / name / "model.safetensors"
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
    result = evaluate_thetas(problem_ref(model), model.layout, model.generate(prefs[rows]),
                             model.obs_mean, model.obs_var, seed=published["seed"], workers=2,
                             pool=pool)
    objectives = [published["objectives"][i] for i in rows]
    if EXACT_BITS:
        assert result.objectives.tolist() == objectives, (
            f"published on {published['platform']}, evaluated on {platform_record()}")
        assert result.lengths.tolist() == [published["episode_lengths"][i] for i in rows]
    else:  # other last bits, other episodes: the front's HV within the tolerance
        hv = front_report(result.objectives, prefs[rows], PROTOCOLS[published["protocol"]])
        ref = front_report(np.array(objectives), prefs[rows], PROTOCOLS[published["protocol"]])
        assert hv["hv"] == pytest.approx(ref["hv"], rel=HV_TOLERANCE), REASON
    assert {"cpu", "numpy_simd", "numpy", "mujoco"} <= set(published["platform"])
    if model.env_id in BUILTIN_PROBLEMS:  # the paper's budgets
        assert model.training_config["total_steps"] >= 12_000_000


@pytest.mark.parametrize("name", FOLDERS)
def test_shipped_dense_front_is_the_models(name: str) -> None:
    """The cached dense front ``hypermorl-query`` answers from is this model's, bit for bit."""
    path = MODELS / name / "model.safetensors"
    front = json.loads((path.parent / CACHE_NAME).read_text())
    assert front["model_sha256"] == file_sha256(path)
    model = HyperMORLModel.load(path)
    assert front["num_prefs"] == DENSE_SIZE[model.obj_dim] == len(front["objectives"])
    if not EXACT_BITS:  # (the cache is keyed by the model file, checked above)
        pytest.skip(f"five of its points re-rolled bit for bit: {REASON}")
    rows = np.linspace(0, front["num_prefs"] - 1, 5).astype(int)
    prefs = np.array(front["preferences"])[rows]
    result = evaluate_thetas(problem_ref(model), model.layout, model.generate(prefs),
                             model.obs_mean, model.obs_var, workers=1)
    assert result.objectives.tolist() == [front["objectives"][i] for i in rows]
