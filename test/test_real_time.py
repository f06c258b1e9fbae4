"""The sim bridge's real-time schedule on made-up clocks: no DDS, no MuJoCo, no waiting."""

from __future__ import annotations

import pytest

from hypermorl_ros.serving.real_time import MAX_LAG_S, RealTimeSchedule, Step

PERIOD, WAIT = 0.01, 0.25  # Hopper's control period, the bridge's default answer_wait


def started(at: float = 0.0) -> RealTimeSchedule:
    schedule = RealTimeSchedule(PERIOD, WAIT, now=at)
    schedule.start(at)
    return schedule


def test_the_first_step_waits_for_a_controller_then_steps_are_a_period_apart() -> None:
    schedule = RealTimeSchedule(PERIOD, WAIT, now=0.0)
    assert schedule.due(10.0, answered=True, state_sent=0.0) is None  # no controller yet
    schedule.start(10.0)
    assert schedule.due(10.0 + PERIOD / 2, answered=True, state_sent=10.0) is None
    times = [10.0 + PERIOD * k for k in range(1, 6)]
    assert [schedule.due(t, answered=True, state_sent=t - PERIOD) for t in times] == \
        [Step(late=False)] * 5
    assert schedule.next_due == pytest.approx(10.0 + 6 * PERIOD)
    assert (schedule.waited_steps, schedule.lost_time_s) == (0, 0.0)


def test_a_step_waits_for_its_answer_up_to_answer_wait_then_goes_late() -> None:
    schedule = started()
    due = PERIOD
    assert schedule.due(due, answered=False, state_sent=0.0) is None      # held back
    assert schedule.due(due + 0.1, answered=False, state_sent=0.0) is None
    assert schedule.due(due + WAIT, answered=False, state_sent=0.0) == Step(late=True)
    assert schedule.waited_steps == 1 and schedule.max_wait_s == pytest.approx(WAIT)
    # An answer that comes while the step waits lets it go at once, on time.
    schedule = started()
    assert schedule.due(due, answered=False, state_sent=0.0) is None
    assert schedule.due(due + 0.003, answered=True, state_sent=0.0) == Step(late=False)
    assert schedule.waited_steps == 0 and schedule.max_wait_s == pytest.approx(0.003)


def test_the_schedule_is_absolute_so_waited_steps_are_caught_up() -> None:
    schedule = started()
    now = 5.5 * PERIOD  # a stall: five steps are due at once
    steps = [schedule.due(now, answered=True, state_sent=now) for _ in range(6)]
    assert steps == [Step(late=False)] * 5 + [None]
    assert schedule.max_behind_s == pytest.approx(4.5 * PERIOD)
    assert schedule.lost_time_s == 0.0


def test_behind_by_more_than_max_lag_the_time_is_given_up_and_counted() -> None:
    schedule = started()
    now = PERIOD + MAX_LAG_S + 0.2
    assert schedule.due(now, answered=True, state_sent=now) == Step(late=False)
    assert schedule.lost_time_s == pytest.approx(MAX_LAG_S + 0.2)
    assert schedule.next_due == pytest.approx(now + PERIOD)  # no burst of catch-up steps
    assert schedule.due(now, answered=True, state_sent=now) is None


def test_behind_schedule_the_answer_wait_runs_from_when_the_state_went_out() -> None:
    schedule = started()
    sent = 0.1  # the state went out long after its step was due (PERIOD)
    assert schedule.due(sent + 0.01, answered=False, state_sent=sent) is None
    assert schedule.due(sent + WAIT, answered=False, state_sent=sent) == Step(late=True)


def test_a_new_episode_waits_for_its_answer_again() -> None:
    schedule = started()
    assert schedule.due(PERIOD, answered=True, state_sent=0.0) == Step(late=False)
    schedule.await_answer(1.0)
    assert schedule.awaiting_answer and schedule.awaiting_since == 1.0
    assert schedule.due(2.0, answered=True, state_sent=1.0) is None
    schedule.start(2.0)
    assert schedule.due(2.0 + PERIOD, answered=True, state_sent=2.0) == Step(late=False)
    assert schedule.statistics() == {"waited_steps": "0", "max_wait_ms": "0.0",
                                     "max_behind_schedule_ms": "0.0", "lost_time_s": "0.000"}
