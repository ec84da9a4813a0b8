"""Reading a damaged run log, and rebuilding it as a valid, indexed MCAP file.

:class:`RecordScan` reads the records of any MCAP file in file order through damage (a
cut, a full disk, corrupted bytes); :func:`~orchestrator.logging.log_reader.read_log`
reads through it, and :func:`recover_log` copies what it keeps into a new file.
"""

from __future__ import annotations

import io
import mmap
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)

from orchestrator.logging.log_reader import LogError
from orchestrator.logging.mcap_writer import MAGIC

#: opcodes a resynchronisation may start at: records that validate on their own (a chunk
#: and an attachment by their CRC, the others by their exact structure and the next one)
_RESYNC = re.compile(b"[\x01\x02\x06\x09\x0c\x0f]")
_HEAD = struct.Struct("<BQ")
_FOOTER_BYTES = 9 + 20 + 8  # the footer record and the closing magic
_MAX_CHUNK = 1 << 30  # a larger uncompressed size is damage
#: the index and summary records (never resynchronised on, never needed)
_INDEXES = frozenset(
    {
        Opcode.MESSAGE_INDEX,
        Opcode.CHUNK_INDEX,
        Opcode.ATTACHMENT_INDEX,
        Opcode.METADATA_INDEX,
        Opcode.STATISTICS,
        Opcode.SUMMARY_OFFSET,
    }
)
#: the ``mcap`` library's parser of each record read (a message's needs its length)
_READERS: dict[int, Callable[[ReadDataStream], Any]] = {
    Opcode.HEADER: Header.read,
    Opcode.FOOTER: Footer.read,
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read,
    Opcode.ATTACHMENT: Attachment.read,
    Opcode.METADATA: Metadata.read,
    Opcode.DATA_END: DataEnd.read,
}


