"""
Reading MCAP recordings, including ones cut short by a crash (no summary, truncated tail).

:func:`read_messages` walks the file's records in order with mcap's stream reader, so it needs
neither the summary nor the footer; a truncated last chunk ends the iteration and is reported
through ``Recording.truncated``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader


@dataclass
class RecordedMessage:
    topic: str
    data: bytes      # raw CDR, as received
    log_time: int    # ns, when the recorder received it


@dataclass
class Recording:
    """A recording's contents; ``truncated`` is set when the file ended before its footer."""

    path: Path
    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    channels: dict[str, tuple[str, dict[str, str]]] = field(default_factory=dict)
    profile: str = ""
    truncated: bool = False

    @property
    def topics(self) -> dict[str, str]:
        return {topic: type_name for topic, (type_name, _) in self.channels.items()}


def _records(path: Path, state: Recording) -> Iterator:
    with open(path, "rb") as handle:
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
        elif isinstance(record, Channel):
            type_name = schemas[record.schema_id].name if record.schema_id in schemas else ""
            channel_topics[record.id] = record.topic
            state.channels[record.topic] = (type_name, dict(record.metadata))
        elif isinstance(record, Message):
            topic = channel_topics[record.channel_id]
            if topics is None or topic in topics:
                state.messages.append(RecordedMessage(topic, record.data, record.log_time))
        elif isinstance(record, Metadata):
            state.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Header):
            state.profile = record.profile
    return state
