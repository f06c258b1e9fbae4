"""The processes a command under test started, read off /proc, and waiting for them to end."""

from __future__ import annotations

import os
import select
import time
from pathlib import Path


def children(pid: int, command_has: str = "") -> list[int]:
    """Return the ids of the children of ``pid`` whose command line contains ``command_has``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            if parent == pid and command_has in (stat.parent / "cmdline").read_text():
                found.append(int(stat.parent.name))
        except (OSError, IndexError, ValueError):
            continue  # (gone meanwhile)
    return found


def evaluation_workers(pid: int, count: int, timeout: float = 120) -> list[int]:
    """Wait until ``pid`` has started ``count`` evaluation workers; return pidfds of them."""
    deadline = time.monotonic() + timeout
    while len(workers := children(pid, "spawn_main")) < count:
        assert time.monotonic() < deadline, f"no {count} evaluation workers"
        time.sleep(0.05)
    return [os.pidfd_open(worker) for worker in workers]


def still_running(pidfds: list[int], timeout: float) -> set[int]:
    """Wait up to ``timeout`` s for the processes of ``pidfds`` to exit; return those that run."""
    running, deadline = set(pidfds), time.monotonic() + timeout
    while running and (left := deadline - time.monotonic()) > 0:
        running -= set(select.select(list(running), [], [], left)[0])  # (ready once exited)
    return running
