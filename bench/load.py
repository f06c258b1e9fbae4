"""Busy processes that keep the cores at 100 % for the load benchmarks, and end with them."""

from __future__ import annotations

import os
import subprocess
import sys

# Spin until the benchmark that started it is gone: a benchmark killed before its cleanup
# (SIGTERM, SIGKILL) must not leave the cores busy.
BUSY = ("import os\nparent = int(os.environ['BENCH_PARENT'])\n"
        "while os.getppid() == parent:\n    pass\n")


def start_load(count: int) -> list[subprocess.Popen]:
    """Start ``count`` busy processes."""
    env = {**os.environ, "BENCH_PARENT": str(os.getpid())}
    return [subprocess.Popen([sys.executable, "-c", BUSY], env=env) for _ in range(count)]


def stop(processes: list[subprocess.Popen]) -> None:
    """Kill the busy processes and reap them."""
    for process in processes:
        process.kill()
        process.wait()
