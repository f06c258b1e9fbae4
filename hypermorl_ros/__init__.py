"""
Hyper-MORL: one hypernet for the whole Pareto set of a multi-objective robot controller.

Importing the package registers the seven PGMORL problems with gymnasium
(``hypermorl_ros/MO-Hopper-v2`` and so on).
"""

from hypermorl_ros.envs import make_env, register_problems

__version__ = "0.1.0"

register_problems()

__all__ = ["make_env", "register_problems", "__version__"]
