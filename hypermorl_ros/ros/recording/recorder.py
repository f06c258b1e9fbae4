"""
Recording serialized ROS messages to MCAP with rosbag2's layout.

Layout (what ``ros2 bag record -s mcap`` writes): profile ``ros2``; one ``ros2msg`` schema per
type holding the full definition; ``cdr`` channels whose metadata carries
``offered_qos_profiles`` and ``topic_type_hash``; plus a ``hypermorl`` metadata record naming
the model that produced the run.  Messages are stored exactly as received (raw CDR bytes).

Chunks are small and the file is flushed every 0.1 s, so a recorder killed with SIGKILL leaves
a file readable up to its last complete chunk (:func:`hypermorl_ros.ros.recording.bag.
read_recording` reads such a file); a normal close writes the summary and footer.

:class:`TopicRecorder` is what the controller records with.  Recording must stay lossless at
1 kHz while other work saturates the cores, and a Python executor cannot afford one callback per
recorded message next to the control callbacks (measured: 9 % of the joint states and 42 % of
the commands lost at 1 kHz with both cores busy).  So the recorder's subscriptions live on a
node of their own that no executor spins; a thread takes whatever DDS has queued for them
every few milliseconds (about 2 µs a message, no deserialization) and writes it.  The queues
are reliable and one second deep on both ends, which covers a thread that was descheduled for
that long.  Every message carries its publisher's sequence number, so a message that was
nevertheless lost shows up as a gap and is counted (``lost``), never dropped silently.
"""

from __future__ import annotations

import os
import threading
import time
from datetime import datetime
from pathlib import Path

from mcap.writer import CompressionType, Writer
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from hypermorl_ros.ros.interfaces import RECORDED_QOS

from hypermorl_ros.ros.recording.message_definitions import message_definition, type_hash

CHUNK_SIZE = 64 * 1024

# rosbag2 writes an infinite duration as the largest representable time.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


def qos_yaml(qos: QoSProfile) -> str:
    """``offered_qos_profiles`` metadata for one publisher, in rosbag2's YAML form."""
    def duration(value) -> dict:
        ns = value.nanoseconds
        return _INFINITE if ns <= 0 or ns >= 2**63 - 1 else {"sec": ns // 10**9,
                                                             "nsec": ns % 10**9}

    def name(policy) -> str:
        return policy.name.lower()

    lines = [
        f"- history: {name(qos.history)}",
        f"  depth: {qos.depth}",
        f"  reliability: {name(qos.reliability)}",
        f"  durability: {name(qos.durability)}",
    ]
    for key, value in (("deadline", qos.deadline), ("lifespan", qos.lifespan)):
        d = duration(value)
        lines += [f"  {key}:", f"    sec: {d['sec']}", f"    nsec: {d['nsec']}"]
    lines.append(f"  liveliness: {name(qos.liveliness)}")
    d = duration(qos.liveliness_lease_duration)
    lines += ["  liveliness_lease_duration:", f"    sec: {d['sec']}", f"    nsec: {d['nsec']}",
              "  avoid_ros_namespace_conventions: false"]
    return "\n".join(lines)


def recording_path(target: str | os.PathLike) -> Path:
    """Return the file for ``record``: a ``.mcap`` path as given, else a stamped file in it."""
    target = Path(target)
    if target.suffix == ".mcap":
        target.parent.mkdir(parents=True, exist_ok=True)
        return target
    target.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return target / f"hypermorl_{stamp}.mcap"


