"""Reading run logs back: messages by topic, metadata, attachments, robust to damage.

Every log, finished, cut short (a killed process, a full disk) or damaged, is read
record by record (:class:`~orchestrator.logging.recover.RecordScan`): each record is
parsed by the ``mcap`` library's record classes and kept when it is whole (chunks and
attachments checked against their CRCs); at a damaged record the scan resynchronises on
the next valid one, so only the damaged chunks are lost. Only a file with no MCAP in it
at all is a :class:`LogError`. Times are robot seconds (log time minus the run's time
offset). A ROS 2 bag of a log (:func:`orchestrator.logging.ros2.export_ros2`) reads back
as the same :class:`RunLog`.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema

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
        attachments: name -> bytes; complete: the file is whole (its summary, footer and
        end magic too, nothing damaged); damage: a line per damaged region skipped.
    """

    path: Path
    messages: list[Record] = field(default_factory=list)
    metadata: dict[str, dict[str, Any]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = True
    damage: list[str] = field(default_factory=list)

    @property
    def offset_ns(self) -> int:
        run = self.metadata.get("run")
        try:
            return int(run.get("time_offset_ns", 0)) if isinstance(run, dict) else 0
        except (TypeError, ValueError):  # a damaged value
            return 0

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
        except (ValueError, RecursionError):
            out[k] = v
    return out


@dataclass
class McapRecords:
    """The records of one MCAP file, as :func:`read_records` found them.

    Attributes:
        profile: the header's profile (``""``: the default run log, ``"ros2"``: a bag);
        schemas, channels: by id; messages: in file order; metadata: name -> its map of
        (undecoded) strings; complete: the file is whole (its summary, footer and end
        magic too, nothing damaged); damage: a line per damaged region that was skipped.
    """

    path: Path
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    complete: bool = True
    damage: list[str] = field(default_factory=list)


def read_records(path: str | Path) -> McapRecords:
    """Every intact record of an MCAP file (finished, cut short or damaged: see
    :class:`~orchestrator.logging.recover.RecordScan`), unparsed.

    Raises:
        LogError: no such file, or not an MCAP file at all.
    """
    from orchestrator.logging.recover import not_mcap, scan_file

    path = Path(path)
    out = McapRecords(path)
    with scan_file(path) as scan:
        for record in scan:
            if isinstance(record, Header):
                out.profile = record.profile
            elif isinstance(record, Schema):
                out.schemas[record.id] = record
            elif isinstance(record, Channel):
                out.channels[record.id] = record
            elif isinstance(record, Message):
                out.messages.append(record)
            elif isinstance(record, Metadata):
                out.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                out.attachments.append(record)
        if not scan.found:
            raise not_mcap(path)
        out.complete, out.damage = scan.complete, scan.damage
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
    log = RunLog(path, complete=records.complete, damage=records.damage)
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
        except (ValueError, RecursionError):
            data = None
        if not isinstance(data, dict):
            data = {"raw": m.data.hex()}
        log.messages.append(Record((m.log_time - offset) * 1e-9, topic, schema, data, m.log_time))
    return log
