"""
Plumbing every command-line tool shares: one-line errors, output folders, ROS arguments.

Used by the tools in cli/ and by the ROS executables in ros/.
"""

from __future__ import annotations

import argparse
import ast
import functools
import importlib.util
import math
import os
import sys
from pathlib import Path
from typing import Callable, NoReturn


def fail(message: str, code: int = 2) -> NoReturn:
    """Print ``error: message`` on one line to stderr and exit."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(code)


def ends_in_one_line(main: Callable[..., int]) -> Callable[..., int]:
    """
    Make a long-running tool end with one line, not a traceback, when it is stopped.

    Ctrl-C: ``<tool>: interrupted``, status 130 (128 + SIGINT).  A worker process killed on
    its own (the out-of-memory killer, a stray ``kill``) breaks the tool's process pool:
    ``error: ...``, status 2.  (The training tools handle both themselves: they say how to
    resume.)
    """
    @functools.wraps(main)
    def one_line(argv: list[str] | None = None) -> int:
        try:
            return main(argv)
        except KeyboardInterrupt:
            print(f"{Path(sys.argv[0]).name}: interrupted", file=sys.stderr)
            return 130
        except Exception as exc:  # (the pool's module only where a tool pools: 11 ms)
            pool = sys.modules.get("concurrent.futures.process")
            if pool is None or not isinstance(exc, pool.BrokenProcessPool):
                raise
            fail("a worker process died (out of memory or killed) before the tool finished: "
                 "run the command again")
    return one_line


def module_docstring(name: str) -> str | None:
    """
    Return the docstring of module ``name`` without importing it.

    A tool's ``--help`` shows the docstring of the module it drives; importing that module
    would load what it drives (torch for the trainer: 2 s) before any argument is read.
    """
    spec = importlib.util.find_spec(name)
    return ast.get_docstring(ast.parse(Path(spec.origin).read_text(encoding="utf-8")),
                             clean=False)


def in_interval(value: float, interval: str) -> bool:
    """Whether ``value`` is finite and lies in ``interval``, written ``[a, b)`` and the like."""
    low, high = (float(bound) for bound in interval[1:-1].split(","))
    above = value >= low if interval[0] == "[" else value > low
    below = value <= high if interval[-1] == "]" else value < high
    return math.isfinite(value) and above and below


def number(interval: str = "(-inf, inf)", kind: type = float) -> Callable[[str], float]:
    """
    Return an argparse ``type``: a finite ``kind`` (float or int) in ``interval``.

    ``--seed`` takes ``number("[0, inf)", int)``, ``--rate`` ``number("(0, inf)")``; NaN and
    infinity are refused everywhere, as in a training config (``training/config.py``).
    """
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {'an integer' if kind is int else 'a number'}: {text!r}") from None
        if not in_interval(value, interval):
            rule = "finite" if interval == "(-inf, inf)" else f"in {interval}"
            raise argparse.ArgumentTypeError(f"must be {rule}, not {text}")
        return value
    return parse


def output_folder(path: str | os.PathLike) -> Path:
    """
    Create the folder ``path`` (with its parents) now, or fail with one line saying why.

    Tools call it for their outputs before any work, so an output that cannot be written never
    costs a training run or an evaluation its results.
    """
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocking = next(p for p in (path, *path.parents) if p.exists() and not p.is_dir())
        fail(f"cannot write to {path}: {blocking} is a file, not a folder")
    except OSError as exc:
        fail(f"cannot write to {path}: {exc.strerror or exc}")
    if not os.access(path, os.W_OK | os.X_OK):
        fail(f"cannot write to {path}: permission denied")
    return path


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """
    Return (the tool's arguments, those of the ``--ros-args ...`` sections, markers dropped).

    A section ends at ``--`` or at the end, as rclpy reads it.
    """
    kept: list[str] = []
    ros: list[str] = []
    in_ros_args = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros_args = True
        elif in_ros_args and arg == "--":
            in_ros_args = False
        else:
            (ros if in_ros_args else kept).append(arg)
    return kept, ros


def strip_ros_args(argv: list[str]) -> list[str]:
    """
    Drop ``--ros-args ...`` sections (``ros2 run`` users may pass them to any tool).

    The same as rclpy's ``remove_ros_args``, for tools that parse their arguments before
    importing rclpy.
    """
    return split_ros_args(argv)[0]


class _DeprecatedOption(argparse.Action):
    """An old spelling of an option: it works, with a one-line warning naming the new one."""

    def __init__(self, option_strings, dest, new: str, append: bool = False, **kwargs):
        self.new, self.append = new, append
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"warning: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        if self.append:  # (the new option is repeatable: action="append")
            values = [*(getattr(namespace, self.dest, None) or []), values]
        setattr(namespace, self.dest, values)


def deprecated_option(parser: argparse.ArgumentParser, old: str, new: str,
                      dest: str, append: bool = False, **kwargs) -> None:
    """
    Keep ``old`` working as a hidden spelling of ``new`` (the vocabulary of docs/reference).

    Every tool names one concept with one option (``--problem``, ``--model``, ``--prefs``, ...);
    the spellings they used before still parse, with a warning, until they are removed.
    """
    parser.add_argument(old, dest=dest, action=_DeprecatedOption, new=new, append=append,
                        help=argparse.SUPPRESS, **kwargs)
