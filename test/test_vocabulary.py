"""
Every tool speaks the vocabulary of docs/reference/vocabulary.md, and old spellings still work.

The table there names each concept's option and the tools that take it; each tool's argparse
parser is read here (``--help`` prints what it holds) and must have the option, and no tool
may show an old spelling.  An old spelling still parses, with a one-line warning naming the
new one.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
from pathlib import Path

import pytest

from paths import BIN, ROOT

VOCABULARY = ROOT / "docs" / "reference" / "vocabulary.md"

# tool -> the module:function that builds its parser (or runs main with --help)
PARSERS = {
    "train": "hypermorl_ros.cli.train:build_parser",
    "evaluate": "hypermorl_ros.cli.evaluate:build_parser",
    "demo": "hypermorl_ros.ros.demo:build_parser",
    "explorer": "hypermorl_ros.ros.explorer.main:build_parser",
    "steering": "hypermorl_ros.cli.steering:build_parser",
    "query": "hypermorl_ros.cli.query:build_parser",
    "sweep": "hypermorl_ros.cli.sweep:build_parser",
    "export": "hypermorl_ros.cli.export:build_parser",
    "report": "hypermorl_ros.cli.report:build_parser",  # (its subcommands' options together)
}
# Tools whose parser is built inside main: their --help is read instead.
HELP_ONLY = ("ablation", "pgmorl", "rollout", "import")


def vocabulary_rows() -> list[tuple[str, str, list[str], list[str]]]:
    """(concept, option, tools, old spellings) of the command-line table."""
    text = VOCABULARY.read_text().split("## Node parameters")[0]
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[1].startswith("`--"):
            continue
        option = cells[1].strip("`").split()[0]
        tools = [t.strip() for t in cells[2].split(",") if t.strip()]
        old = re.findall(r"`(--[a-z-]+)`", cells[3])
        rows.append((cells[0], option, tools, old))
    return rows


def visible_options(tool: str) -> set[str]:
    if tool in PARSERS:
        module, function = PARSERS[tool].split(":")
        parsers = [getattr(importlib.import_module(module), function)()]
        for action in parsers[0]._actions:
            if isinstance(action, argparse._SubParsersAction):
                parsers += action.choices.values()
        return {option for parser in parsers for action in parser._actions
                if action.help != argparse.SUPPRESS for option in action.option_strings}
    shown = subprocess.run([str(BIN / f"hypermorl-{tool}"), "--help"], capture_output=True,
                           text=True, timeout=60).stdout
    return set(re.findall(r"^\s+(?:-\w, )?(--[a-z-]+)", shown, re.M))


def test_the_table_covers_the_concepts() -> None:
    options = {option for _, option, _, _ in vocabulary_rows()}
    assert {"--problem", "--robot", "--model", "--prefs", "--seed", "--seeds", "--ray",
            "--workers", "--out"} <= options


@pytest.mark.parametrize("tool", sorted([*PARSERS, *HELP_ONLY]))
def test_each_tool_speaks_the_vocabulary(tool: str) -> None:
    shown = visible_options(tool)
    rows = vocabulary_rows()
    # (--problem is the name of a problem, and an old way to name a shipped model: it is
    # stale only in a tool that takes no problem)
    current = {option for _, option, tools, _ in rows if tool in tools}
    for concept, option, tools, old in rows:
        if tool in tools:
            assert option in shown, f"hypermorl-{tool} lacks {option} ({concept})"
        stale = [o for o in old if o in shown and o not in current]
        assert not stale, f"hypermorl-{tool} shows the old spelling(s) {stale} of {option}"


@pytest.mark.parametrize("args, old, new", [
    (["hypermorl-evaluate", "--model", "missing.safetensors", "--out", "r.json",
      "--num-prefs", "5"], "--num-prefs", "--prefs"),
    (["hypermorl-query", "--problem", "MO-Swimmer-v2", "--max", "x=1", "--maximize", "nope"],
     "--problem", "--model NAME"),
    (["hypermorl-train", "--env", "MO-Nope-v1", "--out", "r"], "--env", "--problem"),
    (["hypermorl-steering", "--model", "missing.safetensors", "--out", "s.json",
      "--points", "5"], "--points", "--prefs"),
    (["hypermorl-report", "tsne", "--model", "missing.safetensors", "--out", "t.png",
      "--num-prefs", "5"], "--num-prefs", "--prefs"),
])
def test_old_spellings_still_work_with_a_warning(tmp_path: Path, args, old, new) -> None:
    done = subprocess.run([str(BIN / args[0]), *args[1:]], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert f"warning: {old} is deprecated; use {new}" in done.stderr, done.stderr


def test_the_config_key_sim_threads_was_num_workers(capsys) -> None:
    from hypermorl_ros.training.config import from_dict

    config = from_dict({"env_id": "MO-Swimmer-v2", "num_workers": 2}, "old.yaml")
    assert config.sim_threads == 2
    assert "old.yaml: num_workers is now called sim_threads" in capsys.readouterr().err
