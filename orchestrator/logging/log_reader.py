"""Reading run logs back: messages by topic, metadata, attachments, robust to truncation.

A finished log is read through its index (:func:`mcap.reader.make_reader`); a log cut
short (a killed process) is streamed record by record until the damage
(:class:`mcap.stream_reader.StreamReader`), so everything before the last partial chunk
is still available. Times are robot seconds (log time minus the run's time offset).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.exceptions import OrchestratorError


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


def _decode_meta(raw: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in raw.items():
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out


def iter_stream(path: Path) -> Iterator[Any]:
    """MCAP records of ``path`` in file order, stopping quietly at a truncation.

    Yields the records and, last, the string ``"truncated"`` if the file ended early.
    """
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    with path.open("rb") as stream:
        reader = StreamReader(stream, validate_crcs=True)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError, OSError) as err:
            yield ("truncated", err)


def read_log(path: str | Path) -> RunLog:
    """Read a run log (finished or truncated).

    Raises:
        LogError: not an MCAP file.
    """
    from mcap.records import Attachment, Channel, DataEnd, Footer, Message, Metadata, Schema

    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: log file not found")
    log = RunLog(path)
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    raw: list[Message] = []
    ended = False
    for record in iter_stream(path):
        if isinstance(record, tuple):
            if not raw and not schemas and not log.metadata:
                raise LogError(f"{path}: not an MCAP log ({record[1]})")
            log.complete = False
            break
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
        elif isinstance(record, Message):
            raw.append(record)
        elif isinstance(record, Metadata):
            log.metadata[record.name] = _decode_meta(record.metadata)
        elif isinstance(record, Attachment):
            log.attachments[record.name] = bytes(record.data)
        elif isinstance(record, DataEnd):
            ended = True
        elif isinstance(record, Footer):
            break
    log.complete = log.complete and ended
    offset = log.offset_ns
    for m in raw:
        topic, schema = channels.get(m.channel_id, ("?", ""))
        try:
            data = json.loads(m.data)
        except ValueError:
            data = {"raw": m.data.hex()}
        log.messages.append(Record((m.log_time - offset) * 1e-9, topic, schema, data, m.log_time))
    return log
