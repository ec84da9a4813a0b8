"""Writing log messages: orchestrator.logging.mcap_writer.McapWriter against ``mcap``'s Writer.

Usage: ``python benchmarks/mcap_write.py [--messages N]``; prints JSON with
``ours_us_per_message``, ``mcap_us_per_message``, ``speedup_vs_mcap`` and
``identical_messages`` (both files read back by the ``mcap`` reader give the same
channels, times and bytes in the same order). The messages are the pour job's telemetry
mix: a joint-state-sized JSON body and two pose-sized ones per tick, 1 MiB chunks, no
compression (the control loop's defaults). Best of 5 passes each, interleaved.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from orchestrator.logging.mcap_writer import McapWriter

TOPICS = (("/robot/joint_states", 900), ("/robot/left/ee_pose", 220), ("/robot/right/ee_pose", 220))


def _bodies(n_ticks: int) -> list[tuple[int, int, bytes]]:
    """(topic index, log time ns, body) of ``n_ticks`` ticks at 100 Hz."""
    out = []
    for k in range(n_ticks):
        ns = 1_000_000_000 + k * 10_000_000
        for i, (_, size) in enumerate(TOPICS):
            body = json.dumps({"t": k * 0.01, "pad": "x" * size}).encode()
            out.append((i, ns, body))
    return out


def _ours(messages: list[tuple[int, int, bytes]]) -> tuple[float, bytes]:
    stream = io.BytesIO()
    w = McapWriter(stream, 1024 * 1024, "")
    w.start()
    sid = w.register_schema("bench", "jsonschema", b"{}")
    cids = [w.register_channel(t, "json", sid) for t, _ in TOPICS]
    add = w.add_message
    t0 = time.perf_counter()
    for i, ns, body in messages:
        add(cids[i], ns, body, ns)
    elapsed = time.perf_counter() - t0
    w.finish()
    return elapsed, stream.getvalue()


def _theirs(messages: list[tuple[int, int, bytes]]) -> tuple[float, bytes]:
    stream = io.BytesIO()
    w = Writer(stream, chunk_size=1024 * 1024, compression=CompressionType.NONE)
    w.start()
    sid = w.register_schema("bench", "jsonschema", b"{}")
    cids = [w.register_channel(t, "json", sid) for t, _ in TOPICS]
    t0 = time.perf_counter()
    for i, ns, body in messages:
        w.add_message(cids[i], ns, body, ns)
    elapsed = time.perf_counter() - t0
    w.finish()
    return elapsed, stream.getvalue()


def _read(data: bytes) -> list[tuple[str, int, int, bytes]]:
    reader = make_reader(io.BytesIO(data))
    return [
        (c.topic, m.log_time, m.publish_time, m.data)
        for _, c, m in reader.iter_messages(log_time_order=False)
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=30_000, help="messages per pass")
    args = ap.parse_args(argv)
    messages = _bodies(max(1, args.messages // len(TOPICS)))
    ours, theirs = [], []
    for _ in range(5):
        t, ours_file = _ours(messages)
        ours.append(t)
        t, theirs_file = _theirs(messages)
        theirs.append(t)
    n = len(messages)
    ours_us = min(ours) / n * 1e6
    theirs_us = min(theirs) / n * 1e6
    print(
        json.dumps(
            {
                "messages": n,
                "ours_us_per_message": round(ours_us, 3),
                "mcap_us_per_message": round(theirs_us, 3),
                "speedup_vs_mcap": round(theirs_us / ours_us, 2),
                "identical_messages": _read(ours_file) == _read(theirs_file),
                "bytes_ours": len(ours_file),
                "bytes_mcap": len(theirs_file),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
