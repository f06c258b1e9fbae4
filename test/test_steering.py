"""``hypermorl-steering``: the controller's preference ramp, many episodes at once, bit for bit."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.core.preferences import ramp_preference
from hypermorl_ros.envs import make_env
from hypermorl_ros.envs.problems import control_period_ns
from hypermorl_ros.evaluation.evaluate import rollout_deterministic
from hypermorl_ros.evaluation.steering import (SteeringEpisodes, default_points,
                                               stair_counts, steering_pairs, steering_rollouts,
                                               steering_summary)
from hypermorl_ros.serving.policy_server import PolicyServer
from hypermorl_ros.shipped import shipped_model_path
from paths import BIN


@pytest.fixture(scope="module")
def hopper() -> HyperMORLModel:
    """Return the shipped MO-Hopper-v2 model: trained, so its falls are the real ones."""
    return HyperMORLModel.load(shipped_model_path("MO-Hopper-v2"))


def served_episode(model: HyperMORLModel, start, target, change_step: int,
                   ramp_time: float, stairs: int = 1,
                   stair_steps: int = 0) -> tuple[np.ndarray, int, bool]:
    """
    Run one episode the way the controller runs it: joint states in, efforts out.

    The policy server generates θ again at every state of the ramp, from the preference the
    controller's ramp gives (elapsed: the states since the change times the bridge's control
    period; ``test_ros_robustness.py`` checks the controller ramps with these bits).  With
    ``stairs`` > 1, a new preference is published every ``stair_steps`` states, each a further
    ``1/stairs`` of the way, as a user stepping it by hand.
    """
    start, target = np.asarray(start, dtype=np.float64), np.asarray(target, dtype=np.float64)

    def stair_end(k: int) -> np.ndarray:
        return start if k == 0 else target if k == stairs else start + k / stairs * (
            target - start)

    server = PolicyServer(model)
    env = make_env(model.env_id)
    data, period_ns = env.unwrapped.data, control_period_ns(env.unwrapped.dt)
    env.reset(seed=0)
    total, steps = np.zeros(model.obj_dim), 0
    while True:
        since = steps - change_step
        k = min(since // stair_steps, stairs - 1) if stairs > 1 else 0
        preference = (start if since < 0
                      else ramp_preference(stair_end(k), stair_end(k + 1),
                                           (since - k * stair_steps) * period_ns, ramp_time))
        server.set_preference(preference)
        positions, velocities, efforts = server.joints.joint_state(data)
        action = server.act(list(server.joints.names), positions, velocities, efforts)
        _, reward, terminated, truncated, _ = env.step(action)
        total += reward
        steps += 1
        if terminated or truncated:
            return total, steps, bool(terminated and not truncated)


def test_ramped_episodes_are_the_served_ones_falls_included(hopper: HyperMORLModel) -> None:
    # (start, target, change step), ramped over 0.5 s in one batch: a fall during a ramp from
    # the reset state, a fall after a mid-episode ramp, and an episode that stays whole.
    ramped = [((0.2, 0.8), (1.0, 0.0), 0), ((1.0, 0.0), (0.0, 1.0), 125),
              ((0.5, 0.5), (0.8, 0.2), 250)]
    starts, targets, steps = (np.array(column) for column in zip(*ramped))
    batch = steering_rollouts(hopper, starts, targets, steps, 0.5)
    for i, (start, target, step) in enumerate(ramped):
        objectives, length, fell = served_episode(hopper, start, target, step, 0.5)
        assert np.array_equal(batch.objectives[i], objectives), ramped[i]
        assert (batch.lengths[i], batch.fell[i]) == (length, fell), ramped[i]
    assert batch.fell.tolist() == [True, True, False]  # the shipped hopper's, as measured
    # A jump (ramp 0): the new preference acts from the change step's state on.
    jump = steering_rollouts(hopper, np.array([[0.6, 0.4]]), np.array([[0.3, 0.7]]),
                             np.array([300]), 0.0)
    objectives, length, fell = served_episode(hopper, (0.6, 0.4), (0.3, 0.7), 300, 0.0)
    assert np.array_equal(jump.objectives[0], objectives)
    assert (jump.lengths[0], jump.fell[0]) == (length, fell)


def test_stairs_are_the_served_episodes(hopper: HyperMORLModel) -> None:
    """A preference stepped down by hand (three stairs, 60 states apart) runs as published."""
    starts, targets = np.array([[1.0, 0.0], [0.2, 0.8]]), np.array([[0.4, 0.6], [0.8, 0.2]])
    period = control_period_ns(make_env(hopper.env_id).unwrapped.dt)
    batch = steering_rollouts(hopper, starts, targets, np.array([100, 50]), 0.1,
                              stairs=np.array([3, 2]), stair_time=60 * period * 1e-9)
    for i, (row_stairs, step) in enumerate(((3, 100), (2, 50))):
        objectives, length, fell = served_episode(hopper, starts[i], targets[i], step, 0.1,
                                                  row_stairs, 60)
        assert np.array_equal(batch.objectives[i], objectives), i
        assert (batch.lengths[i], batch.fell[i]) == (length, fell), i
    with pytest.raises(ValueError, match="stair time"):
        steering_rollouts(hopper, starts, targets, np.array([0, 0]), 0.0, stairs=np.array([2, 1]))
    with pytest.raises(ValueError, match="the ramp time"):  # the next stair would come mid-ramp
        steering_rollouts(hopper, starts, targets, np.array([0, 0]), 0.5, stairs=np.array([2, 1]),
                          stair_time=0.2)
    # How many stairs a change takes: its largest weight change over the stair, rounded up.
    grid_starts, grid_targets, _ = steering_pairs(2, 11, [0])
    counts = stair_counts(grid_starts, grid_targets, 0.1)
    assert counts.tolist() == np.maximum(1, np.round(
        np.abs(grid_targets - grid_starts)[:, 0] * 10)).astype(int).tolist()
    assert stair_counts(starts, targets, 0.25).tolist() == [3, 3]  # 0.6 in stairs of 0.2
    assert stair_counts(starts, targets, 0.0).tolist() == [1, 1]


def test_held_preferences_are_the_evaluations_episodes(hopper: HyperMORLModel) -> None:
    """With a = b the change is no change: the evaluation's rollout, bit for bit."""
    prefs = np.array([[1.0, 0.0], [0.35, 0.65], [0.0, 1.0]])
    held = steering_rollouts(hopper, prefs, prefs, np.array([0, 200, 499]), 0.5)
    evaluated = rollout_deterministic(hopper.env_id, hopper.layout, hopper.generate(prefs),
                                      hopper.obs_mean, hopper.obs_var)
    assert np.array_equal(held.objectives, evaluated.objectives)
    assert np.array_equal(held.lengths, evaluated.lengths) and not held.fell.any()


