"""Target queries (``hypermorl-query``) and setting a live preference from the CLI."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from hypermorl_ros.evaluation.targets import (Constraint, best_preference, dense_front,
                                              parse_bound)
from paths import BIN
from ros_helpers import start_node, stop_node

FRONT = {"objective_names": ["speed", "jump height"],
         "preferences": [[1.0, 0.0], [0.75, 0.25], [0.5, 0.5], [0.25, 0.75], [0.0, 1.0]],
         "objectives": [[3700, 2900], [3600, 3700], [3400, 4200], [2900, 4800], [2600, 5000]]}


def test_best_feasible_point_maximises_the_asked_objective() -> None:
    answer = best_preference(FRONT, [Constraint("speed", min=3000)], "jump height")
    assert answer.feasible and answer.preference == [0.5, 0.5]
    assert answer.predicted == {"speed": 3400.0, "jump height": 4200.0}
    both = best_preference(FRONT, [Constraint("speed", min=2800),
                                   Constraint("jump height", max=4500)], "speed")
    assert both.feasible and both.preference == [1.0, 0.0]


def test_infeasible_gives_the_closest_point() -> None:
    answer = best_preference(FRONT, [Constraint("speed", min=3500),
                                     Constraint("jump height", min=4900)], "speed")
    assert not answer.feasible
    # (3400, 4200) misses by 100/1100 + 700/2100, (2900, 4800) by 600/1100 + 100/2100, ...
    assert answer.preference == [0.5, 0.5]


def test_bad_queries_are_one_line_errors() -> None:
    with pytest.raises(ValueError, match="unknown objective 'height'; this model has 'speed'"):
        best_preference(FRONT, [Constraint("height", min=1)], None)
    with pytest.raises(ValueError, match="min 5 > max 1"):
        best_preference(FRONT, [Constraint("speed", min=5, max=1)], None)
    with pytest.raises(ValueError, match="unknown objective 'energy'"):
        best_preference(FRONT, [], "energy")
    for text in ("speed", "=3", "speed=fast", "speed=nan"):
        with pytest.raises(ValueError, match="is not NAME=NUMBER"):
            parse_bound(text)
    assert parse_bound("jump height=4000") == ("jump height", 4000.0)


def test_dense_front_is_evaluated_once_and_cached(untrained_model_file, tmp_path: Path) -> None:
    """
    A grid of another size than the default is cached in the user cache, never beside the model.

    Before, the explorer's ``--prefs 6`` replaced a shipped model's 2,016-point grid.
    """
    from hypermorl_ros.core.model_file import file_sha256

    model = untrained_model_file("MO-Swimmer-v2")
    front = dense_front(model, num_prefs=9, workers=1, cache_dir=tmp_path / "cache")
    assert front["num_prefs"] == 9 and not (model.parent / "dense_front.json").exists()
    saved = tmp_path / "cache" / f"{file_sha256(model)}-9.json"
    cached = dense_front(model, num_prefs=9, workers=1, cache_dir=tmp_path / "cache")
    assert cached == json.loads(saved.read_text())
    assert cached["objectives"] == front["objectives"]


def _query(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "hypermorl-query"), *args], capture_output=True,
                          text=True, timeout=300)


def test_query_cli(untrained_model_file) -> None:
    model = str(untrained_model_file("MO-Swimmer-v2"))
    result = _query("--model", model, "--prefs", "9", "--workers", "1", "--min",
                    "speed=-1000", "--maximize", "energy efficiency", "--json")
    assert result.returncode == 0, result.stderr
    answer = json.loads(result.stdout)
    assert answer["feasible"] and len(answer["preference"]) == 2
    text = _query("--model", model, "--prefs", "9", "--min", "speed=1e9")
    assert text.returncode == 0 and text.stdout.startswith("infeasible; the closest point")
    for bad, message in ((["--min", "sped=3"], "unknown objective 'sped'"),
                         (["--min", "speed"], "is not NAME=NUMBER")):
        failed = _query("--model", model, "--prefs", "9", *bad)
        lines = failed.stderr.strip().splitlines()
        assert failed.returncode == 2 and len(lines) == 1 and message in lines[0], failed.stderr


def _preference(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "hypermorl-preference"), *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.slow
@pytest.mark.ros
def test_preference_cli_waits_for_the_controller(untrained_model_file, tmp_path: Path) -> None:
    controller = start_node("controller", f"model:={untrained_model_file('MO-Swimmer-v2')}",
                            namespace="/r9", log=tmp_path / "controller.log")
    renamed = start_node("controller", f"model:={untrained_model_file('MO-Swimmer-v2')}",
                         namespace="/r9", name="arm_controller", log=tmp_path / "arm.log")
    try:
        result = _preference("8", "2", "--ns", "/r9", "--timeout", "60")
        assert result.returncode == 0, result.stderr
        assert result.stdout.strip() == "active preference: (0.8000, 0.2000)"
        # The renamed one, by its name (it hears the same preference topic).
        result = _preference("1", "3", "--ns", "/r9", "--controller", "arm_controller",
                             "--timeout", "60")
        assert result.returncode == 0, result.stderr
        assert result.stdout.strip() == "active preference: (0.2500, 0.7500)"
        # Three weights for a two-objective model: the controller rejects it, nobody confirms.
        wrong = _preference("1", "1", "1", "--ns", "/r9", "--timeout", "5")
        assert wrong.returncode == 1 and "no controller in namespace /r9" in wrong.stderr
        nobody = _preference("1", "1", "--ns", "/r9", "--controller", "no_such", "--timeout", "2")
        assert nobody.returncode == 1
        assert "no controller named no_such in namespace /r9" in nobody.stderr
    finally:
        assert stop_node(controller) == 0
        assert stop_node(renamed) == 0


@pytest.mark.slow
@pytest.mark.ros
def test_preference_cli_without_a_controller_or_with_bad_weights() -> None:
    started = time.monotonic()
    none = _preference("0.5", "0.5", "--ns", "/nobody_here", "--timeout", "3")
    assert none.returncode == 1 and len(none.stderr.strip().splitlines()) == 1
    assert time.monotonic() - started < 60
    for bad in (["-1", "2"], ["0", "0"], ["a", "b"], ["nan", "1"]):
        result = _preference(*bad, "--timeout", "1")
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1 and "invalid preference" in lines[0]
