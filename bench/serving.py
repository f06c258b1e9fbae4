"""
Serving speed: θ generation, cross-process control latency, and MCAP recorder throughput.

    python bench/serving.py [--problem MO-Hopper-v2] [--messages 2000] [--starts 5]

Each figure comes with a baseline measured in the same run:
(a) preference change -> new θ ready, against one control step of the generated policy; and
    one control step (the reproducible numpy actor serving uses) against the same step with
    torch's fast kernels (what serving used before evaluation was made CPU-independent);
(b) /joint_states published -> command received, across processes over loopback DDS at the
    problem's control rate (p50 / p99), against an echo node that answers with no work;
(c) recorder throughput of serialized JointState messages, against mcap's bare Writer;
(d) the controller's start: launch to its first command beside a running bridge, and its
    resident memory then, for the controller as it is (no torch in the process), the same
    controller with torch imported first (the serving path before the model file went
    torch-free), and a bare rclpy node that publishes one message (the floor), each started
    ``--starts`` times in turn; the figure is the median, and the ratio to the bare node.
The model is an untrained hypernet of the problem's real size (speed does not depend on it).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.training.policy_net import action_mean
from hypermorl_ros.envs import make_env
from hypermorl_ros.serving.policy_server import PolicyServer
from hypermorl_ros.training.untrained import untrained_model
from record import recorded  # (bench/record.py: the docs' data file)

# A bare rclpy node: publishes a command every millisecond until it is stopped (the first
# one the bench's subscriber gets marks its start, as the controller's first answer does).
BARE = """
import rclpy
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node("bare")
pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", QoSProfile(depth=10))
node.create_timer(0.001, lambda: pub.publish(Float64MultiArray(data=[0.0])))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
rclpy.try_shutdown()
"""

# The controller with torch loaded first, as the serving path loaded it before.
WITH_TORCH = "import sys, torch; from hypermorl_ros.ros.controller import main; sys.exit(main())"

ECHO = """
import rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node("echo")
pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", QoSProfile(depth=10))
node.create_subscription(JointState, "/joint_states",
                         lambda m: pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0])),
                         QoSProfile(depth=10))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
rclpy.try_shutdown()
"""


def bench_theta(model_path: Path, repeats: int = 2000) -> tuple[float, float, float]:
    torch.set_num_threads(1)
    server = PolicyServer(HyperMORLModel.load(model_path))
    sim = make_env(server.model.env_id).unwrapped
    sim.reset(seed=0)
    names = list(server.joints.names)
    positions, velocities, efforts = server.joints.joint_state(sim.data)
    free_root = server.joints.free_qpos_adr is not None
    odometry = server.joints.odometry(sim.data) if free_root else None
    prefs = np.random.default_rng(0).dirichlet(np.ones(server.model.obj_dim), repeats)
    start = time.perf_counter()
    for w in prefs:
        server.set_preference(w)
    theta = (time.perf_counter() - start) / repeats
    start = time.perf_counter()
    for _ in range(repeats):
        server.act(names, positions, velocities, efforts, odometry)
    step = (time.perf_counter() - start) / repeats
    layout, params = server.model.layout, server.model.layout.split(
        torch.as_tensor(server.model.generate(server.preference[None])))
    start = time.perf_counter()
    for _ in range(repeats):
        obs = server.observation(names, positions, velocities, efforts, odometry)
        x = torch.as_tensor(server.model.normalize(obs)).reshape(1, 1, -1)
        with torch.no_grad():
            action = action_mean(layout, params, x).numpy().reshape(-1)
        np.minimum(np.maximum(action, server.low), server.high)
    torch_step = (time.perf_counter() - start) / repeats
    return theta, step, torch_step


def round_trips(problem_id: str, count: int) -> np.ndarray:
    """Ping-pong latencies (s) of joint states -> command at the control rate."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from hypermorl_ros.core.robot_layout import JointMap
    from hypermorl_ros.ros.interfaces import odometry_message

    sim = make_env(problem_id).unwrapped
    sim.reset(seed=0)
    joints = JointMap.from_model(sim.model)
    period = sim.dt
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    replies: list[float] = []
    node.create_subscription(Float64MultiArray, "/effort_controller/commands",
                             lambda _: replies.append(time.perf_counter()), QoSProfile(depth=10))
    pub = node.create_publisher(JointState, "/joint_states", QoSProfile(depth=10))
    # (a free root's state comes as odometry: the controller answers once it has one)
    odom = (node.create_publisher(Odometry, "/odom", QoSProfile(depth=10))
            if joints.free_qpos_adr is not None else None)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    positions, velocities, efforts = joints.joint_state(sim.data)
    latencies = []
    for i in range(count + 20):
        msg = JointState(name=list(joints.names), position=positions.tolist(),
                         velocity=velocities.tolist(), effort=efforts.tolist())
        msg.header.stamp = node.get_clock().now().to_msg()
        if odom is not None:
            odom.publish(odometry_message(joints.odometry(sim.data), msg.header.stamp,
                                          joints.root_body))
        seen = len(replies)
        sent = time.perf_counter()
        pub.publish(msg)
        while len(replies) == seen and time.perf_counter() - sent < 1.0:
            executor.spin_once(timeout_sec=0.001)
        if len(replies) > seen and i >= 20:  # the first 20 warm the path up
            latencies.append(replies[-1] - sent)
        time.sleep(max(0.0, period - (time.perf_counter() - sent)))
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return np.array(latencies)


