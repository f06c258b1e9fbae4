"""
``replay``: play an MCAP recording back onto ROS topics, or summarise it.

    replay FILE [--rate R] [--loop] [--topics T ...] [--clock] [--wait S]
    replay FILE --info

Messages are republished as recorded (raw CDR bytes) with their recorded timing, scaled by
``--rate``, like ``ros2 bag play``; ``--clock`` also publishes ``/clock`` from the recording's
time.  ``--info`` prints the topics, types, counts and duration, and for every preference
segment (from one ``/preference`` message to the next) the summed ``/objectives``.  A
recording cut short by a crash replays what it holds and says it was truncated.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from hypermorl_ros.ros.interfaces import (CLOCK, OBJECTIVES, PREFERENCE, STATE_QOS, is_topic,
                                          time_from_ns)
from hypermorl_ros.ros.recording.bag import Recording, read_recording


def preference_segments(recording: Recording) -> list[tuple[list[float] | None, np.ndarray, int]]:
    """(preference, summed objectives, number of steps) per preference segment."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    segments: list[tuple[list[float] | None, np.ndarray, int]] = []
    preference, total, steps = None, None, 0
    for message in recording.messages:
        if is_topic(message.topic, PREFERENCE):
            if total is not None:
                segments.append((preference, total, steps))
            preference = list(deserialize_message(message.data, Float64MultiArray).data)
            total, steps = None, 0
        elif is_topic(message.topic, OBJECTIVES):
            values = np.array(deserialize_message(message.data, Float64MultiArray).data)
            total = values if total is None else total + values
            steps += 1
    if total is not None:
        segments.append((preference, total, steps))
    return segments


def print_info(recording: Recording) -> None:
    messages = recording.messages
    counts: dict[str, int] = {}
    for message in messages:
        counts[message.topic] = counts.get(message.topic, 0) + 1
    duration = (messages[-1].log_time - messages[0].log_time) * 1e-9 if messages else 0.0
    print(f"file:      {recording.path}")
    print(f"profile:   {recording.profile or '(none)'}"
          + ("   TRUNCATED: the recording was cut short" if recording.truncated else ""))
    print(f"duration:  {duration:.3f} s    messages: {len(messages)}")
    for name, values in recording.metadata.items():
        print(f"metadata {name}: " + ", ".join(f"{k}={v}" for k, v in values.items()))
    for topic, type_name in sorted(recording.topics.items()):
        print(f"  {topic:<32} {type_name:<36} {counts.get(topic, 0):>8}")
    segments = preference_segments(recording)
    if segments:
        print("preference segments (summed /objectives):")
        for preference, total, steps in segments:
            label = "(none)" if preference is None else "[" + ", ".join(
                f"{x:.3f}" for x in preference) + "]"
            print(f"  {label:<24} {steps:>7} steps  " + "  ".join(f"{x:.3f}" for x in total))


def play(recording: Recording, rate: float, loop: bool, clock: bool, wait: float) -> int:
    """Publish every message with its recorded timing; returns the number published."""
    import rclpy
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    from hypermorl_ros.ros.recording.message_definitions import message_class

    rclpy.init()
    node = rclpy.create_node("replay")
    qos = QoSProfile(depth=1000)
    publishers = {topic: node.create_publisher(message_class(type_name), topic, qos)
                  for topic, type_name in recording.topics.items()}
    clock_pub = node.create_publisher(Clock, CLOCK, STATE_QOS) if clock else None
    # Discovery takes up to seconds: give every topic that has messages time to find its
    # subscribers before the first message goes out (messages are volatile).
    used = {message.topic for message in recording.messages}
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and not all(publishers[t].get_subscription_count()
                                                  for t in used):
        time.sleep(0.05)
    published = 0
    try:
        while True:
            start_wall = time.monotonic()
            start_log = recording.messages[0].log_time if recording.messages else 0
            for message in recording.messages:
                due = start_wall + (message.log_time - start_log) * 1e-9 / rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock_pub is not None:
                    clock_pub.publish(Clock(clock=time_from_ns(message.log_time)))
                publishers[message.topic].publish(message.data)
                published += 1
            if not loop:
                break
    except KeyboardInterrupt:
        pass
    finally:
        time.sleep(0.2)  # let reliable deliveries drain before the node goes away
        node.destroy_node()
        rclpy.try_shutdown()
    return published


def main(argv: list[str] | None = None) -> int:
    import rclpy

    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", help="an .mcap recording")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    parser.add_argument("--loop", action="store_true", help="play again and again")
    parser.add_argument("--topics", nargs="+", help="only these topics")
    parser.add_argument("--clock", action="store_true", help="also publish /clock")
    parser.add_argument("--info", action="store_true", help="summarise instead of playing")
    parser.add_argument("--wait", type=float, default=2.0,
                        help="seconds to wait for subscribers on every recorded topic")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(["replay", *argv])[1:])
    path = Path(args.file)
    if not path.is_file():
        print(f"error: no such recording: {path}", file=sys.stderr)
        return 2
    if args.rate <= 0:
        print("error: --rate must be > 0", file=sys.stderr)
        return 2
    recording = read_recording(path, set(args.topics) if args.topics else None)
    if args.info:
        print_info(recording)
        return 0
    if recording.truncated:
        print(f"warning: {path} was truncated; replaying the {len(recording.messages)} "
              "messages it holds", file=sys.stderr)
    published = play(recording, args.rate, args.loop, args.clock, args.wait)
    print(f"published {published} messages from {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
