"""Blend-in, the rate limit and the preference ramp as plain objects (over ROS: test_lifecycle)."""

from __future__ import annotations

import numpy as np

from hypermorl_ros.serving.command_shaping import CommandShaper, PreferenceRamp


def test_command_shaper_blends_and_limits_the_rate() -> None:
    shaper = CommandShaper(2, blend_in_steps=4, max_change=0.0)
    shaper.blend_in(np.zeros(2))
    target = np.array([1.0, -2.0])
    assert [shaper(target).tolist() for _ in range(5)] == [
        [0.25, -0.5], [0.5, -1.0], [0.75, -1.5], [1.0, -2.0], [1.0, -2.0]]
    limited = CommandShaper(2, max_change=0.3)
    steps = [limited(target).tolist() for _ in range(3)]
    assert np.allclose(steps, [[0.3, -0.3], [0.6, -0.6], [0.9, -0.9]])
    assert limited.limited_steps == 3
    assert limited.hold_zero().tolist() == [0.0, 0.0] and limited.last.tolist() == [0.0, 0.0]
    unchanged = CommandShaper(2)
    assert unchanged(target) is not None and unchanged.last.tolist() == target.tolist()


def test_preference_ramp_runs_on_stamps_and_restarts_when_time_runs_backwards() -> None:
    ramp = PreferenceRamp(np.array([1.0, 0.0]), np.array([0.0, 1.0]), 1.0)
    first, done = ramp.at(5_000_000_000, np.array([1.0, 0.0]))
    assert first.tolist() == [1.0, 0.0] and not done
    half, done = ramp.at(5_500_000_000, first)
    assert np.allclose(half, [0.5, 0.5]) and not done
    restarted, _ = ramp.at(1_000_000_000, half)  # a restarted simulation: start from here
    assert restarted.tolist() == half.tolist()
    end, done = ramp.at(2_000_000_000, restarted)
    assert end.tolist() == [0.0, 1.0] and done


def test_an_unusable_state_during_or_after_a_blend_in_blends_in_again_from_rest() -> None:
    """A rejected state sends zeros; the next good one must not jump to the full command."""
    shaper = CommandShaper(2, blend_in_steps=4)
    target = np.array([1.0, -2.0])
    shaper.blend_in(np.zeros(2))
    shaper(target)  # a quarter of the way
    assert shaper.hold_zero().tolist() == [0.0, 0.0]
    assert [shaper(target).tolist() for _ in range(5)] == [
        [0.25, -0.5], [0.5, -1.0], [0.75, -1.5], [1.0, -2.0], [1.0, -2.0]]