def measure_process(command: list[str], problem_id: str, count: int) -> np.ndarray:
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        time.sleep(3.0)  # let it start (imports, model load, discovery)
        return round_trips(problem_id, count)
    finally:
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=20)


def first_command_s(command: list[str], node) -> tuple[float, float, bool, float]:
    """
    Return (launch -> first command in s, resident MiB, libtorch mapped, CPU seconds then).

    The CPU seconds (user + system) the process spent until then count its own work only:
    a figure that the VM's load moves less than the wall time.
    """
    from std_msgs.msg import Float64MultiArray
    from rclpy.qos import QoSProfile

    seen: list[float] = []
    subscription = node.node.create_subscription(
        Float64MultiArray, "/effort_controller/commands",
        lambda _: seen.append(time.perf_counter()), QoSProfile(depth=10))
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        while not seen and time.perf_counter() - start < 120:
            node.executor.spin_once(timeout_sec=0.05)  # (returns on a message: no busy wait)
        if not seen:
            raise RuntimeError(f"no command from {command[:3]}")
        with open(f"/proc/{process.pid}/status") as handle:
            rss = next(int(line.split()[1]) for line in handle if line.startswith("VmRSS"))
        with open(f"/proc/{process.pid}/maps") as handle:
            torch_mapped = "libtorch" in handle.read()
        with open(f"/proc/{process.pid}/stat") as handle:  # utime + stime, in clock ticks
            fields = handle.read().rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        return seen[0] - start, rss / 1024, torch_mapped, cpu
    finally:
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=20)
        node.node.destroy_subscription(subscription)


