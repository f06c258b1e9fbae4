"""
Hyper-MORL: one hypernet for the whole Pareto set of a multi-objective robot controller.

``hypermorl_ros.envs`` registers the seven PGMORL problems with gymnasium
(``hypermorl_ros/MO-Hopper-v2`` and so on) on its first ``make_env``, or on its import where
gymnasium is imported already; the package itself imports nothing heavy, so that
``hypermorl_ros.core`` (the model file, θ(ω) generation, the policy's action) loads with numpy
alone, as a serving process does.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
