"""
``launch/demo.launch.py``, checked statically: PyPI has no ``launch`` package to run it.

Every executable it starts is one the package installs, every parameter it sets is one the
node declares, every parameter file it names is installed, and every launch argument it reads
is declared.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

from paths import ROOT

LAUNCH = ROOT / "launch" / "demo.launch.py"
NODE_SOURCES = {"sim_bridge": "hypermorl_ros.ros.sim_bridge:SimBridge",
                "controller": "hypermorl_ros.ros.controller:Controller"}
BUILT_IN_PARAMETERS = {"use_sim_time"}


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, "id", getattr(node.func, "attr", None)) == name]


def _keywords(call: ast.Call) -> dict[str, ast.AST]:
    return {kw.arg: kw.value for kw in call.keywords}


def _entry_points() -> dict:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "ENTRY_POINTS":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no ENTRY_POINTS")


def _declared(node_class: str) -> set[str]:
    """Return the parameters a node declares: its PARAMETERS table (what --help lists)."""
    module, name = node_class.split(":")
    return {p.name for p in getattr(importlib.import_module(module), name).PARAMETERS}


def test_launch_file_names_real_executables_parameters_and_files() -> None:
    tree = ast.parse(LAUNCH.read_text())
    namespace: dict = {}
    for node in tree.body:  # the module-level ARGUMENTS table
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "ARGUMENTS":
            namespace = ast.literal_eval(node.value)
    assert {"namespace", "problem", "model"} <= set(namespace)
    nodes = _calls(tree, "Node")
    assert len(nodes) == 2
    executables = _entry_points()
    for call in nodes:
        kw = _keywords(call)
        assert ast.literal_eval(kw["package"]) == "hypermorl_ros"
        executable = ast.literal_eval(kw["executable"])
        assert executable in executables, executable
        assert ast.literal_eval(kw["name"]) == executable
        assert "namespace" in kw
        joins = _calls(kw["parameters"], "PathJoinSubstitution")
        files = [ast.literal_eval(arg) for join in joins
                 for element in join.args for arg in getattr(element, "elts", [])
                 if isinstance(arg, ast.Constant)]
        assert f"{executable}.yaml" in files
        assert (ROOT / "config" / f"{executable}.yaml").is_file()
        overrides = {ast.literal_eval(key) for d in ast.walk(kw["parameters"])
                     if isinstance(d, ast.Dict) for key in d.keys}
        missing = overrides - _declared(NODE_SOURCES[executable]) - BUILT_IN_PARAMETERS
        assert not missing, f"{executable} does not declare {missing}"
    # Launch arguments are read as arg["name"] (LaunchConfiguration(name) for each declared).
    used = {ast.literal_eval(node.slice) for node in ast.walk(tree)
            if isinstance(node, ast.Subscript) and getattr(node.value, "id", "") == "arg"}
    assert used and used <= set(namespace), used - set(namespace)


def test_parameter_files_set_only_declared_parameters() -> None:
    import yaml

    for executable, source in NODE_SOURCES.items():
        config = yaml.safe_load((ROOT / "config" / f"{executable}.yaml").read_text())
        (key, body), = config.items()
        assert key == f"/**/{executable}"  # applies in any namespace
        missing = set(body["ros__parameters"]) - _declared(source) - BUILT_IN_PARAMETERS
        assert not missing, f"{executable}.yaml sets undeclared {missing}"


def test_setup_installs_the_launch_file() -> None:
    assert 'glob("launch/*.launch.py")' in (ROOT / "setup.py").read_text()


def test_node_help_lists_every_parameter_with_its_default() -> None:
    import subprocess
    import sys

    for executable, node_class in NODE_SOURCES.items():
        script = Path(sys.executable).parent / f"hypermorl-{executable.replace('_', '-')}"
        done = subprocess.run([str(script), "--help"], capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 0, done.stderr
        module, name = node_class.split(":")
        for parameter in getattr(importlib.import_module(module), name).PARAMETERS:
            epilog = done.stdout[done.stdout.index("ROS parameters"):]
            line = next((line for line in epilog.splitlines()
                         if line.split()[:1] == [parameter.name]), "")
            assert parameter.description[:30] in line and "(default " in line, (parameter, line)
        assert "use_sim_time" in done.stdout