def bench_start(model: Path, problem_id: str, starts: int) -> dict[str, list]:
    """Start each of (d)'s three processes ``starts`` times in turn beside one bridge."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from types import SimpleNamespace

    bin_dir = Path(sys.executable).parent
    controller = [str(bin_dir / "hypermorl-controller"), "--ros-args", "-p", f"model:={model}"]
    commands = {"controller": controller,
                "controller + torch": [sys.executable, "-c", WITH_TORCH, *controller[1:]],
                "bare rclpy node": [sys.executable, "-c", BARE]}
    bridge = subprocess.Popen([str(bin_dir / "hypermorl-sim-bridge"), "--ros-args", "-p",
                               f"problem:={problem_id}", "-p", "republish_period:=0.02"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    context = Context()
    rclpy.init(context=context)
    node = SimpleNamespace(node=rclpy.create_node("bench_start", context=context),
                           executor=SingleThreadedExecutor(context=context))
    node.executor.add_node(node.node)
    results: dict[str, list] = {name: [] for name in commands}
    try:
        time.sleep(3.0)  # the bridge up and discovered
        for _ in range(starts):
            for name, command in commands.items():
                results[name].append(first_command_s(command, node))
    finally:
        node.executor.shutdown()
        node.node.destroy_node()
        rclpy.try_shutdown(context=context)
        os.killpg(bridge.pid, signal.SIGINT)
        bridge.wait(timeout=20)
    return results


def bench_recorder(messages: int = 50000) -> tuple[float, float]:
    from mcap.writer import CompressionType, Writer
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from hypermorl_ros.ros.recording.recorder import McapRecorder

    msg = JointState(name=[f"joint_{i}" for i in range(7)], position=[0.1] * 7,
                     velocity=[0.2] * 7, effort=[0.3] * 7)
    data = serialize_message(msg)
    with tempfile.TemporaryDirectory() as folder:
        recorder = McapRecorder(Path(folder) / "a.mcap", {"bench": "1"})
        recorder.add_topic("/joint_states", "sensor_msgs/msg/JointState", QoSProfile(depth=10))
        start = time.perf_counter()
        for i in range(messages):
            recorder.write("/joint_states", data, log_time_ns=i)
        recorder.close()
        ours = messages / (time.perf_counter() - start)
        with open(Path(folder) / "b.mcap", "wb") as handle:
            writer = Writer(handle, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
            writer.start(profile="ros2")
            schema = writer.register_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
            channel = writer.register_channel("/joint_states", "cdr", schema)
            start = time.perf_counter()
            for i in range(messages):
                writer.add_message(channel, log_time=i, data=data, publish_time=i, sequence=i)
            writer.finish()
            bare = messages / (time.perf_counter() - start)
    return ours, bare


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env", default="MO-Hopper-v2")
    parser.add_argument("--messages", type=int, default=2000)
    parser.add_argument("--starts", type=int, default=5, help="(d): starts of each process")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    with tempfile.TemporaryDirectory() as folder:
        model = untrained_model(args.env, w_scale=0.01).save(Path(folder) / "model.safetensors")
        theta, step, torch_step = bench_theta(model)
        print(f"(a) preference -> θ ready: {theta * 1e3:.3f} ms   one control step: "
              f"{step * 1e3:.3f} ms   ratio {theta / step:.2f}   (the step with torch's "
              f"kernels: {torch_step * 1e3:.3f} ms, reproducible/torch {step / torch_step:.2f})")
        bin_dir = Path(sys.executable).parent
        controller = measure_process(
            [str(bin_dir / "hypermorl-controller"), "--ros-args", "-p", f"model:={model}",
             "-p", "use_sim_time:=false", "-p", "state_timeout:=5.0"], args.env,
            args.messages)
        echo = measure_process([sys.executable, "-c", ECHO], args.env, args.messages)
        starts = bench_start(model, args.env, args.starts)
    rate = 1.0 / make_env(args.env).unwrapped.dt
    c50, c99 = np.percentile(controller, [50, 99]) * 1e3
    e50, e99 = np.percentile(echo, [50, 99]) * 1e3
    print(f"(b) joint_states -> command at {rate:.0f} Hz, {len(controller)} round trips: "
          f"controller p50 {c50:.3f} ms p99 {c99:.3f} ms   echo p50 {e50:.3f} ms "
          f"p99 {e99:.3f} ms   ratio p50 {c50 / e50:.2f} p99 {c99 / e99:.2f}")
    ours, bare = bench_recorder()
    print(f"(c) recorder: {ours:.0f} msg/s   bare mcap Writer: {bare:.0f} msg/s   "
          f"ratio {ours / bare:.2f}")
    floor = float(np.median([run[0] for run in starts["bare rclpy node"]]))
    cpu_floor = float(np.median([run[3] for run in starts["bare rclpy node"]]))
    print(f"(d) launch -> first command, median of {args.starts} starts beside a running "
          f"bridge (wall, and the process's CPU time), and resident memory then:")
    for name, runs in starts.items():
        seconds, rss, cpu = (float(np.median([run[i] for run in runs])) for i in (0, 1, 3))
        print(f"    {name:<20} {seconds:6.3f} s ({seconds / floor:4.2f} x the bare node)  "
              f"CPU {cpu:5.2f} s ({cpu / cpu_floor:4.2f} x)  {rss:6.1f} MiB  "
              f"libtorch mapped: {any(run[2] for run in runs)}")


if __name__ == "__main__":
    main()
