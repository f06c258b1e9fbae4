"""
The controller's age check: is a joint state fresh enough to act on, and if not, why not.

A state is used when its stamp lies within ``state_timeout`` of the controller's clock.  Outside
that window the common causes are clock mix-ups, not late messages, so the verdict names them:

* far too old (over an hour: a stamp that counts from a simulation's start), and a clock is
  published in the namespace: sim time read on wall time (the bridge stamps with its sim
  time); the controller switches to that clock (``use_sim_time``) and goes on, unless the user
  set ``use_sim_time`` false themselves;
* too new: a publisher whose clock runs ahead (wall-time stamps read on sim time, another
  machine's unsynchronized clock), which would otherwise pass the check with any delay;
* under sim time before the first clock message there is nothing to compare with.

A plain function of what the node knows, so every case is tested without DDS
(``test/test_state_age.py``); ``ros/controller.py`` gathers the facts and acts on the verdict.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from hypermorl_ros.core.robot_layout import StateError

SIM_STAMP_S = 3600  # a stamp this far from wall time is taken for sim time (or vice versa)


@dataclass(frozen=True)
class Clocks:
    """What the controller knows of the clocks when a state comes."""

    now_ns: int             # the node's clock (its sim clock under use_sim_time)
    on_sim_time: bool       # use_sim_time is true
    sim_time_chosen: bool   # use_sim_time was given by the user (command line, parameter file)
    # whether anyone publishes the clock topic the node would follow: a DDS graph query, so
    # asked only for a state outside the window
    clock_published: Callable[[], bool]
    clock_topic: str = "/clock"


def follows_sim_clock(stamp_ns: int, timeout_s: float, clocks: Clocks) -> bool:
    """
    Return whether the state may be used as it is (False) or after switching to sim time (True).

    Raise :class:`StateError` saying why when the state must not be used.
    """
    age = (clocks.now_ns - stamp_ns) * 1e-9
    if -timeout_s <= age <= timeout_s:
        return False
    on = "sim" if clocks.on_sim_time else "wall"
    if age < 0:
        if clocks.on_sim_time and clocks.now_ns == 0:
            return False  # no clock message yet: nothing to compare with
        hint = (f"wall-time stamps read on the sim time of {clocks.clock_topic}? set "
                "use_sim_time:=false" if clocks.on_sim_time and -age > SIM_STAMP_S else
                "the publisher's clock runs ahead of this machine's: synchronize them")
        raise StateError(f"joint state is stamped {-age:.3f} s ahead of this node's {on} "
                         f"clock (state_timeout {timeout_s:g} s): {hint}")
    published = clocks.clock_published()
    if (not clocks.on_sim_time and age > SIM_STAMP_S and published
            and not clocks.sim_time_chosen):
        return True
    if clocks.on_sim_time:
        hint = (f"this node runs on the sim time of {clocks.clock_topic}; is that the clock "
                "of the bridge that publishes the joint states?")
    elif age > SIM_STAMP_S and published:
        hint = (f"its stamp looks like sim time and {clocks.clock_topic} is published, but "
                "use_sim_time is set false: set use_sim_time:=true")
    elif age > SIM_STAMP_S:
        hint = (f"its stamp looks like sim time, but nothing publishes {clocks.clock_topic}: "
                "publish the simulator's clock there, or set use_sim_time:=true")
    else:
        hint = "the publisher is late or stamps with another clock; raise state_timeout?"
    raise StateError(f"joint state is {age:.3f} s old by this node's {on} clock "
                     f"(state_timeout {timeout_s:g} s): {hint}")
