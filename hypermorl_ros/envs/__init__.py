"""
Problems by name: the seven built-in robot files, your own robot files, gymnasium registration.

Every problem is a robot file (:mod:`hypermorl_ros.envs.robot_file`).  The seven benchmark
problems ship with the package (``hypermorl_ros/robots/``) and are found by id
(``MO-Hopper-v2``); a robot file of your own is loaded by path (:func:`load_problem`) or comes
with the model trained on it (:func:`model_problem`), and is then known by its ``name`` in this
process.  Wherever a problem must reach another process (evaluation workers, Ray actors), pass
its :class:`~hypermorl_ros.envs.robot_file.Robot` instead of the name: it pickles as its text
and model files and registers itself there (:data:`ProblemRef`).

The problems are registered with gymnasium as ``hypermorl_ros/<name>`` (on import of this
package when gymnasium is imported already, else on the first :func:`make_env` or
:func:`register_problems`: a controller that never makes a gym env never imports gymnasium);
:func:`make_env` also accepts the bare ids (``MO-Hopper-v2``) and any MO-Gymnasium id
(``mo-hopper-v5``) when the optional ``mo-gymnasium`` extra is installed.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from hypermorl_ros.envs.problems import Problem
from hypermorl_ros.envs.robot_file import (BUILTIN_DIR, Robot, RobotFileError, load_robot,
                                           robot_from_record)

if TYPE_CHECKING:
    import gymnasium

    from hypermorl_ros.core.model_file import HyperMORLModel

NAMESPACE = "hypermorl_ros"

# The seven PGMORL benchmark problems (paper §4.1), in the paper's order.
BUILTIN_PROBLEMS = ("MO-Swimmer-v2", "MO-HalfCheetah-v2", "MO-Walker2d-v2", "MO-Ant-v2",
                    "MO-Hopper-v2", "MO-Humanoid-v2", "MO-Hopper-v3")

# A problem as one process hands it to another: a name this process knows, or the robot.
ProblemRef = str | Robot

_registered: dict[str, Problem] = {}


def builtin_robot_file(env_id: str) -> Path:
    """Return a built-in problem's robot file (``MO-Hopper-v2``: ``MO-Hopper-v2.yaml``)."""
    return BUILTIN_DIR / f"{env_id.removeprefix(f'{NAMESPACE}/')}.yaml"


def register_robot(robot: Robot) -> Problem:
    """
    Make ``robot`` known by its name in this process (and to gymnasium); return its problem.

    A second robot of the same name must be the same problem: the same model (its digest) and
    the same objectives, observation, termination, control and episode.  Two different robots
    under one name would make every name-based lookup ambiguous.
    """
    known = _registered.get(robot.name)
    if known is not None:
        if (known.robot.text, known.robot.assets) == (robot.text, robot.assets):
            return known  # (the same robot again, as another process's copy arrives)
        _check_same_problem(robot, known.robot, f"another robot named {robot.name} is already "
                            f"loaded ({known.robot.path or 'built in'})")
        return known
    if robot.name in BUILTIN_PROBLEMS and robot.path != builtin_robot_file(robot.name):
        _check_same_problem(robot, load_robot(builtin_robot_file(robot.name)),
                            f"{robot.name} is a built-in problem's name")
    problem = robot.problem
    _registered[robot.name] = problem
    if "gymnasium" in sys.modules:
        _gymnasium_id(problem.env_id, problem.max_episode_steps)
    return problem


# What a robot file says beyond its model (whose digest is compared) that makes its problem.
_PROBLEM_KEYS = ("objectives", "observation", "termination", "control", "episode")


def _check_same_problem(robot: Robot, other: Robot, clash: str) -> None:
    """Raise RobotFileError unless ``robot`` defines the problem ``other`` defines."""
    if other.digest != robot.digest:
        differs = "another model"
    else:
        keys = [k for k in _PROBLEM_KEYS if robot.values.get(k) != other.values.get(k)]
        if not keys:
            return
        differs = f"another {', '.join(keys)}"
    raise RobotFileError(f"{robot.path or robot.name}: {clash}, with {differs}; give your "
                         "robot another name")


def _gymnasium():
    """Return gymnasium with every problem known here registered."""
    import gymnasium

    register_problems()
    for problem in _registered.values():
        _gymnasium_id(problem.env_id, problem.max_episode_steps)
    return gymnasium


def _gymnasium_id(name: str, max_episode_steps: int) -> None:
    import gymnasium

    full_id = f"{NAMESPACE}/{name}"
    if full_id in gymnasium.registry:
        return
    gymnasium.register(
        id=full_id,
        entry_point="hypermorl_ros.envs.mo_mujoco_env:MOMujocoEnv",
        kwargs={"problem": name},
        max_episode_steps=max_episode_steps,
        # The passive checker insists on scalar rewards; MO envs return vectors.
        disable_env_checker=True,
    )


def register_problems() -> None:
    """
    Register the seven built-in problems with gymnasium (idempotent).

    Only their ids and episode lengths: a problem compiles its model when first made.  Run on
    import where gymnasium is imported already; call it before ``gymnasium.make`` otherwise.
    """
    for env_id in BUILTIN_PROBLEMS:
        episode = yaml.safe_load(builtin_robot_file(env_id).read_text()).get("episode", {})
        _gymnasium_id(env_id, int(episode.get("max_steps", 1000)))


