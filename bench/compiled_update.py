"""
The PPO update three ways, compile time included, in the same run.

    python bench/compiled_update.py [--problem MO-HalfCheetah-v2] [--updates 5]

One update is the trainer's: the config's epochs x minibatches (10 x 32), each an Adam step on
the mean of the K preferences' clipped PPO losses, at the problem's sizes and with its config's
settings (``update_dtype`` included), on random data.  Both stages run: the warm-up's (one
policy, K = 1) and Pareto-set learning's (the hypernet, K preferences).  The three ways:

* ``autograd``: the loss through autograd (:func:`hypermorl_ros.training.ppo.ppo_losses`, its
  hand-written backward pass as an autograd function) and ``backward()``, as the trainer did
  before ``ppo_update`` called the two passes directly;
* ``direct``: the trainer's :func:`hypermorl_ros.training.ppo.ppo_update`;
* ``compiled``: ``autograd`` with the loss and the gradient clip with the Adam step as two
  ``torch.compile`` graphs.

Printed per stage: the median seconds of an update each way (the ways take turns, so that
a VM's drifting speed weighs on each alike), the ratios to ``autograd``, the compile seconds,
after how many updates compiling pays, and how far each way's θ(ω) lies from ``autograd``'s
after one update from the same start.  ``direct`` must agree bit for bit (0.0e+00); fused
kernels round differently, so ``compiled`` does not, and the trainer does not compile: the
shipped models were trained with eager bits.  ``torch.compile`` on the CPU needs a C++
compiler (inductor's backend); without one the compiled variant fails to build.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch

from hypermorl_ros.training.hypernet import Hypernet
from hypermorl_ros.core.policy import PolicyLayout
from hypermorl_ros.training.policy_net import initial_theta
from hypermorl_ros.training import ppo
from hypermorl_ros.training.config import TrainConfig, default_config_path, load_config
from hypermorl_ros.training.trainer import describe_env
from record import recorded  # (bench/record.py: the docs' data file)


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


def make_update(config: TrainConfig, way: str, generator: torch.nn.Module,
                optimizer: torch.optim.Optimizer, preferences: torch.Tensor,
                layout: PolicyLayout, batch: ppo.Batch):
    """Return one whole update (epochs x minibatches) done ``way``, with its own shuffle."""
    rng = torch.Generator().manual_seed(1)
    if way == "direct":
        return lambda: ppo.ppo_update(
            generator, optimizer, preferences, layout, batch, epochs=config.ppo_epochs,
            num_minibatches=config.num_minibatches, clip=config.clip,
            value_coef=config.value_coef, entropy_coef=config.entropy_coef,
            max_grad_norm=config.max_grad_norm, rng=rng)
    step = make_step(config, generator, optimizer, preferences, layout,
                     compiled=way == "compiled")
    return lambda: one_update(config, step, batch, rng)


def stage(problem: str, k: int, updates: int) -> None:
    """Time the three ways at K = ``k`` preferences; print the comparison."""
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
    updaters, first, after_one = {}, {}, {}
    for way in ("autograd", "direct", "compiled"):
        # The same start each way: the warm-up's policy, or the hypernet's initial state.
        generator = ppo.SinglePolicy(theta) if k == 1 else copy.deepcopy(hypernet)
        # The trainer's optimizer (fused Adam); compiled, inductor fuses the plain Adam.
        optimizer = torch.optim.Adam(generator.parameters(),
                                     lr=config.warmup_lr if k == 1 else config.psl_lr,
                                     eps=config.adam_eps, fused=way != "compiled")
        updaters[way] = update = make_update(config, way, generator, optimizer, preferences,
                                             layout, batch)
        start = time.perf_counter()
        update()  # the first: compiles, or warms the eager path
        first[way] = time.perf_counter() - start
        after_one[way] = generator(preferences).detach().clone()
    times: dict[str, list[float]] = {way: [] for way in updaters}
    for _ in range(updates):
        for way, update in updaters.items():
            start = time.perf_counter()
            update()
            times[way].append(time.perf_counter() - start)
    seconds = {way: statistics.median(t) for way, t in times.items()}
    base, direct, fast = seconds["autograd"], seconds["direct"], seconds["compiled"]
    compile_s = first["compiled"] - fast
    pays = compile_s / (base - fast) if base > fast else float("inf")

    def apart(way: str) -> float:
        return float((after_one[way] - after_one["autograd"]).abs().max())

    name = "warmup" if k == 1 else "psl"
    print(f"{problem:18} {name:6} K={k:<3} {config.update_dtype}  autograd {base:6.3f} s  "
          f"direct {direct:6.3f} s  x{base / direct:4.2f}  |Δθ| {apart('direct'):.1e}  "
          f"compiled {fast:6.3f} s  x{base / fast:4.2f}  |Δθ| {apart('compiled'):.1e}  "
          f"compile {compile_s:5.1f} s  pays after {pays:6.1f} updates")


@recorded
def main() -> None:
    """Run both stages of one problem."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", default="MO-HalfCheetah-v2")
    parser.add_argument("--updates", type=int, default=5,
                        help="timed updates of each way, taken in turns")
    args = parser.parse_args()
    config = load_config(default_config_path(args.problem))
    for k in (1, config.num_preferences(describe_env(args.problem).obj_dim)):
        stage(args.problem, k, args.updates)


if __name__ == "__main__":
    main()
