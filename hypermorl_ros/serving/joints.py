"""
Which robot a joint state or a command count belongs to, to name a mismatch in one line.

A joint state whose names are not the model's robot's may be another robot's: the error then
says which (``core/robot_layout.py`` has how a robot's state travels over ROS).  These run only
on that error path, and they import MuJoCo to compile every known robot, which serving a
model otherwise does without.
"""

from __future__ import annotations

from hypermorl_ros.core.robot_layout import JointMap


_JOINT_MAPS: dict[str, JointMap] = {}


def _problem_joint_maps() -> dict[str, JointMap]:
    """Return the joint map of every problem known here (built in, or a robot loaded so far)."""
    from hypermorl_ros.envs import known_problems, problem_for
    for name in known_problems():
        if name not in _JOINT_MAPS:
            _JOINT_MAPS[name] = JointMap.from_model(problem_for(name).build_model())
    return _JOINT_MAPS


def problems_with_joints(names) -> list[str]:
    """Return the problems whose robot has exactly these named joints (to name a mismatch)."""
    wanted = set(names)
    return [env_id for env_id, joints in _problem_joint_maps().items()
            if set(joints.names) == wanted]


def other_problems(names, model_problem: str) -> list[str]:
    """Return the problems other than ``model_problem`` whose robot has exactly these joints."""
    return [env_id for env_id in problems_with_joints(names) if env_id != model_problem]


def joint_source(names, model_problem: str) -> str:
    """Say where joint states with these names come from, for an error about ``model_problem``."""
    others = other_problems(names, model_problem)
    source = f"come from {' or '.join(others)}" if others else "name other joints"
    return f"the model is for {model_problem}, but the joint states {source}"


def problems_with_actuators(count: int) -> list[str]:
    """Return the problems whose robot takes ``count`` effort commands (to name a mismatch)."""
    return [env_id for env_id, joints in _problem_joint_maps().items()
            if len(joints.command_joints) == count]
