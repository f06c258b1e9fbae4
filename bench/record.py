"""
Each bench script's latest figures, kept as a data file that the docs render.

``@recorded`` on a script's ``main`` copies what it prints, and once it has finished writes
``bench/results/<script>.json``: the command, the date, the machine and the printed lines.
``docs/generate.py`` renders every such file into the docs' benchmarks page, so the page
shows the latest figures with the command that made them, and history stays in git.
"""

from __future__ import annotations

import datetime
import functools
import io
import json
import os
import platform
import sys
from pathlib import Path
from typing import Callable

RESULTS = Path(__file__).resolve().parent / "results"


class _Tee(io.TextIOBase):
    def __init__(self, stream):
        self.stream, self.text = stream, io.StringIO()

    def write(self, text: str) -> int:
        self.text.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


def machine() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            cpu = next(line.split(":", 1)[1].strip() for line in cpuinfo
                       if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores"


def recorded(main: Callable[[], object]) -> Callable[[], object]:
    """Run ``main``, printing as usual, then record what it printed (only if it finished)."""
    @functools.wraps(main)
    def run():
        tee = _Tee(sys.stdout)
        sys.stdout = tee
        try:
            value = main()
        finally:
            sys.stdout = tee.stream
        script = Path(sys.argv[0]).name
        record = {"command": " ".join(["python", f"bench/{script}", *sys.argv[1:]]),
                  "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
                  "platform": machine(),
                  "lines": tee.text.getvalue().rstrip("\n").splitlines()}
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / f"{Path(script).stem}.json").write_text(json.dumps(record, indent=1) + "\n")
        return value
    return run
