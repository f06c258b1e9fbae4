"""A real ``colcon build`` of the package, and ``ros2 run`` resolution of every executable."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from paths import BIN, ROOT
from ros2run import resolve


def ros_executables() -> list[str]:
    """Return the short ROS names declared in setup.py's ENTRY_POINTS (read, not imported)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "ENTRY_POINTS":
            return sorted(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no ENTRY_POINTS")


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    colcon = shutil.which("colcon", path=str(BIN)) or shutil.which("colcon")
    if colcon is None:
        pytest.fail("colcon is not installed (pip install colcon-common-extensions)")
    workspace = tmp_path_factory.mktemp("ws")
    ignore = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "*.egg-info",
                                    "__pycache__", ".pytest_cache", "runs", "results")
    shutil.copytree(ROOT, workspace / "src" / "hypermorl_ros", ignore=ignore)
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix}
    result = subprocess.run([colcon, "build"], cwd=workspace, env=env, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 package finished" in result.stdout
    return workspace / "install"


@pytest.mark.slow
@pytest.mark.ros
def test_ros2_run_resolves_and_starts_every_executable(colcon_install: Path,
                                                       monkeypatch) -> None:
    package_prefix = colcon_install / "hypermorl_ros"
    # What `source install/setup.bash` does on top of the venv underlay.
    ament_path = f"{package_prefix}{os.pathsep}{sys.prefix}"
    site = package_prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    python_path = os.pathsep.join(
        [str(site / "site-packages"), *filter(None, [os.environ.get("PYTHONPATH")])])
    monkeypatch.setenv("AMENT_PREFIX_PATH", ament_path)
    assert (package_prefix / "share" / "hypermorl_ros" / "package.xml").is_file()
    assert (package_prefix / "share" / "hypermorl_ros" / "launch" / "demo.launch.py").is_file()
    names = ros_executables()
    assert names
    helps = {}
    for name in names:  # started together: each spends its second or two importing
        path = resolve("hypermorl_ros", name)
        assert Path(path) == package_prefix / "lib" / "hypermorl_ros" / name
        assert os.access(path, os.X_OK)
        helps[name] = subprocess.Popen([path, "--help"], stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True,
                                       env={**os.environ, "AMENT_PREFIX_PATH": ament_path,
                                            "PYTHONPATH": python_path})
    try:
        for name, process in helps.items():
            out, err = process.communicate(timeout=120)
            assert process.returncode == 0, f"{name} --help: {err}"
            assert "usage" in out.lower()
    finally:
        for process in helps.values():
            if process.poll() is None:
                process.kill()
    # It is the colcon-installed package that runs, not another copy.
    probe = subprocess.run(
        [sys.executable, "-c", "import hypermorl_ros; print(hypermorl_ros.__file__)"],
        capture_output=True, text=True, cwd=colcon_install,
        env={**os.environ, "PYTHONPATH": python_path})
    assert str(package_prefix) in probe.stdout, probe.stdout + probe.stderr
    with pytest.raises(LookupError, match="No executable found"):
        resolve("hypermorl_ros", "no_such_tool")
    with pytest.raises(LookupError, match="not found"):
        resolve("no_such_package", "x")
