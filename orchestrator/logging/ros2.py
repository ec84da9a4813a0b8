"""The ROS 2 profile of the run logs: a rosbag2 bag of a log, and reading one back.

:func:`export_ros2` writes a default run log (JSON messages) as a rosbag2 bag: a folder
with ``metadata.yaml`` and one MCAP file of profile ``ros2``, CDR messages and ``ros2msg``
schemas (the types and conversions of :mod:`orchestrator.logging.ros2_mapping`). rosbags'
rosbag2 :class:`~rosbags.rosbag2.Writer` writes ``metadata.yaml``, the QoS profiles and
the type hashes; the MCAP file is written through the ``mcap`` library (a storage plug-in
of that writer, :class:`_McapStorage`) because rosbags' own MCAP storage has no
attachments and no metadata records. The bag keeps the log's times, its attachments and
its metadata records (``run``, ``result``; also in ``custom_data`` of ``metadata.yaml`` as
``run.task``, ``result.outcome``, ...), and adds the record :data:`SOURCE_SCHEMAS`, each
topic's schema in the default log.

:func:`read_bag` (what :func:`~orchestrator.logging.log_reader.read_log` calls for a bag)
decodes the CDR messages with rosbags (the definitions the bag carries) and turns them back
into the default profile's JSON and schema names.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from importlib.metadata import version as package_version
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final

import yaml
from mcap.records import Attachment, Channel
from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionMode, StoragePlugin, Writer
from rosbags.serde import SerdeError
from rosbags.typesys import (
    Stores,
    TypesysError,
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
)
from rosbags.typesys.store import Typestore

from orchestrator.logging.log_reader import LogError, McapRecords, Record, RunLog, read_records
from orchestrator.logging.messages import LATCHED
from orchestrator.logging.ros2_mapping import build, converter, from_ros, plain, typestore

#: rosbag2 metadata version of the bags (that of Jazzy)
BAG_VERSION: Final = 9
#: topics published once and latched: offered ``transient_local``, depth 1
#: the bag's metadata record of each topic's schema in the default log (topic -> name)
SOURCE_SCHEMAS = "source_schemas"
#: metadata records of the bag itself, not of the run
_BAG_RECORDS = ("rosbag2", SOURCE_SCHEMAS)


def qos(latched: bool) -> Qos:
    """The offered QoS of a topic: reliable, keep last 10 (volatile) or 1 (latched:
    transient_local), default deadline, lifespan and liveliness."""
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        1 if latched else 10,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


class _McapStorage:
    """rosbags' storage interface over the ``mcap`` library's writer (profile ``ros2``,
    zstd chunks, the ``rosbag2`` metadata record), with attachments and metadata records.
    """

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        del compression  # the chunks are always zstd; rosbag2 file compression is not used
        self.path = path / f"{path.name}_0.mcap"
        self._file = self.path.open("xb")
        self._writer = McapFileWriter(self._file, compression=CompressionType.ZSTD)
        self._writer.start(
            profile="ros2", library=f"baxter-pbd, rosbags {package_version('rosbags')}"
        )
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}

    def add_msgtype(self, connection: Connection) -> None:
        idl = connection.msgdef.format == MessageDefinitionFormat.IDL
        self._schemas[connection.msgtype] = self._writer.register_schema(
            connection.msgtype, "ros2idl" if idl else "ros2msg", connection.msgdef.data.encode()
        )

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        assert isinstance(connection.ext, ConnectionExtRosbag2)
        self._channels[connection.id] = self._writer.register_channel(
            connection.topic,
            connection.ext.serialization_format,
            self._schemas[connection.msgtype],
            {"offered_qos_profiles": offered_qos_profiles},
        )

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        self._writer.add_message(self._channels[connection.id], timestamp, bytes(data), timestamp)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, dict(data))

    def add_attachment(self, a: Attachment) -> None:
        self._writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)

    def close(self, version: int, metadata: str) -> None:
        del version
        self._writer.add_metadata("rosbag2", {"serialized_metadata": metadata})
        self._writer.finish()
        self._file.close()

    def abort(self) -> None:
        self._file.close()


class _BagWriter(Writer):
    """rosbags' rosbag2 writer with the MCAP storage of :class:`_McapStorage`."""

    STORAGE_PLUGINS = MappingProxyType({StoragePlugin.MCAP: _McapStorage})


