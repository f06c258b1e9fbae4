"""
ROS 2's lint, as ``ros2 pkg create`` sets it up: ament_flake8 and ament_pep257.

Default ament configurations (pycodestyle, pyflakes and 99 columns; pydocstyle's ament
convention), over the package, its tests, benches and launch file.
"""

from __future__ import annotations

import subprocess

from ament_pep257.main import main as pep257_main

from paths import BIN, ROOT

NAMES = ("hypermorl_ros", "test", "bench", "launch", "setup.py")


def test_flake8() -> None:
    # In a process of its own: flake8 forks workers, and a fork of a process whose earlier
    # tests left DDS threads behind (in-process rclpy contexts) hangs.
    done = subprocess.run([str(BIN / "ament_flake8"), *(str(ROOT / name) for name in NAMES)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr


def test_pep257() -> None:
    assert pep257_main(argv=[str(ROOT / name) for name in NAMES]) == 0, "see the errors above"