class RecordScan:
    """The records of an MCAP file in file order, read through any damage.

    Each record is parsed by the ``mcap`` library's record classes from its bytes, and
    kept only when it is whole: exactly its length, a chunk whose uncompressed records
    match its CRC, an attachment that matches its CRC. At a damaged or cut record the
    scan looks forward for the next record that validates on its own (a chunk or an
    attachment by CRC; a header, metadata, data end or footer by its exact structure and a
    plausible record after it) and goes on from there, so one damaged chunk costs only
    its own messages. A message whose channel was in a damaged chunk gets it from the
    summary (read through the footer first) when that is intact.

    Yields Header, Schema, Channel, Message, Metadata, Attachment, DataEnd and Footer
    records. Attributes, once iterated: ``damage`` (a line per skipped region); ``ended``:
    the data section ended (DataEnd) with no damage before it, so no message was lost;
    ``complete``: all of the file is intact, summary, footer and closing magic too.
    """

    def __init__(self, data: bytes | mmap.mmap) -> None:
        self._data = data
        self._n = len(data)
        self.damage: list[str] = []
        self.ended = self.complete = False
        self.found = False  # a valid record (beyond the magic) was found
        self._schemas: dict[int, Any] = {}
        self._channels: dict[int, Any] = {}
        self._summary_schemas, self._summary_channels = self._summary()

    # -- one record ----------------------------------------------------------------------
    @staticmethod
    def _parse(opcode: int, body: bytes) -> Any:
        """The record of ``body`` (exactly its bytes), None for an opcode that is not one of
        MCAP's; raises on anything else."""
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.MESSAGE:
            record = Message.read(stream, len(body))
        else:
            read = _READERS.get(opcode)
            if read is None:
                return None
            record = read(stream)
        if stream.count != len(body):
            raise ValueError(f"a record of {len(body)} bytes holds {stream.count}")
        return record

    def _chunk(self, chunk: Any) -> list[Any] | None:
        """The schemas, channels and messages of a chunk (None: damaged)."""
        size = chunk.uncompressed_size
        if size > _MAX_CHUNK:
            return None
        try:
            if chunk.compression == "zstd":
                import zstandard  # type: ignore[import-not-found]

                reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data))
                parts, got = [], 0
                while got <= size:
                    part = reader.read(1 << 20)
                    if not part:
                        break
                    parts.append(part)
                    got += len(part)
                data = b"".join(parts)
            elif chunk.compression == "lz4":
                import lz4.frame  # type: ignore[import-not-found]

                data = lz4.frame.decompress(chunk.data)
            elif chunk.compression == "":
                data = chunk.data
            else:
                return None
        except Exception:  # the decompressors' errors: the data is damaged
            return None
        crc = chunk.uncompressed_crc
        if len(data) != size or (crc and zlib.crc32(data) != crc):
            return None
        out, at = [], 0
        while at < size:
            if at + 9 > size:
                return None
            opcode, length = _HEAD.unpack_from(data, at)
            end = at + 9 + length
            if end > size:
                return None
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                try:
                    out.append(self._parse(opcode, data[at + 9 : end]))
                except Exception:
                    return None
            at = end
        return out

    def _at(self, at: int, strict: bool) -> tuple[list[Any], int, int] | str:
        """The records of the record at ``at``, its end and opcode, or what is wrong.
        ``strict``: a record without a CRC must also be followed by a plausible one."""
        data, n = self._data, self._n
        if at + 9 > n:
            return "cut short"
        opcode, length = _HEAD.unpack_from(data, at)
        end = at + 9 + length
        if end > n:
            return "cut short" if 0x01 <= opcode <= 0x0F and length < 1 << 40 else "damaged"
        if opcode in _INDEXES:  # nothing a reader here needs: only its bounds are checked
            return [], end, opcode
        body = bytes(data[at + 9 : end])
        try:
            record = self._parse(opcode, body)
        except Exception:
            return "damaged"
        if record is None:
            return "damaged"
        checked = False
        if opcode == Opcode.CHUNK:
            records = self._chunk(record)
            if records is None:
                return "a chunk whose records do not match its CRC"
            checked = record.uncompressed_crc != 0
        else:
            records = [record]
            if opcode == Opcode.ATTACHMENT:
                crc = struct.unpack_from("<I", body, len(body) - 4)[0]
                if crc and zlib.crc32(body[:-4]) != crc:
                    return "an attachment that does not match its CRC"
                checked = crc != 0
        if opcode == Opcode.FOOTER:
            if data[end:] != MAGIC:
                return "damaged"
        elif strict and not checked and not self._plausible(end):
            return "damaged"
        return records, end, opcode

    def _plausible(self, at: int) -> bool:
        """Whether a record can start at ``at`` (or the file ends there)."""
        if at == self._n:
            return True
        if at + 9 > self._n:
            return False
        opcode, length = _HEAD.unpack_from(self._data, at)
        return 0x01 <= opcode <= 0x0F and at + 9 + length <= self._n

    def _resync(self, at: int, what: str, first: int | None = None) -> int | None:
        """The next offset from ``first`` (default ``at + 1``) where a record validates
        (None: none), noting the damaged region from ``at``."""
        pos = at + 1 if first is None else first
        while True:
            match = _RESYNC.search(self._data, pos)
            if match is None:
                self.damage.append(f"bytes {at}-{self._n}: {what}; nothing readable after it")
                return None
            pos = match.start()
            if not isinstance(self._at(pos, strict=True), str):
                self.damage.append(f"bytes {at}-{pos}: {what}, skipped")
                return pos
            pos += 1

    def _summary(self) -> tuple[dict[int, Any], dict[int, Any]]:
        """The schemas and channels of the summary, when the footer and the summary are
        intact (for messages whose channel was in a damaged chunk)."""
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        at = self._n - _FOOTER_BYTES
        found = self._at(at, strict=False) if at >= len(MAGIC) else "no footer"
        if isinstance(found, str) or found[2] != Opcode.FOOTER:
            return schemas, channels
        footer = found[0][0]
        start = footer.summary_start
        if not 0 < start <= at:
            return schemas, channels
        crc = zlib.crc32(self._data[start : at + 25])
        if footer.summary_crc and crc != footer.summary_crc:
            return schemas, channels
        while start < at:
            got = self._at(start, strict=False)
            if isinstance(got, str):
                break
            for record in got[0]:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
            start = got[1]
        return schemas, channels

    # -- the file ------------------------------------------------------------------------
    def __iter__(self) -> Iterator[Any]:
        at: int | None = len(MAGIC)
        if self._data[: len(MAGIC)] != MAGIC:
            at = self._resync(0, "no MCAP magic at the start", first=0)
        while at is not None and at < self._n:
            found = self._at(at, strict=False)
            if isinstance(found, str):
                at = self._resync(at, found)
                continue
            records, end, opcode = found
            self.found = True
            for record in records:
                if isinstance(record, Message) and record.channel_id not in self._channels:
                    yield from self._from_summary(record.channel_id)
                elif isinstance(record, Schema):
                    self._schemas[record.id] = record
                elif isinstance(record, Channel):
                    self._channels[record.id] = record
                yield record
            if opcode == Opcode.DATA_END:
                self.ended = self.ended or not self.damage
            if opcode == Opcode.FOOTER:  # with the closing magic after it (``_at``)
                self.complete = self.ended and not self.damage
                return
            at = end

    def _from_summary(self, channel_id: int) -> Iterator[Any]:
        channel = self._summary_channels.get(channel_id)
        if channel is None:
            return
        schema = self._summary_schemas.get(channel.schema_id)
        if schema is not None and schema.id not in self._schemas:
            self._schemas[schema.id] = schema
            yield schema
        self._channels[channel_id] = channel
        yield channel


