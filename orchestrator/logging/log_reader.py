"""Reading run logs back: messages by topic, metadata, attachments, robust to truncation.

A finished log is read through its index (:func:`mcap.reader.make_reader`); a log cut
short (a killed process) is streamed record by record until the damage
(:class:`mcap.stream_reader.StreamReader`), so everything before the last partial chunk
is still available. Times are robot seconds (log time minus the run's time offset).
A ROS 2 bag of a log (:func:`orchestrator.logging.ros2.export_ros2`) reads back as the
same :class:`RunLog`.
"""

from __future__ import annotations

import json
import struct
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.exceptions import OrchestratorError

if TYPE_CHECKING:
    from mcap.records import Attachment, Channel, Message, Schema


class LogError(OrchestratorError):
    """A file that is not a readable run log."""


@dataclass
class Record:
    """One decoded message: robot time [s], topic, schema name, JSON body."""

    t: float
    topic: str
    schema: str
    data: dict[str, Any]
    log_time: int


@dataclass
class RunLog:
    """Everything read from a log.

    Attributes:
        messages: decoded messages in file order; metadata: name -> decoded dict;
        attachments: name -> bytes; complete: the file had its summary and end magic.
    """

    path: Path
    messages: list[Record] = field(default_factory=list)
    metadata: dict[str, dict[str, Any]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = True

    @property
    def offset_ns(self) -> int:
        return int(self.metadata.get("run", {}).get("time_offset_ns", 0))

    def topic(self, topic: str) -> list[Record]:
        """Messages of ``topic`` in time order."""
        return sorted((m for m in self.messages if m.topic == topic), key=lambda m: m.log_time)

    def counts(self) -> Counter[str]:
        return Counter(m.topic for m in self.messages)

    @property
    def transitions(self) -> list[dict[str, Any]]:
        return [m.data for m in self.topic("/task/transitions")]

    @property
    def result(self) -> dict[str, Any]:
        return self.metadata.get("result", {})

    def add_metadata(self, name: str, raw: Mapping[str, str]) -> None:
        """Keep the metadata record ``name`` (its values decoded: JSON, or the string)."""
        self.metadata[name] = _decode_meta(raw)


def _decode_meta(raw: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in raw.items():
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out


def iter_stream(path: Path) -> Iterator[Any]:
    """MCAP records of ``path`` in file order, stopping quietly at a truncation.

    Yields the records and, last, the tuple ``("truncated", error)`` if the file ended
    early.
    """
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    with path.open("rb") as stream:
        reader = StreamReader(stream, validate_crcs=True)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError, OSError, struct.error) as err:
            yield ("truncated", err)


@dataclass
class McapRecords:
    """The records of one MCAP file, as :func:`read_records` found them.

    Attributes:
        profile: the header's profile (``""``: the default run log, ``"ros2"``: a bag);
        schemas, channels: by id; messages: in file order; metadata: name -> its map of
        (undecoded) strings; complete: the file had its data end and was not cut short.
    """

    path: Path
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    complete: bool = True


def read_records(path: str | Path) -> McapRecords:
    """Every record of an MCAP file (finished or truncated), unparsed.

    Raises:
        LogError: no such file, or not an MCAP file.
    """
    from mcap.records import Attachment, Channel, DataEnd, Footer, Header, Message, Metadata
    from mcap.records import Schema as SchemaRecord

    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: log file not found")
    out = McapRecords(path)
    ended = False
    for record in iter_stream(path):
        if isinstance(record, tuple):
            if not out.messages and not out.schemas and not out.metadata:
                reason = " ".join(str(record[1]).split())
                raise LogError(f"{path}: not an MCAP log ({reason})")
            out.complete = False
            break
        if isinstance(record, Header):
            out.profile = record.profile
        elif isinstance(record, SchemaRecord):
            out.schemas[record.id] = record
        elif isinstance(record, Channel):
            out.channels[record.id] = record
        elif isinstance(record, Message):
            out.messages.append(record)
        elif isinstance(record, Metadata):
            out.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            out.attachments.append(record)
        elif isinstance(record, DataEnd):
            ended = True
        elif isinstance(record, Footer):
            break
    out.complete = out.complete and ended
    return out


def read_log(path: str | Path) -> RunLog:
    """Read a run log (finished or truncated): a default-profile MCAP file, or a ROS 2
    bag (its folder, or its ``.mcap`` file; see :mod:`orchestrator.logging.ros2`) with
    its messages turned back into the default profile's JSON.

    Raises:
        LogError: not a run log.
    """
    path = Path(path)
    if path.is_dir():
        from orchestrator.logging.ros2 import read_bag

        return read_bag(path)
    records = read_records(path)
    if records.profile == "ros2":
        from orchestrator.logging.ros2 import read_bag

        return read_bag(path, records)
    log = RunLog(path, complete=records.complete)
    for name, raw in records.metadata.items():
        log.add_metadata(name, raw)
    for a in records.attachments:
        log.attachments[a.name] = bytes(a.data)
    offset = log.offset_ns
    schemas = {sid: s.name for sid, s in records.schemas.items()}
    channels = {c.id: (c.topic, schemas.get(c.schema_id, "")) for c in records.channels.values()}
    for m in records.messages:
        topic, schema = channels.get(m.channel_id, ("?", ""))
        try:
            data = json.loads(m.data)
        except ValueError:
            data = {"raw": m.data.hex()}
        log.messages.append(Record((m.log_time - offset) * 1e-9, topic, schema, data, m.log_time))
    return log
