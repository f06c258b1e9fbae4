"""
``hypermorl-export --onnx``: the graph in onnxruntime acts as the controller does.

For every shipped model, 1,000 recorded states (its own deterministic episodes at random
preferences, recorded as the joint states a bridge publishes) times 20 preferences: the
graph's action for (observation, preference) against the controller's own (``PolicyServer``
on the joint state, at that preference).  The tolerances: float64 graphs 1e-9 (the largest
error seen here: about 3e-15), float32 graphs 1e-2 of the action range (the largest seen:
about 1e-3, Humanoid's).  A graph with one preference baked in gives the same actions.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

onnxruntime = pytest.importorskip("onnxruntime")

from hypermorl_ros.core.model_file import HyperMORLModel  # noqa: E402
from hypermorl_ros.envs import make_env, model_problem  # noqa: E402
from hypermorl_ros.serving.onnx_export import build_onnx  # noqa: E402
from hypermorl_ros.serving.policy_server import PolicyServer  # noqa: E402
from hypermorl_ros.shipped import MODELS, shipped_problems  # noqa: E402
from paths import BIN  # noqa: E402

STATES, PREFERENCES = 1000, 20
TOLERANCE = {"float64": 1e-9, "float32": 1e-2}  # float32: of the action range


def recorded_states(model: HyperMORLModel, server: PolicyServer, count: int, seed: int = 0):
    """(observations, joint states) of the model's own episodes at random preferences."""
    env = make_env(model_problem(model).robot)
    sim, rng = env.unwrapped, np.random.default_rng(seed)
    observations, states = [], []
    obs, _ = env.reset(seed=seed)
    server.set_preference(rng.dirichlet(np.ones(model.obj_dim)))
    while len(states) < count:
        names = list(server.joints.names)
        positions, velocities, efforts = server.joints.joint_state(sim.data)
        odometry = (server.joints.odometry(sim.data) if server.joints.free_qpos_adr is not None
                    else None)
        observations.append(obs)
        states.append((names, positions, velocities, efforts, odometry))
        action = server.act(names, positions, velocities, efforts, odometry)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
            server.set_preference(rng.dirichlet(np.ones(model.obj_dim)))
    return np.array(observations), states


def controller_actions(server: PolicyServer, states, preferences) -> np.ndarray:
    actions = np.zeros((len(preferences), len(states), len(server.low)))
    for p, preference in enumerate(preferences):
        server.set_preference(preference)
        for s, state in enumerate(states):
            actions[p, s] = server.act(*state)
    return actions


def graph_actions(session, observations, preferences, dtype: str, chunk: int = 200):
    """Return the graph's actions for every (preference, observation) pair, in chunks of rows."""
    pairs_obs = np.tile(observations, (len(preferences), 1)).astype(dtype)
    pairs_pref = np.repeat(preferences, len(observations), axis=0).astype(dtype)
    out = [session.run(["action"], {"observation": pairs_obs[i:i + chunk],
                                    "preference": pairs_pref[i:i + chunk]})[0]
           for i in range(0, len(pairs_obs), chunk)]
    return np.concatenate(out).reshape(len(preferences), len(observations), -1)


@pytest.mark.slow
@pytest.mark.parametrize("name", shipped_problems())
def test_the_graph_acts_as_the_controller(name: str) -> None:
    model = HyperMORLModel.load(MODELS / name)
    server = PolicyServer(model)
    observations, states = recorded_states(model, server, STATES)
    preferences = np.random.default_rng(1).dirichlet(np.ones(model.obj_dim), PREFERENCES)
    expected = controller_actions(server, states, preferences)
    span = server.high - server.low
    for dtype in ("float64", "float32"):
        proto = build_onnx(model, model_problem(model), dtype)
        session = onnxruntime.InferenceSession(proto.SerializeToString(),
                                               providers=["CPUExecutionProvider"])
        got = graph_actions(session, observations, preferences, dtype)
        error = np.abs(got - expected).max() if dtype == "float64" else \
            (np.abs(got - expected) / span).max()
        assert error <= TOLERANCE[dtype], (name, dtype, error)


@pytest.mark.skipif("MO-Hopper-v2" not in shipped_problems(), reason="no shipped Hopper")
@pytest.mark.slow
def test_the_command_line_writes_a_graph_with_its_metadata(tmp_path: Path) -> None:
    out = tmp_path / "hopper.onnx"
    done = subprocess.run([str(BIN / "hypermorl-export"), "--model", "MO-Hopper-v2", "--onnx",
                           str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == ["observation", "preference"]
    meta = session.get_modelmeta().custom_metadata_map
    assert meta["hypermorl_ros.robot"] == "MO-Hopper-v2"
    joints = json.loads(meta["hypermorl_ros.action_joints"])
    assert joints == ["thigh_joint", "leg_joint", "foot_joint"]
    labels = json.loads(meta["hypermorl_ros.observation_labels"])
    assert labels[:2] == ["qpos:rootz", "qpos:rooty"]
    assert float(meta["hypermorl_ros.control_period_s"]) == pytest.approx(0.01)
    # One preference baked in: the graph takes the observation only, and acts the same.
    baked = tmp_path / "baked.onnx"
    done = subprocess.run([str(BIN / "hypermorl-export"), "--model", "MO-Hopper-v2", "--onnx",
                           str(baked), "--preference", "3", "1"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    plain = onnxruntime.InferenceSession(str(baked), providers=["CPUExecutionProvider"])
    assert [i.name for i in plain.get_inputs()] == ["observation"]
    obs = np.random.default_rng(0).normal(size=(16, 11))
    preference = np.tile([0.75, 0.25], (16, 1))
    both = session.run(["action"], {"observation": obs, "preference": preference})[0]
    np.testing.assert_allclose(plain.run(["action"], {"observation": obs})[0], both,
                               rtol=0, atol=1e-12)
    # Bad input: one line each, nothing written.
    for args, message in ((["--preference", "-1", "2"], "negative entry"),
                          (["--preference", "1", "2", "3"], "3 entries"),
                          (["--model", str(tmp_path / "none.safetensors")], "not found")):
        bad = subprocess.run([str(BIN / "hypermorl-export"), "--model", "MO-Hopper-v2",
                              "--onnx", str(tmp_path / "bad.onnx"), *args],
                             capture_output=True, text=True, timeout=120)
        assert bad.returncode == 2 and message in bad.stderr, (args, bad.stderr)
        assert len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad.onnx").exists()
