"""The fast MCAP writer: read back by the mcap library, indexed and as a stream."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from orchestrator.logging.mcap_writer import McapWriter

from .mcap_parser import parse_mcap


@pytest.mark.parametrize("compression", ["", "lz4", "zstd"])
def test_messages_in_several_chunks_read_back_with_index_and_statistics(
    tmp_path: Path, compression: str
) -> None:
    path = tmp_path / "w.mcap"
    with path.open("wb") as f:
        w = McapWriter(f, chunk_size=4096, compression=compression)
        w.start(profile="", library="test")
        sid = w.register_schema("s", "jsonschema", b"{}")
        a = w.register_channel("/a", "json", sid)
        b = w.register_channel("/b", "json", sid)
        for i in range(300):
            w.add_message(a, 1000 + i, b'{"i":%d}' % i, 1000 + i)
            if i % 3 == 0:
                w.add_message(b, 1000 + i, b"{}", 1000 + i)
            if i == 150:
                w.flush()
                w.add_attachment(5, 6, "x.txt", "text/plain", b"hello")
        w.add_metadata("result", {"ok": "true"})
        w.finish()
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        assert stats.message_count == 400 and stats.chunk_count > 2
        assert dict(stats.channel_message_counts) == {a: 300, b: 100}
        assert (stats.message_start_time, stats.message_end_time) == (1000, 1299)
        got = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(topics=["/a"])]
        assert [t for _, t, _ in got] == list(range(1000, 1300))
        assert got[7] == ("/a", 1007, b'{"i":7}')
        assert [x.name for x in reader.iter_attachments()] == ["x.txt"]
        assert {m.name: m.metadata for m in reader.iter_metadata()} == {"result": {"ok": "true"}}
        assert {c.compression for c in summary.chunk_indexes} == {compression}
    records = list(StreamReader(io.BytesIO(path.read_bytes()), validate_crcs=True).records)
    assert records  # every CRC checks
    parsed = parse_mcap(path.read_bytes())
    assert parsed.complete and len(parsed.messages) == 400
    assert set(parsed.compressions) == {compression}
    assert parsed.messages[7 + 3] == (a, 1007, b'{"i":7}')  # three of /b before it


def test_an_unknown_compression_is_refused_with_the_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown compression 'brotli'; valid: '', 'lz4', 'zstd'"):
        McapWriter(io.BytesIO(), compression="brotli")


@pytest.mark.parametrize("compression", ["lz4", "zstd"])
def test_a_chunk_compressed_as_it_grows_reads_back_as_one_frame_with_its_crc(
    tmp_path: Path, compression: str
) -> None:
    """``pump`` between messages (the log writer's, after each batch) compresses the open
    chunk in parts; each chunk is still one frame whose CRC is the uncompressed records'."""
    pumped, whole = io.BytesIO(), io.BytesIO()
    for out, pump_every in ((pumped, 7), (whole, 0)):
        w = McapWriter(out, chunk_size=2048, compression=compression)
        w.start(library="test")
        a = w.register_channel("/a", "json", w.register_schema("s", "jsonschema", b"{}"))
        for i in range(500):
            w.add_message(a, i, b'{"i":%d,"pad":"%s"}' % (i, b"x" * (i % 40)), i)
            if pump_every and i % pump_every == 0:
                w.pump()
                w.pump()  # nothing new: a no-op
            if i == 250:
                w.flush()
        w.finish()
    for out in (pumped, whole):
        out.seek(0)
        reader = make_reader(out, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and len(summary.chunk_indexes) > 5
        got = [(m.log_time, m.data) for _, _, m in reader.iter_messages()]
        assert [t for t, _ in got] == list(range(500))
        assert got[42][1] == b'{"i":42,"pad":"%s"}' % (b"x" * 2)
    records = list(StreamReader(io.BytesIO(pumped.getvalue()), validate_crcs=True).records)
    assert records  # every chunk's CRC checks
    parsed = parse_mcap(pumped.getvalue())
    assert parsed.complete and len(parsed.messages) == 500
    assert set(parsed.compressions) == {compression}
