"""
The sim bridge's real-time schedule, as a plain object: when the next control step is due.

Real time steps the physics on a fixed wall-clock schedule, one control period per step.  Each
step applies the command that answers the state it starts from; one that has not come when
the step is due is waited for up to ``answer_wait`` seconds, then the step goes with the held
command and counts as late.  The wait stands in for the real-time kernel a robot's controller
runs on: without it the scheduling stalls of a shared machine (tens of ms) act on the robot as
control delay.  The schedule is absolute, so steps that waited are caught up and the average
rate holds; behind it by more than :data:`MAX_LAG_S`, the time is given up and reported
instead of stepping as fast as possible to catch up.  Each episode's first step waits until a
controller has answered the episode's first state.

Times are ``time.monotonic()`` seconds passed in by the caller, so the rules are tested with
made-up clocks (``test/test_real_time.py``); ``ros/sim_bridge.py`` does the ROS side.
"""

from __future__ import annotations

from dataclasses import dataclass

# Behind schedule by more than this, the bridge gives the time up (and reports it).
MAX_LAG_S = 0.5
# A timer callback this much early still counts as on time (the executor's wake-up is coarse).
TICK_TOLERANCE_S = 0.0005


@dataclass(frozen=True)
class Step:
    """A step to take now; ``late``: with the held command, which answers an earlier state."""

    late: bool


class RealTimeSchedule:
    """
    Decide when the next step is due and whether it waits for its command.

    ``period`` is one control period of wall time (the sim's dt over the real-time factor),
    ``answer_wait`` the longest a due step waits for the command that answers its state.
    The statistics (``waited_steps``, ``max_wait_s``, ``max_behind_s``, ``lost_time_s``)
    are what the bridge's ``~/status`` reports.
    """

    def __init__(self, period: float, answer_wait: float, now: float):
        self.period, self.answer_wait = period, answer_wait
        self.next_due: float | None = None  # when the next step is due; None: not scheduled
        self.awaiting_answer, self.awaiting_since = True, now
        self.held_back = False  # the due step is waiting for its answer
        self.waited_steps = 0   # steps that waited longer than a period for their command
        self.max_wait_s = self.max_behind_s = self.lost_time_s = 0.0

    def await_answer(self, now: float) -> None:
        """Hold the next step until a command answers the state about to be sent."""
        self.awaiting_answer, self.awaiting_since = True, now
        self.next_due, self.held_back = None, False

    def start(self, now: float) -> None:
        """Make the next step due one period from ``now`` (the first state was answered)."""
        self.awaiting_answer = False
        self.next_due = now + self.period

    def due(self, now: float, answered: bool, state_sent: float) -> Step | None:
        """
        Return the step to take at ``now``, or None while it is not due or still waits.

        ``answered``: the held command answers the current state; ``state_sent``: when that
        state went out.  The answer gets ``answer_wait`` from when the step was due or, when
        the bridge runs behind its schedule, from when the state went out.  A step returned
        is taken: the schedule moves on by a period.  Time given up adds to ``lost_time_s``.
        """
        if self.awaiting_answer or self.next_due is None:
            return None
        if now < self.next_due - TICK_TOLERANCE_S:
            return None
        if now - self.next_due > MAX_LAG_S:  # cannot keep up: give the time up, say so
            self.lost_time_s += now - self.next_due
            self.next_due = now
        waited = now - max(self.next_due, state_sent)
        if not answered and waited < self.answer_wait - TICK_TOLERANCE_S:
            self.held_back = True  # the answer may still come
            return None
        if self.held_back:
            self.held_back = False
            if waited > self.period:
                self.waited_steps += 1
            self.max_wait_s = max(self.max_wait_s, waited)
        self.max_behind_s = max(self.max_behind_s, now - self.next_due)
        self.next_due += self.period
        return Step(late=not answered)

    def statistics(self) -> dict[str, str]:
        """Return the figures ``~/status`` reports, as its strings."""
        return {"waited_steps": str(self.waited_steps),
                "max_wait_ms": f"{self.max_wait_s * 1e3:.1f}",
                "max_behind_schedule_ms": f"{self.max_behind_s * 1e3:.1f}",
                "lost_time_s": f"{self.lost_time_s:.3f}"}
