"""
GIFs of recorded episodes, drawn by MuJoCo's offscreen renderer (EGL or OSMesa).

There is no screen on a server, so rendering needs a headless OpenGL context: EGL (Debian
``libegl1`` + ``libgl1-mesa-dri``) or OSMesa (``libosmesa6``).  MuJoCo picks the backend from
``MUJOCO_GL`` when it is first imported and a failing backend can abort the process, so each one
is tried in a fresh child process:
``python -m hypermorl_ros.analysis.rendering EPISODES.npz OUT_DIR``.
The episodes are joint positions (``qpos`` rows) only; the renderer needs no physics.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BACKENDS = ("egl", "osmesa")
INSTALL_HINT = ("install an offscreen OpenGL backend, e.g. Debian's libegl1 and libgl1-mesa-dri "
                "(EGL) or libosmesa6 (OSMesa)")
MAX_FRAMES = 60   # per episode: enough to see the gait, small enough to render in seconds
MAX_FPS = 12.5
MIN_FPS = 10.0    # long episodes play faster than real time rather than as a slide show


def frame_plan(num_states: int, dt: float) -> tuple[int, float]:
    """
    Return (stride, fps): which recorded states a GIF shows, and how fast.

    Every ``stride``-th state, played back at real time where that gives at least MIN_FPS
    (a 4 s Hopper episode), faster otherwise (a 20 s Swimmer one).
    """
    stride = max(1, math.ceil(1.0 / (MAX_FPS * dt)), math.ceil(num_states / MAX_FRAMES))
    return stride, max(MIN_FPS, 1.0 / (stride * dt))


def render_gifs(env_id: str, episodes: dict[str, np.ndarray], out_dir: str | Path,
                timeout: float = 300.0) -> tuple[list[Path], str]:
    """
    Write ``<name>.gif`` for each episode (``name -> (T, nq)`` qpos rows).

    Returns the GIFs written and a line saying which backend drew them, or why none could.
    An episode without rows (nothing recorded) gets no GIF, and the line says so.
    """
    empty = [name for name, qpos in episodes.items() if len(qpos) == 0]
    episodes = {name: qpos for name, qpos in episodes.items() if len(qpos)}
    gifs, note = ([], "")
    if episodes:
        gifs, note = _render_with_a_backend(env_id, episodes, Path(out_dir), timeout)
    if empty:
        missing = f"no recorded states to draw for {', '.join(empty)}"
        note = f"{note}; {missing}" if note else missing
    return gifs, note


def _render_with_a_backend(env_id: str, episodes: dict[str, np.ndarray], out: Path,
                           timeout: float) -> tuple[list[Path], str]:
    """Render in a fresh process per backend (EGL, then OSMesa) until one works."""
    out.mkdir(parents=True, exist_ok=True)
    spec = out / "episodes.npz"
    np.savez(spec, env_id=env_id, names=json.dumps(list(episodes)), **{
        f"qpos_{i}": qpos for i, qpos in enumerate(episodes.values())})
    failures = []
    try:
        for backend in BACKENDS:
            env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
            try:
                done = subprocess.run([sys.executable, "-m", "hypermorl_ros.analysis.rendering",
                                       str(spec), str(out)], env=env, capture_output=True,
                                      text=True, timeout=timeout)
            except subprocess.TimeoutExpired:
                failures.append(f"{backend}: timed out after {timeout:.0f} s")
                continue
            if done.returncode == 0:
                return [out / f"{name}.gif" for name in episodes], f"rendered with {backend}"
            lines = (done.stderr or done.stdout).strip().splitlines() or [
                f"exit status {done.returncode}"]
            failures.append(f"{backend}: {lines[-1]}")
    finally:
        spec.unlink(missing_ok=True)
    return [], f"no offscreen renderer works here ({'; '.join(failures)}); {INSTALL_HINT}"


def _render(spec_path: Path, out: Path, width: int = 320, height: int = 240) -> None:
    import imageio.v3 as iio
    import mujoco

    from hypermorl_ros.envs import make_env

    spec = np.load(spec_path)
    env = make_env(str(spec["env_id"]), render_mode="rgb_array", width=width, height=height)
    sim = env.unwrapped
    try:
        for i, name in enumerate(json.loads(str(spec["names"]))):
            qpos = spec[f"qpos_{i}"]
            stride, fps = frame_plan(len(qpos), sim.dt)
            frames = []
            for row in qpos[::stride]:
                sim.data.qpos[:] = row
                mujoco.mj_forward(sim.model, sim.data)
                frames.append(sim.render())
            iio.imwrite(out / f"{name}.gif", np.stack(frames), duration=1000.0 / fps, loop=0)
    finally:
        env.close()


if __name__ == "__main__":
    _render(Path(sys.argv[1]), Path(sys.argv[2]))
