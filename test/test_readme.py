"""
The README's ROS 2 serving example, run exactly as the README writes it.

The block is read from the README itself, so the commands a new user copies cannot drift from
the ones tested: a real-time bridge, a controller on the shipped Swimmer model, two
preferences set from the command line, and the recording's summary.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hypermorl_ros.shipped import shipped_model_path
from paths import BIN
from platform_bits import EXACT_BITS, HV_TOLERANCE, REASON

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_block(section: str, page: Path = README) -> str:
    """Return the first ```bash block under the heading ``section`` of ``page``."""
    text = page.read_text()
    start = text.index(f"\n## {section}\n")
    match = re.search(r"```bash\n(.*?)```", text[start:], re.S)
    assert match, f"no bash block under {section}"
    return match.group(1)


def segment_rows(info: str) -> dict[str, tuple[list[float], int, list[float]]]:
    """Parse ``replay --info``'s segment table: label -> (preference, steps, objectives)."""
    lines = info.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("preference segments"))
    rows = {}
    for line in lines[first + 2:]:
        label, rest = line.split(None, 1)
        preference, numbers = rest.split("]")
        values = numbers.split()
        rows[label] = ([float(x) for x in preference.strip("[ ").split(",")], int(values[0]),
                       [float(x) for x in values[1:]])
    return rows


@pytest.mark.skipif(shipped_model_path("MO-Swimmer-v2") is None, reason="no shipped model")
@pytest.mark.slow
@pytest.mark.ros
def test_the_serving_example_moves_the_robot_and_follows_the_preference(tmp_path: Path) -> None:
    block = readme_block("ROS 2 serving")
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
    done = subprocess.run(["bash", "-e", "-c", block], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "active preference: (1.0000, 0.0000)" in done.stdout
    assert "active preference: (0.0000, 1.0000)" in done.stdout
    rows = segment_rows(done.stdout)
    fast = next(r for r in rows.values() if r[0] == [1.0, 0.0])
    efficient = next(r for r in rows.values() if r[0] == [0.0, 1.0])
    assert fast[1] > 100 and efficient[1] > 100, done.stdout  # the robot stepped
    speed = [r[2][0] / r[1] for r in (fast, efficient)]
    efficiency = [r[2][1] / r[1] for r in (fast, efficient)]
    assert speed[0] > 0.3 and speed[0] > 2 * speed[1], done.stdout
    assert efficiency[1] > 2 * efficiency[0], done.stdout
    # The controller said why it runs on sim time; at most the states that came before it
    # had discovered the bridge's clock got zero efforts.
    assert "following that sim clock" in done.stderr
    assert done.stderr.count("zero efforts") < 5, done.stderr


@pytest.mark.skipif(shipped_model_path("MO-Hopper-v2") is None, reason="no shipped model")
def test_the_python_example_reproduces_a_point_of_the_evaluated_front() -> None:
    import ast
    import json

    text = README.read_text()
    start = text.index("\n## Models, evaluation and analysis\n")
    block = re.search(r"```python\n(.*?)```", text[start:], re.S).group(1)
    done = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    printed = ast.literal_eval(done.stdout.strip().splitlines()[-1])  # the dict it prints
    results = json.loads((shipped_model_path("MO-Hopper-v2").parent
                          / "results.json").read_text())
    index = results["preferences"].index([1.0, 0.0])
    if EXACT_BITS:
        assert list(printed.values()) == results["objectives"][index], (printed, index)
    else:  # (another CPU's last bits, another episode: the point within the HV tolerance)
        assert list(printed.values()) == pytest.approx(results["objectives"][index],
                                                       rel=HV_TOLERANCE), REASON
    assert list(printed) == results["objective_names"]
