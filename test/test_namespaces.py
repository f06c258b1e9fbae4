"""Two robots in one ROS domain, each a bridge and controller pair moved by one namespace."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.evaluation.evaluate import rollout_deterministic
from hypermorl_ros.ros.interfaces import LATCHED_QOS, STATE_QOS
from hypermorl_ros.shipped import shipped_model_path
from ros_helpers import probe_node, start_node, stop_node

pytestmark = pytest.mark.ros

ROBOTS = {"/r1": ("MO-Swimmer-v2", [1.0, 0.0]), "/r2": ("MO-Hopper-v2", [0.2, 0.8])}


@pytest.mark.slow
def test_two_robots_side_by_side_each_steered_by_its_own_preference(tmp_path: Path) -> None:
    nodes = []
    for ns, (problem, _) in ROBOTS.items():
        log = tmp_path / ns.strip("/")
        nodes.append(start_node("sim-bridge", f"problem:={problem}", "lockstep:=true",
                                "start_paused:=true", "pause_at_episode_end:=true",
                                namespace=ns, log=log.with_suffix(".bridge.log")))
        nodes.append(start_node("controller", f"model:={shipped_model_path(problem)}",
                                "use_sim_time:=true", namespace=ns,
                                log=log.with_suffix(".controller.log")))
    active: dict[str, list[float]] = {}
    returns: dict[str, np.ndarray] = {}
    try:
        with probe_node() as probe:
            node = probe.node
            clients = {}
            # Every node's health on the one /diagnostics topic, named by the node's full name.
            health = probe.collect(DiagnosticArray, "/diagnostics", lambda msg: [
                (status.name, status.hardware_id) for status in msg.status])
            for ns in ROBOTS:
                node.create_subscription(
                    Float64MultiArray, f"{ns}/controller/active_preference",
                    lambda msg, ns=ns: active.__setitem__(ns, list(msg.data)), LATCHED_QOS)
                node.create_subscription(
                    Float64MultiArray, f"{ns}/sim_bridge/episode_return",
                    lambda msg, ns=ns: returns.setdefault(ns, np.array(msg.data)), STATE_QOS)
                clients[ns] = node.create_client(SetBool, f"{ns}/sim_bridge/pause")
            assert probe.spin_until(lambda: all(c.service_is_ready() for c in clients.values()),
                                    timeout=90)
            for ns, (_, preference) in ROBOTS.items():
                probe.set_preference(preference, ns, timeout=90)
            assert probe.spin_until(lambda: all(active.get(ns) == pref
                                                for ns, (_, pref) in ROBOTS.items()),
                                    timeout=60), active
            for client in clients.values():
                client.call_async(SetBool.Request(data=False))
            assert probe.spin_until(lambda: len(returns) == len(ROBOTS), timeout=180), returns
            reporting = {(f"{ns}/{name}", problem) for ns, (problem, _) in ROBOTS.items()
                         for name in ("controller", "sim_bridge")}
            assert probe.spin_until(lambda: reporting <= {pair for statuses in health
                                                          for pair in statuses},
                                    timeout=30), health[-8:]
            topics = {name for name, _ in node.get_topic_names_and_types()}
    finally:
        for process in nodes:
            assert stop_node(process) == 0
    # Nothing leaked into the root namespace, and each robot kept to its own topics.
    assert not {"/joint_states", "/preference", "/clock",
                "/effort_controller/commands"} & topics
    assert {"/r1/joint_states", "/r2/joint_states", "/r1/clock", "/r2/clock"} <= topics
    for ns, (problem, preference) in ROBOTS.items():
        model = HyperMORLModel.load(shipped_model_path(problem))
        expected = rollout_deterministic(problem, model.layout,
                                         model.generate(np.array([preference])),
                                         model.obs_mean, model.obs_var).objectives[0]
        np.testing.assert_allclose(returns[ns], expected, rtol=1e-9)


def test_a_command_line_clock_remap_has_its_way(untrained_model_file) -> None:
    """In a namespace the clock is the namespace's, unless ``-r /clock:=...`` says otherwise."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from hypermorl_ros.ros.controller import Controller
    from hypermorl_ros.ros.interfaces import clock_remap

    model = Parameter("model", value=str(untrained_model_file("MO-Swimmer-v2")))
    for remaps, clock in (([], "/r1/clock"), (["-r", "/clock:=/sim/clock"], "/sim/clock"),
                          (["-r", "controller:/clock:=/clock"], "/clock"),
                          (["-r", "clock:=/other"], "/r1/clock")):  # a rule for /r1/clock
        argv = ["controller", "--ros-args", "-r", "__ns:=/r1", *remaps]
        context = Context()
        rclpy.init(context=context, args=argv)
        try:
            node = Controller(context=context, cli_args=clock_remap(argv, "controller"),
                              parameter_overrides=[model])
            assert node.resolve_topic_name("/clock") == clock, remaps
            assert node.resolve_topic_name("joint_states") == "/r1/joint_states"
            node.close()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
    assert clock_remap(["x", "--ros-args", "-r", "a:=b", "--", "-r", "/clock:=c"], "x") != []
    assert clock_remap(["x", "--ros-args", "-r", "other:/clock:=c"], "controller") != []


def test_the_run_holds_a_ros_domain_of_its_own() -> None:
    """The conftest's domain is reserved: another run's domain_coordinator cannot take it."""
    from domain_coordinator.impl import PORT_BASE

    domain = int(os.environ["ROS_DOMAIN_ID"])
    assert 1 <= domain <= 100
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as other:
        with pytest.raises(OSError):
            other.bind(("", PORT_BASE + domain))