def test_pairs_and_summary() -> None:
    starts, targets, steps = steering_pairs(2, 3, [0, 100])
    assert starts.shape == targets.shape == (18, 2)
    assert list(np.bincount(steps)[[0, 100]]) == [9, 9]
    assert {tuple(row) for row in starts} == {(0.0, 1.0), (0.5, 0.5), (1.0, 0.0)}
    assert len(steering_pairs(3, 3, [0])[0]) == 36  # 6 preferences, every ordered pair
    # The defaults: step 0.1 for two objectives (121 pairs), 0.25 for three (15 preferences).
    for obj_dim, pairs in ((2, 121), (3, 225)):
        points = default_points(obj_dim)
        grid_starts, _, _ = steering_pairs(obj_dim, points, [0])
        assert len(grid_starts) == pairs
        assert np.allclose(np.unique(grid_starts.round(12)), np.arange(points) / (points - 1))
    fell = np.zeros(18, dtype=bool)
    fell[[1, 2, 11]] = True  # two changes at step 0, one at 100 (row 11: (0, 1) -> (1, 0))
    episodes = SteeringEpisodes(starts, targets, steps, np.ones(18, dtype=np.int64),
                                np.zeros((18, 2)), np.full(18, 500), fell)
    summary = steering_summary(episodes)
    assert summary["held"] == {"episodes": 6, "falls": 0, "fall_rate": 0.0}
    assert summary["changed"] == {"episodes": 12, "falls": 3, "fall_rate": 0.25}
    assert summary["changed_by_step"][0]["falls"] == 2
    assert summary["changed_by_step"][100]["falls"] == 1
    assert summary["changed_by_distance"][2.0] == {"episodes": 4, "falls": 2, "fall_rate": 0.5}


def test_the_tool_writes_its_study_and_refuses_bad_input(tmp_path: Path) -> None:
    out = tmp_path / "steering.json"
    result = subprocess.run([str(BIN / "hypermorl-steering"), "--out", str(out), "--prefs", "3",
                             "--change-steps", "0", "125", "--workers", "2", "--quiet",
                             "--stair", "0.5", "--stair-time", "0.5"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "preference changed:" in result.stdout and "changed at step 125" in result.stdout
    assert "stairs of 0.5 every 0.5 s" in result.stdout
    report = json.loads(out.read_text())
    assert (report["stair"], report["stair_time_s"]) == (0.5, 0.5)
    # each change's stairs of at most 0.5: (0, 1) -> (1, 0) in two, (0, 1) -> (0.5, 0.5) in one
    stairs = {(e["start"][0], e["target"][0]): e["stairs"] for e in report["episodes"]}
    assert (stairs[0.0, 1.0], stairs[0.0, 0.5], stairs[0.5, 0.5]) == (2, 1, 1)
    assert report["env_id"] == "MO-Hopper-v2" and len(report["episodes"]) == 18
    assert report["summary"]["held"]["falls"] == 0
    assert report["summary"]["changed"]["episodes"] == 12
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a model")
    for args in (["--change-steps", "500"], ["--prefs", "1"], ["--ramp-time", "-1"],
                 ["--stair", "1.5"], ["--stair", "0.5", "--stair-time", "0"],
                 ["--model", str(tmp_path / "missing.pt")], ["--model", str(corrupt)],
                 ["--model", "MO-Nope-v0"]):
        bad = subprocess.run([str(BIN / "hypermorl-steering"), "--out", str(out), *args],
                             capture_output=True, text=True, timeout=120)
        assert bad.returncode == 2, (args, bad.stderr)
        assert "error: " in bad.stderr.strip().splitlines()[-1], (args, bad.stderr)
