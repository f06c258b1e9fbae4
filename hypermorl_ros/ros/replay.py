"""
``replay``: play an MCAP recording back onto ROS topics, or summarise it.

    hypermorl-replay FILE [--rate R] [--loop] [--topics T ...] [--clock] [--wait S]
    hypermorl-replay FILE --info
    hypermorl-replay FILE --recover OUT.mcap

Messages are republished as recorded (raw CDR bytes) with their recorded timing, scaled by
``--rate``, like ``ros2 bag play``: topics recorded latched (``controller/active_preference``)
are published latched again, and ``--topics joint_states`` picks that topic in any namespace.
``--clock`` also publishes ``clock`` from the time each message was recorded (as ``ros2 bag
play --clock``; the joint states' own stamps are the bridge's sim time).  ``--info`` prints
the topics, types, counts and duration, and for every preference the controller served (from
one ``controller/active_preference`` to the next: rejected requests start no segment) the
steps and the summed objectives, by name.  A recording cut short by a
crash replays what it holds and says it was truncated; ``--recover`` writes what it holds as a
finalized, indexed MCAP that every reader opens (``ros2 bag reindex`` does the same for
rosbag2).  A file that is not MCAP is a one-line error.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hypermorl_ros.core.command_line import number, output_folder
from hypermorl_ros.ros.interfaces import (ACTIVE_PREFERENCE, CLOCK, OBJECTIVES, PREFERENCE,
                                          RECORDED_QOS, STATE_QOS, is_topic, time_from_ns)
from hypermorl_ros.ros.recording.bag import (Recording, RecordingError, read_recording,
                                             write_recovered)


@dataclass
class Segment:
    label: str                  # "start" for the preference the recording began with
    preference: list[float] | None
    objectives: np.ndarray | None = None
    steps: int = 0


def objective_names(recording: Recording) -> list[str]:
    """Return the objective names: the controller's metadata, else the objectives' label."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    names = recording.metadata.get("hypermorl", {}).get("objective_names", "")
    if names:
        return names.split(",")
    for message in recording.messages:
        if is_topic(message.topic, OBJECTIVES):
            dims = deserialize_message(message.data, Float64MultiArray).layout.dim
            return dims[0].label.split(",") if dims and dims[0].label else []
    return []


def preference_segments(recording: Recording) -> tuple[str, list[Segment]]:
    """
    Return (the topic segments follow, one segment per served preference).

    Segments follow the controller's latched active preference, which changes only when a
    preference was accepted; recordings without it fall back to the requests on
    ``preference`` (each one, accepted or not).
    """
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    # The recording controller's own ~/active_preference, whatever the node is called.
    active = [t for t in recording.topics if is_topic(t, ACTIVE_PREFERENCE.rpartition("/")[2])]
    source = active[0] if active else next(
        (t for t in recording.topics if is_topic(t, PREFERENCE)), "")
    segments: list[Segment] = []
    for message in recording.messages:
        if message.topic == source:
            preference = list(deserialize_message(message.data, Float64MultiArray).data)
            if segments and segments[-1].preference == preference:
                continue  # a latched repeat (a reconnecting recorder) is no new segment
            segments.append(Segment("start" if not segments else str(len(segments)),
                                    preference))
        elif is_topic(message.topic, OBJECTIVES):
            if not segments:
                segments.append(Segment("(before any)", None))
            values = np.array(deserialize_message(message.data, Float64MultiArray).data)
            current = segments[-1]
            current.objectives = values if current.objectives is None \
                else current.objectives + values
            current.steps += 1
    return source, segments


def print_info(recording: Recording) -> None:
    messages = recording.messages
    counts: dict[str, int] = {}
    for message in messages:
        counts[message.topic] = counts.get(message.topic, 0) + 1
    duration = (messages[-1].log_time - messages[0].log_time) * 1e-9 if messages else 0.0
    print(f"file:      {recording.path}")
    print(f"profile:   {recording.profile or '(none)'}"
          + ("   TRUNCATED: the recording was cut short (--recover OUT writes a finalized "
             "copy)" if recording.truncated else ""))
    print(f"duration:  {duration:.3f} s    messages: {len(messages)}")
    for name, values in recording.metadata.items():
        print(f"metadata {name}: " + ", ".join(f"{k}={v}" for k, v in values.items()))
    for topic, type_name in sorted(recording.topics.items()):
        print(f"  {topic:<32} {type_name:<36} {counts.get(topic, 0):>8}")
    source, segments = preference_segments(recording)
    if not segments:
        return
    names = objective_names(recording)
    width = len(segments[0].objectives) if segments[0].objectives is not None else len(names)
    names = names if len(names) == width else [f"objective {i}" for i in range(width)]
    print(f"preference segments (from {source}; objectives summed over each):")
    header = f"  {'segment':<8} {'preference':<24} {'steps':>7}"
    print(header + "".join(f"  {n:>18}" for n in names))
    for segment in segments:
        label = "(none)" if segment.preference is None else "[" + ", ".join(
            f"{x:.3f}" for x in segment.preference) + "]"
        totals = segment.objectives if segment.objectives is not None else []
        print(f"  {segment.label:<8} {label:<24} {segment.steps:>7}"
              + "".join(f"  {x:>18.3f}" for x in totals))


