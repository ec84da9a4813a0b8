"""An independent MCAP parser for the tests, written from the MCAP specification.

Reads the magic, then records (opcode u8, length u64 little-endian, body); opens chunks,
uncompressed or compressed (``lz4`` frames, ``zstd``: decompressed with those libraries,
not the ``mcap`` package), and checks their CRC. Only what the tests need: schemas,
channels, messages, metadata, attachments, the chunks' compressions, and whether the file
ends with the footer and the closing magic.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

MAGIC = b"\x89MCAP0\r\n"
SCHEMA, CHANNEL, MESSAGE, CHUNK, ATTACHMENT, METADATA, FOOTER, DATA_END = (
    0x03,
    0x04,
    0x05,
    0x06,
    0x09,
    0x0C,
    0x02,
    0x0F,
)


@dataclass
class Parsed:
    schemas: dict[int, tuple[str, str]] = field(default_factory=dict)
    channels: dict[int, tuple[str, int, str]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    opcodes: list[int] = field(default_factory=list)
    compressions: list[str] = field(default_factory=list)
    complete: bool = False


class _Buf:
    def __init__(self, data: bytes) -> None:
        self.data, self.pos = data, 0

    def take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            raise EOFError("truncated")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.take(8))[0]

    def string(self) -> str:
        return self.take(self.u32()).decode()

    def map(self) -> dict[str, str]:
        end = self.u32() + self.pos
        out = {}
        while self.pos < end:
            k = self.string()
            out[k] = self.string()
        return out

    def done(self) -> bool:
        return self.pos >= len(self.data)


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)  # type: ignore[no-any-return]
    raise AssertionError(f"unknown chunk compression {compression!r}")


def _records(buf: _Buf, out: Parsed) -> None:
    while not buf.done():
        opcode = buf.take(1)[0]
        body = _Buf(buf.take(buf.u64()))
        out.opcodes.append(opcode)
        if opcode == SCHEMA:
            sid, name, enc = body.u16(), body.string(), body.string()
            out.schemas[sid] = (name, enc)
        elif opcode == CHANNEL:
            cid, sid, topic, enc = body.u16(), body.u16(), body.string(), body.string()
            out.channels[cid] = (topic, sid, enc)
        elif opcode == MESSAGE:
            cid, _seq, log_time, _pub = body.u16(), body.u32(), body.u64(), body.u64()
            out.messages.append((cid, log_time, body.data[body.pos :]))
        elif opcode == CHUNK:
            body.u64(), body.u64()
            size, crc = body.u64(), body.u32()
            compression = body.string()
            records = _decompress(compression, body.take(body.u64()), size)
            assert len(records) == size, "chunk of the wrong uncompressed size"
            assert crc == 0 or zlib.crc32(records) == crc, "chunk CRC mismatch"
            out.compressions.append(compression)
            _records(_Buf(records), out)
        elif opcode == METADATA:
            name = body.string()
            out.metadata[name] = body.map()
        elif opcode == ATTACHMENT:
            body.u64(), body.u64()
            name, _media = body.string(), body.string()
            out.attachments[name] = body.take(body.u64())
        elif opcode == FOOTER:
            out.complete = True
            return


def parse_mcap(data: bytes) -> Parsed:
    """Parse a whole file; a truncated tail stops parsing (``complete`` stays False)."""
    assert data[:8] == MAGIC, "not an MCAP file"
    out = Parsed()
    buf = _Buf(data[8:])
    try:
        _records(buf, out)
    except EOFError:
        out.complete = False
        return out
    out.complete = out.complete and buf.data[buf.pos :] == MAGIC
    return out
