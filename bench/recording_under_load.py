"""
Lossless recording at 1 kHz with every core saturated, and control latency under that load.

    python bench/recording_under_load.py [--seconds 60] [--rate 1000] [--load N]
                                         [--round-trips 2000]

A recording ``hypermorl-controller`` (a Swimmer-sized untrained model) receives
``/joint_states`` and ``/objectives`` at ``--rate`` Hz for ``--seconds`` from this process, as
the bridge sends them, while ``--load`` busy processes (default: one per core) keep every core
at 100 %.  It prints, per recorded topic, the messages published against those in the MCAP file
(commands: as many as the controller reports sending; under overload it acts on the newest
state and skips stale ones), the controller's own lost-message count from ``~/status``, and
then, under the same load, the joint_states -> command round trip (p50 / p99) of the controller
next to an echo node that answers without any work (the baseline, measured in the same run).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load import start_load, stop  # noqa: E402
from serving import ECHO, measure_process  # noqa: E402

from hypermorl_ros.training.untrained import untrained_model  # noqa: E402
from record import recorded  # noqa: E402  (bench/record.py: the docs' data file)


def record_under_load(model: Path, bag: Path, seconds: float, rate: float) -> dict:
    """Stream joint states and objectives to a recording controller; count both ends."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from hypermorl_ros.ros.recording.bag import read_recording
    from hypermorl_ros.ros.interfaces import RECORDED_QOS, STATE_QOS

    controller = subprocess.Popen(
        [str(Path(sys.executable).parent / "hypermorl-controller"), "--ros-args",
         "-p", f"model:={model}", "-p", f"record:={bag}", "-p", "use_sim_time:=false",
         "-p", "state_timeout:=5.0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("load_publisher", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    status: dict[str, str] = {}

    def on_status(msg: DiagnosticArray) -> None:
        status.update({kv.key: kv.value for kv in msg.status[0].values})

    node.create_subscription(DiagnosticArray, "controller/status", on_status, STATE_QOS)
    states = node.create_publisher(JointState, "joint_states", RECORDED_QOS)
    objectives = node.create_publisher(Float64MultiArray, "objectives", RECORDED_QOS)
    deadline = time.monotonic() + 60
    while (states.get_subscription_count() < 2 or objectives.get_subscription_count() < 1) \
            and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    names = [f"joint{i}" for i in range(2)]
    rng = np.random.default_rng(0)
    period, sent = 1.0 / rate, 0
    start = time.perf_counter()
    while sent < seconds * rate:
        msg = JointState(name=names, position=rng.uniform(-1, 1, 2).tolist(),
                         velocity=rng.uniform(-1, 1, 2).tolist())
        msg.header.stamp = node.get_clock().now().to_msg()
        states.publish(msg)
        objectives.publish(Float64MultiArray(data=rng.uniform(-1, 1, 2).tolist()))
        sent += 1
        while time.perf_counter() < start + sent * period:
            pass
    elapsed = time.perf_counter() - start
    drain = time.monotonic() + 5.0
    while time.monotonic() < drain:
        executor.spin_once(timeout_sec=0.05)
    os.killpg(controller.pid, signal.SIGINT)
    controller.wait(timeout=60)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    counts: dict[str, int] = {}
    for message in read_recording(bag).messages:
        counts[message.topic] = counts.get(message.topic, 0) + 1
    return {"sent": sent, "elapsed": elapsed, "counts": counts, "status": status}


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--load", type=int, default=os.cpu_count() or 1,
                        help="busy processes (default: one per core)")
    parser.add_argument("--round-trips", type=int, default=2000)
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    with tempfile.TemporaryDirectory() as folder:
        model = untrained_model("MO-Swimmer-v2").save(Path(folder) / "model.safetensors")
        load = start_load(args.load)
        try:
            result = record_under_load(model, Path(folder) / "run.mcap", args.seconds,
                                       args.rate)
            controller = measure_process(
                [str(Path(sys.executable).parent / "hypermorl-controller"), "--ros-args",
                 "-p", f"model:={model}", "-p", "use_sim_time:=false",
                 "-p", "state_timeout:=5.0"], "MO-Swimmer-v2", args.round_trips)
            echo = measure_process([sys.executable, "-c", ECHO], "MO-Swimmer-v2",
                                   args.round_trips)
        finally:
            stop(load)
    sent, counts = result["sent"], result["counts"]
    print(f"load: {args.load} busy processes on {os.cpu_count()} cores; published "
          f"{sent} joint states and {sent} objectives in {result['elapsed']:.1f} s "
          f"({sent / result['elapsed']:.0f} Hz each)")
    commands = int(result["status"].get("commands_sent", -1))
    for topic, published in (("/joint_states", sent), ("/objectives", sent),
                             ("/effort_controller/commands", commands)):
        got = counts.get(topic, 0)
        print(f"  {topic:30s} published {published:6d}  recorded {got:6d}  "
              f"lost {published - got}")
    print(f"  controller ~/status: lost {result['status'].get('recording_lost', '?')}, "
          f"{result['status'].get('recording', '?')}")
    c50, c99 = np.percentile(controller, [50, 99]) * 1e3
    e50, e99 = np.percentile(echo, [50, 99]) * 1e3
    print(f"joint_states -> command under the same load, {len(controller)} round trips: "
          f"controller p50 {c50:.3f} ms p99 {c99:.3f} ms   echo p50 {e50:.3f} ms p99 "
          f"{e99:.3f} ms   ratio p99 {c99 / e99:.2f}")


if __name__ == "__main__":
    main()
