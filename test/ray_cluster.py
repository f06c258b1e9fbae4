"""
A real two-node Ray cluster on this machine, sealed in its own network and process namespaces.

``ray start --head`` and a second ``ray start --address`` run inside ``unshare --net --pid``:
in a cluster Ray binds its servers to every interface, and the namespace has loopback only,
so nothing of it is reachable from outside; its processes are invisible to (and safe from)
any other Ray on the machine, and killing the namespace's init ends them all.  Needs root (or
user namespaces); without it the tests that need the cluster skip.
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pytest

RAY = str(Path(sys.executable).parent / "ray")
HEAD_PORT = 6380


@dataclass
class Cluster:
    """The namespace's address and how to run a command inside it."""

    address: str
    prefix: list[str]      # nsenter into the namespaces
    env: dict[str, str]    # the cluster's token for every client

    def run(self, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run([*self.prefix, *args], env=self.env, capture_output=True,
                              text=True, timeout=timeout)

    def start(self, *args: str, log: Path) -> subprocess.Popen:
        """Start a command inside; :meth:`interrupt` is its Ctrl-C."""
        return subprocess.Popen([*self.prefix, *args], env=self.env, stdout=open(log, "w"),
                                stderr=subprocess.STDOUT, text=True)

    @staticmethod
    def interrupt(process: subprocess.Popen) -> None:
        """
        Send SIGINT to the command itself, nsenter's child.

        nsenter dies of a SIGINT of its own, but passes on its child's exit status.
        """
        children = Path(f"/proc/{process.pid}/task/{process.pid}/children").read_text().split()
        os.kill(int(children[0]), signal.SIGINT)


@contextmanager
def two_node_cluster() -> Iterator[Cluster]:
    """Yield a head node and a worker node of one CPU each, in sealed namespaces."""
    if not (shutil.which("unshare") and shutil.which("nsenter")):
        pytest.skip("needs unshare and nsenter (util-linux)")
    holder = subprocess.Popen(["unshare", "--net", "--pid", "--fork", "--mount-proc", "sh", "-c",
                               "ip link set lo up && exec sleep 3600"],
                              stderr=subprocess.PIPE, text=True)
    init = _namespace_init(holder)
    if init is None:
        holder.kill()
        pytest.skip(f"cannot create namespaces here: {holder.stderr.read().strip()}")
    # Ray 2.61 requires a token on every node and client of a cluster.
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(16)}
    env.pop("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", None)
    cluster = Cluster(f"127.0.0.1:{HEAD_PORT}", ["nsenter", "-t", str(init), "-n", "-p", "-m"],
                      env)
    temp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")  # Ray's socket paths must be short
    try:
        common = ["--num-cpus", "1", "--disable-usage-stats"]
        for args in (["--head", "--port", str(HEAD_PORT), "--include-dashboard=false",
                      "--temp-dir", temp], ["--address", cluster.address]):
            done = cluster.run(RAY, "start", *args, *common)
            assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        yield cluster
    finally:
        os.kill(init, signal.SIGKILL)   # the namespace's init: every process in it goes too
        holder.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)


def _namespace_init(holder: subprocess.Popen, timeout: float = 10.0) -> int | None:
    """Return the pid (outside) of the namespace's init, once it runs ``sleep``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and holder.poll() is None:
        children = Path(f"/proc/{holder.pid}/task/{holder.pid}/children")
        try:
            pids = children.read_text().split()
            if pids and "sleep" in Path(f"/proc/{pids[0]}/cmdline").read_text():
                return int(pids[0])
        except OSError:
            pass
        time.sleep(0.05)
    return None
