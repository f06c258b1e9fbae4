"""
The PPO update eager against ``torch.compile``d, compile time included, in the same run.

    python bench/compiled_update.py [--problem MO-HalfCheetah-v2] [--updates 3]

One update is the trainer's: 10 epochs x 32 minibatches, each an Adam step on the mean of
the K preferences' clipped PPO losses (:func:`hypermorl_ros.training.ppo.ppo_update`), at the
problem's sizes and the configured ``update_dtype``, on random data.  Both stages run: the
warm-up's (one policy, K = 1) and Pareto-set learning's (the hypernet, K preferences).  The
compiled variant compiles the loss with its hand-written backward pass, and the gradient
clip with the Adam step, as two ``torch.compile`` graphs.  Printed per stage: seconds per
update each way, the ratio, the compile seconds, and after how many updates compiling pays.
The two ways differ in the last bits (fused kernels round differently), so the trainer keeps
eager: a compiled trainer would not reproduce the shipped models.  ``torch.compile`` on the CPU
needs a C++ compiler (inductor's backend); without one the compiled variant fails to build.
"""

from __future__ import annotations

import argparse
import time

import torch

from hypermorl_ros.core.hypernet import Hypernet
from hypermorl_ros.core.policy import PolicyLayout, initial_theta
from hypermorl_ros.training import ppo
from hypermorl_ros.training.config import default_config_path, load_config
from hypermorl_ros.training.trainer import describe_env

EPOCHS, MINIBATCHES, CLIP, VALUE_COEF, MAX_GRAD_NORM = 10, 32, 0.2, 0.5, 0.5


def make_step(generator: torch.nn.Module, optimizer: torch.optim.Optimizer,
              preferences: torch.Tensor, layout: PolicyLayout, compiled: bool):
    """Return one Adam step on a minibatch, eager or compiled."""
    params = [p for p in generator.parameters() if p.requires_grad]

    def loss(thetas: torch.Tensor, minibatch: ppo.Batch) -> torch.Tensor:
        return ppo.ppo_losses(layout, thetas, minibatch, clip=CLIP, value_coef=VALUE_COEF,
                              entropy_coef=0.0)[0].mean()

    def clip_and_step() -> None:
        torch.nn.utils.clip_grad_norm_(params, MAX_GRAD_NORM)
        optimizer.step()

    if compiled:
        loss, clip_and_step = torch.compile(loss), torch.compile(clip_and_step)

    def step(minibatch: ppo.Batch) -> None:
        value = loss(generator(preferences), minibatch)
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        clip_and_step()
    return step


def one_update(step, batch: ppo.Batch, rng: torch.Generator) -> None:
    """Run ``step`` on the update's 10 epochs x 32 minibatches, as ``ppo_update`` does."""
    for minibatch in ppo.minibatches(batch, epochs=EPOCHS, num_minibatches=MINIBATCHES,
                                     rng=rng):
        step(minibatch)


def stage(problem: str, k: int, updates: int) -> None:
    """Time eager against compiled updates at K = ``k`` preferences; print the comparison."""
    spec, config = describe_env(problem), load_config(default_config_path(problem))
    dtype = getattr(torch, config.update_dtype)
    layout = PolicyLayout(spec.obs_dim, spec.act_dim, spec.obj_dim, tuple(config.policy_hidden))
    data = torch.Generator().manual_seed(0)
    B = config.steps_per_iteration

    def random(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=data, dtype=torch.float64).to(dtype)

    batch = ppo.Batch(random(k, B, spec.obs_dim), random(k, B, spec.act_dim),
                      random(k, B) - 3.0, random(k, B, spec.obj_dim),
                      random(k, B, spec.obj_dim), random(k, B))
    preferences = torch.full((k, spec.obj_dim), 1.0 / spec.obj_dim, dtype=dtype)
    theta = initial_theta(layout, data).to(dtype)
    seconds = {}
    for compiled in (False, True):
        if k == 1:
            generator: torch.nn.Module = ppo.SinglePolicy(theta)
        else:
            generator = Hypernet(spec.obj_dim, layout.n, dtype=dtype)
            with torch.no_grad():
                generator.b.copy_(theta)
        optimizer = torch.optim.Adam(generator.parameters(), lr=5e-5, eps=1e-5,
                                     fused=not compiled)
        step = make_step(generator, optimizer, preferences, layout, compiled)
        rng = torch.Generator().manual_seed(1)
        start = time.perf_counter()
        one_update(step, batch, rng)  # the first: compiles, or warms the eager path
        first = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(updates):
            one_update(step, batch, rng)
        seconds[compiled] = (time.perf_counter() - start) / updates, first
    (eager, _), (fast, first) = seconds[False], seconds[True]
    compile_s = first - fast
    pays = compile_s / (eager - fast) if eager > fast else float("inf")
    name = "warmup" if k == 1 else "psl"
    print(f"{problem:18} {name:6} K={k:<3} {config.update_dtype}  eager {eager:6.3f} s  "
          f"compiled {fast:6.3f} s  x{eager / fast:4.2f}  compile {compile_s:5.1f} s  "
          f"pays after {pays:7.1f} updates")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", default="MO-HalfCheetah-v2")
    parser.add_argument("--updates", type=int, default=3, help="timed updates per variant")
    args = parser.parse_args()
    config = load_config(default_config_path(args.problem))
    for k in (1, config.num_preferences(describe_env(args.problem).obj_dim)):
        stage(args.problem, k, args.updates)


if __name__ == "__main__":
    main()
