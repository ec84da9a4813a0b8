"""What the control loop hands the log's formatter: batches of samples, as bytes.

A batch is the telemetry records of a run of ticks (raw float64 rows, laid out by
:class:`RecordLayout`) and the ordered items between them (world samples, ``/tf``
samples, events, transitions, attachments, flush and close), each ``(records before it,
kind, payload)``. :func:`encode_batch` makes one ``bytes`` of them: the records, a raw
region with the items' bytes and float64 arrays, and the items as JSON in which each of
those is a reference into the raw region (floats keep every bit: JSON writes repr). No
pickle: both ends are this package's, and nothing in a batch can construct objects.

The same bytes go to the formatter on the control thread (``writer="inline"``) or through
a pipe to the writer process (``writer="process"``), so both write the same messages.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from orchestrator.exceptions import OrchestratorError

#: item kinds: an interned JSON text (state, phase, arms), a world sample, the world's
#: layout (its grippers, objects, containers and figures), a ``/tf`` sample, a HAL event,
#: a transition, an attachment, "end the chunk", "finish the file"
STRING, WORLD, WORLD_LAYOUT, LINKS, EVENT, TRANSITION, ATTACH, FLUSH, CLOSE = range(9)

_LENGTHS = struct.Struct("<QQ")


#: the outcomes a run ends with when its log cannot go on: a write failed (a full disk, a
#: killed writer process), the log reached its size limit
LOG_ERROR, LOG_FULL = "log_error", "log_full"


class LogWriterError(OrchestratorError):
    """The log's writer could not start or failed (a write error, its process died).

    Attributes:
        outcome: what the run ends with (:data:`LOG_ERROR`).
    """

    outcome = LOG_ERROR


class LogFullError(LogWriterError):
    """The log reached its size limit; the writer goes on (the run's end, the ``result``
    and the summary are still written)."""

    outcome = LOG_FULL


def write_error(path: object, err: BaseException) -> str:
    """One line: the log ``path`` could not be written (``err``) and what is kept."""
    if isinstance(err, OSError) and err.errno is not None:
        what = f"[Errno {err.errno}] {err.strerror}"
    else:
        what = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
    return f"cannot write the log {path}: {what}; {kept(path)}"


def kept(path: object) -> str:
    """What a log cut short still holds, and how to rebuild it."""
    return (
        "messages up to the last flush are kept "
        f"(`task-log recover {path} -o FIXED.mcap` rebuilds an indexed file)"
    )


def full_message(path: object, max_bytes: int) -> str:
    """One line: the log ``path`` reached ``max_bytes``."""
    return (
        f"the log {path} reached its size limit of {max_bytes / 1e6:.6g} MB"
        f" ({max_bytes} bytes); the run is stopped and the log finished"
    )


class BatchWriter(Protocol):
    """Where the batches go: the formatter on this thread, or the writer process."""

    def send(self, data: bytes) -> None:
        """Write (or queue) one batch.

        Raises:
            LogFullError: the log reached its size limit (once; the batch is written, and
                so are the later ones).
            LogWriterError: the writer failed (once; later batches are dropped).
        """

    def close(self, data: bytes, quiet: bool) -> None:
        """Write the last batch (it ends with the close item) and return when the file is
        finished (or, after a failure :meth:`send` raised, at once).

        Raises:
            LogWriterError: the writer failed now (unless ``quiet``: then logged).
        """

    def reap(self, timeout: float) -> None:
        """After :meth:`close`: wait up to ``timeout`` s for whatever ran the writer."""


@dataclass(frozen=True)
class RecordLayout:
    """Where the numbers of one telemetry record are (all float64).

    The head (:attr:`HEAD` numbers): robot time [s]; a state is active (0/1); the ids of
    its name, phase and arms (interned :data:`STRING` items); its distance to the goal
    [m]; it has a goal (0/1); it has a reference (0/1). Then each arm's gripper pose7;
    each arm's joint positions [rad] and velocities [rad/s]; each arm's commanded joint
    velocities [rad/s] (zeros for an arm the state does not move); the first motion's
    goal and reference pose7 (zeros when there is none).

    Attributes:
        arms: the arms' names; n_joints: each arm's joint count.
    """

    arms: tuple[str, ...]
    n_joints: tuple[int, ...]

    HEAD = 8

    @property
    def size(self) -> int:
        """float64 numbers per record."""
        return self.HEAD + 7 * len(self.arms) + 3 * sum(self.n_joints) + 14


def encode_batch(records: bytes | bytearray, items: list[Any]) -> bytes:
    """One batch: ``records`` (float64 rows) and ``items`` (JSON values, bytes, float64
    arrays, numpy scalars; tuples arrive as lists). A dict whose keys are exactly the
    format's own (``$b``, ``$a`` and ``shape``, ``$d``) must go through :func:`escape`
    first: the framework's items have none, a HAL event's data may."""
    raw = bytearray()

    def value(obj: Any) -> Any:
        if isinstance(obj, (bytes, bytearray)):
            at = len(raw)
            raw.extend(obj)
            return {"$b": [at, len(obj)]}
        if isinstance(obj, np.ndarray):
            data = np.ascontiguousarray(obj, dtype=np.float64)
            at = len(raw)
            raw.extend(data.tobytes())
            return {"$a": [at, data.size], "shape": data.shape}
        if isinstance(obj, np.generic):
            return obj.item()
        raise TypeError(f"cannot send {type(obj).__name__} to the log writer")

    body = json.dumps(items, default=value, separators=(",", ":")).encode()
    return _LENGTHS.pack(len(records), len(raw)) + bytes(records) + bytes(raw) + body


_OURS = ({"$b"}, {"$a", "shape"}, {"$d"})


def _looks_like_ours(value: Any) -> bool:
    """Whether a plain dict in ``value`` has exactly the keys the batch format uses."""
    if isinstance(value, dict):
        return value.keys() in _OURS or any(_looks_like_ours(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_looks_like_ours(v) for v in value)
    return False


def _escaped(value: Any) -> Any:
    if isinstance(value, dict):
        if value.keys() in _OURS:
            return {"$d": [[k, _escaped(v)] for k, v in value.items()]}
        return {k: _escaped(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_escaped(v) for v in value]
    return value


def escape(value: Any) -> Any:
    """Free-form data (a HAL event's ``data``) made safe for a batch: a dict with exactly
    the keys the format uses for its references is sent as ``{"$d": [[key, value], ...]}``
    and comes back as it was. The framework's own items never need it."""
    return _escaped(value) if _looks_like_ours(value) else value


def decode_batch(data: bytes) -> tuple[bytes, list[Any]]:
    """The ``(records, items)`` of :func:`encode_batch`.

    Raises:
        ValueError: a reference outside the batch's raw region.
    """
    n_records, n_raw = _LENGTHS.unpack_from(data)
    start = _LENGTHS.size
    records = data[start : start + n_records]
    base = start + n_records
    raw = memoryview(data)[base : base + n_raw]

    def span(ref: Any, width: int) -> tuple[int, int]:
        at, n = ref
        if not (type(at) is int and type(n) is int and 0 <= at and 0 <= n):
            raise ValueError(f"bad reference {ref!r} in a log batch")
        if at + n * width > n_raw:
            raise ValueError(f"reference {ref!r} past the batch's {n_raw} raw bytes")
        return at, n

    def value(obj: dict[str, Any]) -> Any:
        keys = obj.keys()
        if keys == {"$b"}:
            at, n = span(obj["$b"], 1)
            return bytes(raw[at : at + n])
        if keys == {"$a", "shape"}:
            at, n = span(obj["$a"], 8)
            return np.frombuffer(raw, dtype=np.float64, count=n, offset=at).reshape(obj["shape"])
        if keys == {"$d"}:  # an escaped dict of the data
            return dict(obj["$d"])
        return obj

    items = json.loads(data[base + n_raw :], object_hook=value)
    return records, items