class McapRecorder:
    """Thread-safe MCAP writer of raw CDR messages; ``close()`` finalizes the file."""

    def __init__(self, path: str | os.PathLike, metadata: dict[str, str],
                 chunk_size: int = CHUNK_SIZE):
        from hypermorl_ros import __version__

        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=f"hypermorl_ros {__version__}")
        self._writer.add_metadata("hypermorl", {k: str(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._lock = threading.Lock()
        self.count = 0
        self._closed = False

    def add_topic(self, topic: str, type_name: str, qos: QoSProfile) -> None:
        with self._lock:
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg",
                    data=message_definition(type_name).encode())
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name],
                metadata={"offered_qos_profiles": qos_yaml(qos),
                          "topic_type_hash": type_hash(type_name)})
            self._sequence[topic] = 0

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """Add a metadata record (a name of its own: readers keep the last of a name)."""
        with self._lock:
            if not self._closed:
                self._writer.add_metadata(name, {k: str(v) for k, v in values.items()})

    def write(self, topic: str, data: bytes, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        log_time = time.time_ns() if log_time_ns is None else log_time_ns
        with self._lock:
            if self._closed:
                return
            sequence = self._sequence[topic]
            self._sequence[topic] = sequence + 1
            self._writer.add_message(self._channels[topic], log_time=log_time, data=data,
                                     publish_time=publish_time_ns or log_time, sequence=sequence)
            self.count += 1

    def flush(self) -> None:
        """Hand completed chunks to the OS (call periodically)."""
        with self._lock:
            if not self._closed:
                self._file.flush()

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._writer.finish()
            self._file.close()


class _SequenceGaps:
    """
    Counts messages missing from one topic's stream(s) of publisher sequence numbers.

    The message info names no publisher, so each message continues the stream it follows by
    one; otherwise the stream just below it (a gap), or a new one (a new publisher).
    """

    def __init__(self):
        self.streams: list[int] = []
        self.lost = 0

    def see(self, sequence: int | None) -> None:
        if not sequence:
            return
        if sequence - 1 in self.streams:
            self.streams[self.streams.index(sequence - 1)] = sequence
            return
        below = [last for last in self.streams if last < sequence]
        if below:
            last = max(below)
            self.lost += sequence - last - 1
            self.streams[self.streams.index(last)] = sequence
        else:  # a new publisher (what it sent before the recorder matched it is not lost)
            self.streams.append(sequence)


class TopicRecorder:
    """Records topics to one MCAP file from a thread, off the executor (see the module doc)."""

    def __init__(self, context: Context, namespace: str, name: str, path: str | os.PathLike,
                 topics: list[tuple[str, type, QoSProfile]], metadata: dict[str, str],
                 period: float = 0.005, flush_period: float = 0.1):
        from hypermorl_ros.ros.recording.message_definitions import type_name_of

        self.file = McapRecorder(path, metadata)
        self.path = self.file.path
        # The command line's remaps reach every node of the process; a node-name remap meant
        # for the controller would give this node the controller's name too.
        self.node = Node(name, namespace=namespace, context=context,
                         cli_args=["--ros-args", "-r", f"__node:={name}"],
                         start_parameter_services=False, enable_rosout=False)
        self._subscriptions = []
        self._gaps: dict[str, _SequenceGaps] = {}
        for topic, msg_type, offered_qos in topics:
            qos = RECORDED_QOS
            if offered_qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                # a latched topic: its last message, published before the recorder, counts
                qos = QoSProfile(depth=RECORDED_QOS.depth, durability=offered_qos.durability)
            subscription = self.node.create_subscription(msg_type, topic, _never_called,
                                                         qos, raw=True)
            resolved = subscription.topic_name
            self.file.add_topic(resolved, type_name_of(msg_type), offered_qos)
            self._subscriptions.append((resolved, subscription))
            self._gaps[resolved] = _SequenceGaps()
        self.write_errors = 0
        self._period, self._flush_period = period, flush_period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mcap-recorder", daemon=True)
        self._thread.start()

    @property
    def count(self) -> int:
        return self.file.count

    def wait_until_matched(self, topics: list[str], timeout: float) -> list[str]:
        """
        Wait until the subscription to each of ``topics`` has matched a publisher.

        A message published before the match is not delivered, and of a latched topic the
        reader matched late is handed the last message asynchronously, so a publication soon
        after can overwrite it.  So the controller announces its first preference only once
        the recorder has matched its own publishers (at once in one process with Fast DDS;
        discovery decides with other middleware).  Returns the topics still unmatched.
        """
        subscriptions = dict(self._subscriptions)
        deadline = time.monotonic() + timeout
        while True:
            waiting = [topic for topic in topics
                       if subscriptions[topic].get_publisher_count() == 0]
            if not waiting or time.monotonic() >= deadline:
                return waiting
            time.sleep(0.005)

    @property
    def lost(self) -> int:
        """Messages that were published but are not in the file."""
        return sum(gaps.lost for gaps in self._gaps.values()) + self.write_errors

    def _drain(self) -> None:
        for topic, subscription in self._subscriptions:
            with subscription.handle:
                while True:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                    if taken is None:
                        break
                    data, info = taken
                    self._gaps[topic].see(info.get("publication_sequence_number"))
                    try:
                        self.file.write(topic, data, log_time_ns=info.get("received_timestamp"),
                                        publish_time_ns=info.get("source_timestamp"))
                    except (OSError, ValueError):  # disk full, file closed: counted as lost
                        self.write_errors += 1

    def _run(self) -> None:
        next_flush = time.monotonic() + self._flush_period
        while not self._stop.wait(self._period):
            self._drain()
            if time.monotonic() >= next_flush:
                self.file.flush()
                next_flush = time.monotonic() + self._flush_period

    def close(self) -> None:
        """Record what is still queued, then finalize the file."""
        self._stop.set()
        self._thread.join()
        self._drain()
        self.file.close()
        self.node.destroy_node()


def _never_called(_message) -> None:  # the recorder's node is never spun
    raise AssertionError("TopicRecorder subscriptions are drained by its thread")
