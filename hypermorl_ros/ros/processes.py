"""
The sim bridge and controller as child processes of a command that drives them (demo, explorer).

Each node runs in its own process group with its log in a file, so a Ctrl-C of the command
reaches the nodes through :meth:`NodeProcesses.stop` (SIGINT, the nodes' clean shutdown) and a
node that dies is reported with the last lines of its log.  A command that is killed cannot
stop its nodes: they stop themselves once their parent is gone
(:func:`hypermorl_ros.ros.node_main.exit_with_parent`).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hypermorl_ros.core.command_line import fail
from hypermorl_ros.ros.node_main import PARENT_PID_VARIABLE

if TYPE_CHECKING:
    from hypermorl_ros.core.model_file import HyperMORLModel
    from hypermorl_ros.envs.problems import Problem


def simulated(robot: str) -> dict[str, str]:
    """Return the sim bridge's ``robot`` and ``problem`` for a robot_argument string."""
    from hypermorl_ros.envs import BUILTIN_PROBLEMS

    builtin = robot in BUILTIN_PROBLEMS
    return {"robot": "" if builtin else robot, "problem": robot if builtin else ""}


def served_model(path: Path, robot: str | None) -> tuple[HyperMORLModel, Problem]:
    """
    Return the model at ``path`` and the problem its bridge simulates, or exit in one line.

    ``robot`` (a robot file the user named) must be the model's own; without it the model's
    robot record gives the problem.  Loaded as the controller loads it (no checkpoints).
    """
    from hypermorl_ros.core.model_file import load_model
    from hypermorl_ros.envs import check_robot_file, model_problem

    try:
        model = load_model(path)
        problem = (check_robot_file(model, robot, str(path)) if robot
                   else model_problem(model, str(path)))
    except ValueError as exc:  # (a ModelFileError too)
        fail(str(exc))
    if problem is None:
        fail(f"{path} is a model for {model.env_id}, which has no robot file for the sim "
             "bridge to simulate")
    return model, problem


def parameter_value(value: object) -> str:
    """
    Return ``value`` as the YAML that ``-p name:=VALUE`` reads back as that value.

    rcl parses a ``-p`` value as YAML, so a path like ``2024`` or ``true`` would turn into a
    number or a bool and one holding `` #`` would be cut at the comment: strings go quoted.
    """
    if isinstance(value, np.generic):  # a numpy scalar: its Python value
        value = value.item()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(parameter_value(item) for item in value) + "]"
    return "'" + str(value).replace("'", "''") + "'"


class NodeProcesses:
    """The sim bridge and controller processes, with their logs; stopped with Ctrl-C's signal."""

    def __init__(self, out: Path):
        self.out, self.processes, self.logs = out, {}, []

    def start(self, name: str, module: str, parameters: dict[str, object],
              namespace: str = "") -> None:
        args = [sys.executable, "-m", module, "--ros-args"]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        for key, value in parameters.items():
            args += ["-p", f"{key}:={parameter_value(value)}"]
        self.logs.append(open(self.out / f"{name}.log", "w"))
        self.processes[name] = subprocess.Popen(
            args, stdout=self.logs[-1], stderr=subprocess.STDOUT, start_new_session=True,
            env={**os.environ, PARENT_PID_VARIABLE: str(os.getpid())})

    def check_alive(self) -> None:
        for name, process in self.processes.items():
            if process.poll() is not None:
                tail = (self.out / f"{name}.log").read_text().strip().splitlines()[-3:]
                raise RuntimeError(f"{name} exited with status {process.returncode}: "
                                   + " | ".join(tail))

    def stop(self) -> None:
        for process in self.processes.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        for process in self.processes.values():
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
        for log in self.logs:
            log.close()
