"""
Between the policy's action and the command a robot receives: blend-in and a rate limit.

Deployed learned controllers start softly (ros2_control's ONNX policy controller blends the
policy's output in over ``blend_in_steps``; Isaac ROS's safety controller blends in too): on
activation, after a model swap and on a preference jump, the command moves linearly from the
previous command to the policy's over a number of control steps, so a robot never sees the
step between two policies.  A rate limit bounds the change of each command entry per step.
Both default to off, which sends the policy's action as it is (the evaluated behaviour).

:class:`PreferenceRamp` is the other smoothing the controller does: a new preference moved to
linearly over a time, on the joint states' stamps.  Both are plain objects, tested without ROS.
"""

from __future__ import annotations

import numpy as np

from hypermorl_ros.core.preferences import ramp_preference


class CommandShaper:
    """
    Shape the policy's actions into commands: a blend-in from the last command, a rate limit.

    ``blend_in_steps`` = 0 and ``max_change`` = 0 send the action unchanged.  The shaped
    command stays inside the action bounds whenever the action and the last command are
    (a blend is a convex combination, a rate limit steps towards the action).
    """

    def __init__(self, size: int, blend_in_steps: int = 0, max_change: float = 0.0):
        self.last = np.zeros(size)
        self.blend_in_steps, self.max_change = int(blend_in_steps), float(max_change)
        self._start = self.last.copy()
        self._steps = 0         # the length of the blend-in under way
        self.remaining = 0      # steps of the blend-in still to go
        self.limited_steps = 0  # commands the rate limit changed

    def blend_in(self, start: np.ndarray | None = None) -> None:
        """Blend in from ``start`` (default: the last command) over ``blend_in_steps``."""
        self._start = self.last.copy() if start is None else np.asarray(start, float).copy()
        self._steps = self.remaining = self.blend_in_steps  # (a later change: the next one)

    def __call__(self, action: np.ndarray) -> np.ndarray:
        command = np.asarray(action, dtype=np.float64)
        if self.remaining > 0:
            done = self._steps - self.remaining + 1
            command = self._start + (command - self._start) * (done / self._steps)
            self.remaining -= 1
        if self.max_change > 0:
            limited = self.last + np.clip(command - self.last, -self.max_change,
                                          self.max_change)
            if not np.array_equal(limited, command):
                self.limited_steps += 1
            command = limited
        self.last = command
        return command

    def hold_zero(self) -> np.ndarray:
        """
        Return zero efforts and remember them as the last command (an unusable state).

        With a blend-in configured, the next usable state's command blends in from these
        zeros again, so a robot never sees the jump from rest to the policy's command.
        """
        self.last = np.zeros_like(self.last)
        self.blend_in(self.last)
        return self.last.copy()


class PreferenceRamp:
    """
    A linear move of the preference to ``target`` over ``duration`` s of joint-state stamps.

    Stamps, not a node's clock: under sim time the clock and the joint states arrive in either
    order, which would make a lockstep run ramp differently each time.  The ramp starts at
    the first state after the preference came (:meth:`at`), and again from where it is if
    time runs backwards (a restarted simulation).
    """

    def __init__(self, start: np.ndarray, target: np.ndarray, duration: float):
        self.start, self.target, self.duration = start.copy(), target, duration
        self.t0_ns: int | None = None

    def at(self, stamp_ns: int, current: np.ndarray) -> tuple[np.ndarray, bool]:
        """Return (the preference at ``stamp_ns``, whether the ramp is over)."""
        if self.t0_ns is None or stamp_ns < self.t0_ns:
            self.start, self.t0_ns = current.copy(), stamp_ns
        elapsed = stamp_ns - self.t0_ns
        return (ramp_preference(self.start, self.target, elapsed, self.duration),
                elapsed * 1e-9 >= self.duration)
