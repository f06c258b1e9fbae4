"""
The explorer's live robot view: what one frame costs, against the same frame with shadows.

    python bench/live_frames.py [--problem MO-Hopper-v2] [--frames 60]

Times :class:`LiveRenderer` (the explorer's path: qpos over a pipe to a child process, MuJoCo's
offscreen renderer without shadows and reflections, JPEG encoding, the frame back over the
pipe) on joint positions of a real episode, then the baseline: the same renderer with shadows
and reflections on.  Both run in this process's children on the same backend, in turn.  It
prints the time per frame of each, their ratio, and the frame rate each could sustain.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hypermorl_ros.envs.rendering import LiveRenderer
from hypermorl_ros.envs import make_env
from record import recorded  # (bench/record.py: the docs' data file)


def episode_qpos(env_id: str, frames: int) -> np.ndarray:
    env = make_env(env_id)
    env.reset(seed=0)
    rows = []
    for _ in range(frames):
        _, _, terminated, _, _ = env.step(env.action_space.sample())
        rows.append(env.unwrapped.data.qpos.copy())
        if terminated:
            env.reset()
    env.close()
    return np.array(rows)


def ms_per_frame(renderer: LiveRenderer, qpos: np.ndarray) -> float:
    start = time.perf_counter()
    for row in qpos:
        if renderer.render(row) is None:
            raise SystemExit(f"error: {renderer.note}")
    return (time.perf_counter() - start) / len(qpos) * 1e3


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env", default="MO-Hopper-v2")
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    qpos = episode_qpos(args.env, args.frames)
    results = {}
    for label, shadows in (("live view (no shadows)", False), ("baseline (shadows)", True)):
        renderer = LiveRenderer(args.env, shadows=shadows)
        if renderer.first_frame is None:
            raise SystemExit(f"error: {renderer.note}")
        try:
            results[label] = ms_per_frame(renderer, qpos)
        finally:
            renderer.close()
        print(f"{label:24s} {results[label]:6.1f} ms/frame  ({1e3 / results[label]:5.1f} "
              f"frames/s possible; {renderer.note})")
    live, base = results.values()
    print(f"ratio baseline / live view: {base / live:.2f}x")


if __name__ == "__main__":
    main()
