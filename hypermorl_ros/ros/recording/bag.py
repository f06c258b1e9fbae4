"""
Reading MCAP recordings, including ones cut short by a crash (no summary, truncated tail).

:func:`read_recording` walks the file's records in order with mcap's stream reader, so it needs
neither the summary nor the footer; a truncated last chunk ends the iteration and is reported
through ``Recording.truncated``.  :func:`write_recovered` writes what such a file holds as a
finalized MCAP with its summary and indexes, which indexed readers (``mcap``'s seeking reader,
``rosbags``) require.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

MCAP_MAGIC = b"\x89MCAP0\r\n"


class RecordingError(ValueError):
    """A file that is not an MCAP recording at all; the message is one line."""


@dataclass
class RecordedMessage:
    topic: str
    data: bytes      # raw CDR, as received
    log_time: int    # ns, when the recorder received it
    publish_time: int = 0
    sequence: int = 0


@dataclass
class Recording:
    """A recording's contents; ``truncated`` is set when the file ended before its footer."""

    path: Path
    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    channels: dict[str, tuple[str, dict[str, str]]] = field(default_factory=dict)
    schemas: dict[str, tuple[str, bytes]] = field(default_factory=dict)  # type: (encoding, text)
    profile: str = ""
    library: str = ""
    truncated: bool = False

    @property
    def topics(self) -> dict[str, str]:
        return {topic: type_name for topic, (type_name, _) in self.channels.items()}


def _records(path: Path, state: Recording) -> Iterator:
    with open(path, "rb") as handle:
        if handle.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(f"{path} is not an MCAP recording (it does not start with "
                                 "the MCAP magic bytes)")
        handle.seek(0)
        reader = StreamReader(handle, emit_chunks=False)
        try:
            for record in reader.records:
                yield record
                if isinstance(record, Footer):
                    return
        except (McapError, EOFError, ValueError, OSError):
            state.truncated = True
            return
    state.truncated = True  # no footer: the writer never finished


def read_recording(path: str | Path, topics: set[str] | None = None) -> Recording:
    """Every message of a recording, in file order (``topics`` filters)."""
    path = Path(path)
    state = Recording(path)
    schemas: dict[int, Schema] = {}
    channel_topics: dict[int, str] = {}
    for record in _records(path, state):
        if isinstance(record, Schema):
            schemas[record.id] = record
            state.schemas[record.name] = (record.encoding, record.data)
        elif isinstance(record, Channel):
            type_name = schemas[record.schema_id].name if record.schema_id in schemas else ""
            channel_topics[record.id] = record.topic
            state.channels[record.topic] = (type_name, dict(record.metadata))
        elif isinstance(record, Message):
            topic = channel_topics[record.channel_id]
            if topics is None or topic in topics:
                state.messages.append(RecordedMessage(topic, record.data, record.log_time,
                                                      record.publish_time, record.sequence))
        elif isinstance(record, Metadata):
            state.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Header):
            state.profile, state.library = record.profile, record.library
    return state


def write_recovered(recording: Recording, out: str | Path) -> int:
    """Write ``recording`` as a finalized, indexed MCAP; return the messages written."""
    with open(out, "wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile=recording.profile, library=recording.library or "hypermorl_ros")
        for name, values in recording.metadata.items():
            writer.add_metadata(name, values)
        schema_ids = {name: writer.register_schema(name, encoding, data)
                      for name, (encoding, data) in recording.schemas.items()}
        channel_ids = {topic: writer.register_channel(topic, "cdr", schema_ids.get(type_name, 0),
                                                      metadata)
                       for topic, (type_name, metadata) in recording.channels.items()}
        for message in recording.messages:
            writer.add_message(channel_ids[message.topic], log_time=message.log_time,
                               data=message.data, publish_time=message.publish_time,
                               sequence=message.sequence)
        writer.finish()
    return len(recording.messages)