def known_problems() -> list[str]:
    """Return the built-in problems and the robots loaded in this process, by name."""
    return list(BUILTIN_PROBLEMS) + [name for name in _registered if name not in BUILTIN_PROBLEMS]


def problem_for(ref: ProblemRef) -> Problem | None:
    """
    Return the :class:`Problem` behind a name (namespace optional) or a robot, else ``None``.

    Built-in problems load on first use; a :class:`Robot` is registered here if it is not yet,
    and so is the robot file a name ending in ``.yaml`` or ``.yml`` is the path of (the form
    a problem takes on a command line, in a node parameter or in a child process's arguments).
    """
    if isinstance(ref, Robot):
        return register_robot(ref)
    name = ref.removeprefix(f"{NAMESPACE}/")
    if name in _registered:
        return _registered[name]
    if name in BUILTIN_PROBLEMS:
        return register_robot(load_robot(builtin_robot_file(name)))
    if name.endswith((".yaml", ".yml")):
        return load_problem(name)
    return None


def robot_argument(problem: Problem, folder: str | os.PathLike) -> str:
    """
    Return a string that names ``problem`` to another process: a built-in id or a robot file.

    A robot rebuilt from a model file (no file of its own) is written into ``folder`` first.
    """
    robot = problem.robot
    if robot.name in BUILTIN_PROBLEMS and robot.path == builtin_robot_file(robot.name):
        return robot.name
    if robot.path is not None and robot.path.is_file() and robot.path.read_text() == robot.text:
        return str(robot.path)
    return str(robot.save(folder))


def load_problem(path: str | os.PathLike) -> Problem:
    """Load a robot file, register it and return its problem (RobotFileError if it is bad)."""
    return register_robot(load_robot(path))


def model_problem(model: "HyperMORLModel", where: str = "model") -> Problem | None:
    """
    Return the problem a model was trained on: the robot it carries, else its built-in id.

    ``None`` for a model of another env (an MO-Gymnasium id).
    """
    if model.robot is not None:
        return register_robot(robot_from_record(model.robot, where))
    return problem_for(model.env_id)


def check_robot_file(model: "HyperMORLModel", path: str | os.PathLike,
                     where: str = "model") -> Problem:
    """
    Load a robot file to run ``model`` on, refusing one that is not the model's robot.

    The file must compile to the model the model was trained on (the digest it carries): a
    robot file edited after training is named with both digests.
    """
    robot = load_robot(path)
    trained = model_problem(model, where)
    if trained is None or trained.robot.digest != robot.digest:
        was = (f"{trained.env_id} (model digest {trained.robot.digest[:12]})" if trained
               else model.env_id)
        hint = ("was the robot file edited after training?" if trained is not None
                and trained.env_id == robot.name else "give the model's own robot file")
        raise RobotFileError(f"{path}: robot {robot.name} (model digest {robot.digest[:12]}) "
                             f"is not the robot {where} was trained on, {was}: {hint}")
    return trained


def problem_ref(model: "HyperMORLModel") -> ProblemRef:
    """Return what to hand another process for a model's problem (its robot, or its env id)."""
    problem = model_problem(model)
    return problem.robot if problem is not None else model.env_id


def name_of(ref: ProblemRef) -> str:
    return ref.name if isinstance(ref, Robot) else ref


def canonical_env_id(ref: ProblemRef) -> str:
    """``MO-Hopper-v2`` -> ``hypermorl_ros/MO-Hopper-v2``; other ids are returned unchanged."""
    problem = problem_for(ref)
    return f"{NAMESPACE}/{problem.env_id}" if problem is not None else name_of(ref)


def check_env_id(ref: ProblemRef) -> str:
    """
    Return the gymnasium id :func:`make_env` makes for ``ref``, without making the env.

    Raises ``ValueError`` with the list of known ids for an unknown one, and names the
    ``mo-gymnasium`` extra when an id needs it and it is missing.
    """
    full_id = canonical_env_id(ref)
    gymnasium = _gymnasium()
    if full_id.startswith(f"{NAMESPACE}/"):
        return full_id
    try:
        import mo_gymnasium  # noqa: F401  (registers the mo-* ids)
    except ImportError:
        mo_gymnasium = None
    if full_id not in gymnasium.registry:
        known = ", ".join(BUILTIN_PROBLEMS)
        robot = " or a robot file (--robot FILE)"
        if mo_gymnasium is None:
            raise ValueError(
                f"unknown problem {full_id!r}: the project's problems are {known}{robot}; for "
                "MO-Gymnasium ids install the extra: pip install 'hypermorl_ros[mo-gymnasium]'"
            )
        raise ValueError(f"unknown problem {full_id!r}: the project's problems are {known}"
                         f"{robot}, or any MO-Gymnasium id (mo_gymnasium.envs)")
    return full_id


def make_env(ref: ProblemRef, **kwargs: Any) -> "gymnasium.Env":
    """Make a problem (a name, a robot) or an MO-Gymnasium env (see check_env_id)."""
    full_id = check_env_id(ref)
    gymnasium = _gymnasium()
    if full_id.startswith(f"{NAMESPACE}/"):
        with warnings.catch_warnings():
            # MO-Hopper-v2 and -v3 are different problems, not versions of one another.
            warnings.filterwarnings("ignore", message=".*is out of date.*")
            return gymnasium.make(full_id, **kwargs)
    return gymnasium.make(full_id, **kwargs)


if "gymnasium" in sys.modules:  # (see the module docstring)
    register_problems()
