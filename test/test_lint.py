"""ament_flake8 over the package, its tests, benches and launch file (ROS 2's lint, as
``ros2 pkg create`` sets it up; default ament configuration: pycodestyle and pyflakes, 99
columns)."""

from __future__ import annotations

from pathlib import Path

from ament_flake8.main import main_with_errors

ROOT = Path(__file__).resolve().parents[1]


def test_flake8() -> None:
    names = ("hypermorl_ros", "test", "bench", "launch", "setup.py")
    paths = [str(ROOT / name) for name in names]
    rc, errors = main_with_errors(argv=paths)
    assert rc == 0, f"{len(errors)} flake8 error(s):\n" + "\n".join(errors)
