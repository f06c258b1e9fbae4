"""
Imports run downward: core <- envs <- evaluation <- training / serving <- analysis <- ros / cli.

A package imports its own modules and those of lower layers only (function-level imports
included), so each layer can be read, tested and reused without the ones above it.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "hypermorl_ros"
LAYERS = {"core": 0, "envs": 1, "evaluation": 2, "shipped": 2, "training": 3, "serving": 3,
          "analysis": 4, "ros": 5, "cli": 5}


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {name for name in found if name.startswith("hypermorl_ros.")}


def _package(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_every_module_has_a_layer() -> None:
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders == set(LAYERS)
    assert [p.name for p in PACKAGE.glob("*.py")] == ["__init__.py"]


def test_imports_run_downward() -> None:
    wrong = []
    for path in sorted(PACKAGE.rglob("*.py")):
        package = path.relative_to(PACKAGE).parts[0]
        if package not in LAYERS:
            continue
        for module in _imports(path):
            target = _package(module)
            if target is None or target == package:
                continue
            if LAYERS[target] >= LAYERS[package]:
                wrong.append(f"{path.relative_to(PACKAGE)} imports {module}")
    assert not wrong, "\n".join(sorted(wrong))