def _make_room(bag: Path) -> None:
    """``bag`` may be written: it does not exist, or is an empty folder (removed here, the
    writer creates it)."""
    if bag.is_dir() and not any(bag.iterdir()):
        bag.rmdir()
    elif bag.is_dir():
        raise LogError(f"{bag}: the folder exists and is not empty; choose a new or empty one")
    elif bag.exists():
        raise LogError(f"{bag}: a file of that name exists; choose a new or empty folder")


def export_ros2(log: str | Path, out_dir: str | Path, topics: Sequence[str] | None = None) -> Path:
    """Write the default run log ``log`` as the rosbag2 bag ``out_dir`` (a new or empty
    folder); returns ``out_dir``.

    Args:
        topics: only these topics (default: all of them).

    Raises:
        LogError: ``log`` is not a default run log (missing, not MCAP, already ROS 2, a
            message that does not fit its schema), lacks one of ``topics``, or ``out_dir``
            exists and is not an empty folder.
    """
    source, bag = Path(log), Path(out_dir)
    if source.is_dir():
        raise LogError(f"{source}: a folder, not a run log (.mcap)")
    records = read_records(source)
    if records.profile == "ros2":
        raise LogError(f"{source}: already a ROS 2 bag (MCAP profile 'ros2')")
    channels = list(records.channels.values())
    if topics is not None:
        have = {c.topic for c in channels}
        missing = [t for t in topics if t not in have]
        if missing:
            raise LogError(f"{source}: no topic {missing[0]!r} (topics: {', '.join(sorted(have))})")
        channels = [c for c in channels if c.topic in topics]
    for c in channels:
        if c.message_encoding != "json":
            raise LogError(
                f"{source}: topic {c.topic} has {c.message_encoding!r} messages; a default "
                "run log has 'json' ones"
            )
    _make_room(bag)
    try:
        _write_bag(records, channels, bag)
    except BaseException:
        shutil.rmtree(bag, ignore_errors=True)
        raise
    return bag


