"""
Pictures of the robot drawn by MuJoCo's offscreen renderer (EGL or OSMesa): GIFs, live frames.

There is no screen on a server, so rendering needs a headless OpenGL context: EGL (Debian
``libegl1`` + ``libgl1-mesa-dri``) or OSMesa (``libosmesa6``).  MuJoCo picks the backend from
``MUJOCO_GL`` when it is first imported and a failing backend can abort the process, so each one
is tried in a fresh child process:

* GIFs of recorded episodes: ``python -m hypermorl_ros.envs.rendering EPISODES.npz OUT_DIR``;
* live JPEG frames (:class:`LiveRenderer`, the explorer's robot view): a child that reads joint
  positions on stdin and answers each with a frame on stdout, so the drawing also runs beside,
  not inside, the process that serves them.

Both take joint positions (``qpos`` rows) only; the renderer needs no physics.
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
import subprocess
import sys
import threading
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
            try:
                done = subprocess.run([sys.executable, "-m", "hypermorl_ros.envs.rendering",
                                       str(spec), str(out)], env=_backend_env(backend),
                                      capture_output=True,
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
    return [], _no_backend(failures)


def _backend_env(backend: str) -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}


def _no_backend(failures: list[str]) -> str:
    return f"no offscreen renderer works here ({'; '.join(failures)}); {INSTALL_HINT}"


class LiveRenderer:
    """
    JPEG frames of one problem's robot, drawn on demand by a child process (EGL, then OSMesa).

    ``render(qpos)`` returns the frame of those joint positions, or None once no backend
    works; :attr:`note` says which backend draws, or why none does.  Shadows and reflections
    are off by default: they cost five times the frame (``bench/live_frames.py``).
    """

    def __init__(self, env_id: str, width: int = 320, height: int = 240,
                 start_timeout: float = 60.0, shadows: bool = False,
                 backends: tuple[str, ...] = BACKENDS):
        self.env_id, self.size, self.start_timeout = env_id, (width, height), start_timeout
        self.shadows, self.backends = shadows, backends
        self.note = "starting"
        self._child: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self.first_frame = self._start()

    def _start(self) -> bytes | None:
        """Start a child on the first backend that draws a frame; return that frame."""
        failures = []
        for backend in self.backends:
            child = subprocess.Popen(
                [sys.executable, "-m", "hypermorl_ros.envs.rendering", "--live", self.env_id,
                 str(self.size[0]), str(self.size[1]), str(int(self.shadows))],
                env=_backend_env(backend),
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            timer = threading.Timer(self.start_timeout, child.kill)
            timer.start()
            frame = _read_frame(child.stdout)
            timer.cancel()
            if frame is not None:
                self._child, self.note = child, f"rendered with {backend}"
                threading.Thread(target=child.stderr.read, daemon=True).start()  # drain
                return frame
            child.kill()
            lines = child.stderr.read().decode(errors="replace").strip().splitlines()
            child.wait()
            failures.append(f"{backend}: {lines[-1] if lines else 'no frame'}")
        self.note = _no_backend(failures)
        return None

    def render(self, qpos: np.ndarray) -> bytes | None:
        with self._lock:
            if self._child is None:
                return None
            try:
                self._child.stdin.write(np.ascontiguousarray(qpos, dtype=np.float64).tobytes())
                self._child.stdin.flush()
            except OSError:
                frame = None
            else:
                frame = _read_frame(self._child.stdout)
            if frame is None:
                self.note = f"the renderer exited (status {self._child.poll()})"
                self._child = None
            return frame

    def close(self) -> None:
        with self._lock:
            if self._child is not None:
                self._child.kill()
                self._child.wait()
                self._child = None


def _read_frame(stream) -> bytes | None:
    """Read one length-prefixed frame from a child's stdout (None at its end)."""
    header = stream.read(4)
    if len(header) < 4:
        return None
    size, = struct.unpack(">I", header)
    frame = stream.read(size)
    return frame if len(frame) == size else None


def _serve_frames(env_id: str, width: int, height: int, shadows: bool) -> None:
    """Serve :class:`LiveRenderer` from the child: the reset state's frame, then one per qpos."""
    import mujoco
    from PIL import Image

    from hypermorl_ros.envs import make_env

    protocol = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # whatever a library prints goes to stderr, never into the frames
    env = make_env(env_id, render_mode="rgb_array", width=width, height=height,
                   shadows=shadows)
    sim = env.unwrapped
    env.reset(seed=0)
    size = sim.model.nq * 8
    qpos = sim.data.qpos.copy()
    while True:
        sim.data.qpos[:] = qpos
        mujoco.mj_forward(sim.model, sim.data)
        jpeg = io.BytesIO()
        Image.fromarray(env.render()).save(jpeg, "JPEG", quality=80)
        protocol.write(struct.pack(">I", jpeg.tell()) + jpeg.getvalue())
        protocol.flush()
        request = sys.stdin.buffer.read(size)
        if len(request) < size:
            return
        qpos = np.frombuffer(request, dtype=np.float64)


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
    if sys.argv[1] == "--live":
        _serve_frames(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5] == "1")
    else:
        _render(Path(sys.argv[1]), Path(sys.argv[2]))
