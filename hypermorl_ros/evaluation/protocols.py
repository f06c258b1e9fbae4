"""
The evaluation protocols: how returns become points and points become a hypervolume.

Kept apart from the rollouts (``evaluate.py``, which loads the simulator) so that
``hypermorl-evaluate --help`` can list them without it.
"""

from __future__ import annotations

from dataclasses import dataclass

from hypermorl_ros.envs.problems import DISCOUNT


@dataclass(frozen=True)
class Protocol:
    """How returns become points and points become a hypervolume."""

    name: str
    gamma: float | None       # None: undiscounted; else the discount (default: training γ)
    ref_value: float          # the reference point's value in every objective
    description: str


PROTOCOLS = {
    "pgmorl": Protocol("pgmorl", None, 0.0,
                       "PGMORL / Hyper-MORL: one deterministic episode per preference, "
                       "undiscounted raw objective sums, HV of the non-dominated non-negative "
                       "points, reference point 0"),
    "morl-baselines": Protocol("morl-baselines", DISCOUNT, -100.0,
                               "MORL-Baselines: one deterministic episode per preference, "
                               "returns discounted with gamma, HV from the reference point "
                               "(-100, ..., -100) of its MuJoCo examples, expected utility over "
                               "the preferences"),
}
