"""
A model before any training: the shape of a problem's real model, no skill.

Serving, recording and their benchmarks depend on a model's size and on θ changing with ω, not
on what it learned: this gives them one, in the model file format, for any problem or robot
file.  The policy is the reference initialisation (``initial_theta``), as Bias-HyperInit
would start from it (paper §3.3), and W is random so that every preference gets its own θ.
"""

from __future__ import annotations

import numpy as np
import torch

from hypermorl_ros.training.hypernet import Hypernet
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import initial_theta
from hypermorl_ros.envs import make_env, problem_for


def untrained_model(problem_id: str, w_scale: float = 0.3, seed: int = 0) -> HyperMORLModel:
    problem = problem_for(problem_id)
    if problem is None:
        raise ValueError(f"{problem_id} is not a robot file's problem")
    env = make_env(problem_id)
    layout = PolicyLayout(env.observation_space.shape[0], env.action_space.shape[0],
                          problem.obj_dim)
    with torch.random.fork_rng():  # f_μ's default initialisation, without touching the caller's
        torch.manual_seed(seed)
        hypernet = Hypernet(problem.obj_dim, layout.n)
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        hypernet.b.copy_(initial_theta(layout, generator))
        hypernet.W.copy_(w_scale * torch.randn(hypernet.W.shape, generator=generator,
                                               dtype=torch.float64))
    return HyperMORLModel(problem.env_id, list(problem.objective_names), layout,
                          hypernet.weights(),
                          obs_mean=np.zeros(layout.obs_dim), obs_var=np.ones(layout.obs_dim),
                          robot=problem.robot.record())