def _write_bag(records: McapRecords, channels: list[Channel], bag: Path) -> None:
    writer = _BagWriter(bag, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    for name, raw in records.metadata.items():
        for key, value in raw.items():
            writer.set_custom_data(f"{name}.{key}", value)
    writer.open()
    try:
        _write_records(writer, records, channels)
    except BaseException:
        writer.abort()
        raise
    writer.close()


def _write_records(writer: _BagWriter, records: McapRecords, channels: list[Channel]) -> None:
    """The messages of ``channels`` converted, the metadata records and attachments."""
    store = typestore()
    storage = writer.storage
    assert isinstance(storage, _McapStorage)
    outputs = {}
    schemas: dict[str, str] = {}
    for ch in channels:
        schema = records.schemas.get(ch.schema_id)
        name = schema.name if schema is not None else ""
        ros_type, convert = converter(name)
        connection = writer.add_connection(
            ch.topic, ros_type, typestore=store, offered_qos_profiles=[qos(ch.topic in LATCHED)]
        )
        outputs[ch.id] = (connection, convert, ros_type)
        schemas[ch.topic] = name
    for m in records.messages:
        out = outputs.get(m.channel_id)
        if out is None:
            continue
        connection, convert, ros_type = out
        try:
            message = build(store, ros_type, convert(bytes(m.data).decode()))
            data = store.serialize_cdr(message, ros_type)
        except (ValueError, KeyError, TypeError, AttributeError, IndexError, SerdeError) as err:
            raise LogError(
                f"{records.path}: the {schemas[connection.topic] or 'schemaless'} message on "
                f"{connection.topic} at log time {m.log_time} does not make a {ros_type} "
                f"({type(err).__name__}: {err})"
            ) from err
        writer.write(connection, m.log_time, data)
    for name, raw in records.metadata.items():
        storage.add_metadata(name, raw)
    storage.add_metadata(SOURCE_SCHEMAS, schemas)
    for a in records.attachments:
        storage.add_attachment(a)


# -- reading -----------------------------------------------------------------------------
def bag_files(bag: Path) -> tuple[list[Path], dict[str, str]]:
    """The MCAP files of the rosbag2 folder ``bag`` and the ``custom_data`` of its
    ``metadata.yaml``.

    Raises:
        LogError: not a bag of MCAP files.
    """
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        raise LogError(f"{bag}: a folder without metadata.yaml, not a rosbag2 bag")
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        storage = info.get("storage_identifier")
        files = [bag / name for name in info.get("relative_file_paths") or []]
        custom = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    except (yaml.YAMLError, KeyError, TypeError, AttributeError) as err:
        raise LogError(f"{meta}: not a rosbag2 metadata file ({err})") from err
    if storage != "mcap":
        raise LogError(f"{bag}: storage {storage!r}; only 'mcap' bags are read")
    if info.get("compression_mode"):
        raise LogError(
            f"{bag}: compression mode {info['compression_mode']!r}; only uncompressed bags "
            "(compressed MCAP chunks are fine) are read"
        )
    if not files:
        raise LogError(f"{meta}: names no files")
    return files, custom


def _typestore(records: McapRecords) -> Typestore:
    """The message definitions a bag file carries (those of :func:`typestore` if one
    lacks them).

    Raises:
        LogError: a schema that is not ``ros2msg`` or ``ros2idl``, or does not parse.
    """
    types: dict[str, Any] = {}
    sep = "=" * 80 + "\n"
    try:
        for s in records.schemas.values():
            text = s.data.decode()
            if not text.strip():
                return typestore()
            if s.encoding == "ros2msg":
                types.update(get_types_from_msg(text, s.name))
            elif s.encoding != "ros2idl":
                raise LogError(f"{records.path}: schema {s.name} is {s.encoding!r}, not ros2msg")
            elif text.startswith(f"{sep}IDL: "):
                for part in text.split(sep)[1:]:
                    types.update(get_types_from_idl(part.split("\n", 1)[1]))
            else:
                types.update(get_types_from_idl(text))
        store = get_typestore(Stores.EMPTY)
        store.register(types)
    except (TypesysError, UnicodeDecodeError) as err:
        raise LogError(f"{records.path}: unreadable message definitions ({err})") from err
    return store


def read_bag(path: str | Path, records: McapRecords | None = None) -> RunLog:
    """A ROS 2 bag (its folder, or one of its MCAP files) as a :class:`RunLog` of the
    default profile's JSON messages and schema names.

    Args:
        records: the records of ``path`` when it is an MCAP file already read.

    Raises:
        LogError: not a readable bag.
    """
    path = Path(path)
    if path.is_dir():
        files, custom = bag_files(path)
        parts = [read_records(f) for f in files]
    else:
        custom = {}
        parts = [records if records is not None else read_records(path)]
    log = RunLog(path, complete=all(p.complete for p in parts))
    raw: dict[str, dict[str, str]] = {}
    for dotted, value in custom.items():
        name, _, key = dotted.partition(".")
        raw.setdefault(name, {})[key] = value
    for part in parts:
        raw.update(part.metadata)
        for a in part.attachments:
            log.attachments[a.name] = bytes(a.data)
    sources = raw.get(SOURCE_SCHEMAS, {})
    for name, values in raw.items():
        if name not in _BAG_RECORDS:
            log.add_metadata(name, values)
    offset = log.offset_ns
    for part in parts:
        log.messages += _decode(part, sources, offset)
    return log


def _decode(records: McapRecords, sources: Mapping[str, str], offset: int) -> list[Record]:
    store = _typestore(records)
    out = []
    for m in records.messages:
        ch = records.channels[m.channel_id]
        schema = records.schemas.get(ch.schema_id)
        if ch.message_encoding != "cdr" or schema is None:
            raise LogError(
                f"{records.path}: topic {ch.topic} has {ch.message_encoding!r} messages "
                f"{'without' if schema is None else 'with'} a schema; a ROS 2 bag has 'cdr' ones"
            )
        try:
            fields = plain(store.deserialize_cdr(m.data, schema.name))
            name, data = from_ros(schema.name, fields, ch.topic, sources.get(ch.topic))
        except (SerdeError, ValueError, KeyError, TypeError, IndexError) as err:
            raise LogError(
                f"{records.path}: the message on {ch.topic} at log time {m.log_time} is not a "
                f"readable {schema.name} ({type(err).__name__}: {err})"
            ) from err
        out.append(Record((m.log_time - offset) * 1e-9, ch.topic, name, data, m.log_time))
    return out
