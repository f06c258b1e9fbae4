"""
ROS 2's lint, as ``ros2 pkg create`` sets it up: ament_flake8 and ament_pep257.

Default ament configurations (pycodestyle, pyflakes and 99 columns; pydocstyle's ament
convention), over the package, its tests, benches and launch file.
"""

from __future__ import annotations

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main

from paths import ROOT

NAMES = ("hypermorl_ros", "test", "bench", "launch", "setup.py")


def test_flake8() -> None:
    rc, errors = main_with_errors(argv=[str(ROOT / name) for name in NAMES])
    assert rc == 0, f"{len(errors)} flake8 error(s):\n" + "\n".join(errors)


def test_pep257() -> None:
    assert pep257_main(argv=[str(ROOT / name) for name in NAMES]) == 0, "see the errors above"
