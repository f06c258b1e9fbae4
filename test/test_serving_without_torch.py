"""
Serving runs without torch, and the controller without MuJoCo: their imports fail, it serves.

The controller, the sim bridge, hypermorl-preference and hypermorl-replay run with a ``torch``
package that raises on import first on their ``PYTHONPATH``, so a serving path that imports
torch anywhere (the model file, θ(ω), the action, a helper that pulls in a
training module) fails these tests instead of loading 700 MB of training framework on a
robot's computer.  All but the bridge (the simulator) run with ``mujoco`` blocked the same
way: the controller serves from the robot layout its model file records.  The nodes serve the
shipped Swimmer model end to end: the robot moves, the preference is confirmed, the recording
is summarised.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hypermorl_ros.shipped import shipped_model_path
from paths import BIN
from ros_helpers import start_node, stop_node
from test_readme import segment_rows

pytestmark = pytest.mark.ros


def blocking(folder: Path, *modules: str) -> dict[str, str]:
    """Return an environment in which importing any of ``modules`` raises ImportError."""
    for module in modules:
        (folder / module).mkdir(parents=True)
        (folder / module / "__init__.py").write_text(
            f'raise ImportError("{module} imported on the serving path")\n')
    path = os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path}


@pytest.fixture
def torch_blocked(tmp_path: Path) -> dict[str, str]:
    """Return an environment in which ``import torch`` raises ImportError."""
    return blocking(tmp_path / "torch-blocker", "torch")


@pytest.fixture
def torch_and_mujoco_blocked(tmp_path: Path) -> dict[str, str]:
    """Return an environment in which ``import torch`` and ``import mujoco`` raise."""
    return blocking(tmp_path / "both-blocker", "torch", "mujoco")


@pytest.mark.skipif(shipped_model_path("MO-Swimmer-v2") is None, reason="no shipped model")
@pytest.mark.slow
def test_the_serving_tools_serve_a_model_without_torch(tmp_path: Path, torch_blocked,
                                                       torch_and_mujoco_blocked) -> None:
    both = torch_and_mujoco_blocked
    check = subprocess.run([sys.executable, "-c", "import mujoco"], env=both,
                           capture_output=True, text=True)
    assert "mujoco imported on the serving path" in check.stderr  # the blocker blocks
    recording = tmp_path / "run.mcap"
    bridge = start_node("sim-bridge", "problem:=MO-Swimmer-v2", log=tmp_path / "bridge.log",
                        env=torch_blocked)
    controller = start_node("controller", "model:=MO-Swimmer-v2", f"record:={recording}",
                            log=tmp_path / "controller.log", env=both)
    try:
        for preference in (["1", "0"], ["0", "1"]):
            done = subprocess.run([str(BIN / "hypermorl-preference"), *preference],
                                  env=both, capture_output=True, text=True, timeout=120)
            assert done.returncode == 0, done.stderr
            subprocess.run(["sleep", "4"])
    finally:
        codes = stop_node(controller), stop_node(bridge)
    logs = (tmp_path / "controller.log").read_text() + (tmp_path / "bridge.log").read_text()
    assert codes == (0, 0), logs
    assert "torch" not in logs and "mujoco imported" not in logs, logs
    replay = subprocess.run([str(BIN / "hypermorl-replay"), str(recording), "--info"],
                            env=both, capture_output=True, text=True, timeout=120)
    assert replay.returncode == 0, replay.stderr
    rows = segment_rows(replay.stdout)
    assert [1.0, 0.0] in [r[0] for r in rows.values()]
    assert all(r[1] > 20 for r in rows.values() if r[0] in ([1.0, 0.0], [0.0, 1.0])), rows
