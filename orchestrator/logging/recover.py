"""Rebuild a valid, indexed MCAP file from a truncated run log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from orchestrator.logging.log_reader import LogError, iter_stream


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover_log` kept: messages, and whether the source was complete."""

    messages: int
    complete: bool
    reason: str


def recover_log(source: str | Path, target: str | Path) -> RecoveryReport:
    """Copy every readable record of ``source`` into a new, finished MCAP file ``target``.

    ``complete`` is False when the source ended early (a killed writer): its last partial
    chunk, and the ``result`` metadata if it was never written, are lost.

    Raises:
        LogError: ``source`` is missing or not MCAP at all.
    """
    from mcap.records import (
        Attachment,
        Channel,
        DataEnd,
        Footer,
        Header,
        Message,
        Metadata,
        Schema,
    )
    from mcap.writer import CompressionType, Writer

    source, target = Path(source), Path(target)
    if not source.is_file():
        raise LogError(f"{source}: log file not found")
    target.parent.mkdir(parents=True, exist_ok=True)
    count, ended, reason, started = 0, False, "", False
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    with target.open("wb") as out:
        writer = Writer(out, compression=CompressionType.NONE)
        for record in iter_stream(source):
            if isinstance(record, tuple):
                if not started:
                    out.close()
                    target.unlink(missing_ok=True)
                    raise LogError(f"{source}: not an MCAP log ({record[1]})")
                reason = f"truncated ({type(record[1]).__name__}: {record[1]})"
                break
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
                started = True
            elif isinstance(record, Schema) and record.id not in schema_ids:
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
            elif isinstance(record, Message) and record.channel_id in channel_ids:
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
                    record.log_time,
                    record.create_time,
                    record.name,
                    record.media_type,
                    record.data,
                )
            elif isinstance(record, DataEnd):
                ended = True
            elif isinstance(record, Footer):
                break
        if not started:
            raise LogError(f"{source}: no MCAP header")
        writer.finish()
    if not ended and not reason:
        reason = "the file ends without its summary (the writer did not finish)"
    return RecoveryReport(count, ended, reason or "complete")
