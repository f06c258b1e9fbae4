"""
Real-time serving under load: the bridge's answer wait against a plain hardware loop.

    python bench/real_time_under_load.py [--seconds 40] [--load 2] [--problem MO-Hopper-v2]

A real-time ``hypermorl-sim-bridge`` and a recording ``hypermorl-controller`` (the shipped
model, ω = (0.5, 0.5)) run for ``--seconds`` while ``--load`` busy processes keep the cores at
100 %, twice: with ``answer_wait:=0`` (the baseline, measured in the same run: every step
applies whatever command it holds, as a hardware loop does) and with the default wait.  Each
run prints its episodes (length, and the gap of the returns to the model's own evaluation at
that preference), the steps that applied a late command, the longest wait, and the real-time
factor; the last line is the ratio of the mean gaps.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from load import start_load, stop  # bench/ is on sys.path when run as a script
from hypermorl_ros.core.model_file import load_model
from hypermorl_ros.evaluation.evaluate import rollout_deterministic
from hypermorl_ros.shipped import shipped_model_path
from record import recorded  # (bench/record.py: the docs' data file)

BIN = Path(sys.executable).parent
PREFERENCE = (0.5, 0.5)


def run_pair(problem: str, answer_wait: float | None, seconds: float) -> dict:
    """Run bridge and controller for ``seconds``; return the bridge's status and the returns."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    bridge_args = ["-p", f"problem:={problem}"]
    if answer_wait is not None:
        bridge_args += ["-p", f"answer_wait:={answer_wait}"]
    nodes = [subprocess.Popen([str(BIN / "hypermorl-sim-bridge"), "--ros-args", *bridge_args],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True),
             subprocess.Popen([str(BIN / "hypermorl-controller"), "--ros-args",
                               "-p", f"problem:={problem}", "-p", "use_sim_time:=true",
                               "-p", f"preference:=[{PREFERENCE[0]}, {PREFERENCE[1]}]",
                               "-p", "record:=/tmp/hypermorl_bench_real_time.mcap"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    status: dict[str, str] = {}
    returns: list[list[float]] = []
    node.create_subscription(
        DiagnosticArray, "sim_bridge/status",
        lambda m: status.update({kv.key: kv.value for kv in m.status[0].values}), 10)
    node.create_subscription(Float64MultiArray, "sim_bridge/episode_return",
                             lambda m: returns.append(list(m.data)), 10)
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    finally:
        for process in nodes:
            os.killpg(process.pid, signal.SIGINT)
        for process in nodes:
            process.wait(timeout=30)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return {"status": status, "returns": returns}


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--load", type=int, default=os.cpu_count() or 2,
                        help="busy processes (default: one per core)")
    parser.add_argument("--problem", default="MO-Hopper-v2")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

    model = load_model(shipped_model_path(args.problem))
    theta = model.generate(np.array([PREFERENCE]))
    predicted = rollout_deterministic(model.env_id, model.layout, theta, model.obs_mean,
                                      model.obs_var, seed=0).objectives[0]
    busy = start_load(args.load)
    gaps = {}
    try:
        for label, wait in (("hardware loop (answer_wait 0)", 0.0), ("answer_wait default", None)):
            result = run_pair(args.problem, wait, args.seconds)
            returns = np.array(result["returns"]).reshape(-1, len(predicted))
            gap = np.linalg.norm(returns - predicted, axis=1) / np.linalg.norm(predicted)
            gaps[label] = gap
            status = result["status"]
            print(f"{label}: {len(returns)} episodes, return gaps to the evaluation "
                  f"{np.round(100 * gap, 1).tolist()} %; {status.get('late_commands')} of "
                  f"{status.get('steps')} steps applied a late command, longest wait "
                  f"{status.get('max_wait_ms')} ms, at most {status.get('max_behind_schedule_ms')}"
                  f" ms behind schedule")
    finally:
        stop(busy)
    base, ours = (np.mean(g) if len(g) else float("nan") for g in gaps.values())
    print(f"load: {args.load} busy processes on {os.cpu_count()} cores; mean return gap to the "
          f"evaluation {100 * base:.2f} % (hardware loop) -> {100 * ours:.2f} % (answer wait), "
          f"ratio {ours / base if base else float('nan'):.3f}; predicted "
          f"{np.round(predicted, 1).tolist()} at ω = {PREFERENCE}")


if __name__ == "__main__":
    main()
