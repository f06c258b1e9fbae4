"""Real rclpy over loopback DDS for tests: node processes and an in-test probe node."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hypermorl_ros.ros.node_main import PARENT_PID_VARIABLE
from paths import BIN

SWIMMER_JOINTS = ["slider1", "slider2", "rot", "rot2", "rot3"]  # MO-Swimmer-v2's joints
_STARTED: list[subprocess.Popen] = []  # every node started, for reap_nodes


def start_node(executable: str, *parameters: str, log: Path | None = None,
               namespace: str | None = None, name: str | None = None,
               env: dict[str, str] | None = None) -> subprocess.Popen:
    """
    Start ``hypermorl-<executable> --ros-args [-r __ns:=NS] [-r __node:=NAME] -p a:=b ...``.

    The node runs in its own process group (``env``: its environment, default this one's),
    and ends itself once this test run has ended, however it ended (a timeout's SIGTERM,
    SIGKILL): :func:`~hypermorl_ros.ros.node_main.exit_with_parent` watches this process.
    """
    args = [str(BIN / f"hypermorl-{executable}"), "--ros-args"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    if name:
        args += ["-r", f"__node:={name}"]
    for parameter in parameters:
        args += ["-p", parameter]
    output = open(log, "w") if log else subprocess.DEVNULL
    env = {**(os.environ if env is None else env), PARENT_PID_VARIABLE: str(os.getpid())}
    process = subprocess.Popen(args, stdout=output, stderr=subprocess.STDOUT,
                               start_new_session=True, env=env)
    _STARTED.append(process)
    return process


def stop_node(process: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 20) -> int:
    if process.poll() is None:
        os.killpg(process.pid, sig)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        return process.wait()


def reap_nodes() -> None:
    """
    Kill every node a test started and left running (the conftest calls this after each test).

    A test that fails between its nodes' stops (``assert stop_node(a) == 0`` raising before
    ``stop_node(b)``) would otherwise leave a node in the domain, where it answers the next
    test's messages: an orphaned lockstep bridge answers every state's command of any
    controller, so a later test waiting for its controller to fall quiet would wait forever.
    """
    while _STARTED:
        process = _STARTED.pop()
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


class Probe:
    """A node inside the test, spun by hand in bounded loops."""

    def __init__(self, node: Node, executor: SingleThreadedExecutor):
        self.node, self.executor = node, executor

    def spin_until(self, condition: Callable[[], bool], timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def collect(self, msg_type, topic: str, convert: Callable = lambda msg: msg) -> list:
        """Return a list that fills with ``convert(message)`` for every message on ``topic``."""
        from rclpy.qos import QoSProfile

        received: list = []
        self.node.create_subscription(msg_type, topic, lambda msg: received.append(convert(msg)),
                                      QoSProfile(depth=10))
        return received

    def matched(self, topic: str, timeout: float = 30.0) -> bool:
        """
        Spin until each of the probe's subscriptions to ``topic`` has matched a publisher.

        The count is the reader's own (the writer may know the reader first, and a reader
        drops samples of a writer it does not know yet): from then on it misses nothing.
        """
        subscriptions = [s for s in self.node.subscriptions if s.topic_name == topic]
        assert subscriptions, f"the probe does not subscribe to {topic}"
        return self.spin_until(
            lambda: all(s.get_publisher_count() > 0 for s in subscriptions), timeout)

    def parameter(self, node_name: str, name: str, timeout: float = 20.0):
        """Return the value of another node's parameter, read over its get_parameters service."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        client = self.node.create_client(GetParameters, f"{node_name}/get_parameters")
        try:
            assert self.spin_until(client.service_is_ready, timeout), f"{node_name}: no service"
            future = client.call_async(GetParameters.Request(names=[name]))
            assert self.spin_until(future.done, timeout), f"{node_name} did not answer"
            return parameter_value_to_python(future.result().values[0])
        finally:
            self.node.destroy_client(client)

    def set_preference(self, preference: list[float], namespace: str = "",
                       timeout: float = 60.0) -> None:
        """
        Deliver ``preference`` as ``hypermorl-preference`` does: again until confirmed.

        One message published as soon as the controller's reader has matched can still be
        lost: Fast DDS's writer may know the reader before the reader knows the writer, and
        a reader drops samples of a writer it does not know yet (CI lost one so).  The probe
        spins meanwhile, so its own subscriptions miss nothing.
        """
        import numpy as np

        from hypermorl_ros.ros.preference import deliver_preference

        node = rclpy.create_node("probe_preference", namespace=namespace or "/",
                                 context=self.node.context, start_parameter_services=False)
        self.executor.add_node(node)
        try:
            assert deliver_preference(node, lambda: self.executor.spin_once(timeout_sec=0.02),
                                      np.asarray(preference, dtype=float), timeout) is not None, \
                f"{namespace}/controller never confirmed {preference}"
        finally:
            self.executor.remove_node(node)
            node.destroy_node()

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)


@contextmanager
def probe_node(name: str = "probe") -> Iterator[Probe]:
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield Probe(node, executor)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
