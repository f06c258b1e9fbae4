"""
Gymnasium registration of the seven problems and :func:`make_env` for any supported id.

The problems are registered as ``hypermorl_ros/MO-<Robot>-v<N>`` on import of
``hypermorl_ros``.  :func:`make_env` also accepts the bare PGMORL ids (``MO-Hopper-v2``) and any
MO-Gymnasium id (``mo-hopper-v5``) when the optional ``mo-gymnasium`` extra is installed.
"""

from __future__ import annotations

import warnings

import gymnasium

from hypermorl_ros.envs.problems import PROBLEMS, Problem

NAMESPACE = "hypermorl_ros"


def register_problems() -> None:
    """Register the seven problems with gymnasium (idempotent)."""
    for env_id, problem in PROBLEMS.items():
        full_id = f"{NAMESPACE}/{env_id}"
        if full_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=full_id,
            entry_point="hypermorl_ros.envs.mo_mujoco_env:MOMujocoEnv",
            kwargs={"problem": env_id},
            max_episode_steps=problem.max_episode_steps,
            # The passive checker insists on scalar rewards; MO envs return vectors.
            disable_env_checker=True,
        )


def problem_for(env_id: str) -> Problem | None:
    """Return the :class:`Problem` behind a project id (namespace optional), else ``None``."""
    return PROBLEMS.get(env_id.removeprefix(f"{NAMESPACE}/"))


def canonical_env_id(env_id: str) -> str:
    """``MO-Hopper-v2`` -> ``hypermorl_ros/MO-Hopper-v2``; other ids are returned unchanged."""
    problem = problem_for(env_id)
    return f"{NAMESPACE}/{problem.env_id}" if problem is not None else env_id


def check_env_id(env_id: str) -> str:
    """
    Return the gymnasium id :func:`make_env` makes for ``env_id``, without making the env.

    Raises ``ValueError`` with the list of known ids for an unknown one, and names the
    ``mo-gymnasium`` extra when an id needs it and it is missing.
    """
    register_problems()
    full_id = canonical_env_id(env_id)
    if full_id.startswith(f"{NAMESPACE}/"):
        return full_id
    try:
        import mo_gymnasium  # noqa: F401  (registers the mo-* ids)
    except ImportError:
        mo_gymnasium = None
    if full_id not in gymnasium.registry:
        known = ", ".join(PROBLEMS)
        if mo_gymnasium is None:
            raise ValueError(
                f"unknown env id {env_id!r}: the project's problems are {known}; for MO-Gymnasium "
                "ids install the extra: pip install 'hypermorl_ros[mo-gymnasium]'"
            )
        raise ValueError(f"unknown env id {env_id!r}: the project's problems are {known}, "
                         "or any MO-Gymnasium id (mo_gymnasium.envs)")
    return full_id


def make_env(env_id: str, **kwargs) -> gymnasium.Env:
    """Make one of the seven problems or an MO-Gymnasium env from its id (see check_env_id)."""
    full_id = check_env_id(env_id)
    if full_id.startswith(f"{NAMESPACE}/"):
        with warnings.catch_warnings():
            # MO-Hopper-v2 and -v3 are different problems, not versions of one another.
            warnings.filterwarnings("ignore", message=".*is out of date.*")
            return gymnasium.make(full_id, **kwargs)
    return gymnasium.make(full_id, **kwargs)