@contextmanager
def scan_file(path: Path) -> Iterator[RecordScan]:
    """A :class:`RecordScan` of ``path`` (mapped, not read into memory).

    Raises:
        LogError: no such file, an empty one, or no MCAP record in it at all.
    """
    if not path.is_file():
        raise LogError(f"{path}: log file not found")
    with path.open("rb") as f:
        if os.fstat(f.fileno()).st_size == 0:
            raise LogError(f"{path}: an empty file, not an MCAP log")
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            yield RecordScan(data)


def not_mcap(path: Path) -> LogError:
    """The error of a file in which no MCAP record was found."""
    return LogError(f"{path}: not an MCAP log (no MCAP magic, no valid record in it)")


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover_log` kept: messages; whether the source was complete, i.e.
    nothing was lost (its data section ended, nothing before was damaged); why not; the
    damaged regions skipped."""

    messages: int
    complete: bool
    reason: str
    damage: tuple[str, ...] = ()


def recover_log(source: str | Path, target: str | Path) -> RecoveryReport:
    """Copy every intact record of ``source`` (see :class:`RecordScan`) into a new,
    finished MCAP file ``target``, written beside it first and renamed when done (no
    partial output). A message whose channel was lost with its chunk (and is not in the
    summary) is dropped and counted in ``reason``.

    Raises:
        LogError: ``source`` is missing, not MCAP at all, or ``target`` itself.
    """
    from mcap.writer import CompressionType, Writer

    source, target = Path(source), Path(target)
    if target.exists() and source.exists() and os.path.samefile(source, target):
        raise LogError(f"{target}: the log itself; write the recovered file elsewhere (-o)")
    count = orphans = 0
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    target.parent.mkdir(parents=True, exist_ok=True)
    part = target.with_name(target.name + ".part")
    try:
        with scan_file(source) as scan, part.open("wb") as out:
            writer = Writer(out, compression=CompressionType.NONE)
            started = False
            for record in scan:
                if not started:
                    header = record if isinstance(record, Header) else Header("", "")
                    writer.start(profile=header.profile, library=header.library)
                    started = True
                    if isinstance(record, Header):
                        continue
                if isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
                elif isinstance(record, Channel) and record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schema_ids.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
                elif isinstance(record, Message):
                    if record.channel_id not in channel_ids:
                        orphans += 1
                        continue
                    writer.add_message(
                        channel_ids[record.channel_id],
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    count += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        record.create_time,
                        record.log_time,
                        record.name,
                        record.media_type,
                        record.data,
                    )
            if not scan.found:
                raise not_mcap(source)
            if not started:
                writer.start(profile="", library="")
            writer.finish()
            complete, damage = scan.ended, tuple(scan.damage)
        os.replace(part, target)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    reasons = list(damage[:3]) + (
        [f"{len(damage) - 3} more damaged regions"] if len(damage) > 3 else []
    )
    if not complete and not damage:
        reasons.append("the file ends without its summary (the writer did not finish)")
    if orphans:
        reasons.append(f"{orphans} messages dropped: their channel was in a damaged chunk")
    return RecoveryReport(count, complete, "; ".join(reasons) or "complete", damage)
