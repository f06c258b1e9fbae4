"""
The PPO update eager against ``torch.compile``d, compile time included, in the same run.

    python bench/compiled_update.py [--problem MO-HalfCheetah-v2] [--updates 3]

One update is the trainer's: the config's epochs x minibatches (10 x 32), each an Adam step on
the mean of the K preferences' clipped PPO losses
(:func:`hypermorl_ros.training.ppo.ppo_update`), at the problem's sizes and with its config's
settings (``update_dtype`` included), on random data. Both stages run: the warm-up's (one
policy, K = 1) and Pareto-set learning's (the hypernet, K preferences). The compiled variant
compiles the loss with its hand-written backward pass, and the gradient clip with the Adam
step, as two ``torch.compile`` graphs. Printed per stage: seconds per update each way, the
ratio, the compile seconds, after how many updates compiling pays, and how far the two ways'
θ(ω) lie apart after one update from the same start. Fused kernels round differently, so they
do not agree bit for bit: the trainer keeps eager, whose bits the shipped models were trained
with. ``torch.compile`` on the CPU needs a C++ compiler (inductor's backend); without one the
compiled variant fails to build.
"""

from __future__ import annotations

import argparse
import copy
import time

import torch

from hypermorl_ros.core.hypernet import Hypernet
from hypermorl_ros.core.policy import PolicyLayout, initial_theta
from hypermorl_ros.training import ppo
from hypermorl_ros.training.config import TrainConfig, default_config_path, load_config
from hypermorl_ros.training.trainer import describe_env


def make_step(config: TrainConfig, generator: torch.nn.Module, optimizer: torch.optim.Optimizer,
              preferences: torch.Tensor, layout: PolicyLayout, compiled: bool):
    """Return one Adam step on a minibatch, eager or compiled, with the config's PPO settings."""
    params = [p for p in generator.parameters() if p.requires_grad]

    def loss(thetas: torch.Tensor, minibatch: ppo.Batch) -> torch.Tensor:
        return ppo.ppo_losses(layout, thetas, minibatch, clip=config.clip,
                              value_coef=config.value_coef,
                              entropy_coef=config.entropy_coef)[0].mean()

    def clip_and_step() -> None:
        torch.nn.utils.clip_grad_norm_(params, config.max_grad_norm)
        optimizer.step()

    if compiled:
        loss, clip_and_step = torch.compile(loss), torch.compile(clip_and_step)

    def step(minibatch: ppo.Batch) -> None:
        value = loss(generator(preferences), minibatch)
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        clip_and_step()
    return step


def one_update(config: TrainConfig, step, batch: ppo.Batch, rng: torch.Generator) -> None:
    """Run ``step`` on the update's epochs x minibatches, as ``ppo_update`` does."""
    for minibatch in ppo.minibatches(batch, epochs=config.ppo_epochs,
                                     num_minibatches=config.num_minibatches, rng=rng):
        step(minibatch)


def stage(problem: str, k: int, updates: int) -> None:
    """Time eager against compiled updates at K = ``k`` preferences; print the comparison."""
    spec, config = describe_env(problem), load_config(default_config_path(problem))
    dtype = getattr(torch, config.update_dtype)
    layout = PolicyLayout(spec.obs_dim, spec.act_dim, spec.obj_dim, tuple(config.policy_hidden))
    data = torch.Generator().manual_seed(0)
    B = config.steps_per_iteration

    def noise(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=data, dtype=torch.float64).to(dtype)

    batch = ppo.Batch(noise(k, B, spec.obs_dim), noise(k, B, spec.act_dim),
                      noise(k, B) - 3.0, noise(k, B, spec.obj_dim),
                      noise(k, B, spec.obj_dim), noise(k, B))
    preferences = torch.full((k, spec.obj_dim), 1.0 / spec.obj_dim, dtype=dtype)
    theta = initial_theta(layout, data).to(dtype)
    hypernet = Hypernet(spec.obj_dim, layout.n, config.hypernet_dim,
                        tuple(config.hypernet_hidden), dtype=dtype)
    with torch.no_grad():
        hypernet.b.copy_(theta)
    seconds, after_one = {}, {}
    for compiled in (False, True):
        # The same start both ways: the warm-up's policy, or the hypernet's initial state.
        generator = ppo.SinglePolicy(theta) if k == 1 else copy.deepcopy(hypernet)
        # Eager is the trainer's own (fused Adam); compiled, inductor fuses the plain Adam.
        optimizer = torch.optim.Adam(generator.parameters(),
                                     lr=config.warmup_lr if k == 1 else config.psl_lr,
                                     eps=config.adam_eps, fused=not compiled)
        step = make_step(config, generator, optimizer, preferences, layout, compiled)
        rng = torch.Generator().manual_seed(1)
        start = time.perf_counter()
        one_update(config, step, batch, rng)  # the first: compiles, or warms the eager path
        first = time.perf_counter() - start
        after_one[compiled] = generator(preferences).detach().clone()
        start = time.perf_counter()
        for _ in range(updates):
            one_update(config, step, batch, rng)
        seconds[compiled] = (time.perf_counter() - start) / updates, first
    (eager, _), (fast, first) = seconds[False], seconds[True]
    compile_s = first - fast
    pays = compile_s / (eager - fast) if eager > fast else float("inf")
    differ = float((after_one[True] - after_one[False]).abs().max())
    name = "warmup" if k == 1 else "psl"
    print(f"{problem:18} {name:6} K={k:<3} {config.update_dtype}  eager {eager:6.3f} s  "
          f"compiled {fast:6.3f} s  x{eager / fast:4.2f}  compile {compile_s:5.1f} s  "
          f"pays after {pays:7.1f} updates  max |Δθ| after one update {differ:.1e}")


def main() -> None:
    """Run both stages of one problem."""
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
