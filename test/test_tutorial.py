"""
The tutorial "your robot, from a URDF to a served Pareto set", run exactly as it is written.

The block is read from ``docs/tutorial-your-robot.md`` itself and run in a fresh folder that
holds the repository's ``examples/`` (as the repository root does), so the commands a reader
copies cannot drift from the ones tested: a robot file of a URDF arm checked, trained at a
short budget, evaluated, simulated by the bridge, served by the controller, steered between
two preferences and the recording summarised.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from paths import BIN, ROOT
from test_readme import readme_block, segment_rows

TUTORIAL = ROOT / "docs" / "tutorial-your-robot.md"


@pytest.mark.slow
@pytest.mark.ros
def test_the_tutorial_trains_evaluates_and_serves_the_arm(tmp_path: Path) -> None:
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
    block = readme_block("2. Train, evaluate, serve", TUTORIAL)
    done = subprocess.run(["bash", "-e", "-c", block],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=2400)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "arm " in done.stdout and "HV" in done.stdout  # rollout's row, evaluate's line
    assert (tmp_path / "runs" / "my_arm" / "results.json").is_file()
    rows = segment_rows(done.stdout)
    precise = next(r for r in rows.values() if r[0] == [1.0, 0.0])
    effortless = next(r for r in rows.values() if r[0] == [0.0, 1.0])
    assert precise[1] > 100 and effortless[1] > 100, done.stdout  # the arm was served
    per_step = [[total / r[1] for total in r[2]] for r in (precise, effortless)]
    assert per_step[0][0] > per_step[1][0], done.stdout  # more precise when told to be
    assert per_step[1][1] > per_step[0][1], done.stdout  # less effort when told to be
    assert "edited since training" not in done.stderr
