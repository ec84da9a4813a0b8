"""A chunked MCAP writer whose ``add_message`` costs about a microsecond.

The ``mcap`` library's :class:`mcap.writer.Writer` builds a ``Message`` object, updates
its statistics and encodes the record field by field for every message: about 3.5 us, and
the control loop logs several messages per tick. This writer appends each message record
with one ``struct.pack`` to the open chunk and keeps the chunk's message index as flat
lists; the statistics and indexes are derived when a chunk ends. Everything that is not a
message (header, schemas, channels, chunks, indexes, attachments, metadata, the summary,
the footer) is encoded by the ``mcap`` library's own record classes, so the file is
exactly what its writer would produce: a chunked, indexed MCAP file with a summary
section (schemas, channels, statistics, chunk/attachment/metadata indexes, summary
offsets) and CRCs.

Schemas and channels are written into the open chunk when registered (as the library's
writer does), so a stream reader finds them before the first message that needs them,
also in a file cut after any chunk.

A compressed chunk is compressed as it grows: :meth:`McapWriter.pump` feeds the records
added since the last call to the chunk's streaming compressor (one zstd or LZ4 frame per
chunk, as the specification wants), so ending a chunk only ends its frame. The log's
writer pumps after each batch, while it would otherwise wait for the next one: the
compression is spread over the run instead of falling on the chunk ends (a transition, the
close), where the control process may be waiting for the file.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from typing import IO, Any, Protocol

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
#: opcode, record length, channel id, sequence, log time, publish time (then the data)
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_OVERHEAD = _MESSAGE.size - 9


class FrameCompressor(Protocol):
    """One chunk's streaming compressor: ``compress`` takes the next records (and may
    return nothing yet), ``flush`` ends the frame and returns the rest."""

    def compress(self, data: bytes | memoryview) -> bytes: ...

    def flush(self) -> bytes: ...


class _Lz4Frame:
    """An LZ4 frame compressed as it is fed (``lz4.frame``'s streaming compressor)."""

    def __init__(self) -> None:
        import lz4.frame  # type: ignore[import-not-found]

        self._c = lz4.frame.LZ4FrameCompressor()
        self._head: bytes = self._c.begin()

    def compress(self, data: bytes | memoryview) -> bytes:
        head, self._head = self._head, b""
        return head + self._c.compress(data)  # type: ignore[no-any-return]

    def flush(self) -> bytes:
        head, self._head = self._head, b""
        return head + self._c.flush()  # type: ignore[no-any-return]


def compressor(name: str) -> Callable[[], FrameCompressor] | None:
    """What makes a new chunk's compressor for the compression called ``name`` (None:
    ``""``, no compression).

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
    """
    if name == "":
        return None
    if name == "lz4":
        import lz4.frame  # noqa: F401  (an uninstalled library fails here)

        return _Lz4Frame
    if name == "zstd":
        import zstandard  # type: ignore[import-not-found]

        return zstandard.ZstdCompressor().compressobj  # type: ignore[no-any-return]
    raise ValueError(f"unknown compression {name!r}; valid: '', 'lz4', 'zstd'")


class McapWriter:
    """Writes an MCAP file to a binary stream.

    Args:
        stream: the output (not closed by :meth:`finish`).
        chunk_size: bytes of records after which the open chunk ends.
        compression: ``""`` (none), ``"lz4"`` or ``"zstd"`` for the chunks.
    """

    def __init__(
        self, stream: IO[bytes], chunk_size: int = 1024 * 1024, compression: str = ""
    ) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._new_frame = compressor(compression)
        self._records = bytearray()  # the open chunk's records
        # a compressed chunk: its compressor, the bytes of records fed to it so far, their
        # CRC and what it returned
        self._frame: FrameCompressor | None = None
        self._fed = 0
        self._crc = 0
        self._compressed: list[bytes] = []
        self._index: dict[int, list[int]] = {}  # channel -> [log_time, offset, ...]
        self._offset = 0  # bytes written to the stream
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._n_messages = 0
        self._start_time = 0
        self._end_time = 0

    @property
    def size(self) -> int:
        """Bytes written to the stream and held by the open chunk (uncompressed): what the
        file holds once the chunk ends, at most."""
        return self._offset + len(self._records)

    # -- records outside the hot path ----------------------------------------------------
    def _write(self, data: bytes | bytearray) -> None:
        self._stream.write(data)
        self._offset += len(data)

    @staticmethod
    def _encode(*records: Any) -> bytes:
        builder = RecordBuilder()
        for record in records:
            record.write(builder)
        return builder.end()  # type: ignore[no-any-return]

    def start(self, profile: str = "", library: str = "") -> None:
        """Write the magic and the header."""
        self._write(MAGIC + self._encode(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A new schema's id (written into the open chunk)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._records += self._encode(schema)
        return schema.id  # type: ignore[no-any-return]

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: dict[str, str] | None = None,
    ) -> int:
        """A new channel's id (written into the open chunk)."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=metadata or {},
        )
        self._channels.append(channel)
        self._records += self._encode(channel)
        return channel.id  # type: ignore[no-any-return]

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        """Write an attachment (after the open chunk, which ends first)."""
        self._end_chunk()
        record = self._encode(
            Attachment(
                create_time=create_time,
                log_time=log_time,
                name=name,
                media_type=media_type,
                data=data,
            )
        )
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=self._offset,
                length=len(record),
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._write(record)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record (after the open chunk, which ends first)."""
        self._end_chunk()
        record = self._encode(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(
            MetadataIndex(offset=self._offset, length=len(record), name=name)
        )
        self._write(record)

    # -- messages ------------------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        """Append a message (ns times) to the open chunk; ends it past ``chunk_size``."""
        records = self._records
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append(log_time)
        index.append(len(records))
        records += _MESSAGE.pack(
            5, _MESSAGE_OVERHEAD + len(data), channel_id, 0, log_time, publish_time
        )
        records += data
        if len(records) > self._chunk_size:
            self._end_chunk()

    def pump(self) -> None:
        """Compress the open chunk's records added since the last call (nothing without
        compression): the work its end would do, done now."""
        if self._new_frame is None:
            return
        records = self._records
        if self._fed == len(records):
            return
        if self._frame is None:
            self._frame = self._new_frame()
        with memoryview(records) as view, view[self._fed :] as new:
            self._crc = zlib.crc32(new, self._crc)
            out = self._frame.compress(new)
        if out:
            self._compressed.append(out)
        self._fed = len(records)

    def _end_chunk(self) -> None:
        """Write the open chunk and its message indexes (nothing when it has no message)."""
        index = self._index
        if not index:
            return
        records = self._records
        times = [t for entries in index.values() for t in entries[0::2]]
        start, end = min(times), max(times)
        if self._n_messages == 0:
            self._start_time, self._end_time = start, end
        else:
            self._start_time = min(self._start_time, start)
            self._end_time = max(self._end_time, end)
        self._n_messages += len(times)
        if self._new_frame is None:
            data: bytes | bytearray = records
            crc = zlib.crc32(records)
        else:
            self.pump()
            assert self._frame is not None
            self._compressed.append(self._frame.flush())
            data, crc = b"".join(self._compressed), self._crc
            self._frame, self._fed, self._crc, self._compressed = None, 0, 0, []
        # the chunk record by hand, so the records are written without being copied
        comp = self._compression.encode()
        head = struct.pack(
            f"<BQQQQII{len(comp)}sQ",
            Opcode.CHUNK,
            8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(data),
            start,
            end,
            len(records),
            crc,
            len(comp),
            comp,
            len(data),
        )
        chunk_offset = self._offset
        self._write(head)
        self._write(data)
        chunk_length = len(head) + len(data)
        index_offset = self._offset
        offsets = {}
        parts = []
        at = index_offset
        for channel_id, entries in index.items():
            n = len(entries)
            self._counts[channel_id] = self._counts.get(channel_id, 0) + n // 2
            offsets[channel_id] = at
            part = struct.pack(
                f"<BQHI{n}Q", Opcode.MESSAGE_INDEX, 6 + 8 * n, channel_id, 8 * n, *entries
            )
            parts.append(part)
            at += len(part)
        self._write(b"".join(parts))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=at - index_offset,
                compression=self._compression,
                compressed_size=len(data),
                uncompressed_size=len(records),
            )
        )
        self._records = bytearray()
        self._index = {}

    def flush(self) -> None:
        """End the open chunk and flush the stream (a reader then sees every message)."""
        self._end_chunk()
        self._stream.flush()

    # -- the end -------------------------------------------------------------------------
    def finish(self) -> None:
        """End the data section, write the summary, the footer and the closing magic."""
        self._end_chunk()
        self._write(self._encode(DataEnd(data_section_crc=0)))
        summary_start = self._offset
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, list(self._schemas)),
            (Opcode.CHANNEL, list(self._channels)),
            (
                Opcode.STATISTICS,
                [
                    Statistics(
                        message_count=self._n_messages,
                        schema_count=len(self._schemas),
                        channel_count=len(self._channels),
                        attachment_count=len(self._attachment_indexes),
                        metadata_count=len(self._metadata_indexes),
                        chunk_count=len(self._chunk_indexes),
                        message_start_time=self._start_time,
                        message_end_time=self._end_time,
                        channel_message_counts=dict(self._counts),
                    )
                ],
            ),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        summary = bytearray()
        offsets = []
        for opcode, records in groups:
            group = self._encode(*records)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + len(summary),
                    group_length=len(group),
                )
            )
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += self._encode(*offsets)
        crc = zlib.crc32(summary)
        crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc
        )
        footer = Footer(
            summary_start=summary_start,
            summary_offset_start=summary_offset_start,
            summary_crc=crc,
        )
        self._write(bytes(summary) + self._encode(footer) + MAGIC)
        self._stream.flush()
