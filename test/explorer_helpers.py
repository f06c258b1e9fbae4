"""
Helpers for the explorer's tests: a running explorer and its HTTP API.

The browser (Debian's chromium, driven through its chromedriver by selenium) is the
``browser`` fixture in conftest.py.
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator


CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
STARTUP_S = 90.0
# The points the page drew for the front: the first trace of the plot (0 until it is drawn).
FRONT_POINTS = ("const trace = document.querySelector('#front .scatterlayer .trace');"
                "return trace ? trace.querySelectorAll('.point').length : 0")


@contextmanager
def running_explorer(*args: str, log: Path, command: list[str] | None = None) -> Iterator[str]:
    """
    Start ``hypermorl-explorer ARGS --port 0`` (or ``command ARGS``) and yield its URL.

    The URL is read off the line the explorer prints once it listens; Ctrl-C stops it and it
    must exit 0.
    """
    command = command or [sys.executable, "-m", "hypermorl_ros.ros.explorer.main"]
    process = subprocess.Popen([*command, "--port", "0", *args], stdout=subprocess.PIPE,
                               stderr=open(log, "w"), text=True, start_new_session=True)
    try:
        line = _line(process, STARTUP_S)
        while line.startswith("=="):   # a setup step of quickstart.sh
            line = _line(process, STARTUP_S)
        found = re.search(r"open (http://\S+)/", line)
        assert found, f"no URL in {line!r}; log: {log.read_text()[-2000:]}"
        yield found.group(1)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGINT)
        try:
            status = process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            raise
        assert status == 0, f"exit status {status}; log: {log.read_text()[-2000:]}"


def _line(process: subprocess.Popen, timeout: float) -> str:
    """Read one line of the process's output, or "" after ``timeout`` seconds."""
    ready, _, _ = select.select([process.stdout], [], [], timeout)
    return process.stdout.readline() if ready else ""


def http(url: str, method: str = "GET", body: object = None,
         raw: bytes | None = None) -> tuple[int, object]:
    """Return (status, decoded JSON body) of one request."""
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    request = urllib.request.Request(url, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def wait_for(condition: Callable[[], object], timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def wait_running(url: str) -> dict:
    """Wait until both nodes are heard, the robot moves and frames are drawn."""
    def running():
        state = http(f"{url}/api/state")[1]
        nodes = state["nodes"]
        moving = state["sim_time"] is not None and state["sim_time"] > 0.5
        return state if (nodes["sim_bridge"]["running"] and nodes["controller"]["running"]
                         and moving and state["preference"] is not None
                         and state["robot_view"]["frames"] > 1) else None
    return wait_for(running, STARTUP_S, "the robot to run")


def element(driver, id_: str):
    return driver.find_element("id", id_)


def frames(driver) -> int:
    return int(element(driver, "robot").get_attribute("data-frames"))


def active_text(driver) -> str:
    return element(driver, "active").text


def drag(driver, target, dx: float, dy: float, step_x: int = -5) -> None:
    """Press on ``target`` at (dx, dy) px from its centre, move 4 steps of ``step_x``, release."""
    from selenium.webdriver import ActionChains

    chain = ActionChains(driver).move_to_element_with_offset(target, int(dx), int(dy))
    chain.click_and_hold()
    for _ in range(4):
        chain.move_by_offset(step_x, 0).pause(0.05)
    chain.release().perform()


def screenshot(driver, path: Path) -> None:
    """Save a screenshot; ``HYPERMORL_SCREENSHOT=FILE`` keeps a copy (the README's picture)."""
    driver.execute_script("window.scrollTo(0, 0)")
    driver.save_screenshot(str(path))
    assert path.stat().st_size > 10_000
    if os.environ.get("HYPERMORL_SCREENSHOT"):
        shutil.copy(path, os.environ["HYPERMORL_SCREENSHOT"])