def select_topics(recording: Recording, requested: list[str]) -> set[str]:
    """
    Resolve ``--topics``: a name as recorded, or a relative one in any namespace.

    ``joint_states`` picks ``/joint_states`` and ``/r1/joint_states``; a name that picks
    nothing is an error that lists what the recording holds.
    """
    chosen: set[str] = set()
    for name in requested:
        matches = {topic for topic in recording.topics
                   if topic == name or (not name.startswith("/") and is_topic(topic, name))}
        if not matches:
            raise RecordingError(f"{recording.path} has no topic {name} (it has "
                                 f"{', '.join(sorted(recording.topics)) or 'none'})")
        chosen |= matches
    return chosen


def recorded_qos(recording: Recording, topic: str):
    """Return a publisher QoS for ``topic``: the recorder's, latched where it was latched."""
    from rclpy.qos import DurabilityPolicy, QoSProfile

    offered = recording.channels[topic][1].get("offered_qos_profiles", "")
    if "durability: transient_local" not in offered:
        return RECORDED_QOS
    return QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)  # its last only


def play(recording: Recording, rate: float, loop: bool, clock: bool, wait: float,
         ros_args: list[str]) -> int:
    """Publish every message with its recorded timing; returns the number published."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from hypermorl_ros.ros.recording.message_definitions import message_class

    rclpy.init(args=ros_args)
    node = rclpy.create_node("replay")
    # Publishers for the topics that have messages only: a filtered-out topic of a type this
    # installation lacks is no reason to fail.
    used = {message.topic for message in recording.messages}
    publishers = {topic: node.create_publisher(message_class(recording.topics[topic]), topic,
                                               recorded_qos(recording, topic))
                  for topic in sorted(used)}
    clock_pub = node.create_publisher(Clock, CLOCK, STATE_QOS) if clock else None
    published = 0
    try:
        # Discovery takes up to seconds: give every topic time to find its subscribers
        # before the first message goes out (volatile messages are not kept for later ones).
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and not all(publishers[t].get_subscription_count()
                                                      for t in used):
            time.sleep(0.05)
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hypermorl-replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", help="an .mcap recording")
    parser.add_argument("--rate", type=number("(0, inf)"), default=1.0,
                        help="playback speed factor")
    parser.add_argument("--loop", action="store_true", help="play again and again")
    parser.add_argument("--topics", nargs="+",
                        help="only these topics (relative names: in any namespace)")
    parser.add_argument("--clock", action="store_true", help="also publish /clock")
    parser.add_argument("--info", action="store_true", help="summarise instead of playing")
    parser.add_argument("--recover", metavar="OUT",
                        help="write what the file holds as a finalized, indexed MCAP")
    parser.add_argument("--wait", type=number("[0, inf)"), default=2.0,
                        help="seconds to wait for subscribers on every recorded topic")
    return parser


def main(argv: list[str] | None = None) -> int:
    from hypermorl_ros.ros.node_main import own_arguments  # rclpy

    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(own_arguments(["hypermorl-replay", *argv]))
    path = Path(args.file)
    if not path.is_file():
        print(f"error: no such recording: {path}", file=sys.stderr)
        return 2
    try:
        recording = read_recording(path)
        if args.topics:
            chosen = select_topics(recording, args.topics)
            recording.messages = [m for m in recording.messages if m.topic in chosen]
    except RecordingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.recover:
        out = Path(args.recover)
        if out.resolve() == path.resolve():
            print("error: --recover needs a new file, not the recording itself",
                  file=sys.stderr)
            return 2
        output_folder(out.parent)
        written = write_recovered(recording, out)
        state = "truncated" if recording.truncated else "complete"
        print(f"recovered {written} messages from {path} ({state}) into {out}")
        return 0
    if args.info:
        print_info(recording)
        return 0
    if not recording.messages:
        print(f"error: {path} holds no messages" + (" on those topics" if args.topics else "")
              + " to play", file=sys.stderr)
        return 2
    if recording.truncated:
        print(f"warning: {path} was truncated; replaying the {len(recording.messages)} "
              "messages it holds", file=sys.stderr)
    published = play(recording, args.rate, args.loop, args.clock, args.wait,
                     ["hypermorl-replay", *argv])
    print(f"published {published} messages from {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
