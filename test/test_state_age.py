"""The controller's state-age rules, case by case, without DDS (over ROS: see test_ros_*)."""

from __future__ import annotations

import pytest

from hypermorl_ros.core.robot_layout import StateError
from hypermorl_ros.serving.state_age import Clocks, follows_sim_clock

NOW = 1_700_000_000 * 10**9  # a wall clock's nanoseconds
TIMEOUT = 0.5


def wall(published: bool = False, chosen: bool = False) -> Clocks:
    return Clocks(now_ns=NOW, on_sim_time=False, sim_time_chosen=chosen,
                  clock_published=lambda: published)


def sim(now_ns: int, published: bool = True) -> Clocks:
    return Clocks(now_ns=now_ns, on_sim_time=True, sim_time_chosen=False,
                  clock_published=lambda: published)


def refusal(stamp_ns: int, clocks: Clocks) -> str:
    with pytest.raises(StateError) as refused:
        follows_sim_clock(stamp_ns, TIMEOUT, clocks)
    return str(refused.value)


def test_a_state_inside_the_window_is_used_without_asking_the_graph() -> None:
    def graph() -> bool:
        raise AssertionError("the DDS graph was queried for a fresh state")

    clocks = Clocks(now_ns=NOW, on_sim_time=False, sim_time_chosen=False,
                    clock_published=graph)
    for offset_s in (-0.5, -0.1, 0.0, 0.2, 0.5):
        assert follows_sim_clock(NOW - int(offset_s * 1e9), TIMEOUT, clocks) is False


def test_sim_stamps_on_wall_time_switch_to_a_published_clock_unless_wall_time_was_chosen() -> None:
    sim_stamp = 12 * 10**9  # 12 s of sim time
    assert follows_sim_clock(sim_stamp, TIMEOUT, wall(published=True)) is True
    assert "use_sim_time is set false: set use_sim_time:=true" in refusal(
        sim_stamp, wall(published=True, chosen=True))
    assert "nothing publishes /clock" in refusal(sim_stamp, wall(published=False))


def test_a_late_state_on_wall_time_says_raise_state_timeout() -> None:
    message = refusal(NOW - 2 * 10**9, wall())
    assert message.startswith("joint state is 2.000 s old by this node's wall clock "
                              "(state_timeout 0.5 s)") and "raise state_timeout?" in message


def test_a_state_from_a_clock_that_runs_ahead_is_refused() -> None:
    assert "clock runs ahead of this machine's: synchronize them" in refusal(
        NOW + 3 * 10**9, wall())
    assert "wall-time stamps read on the sim time of /clock? set use_sim_time:=false" in \
        refusal(NOW, sim(now_ns=40 * 10**9))


def test_under_sim_time_before_the_first_clock_message_nothing_is_compared() -> None:
    assert follows_sim_clock(NOW, TIMEOUT, sim(now_ns=0)) is False


def test_an_old_state_on_sim_time_asks_whether_the_clock_is_the_bridges() -> None:
    assert "is that the clock of the bridge that publishes the joint states?" in refusal(
        10 * 10**9, sim(now_ns=20 * 10**9))


def test_a_late_wall_stamp_never_switches_to_a_published_sim_clock() -> None:
    """Only a stamp that counts from a simulation's start is taken for sim time."""
    message = refusal(NOW - 2 * 10**9, wall(published=True))
    assert "raise state_timeout?" in message
