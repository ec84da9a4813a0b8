"""The MCAP run log: an observer of the state machine and the control loop.

The log opens as it is in Foxglove (docs/logs.md; a layout in docs/foxglove_layout.json).
Topics (JSON encoding; the ``foxglove.*`` schemas are Foxglove's published ones, the rest
in :mod:`orchestrator.logging.messages`):

* ``/robot_description`` (``std_msgs/msg/String``): the robot's URDF, once at the start;
* ``/tf_static`` (``foxglove.FrameTransforms``): the links fixed in their parent, once;
* ``/tf`` (``foxglove.FrameTransforms``): the moving links in their parents, at
  ``links_hz`` (the URDF animates in Foxglove's 3-D panel);
* ``/robot/joint_states`` (``foxglove.JointStates``): every joint's position and velocity;
* ``/robot/joint_commands`` (``foxglove.JointStates``): the commanded joint velocities;
* ``/robot/<arm>/ee_pose`` (``foxglove.PoseInFrame``): the gripper frames;
* ``/scene`` (``foxglove.SceneUpdate``): each object's shape (once, locked to its frame),
  the containers' contents and the current goal (:mod:`orchestrator.logging.scene_view`);
* ``/world/tf`` (``foxglove.FrameTransforms``): each object's frame in ``base``;
* ``/task/transitions`` (``task.Transition``): every state change;
* ``/task/status`` (``task.Status``): state, phase, arms, distance, the first motion's goal
  and skill reference (Foxglove's State Transitions panel plots ``/task/status.state``);
* ``/events`` (``foxglove.Log``): the HAL events of each step (clipped, timed-out, refused
  commands, gripper events);
* ``/robot/grippers`` (``robot.Grippers``), ``/world/objects`` (every object's pose and who
  holds it), ``/world/liquid`` (the containers' ``liquid_ml`` and the world's figures;
  only when the scene has containers) at ``world_hz``.

Attachments: the robot's URDF (``robot/<type>.urdf``; with ``logging.meshes: embed`` its
mesh files too, each under the ``package://`` URI the URDF names it by), the task file
and every learned skill (JSON). Metadata: ``run`` (task, seed, package version, world
draw, time offset) and ``result`` (outcome, checks, their figures such as ``poured_ml``,
...), strings as they are and other values as JSON. Log times are ``time_offset_ns`` (the
wall clock at the start) plus robot time. Chunks are zstd-compressed unless
``logging.compression`` says otherwise.

One path writes the file: each tick the :class:`~orchestrator.logging.log_sampler.LogSampler`
copies numbers from the tick's snapshot, and the
:class:`~orchestrator.logging.log_formatter.LogFormatter` turns its batches into
messages, on the control thread (``writer="inline"``) or in a forked process
(``writer="process"``, what ``run-task`` uses; a SIGKILL of the control process then loses
only its last batch). The formatter ends the chunk at every transition and at least every
``flush_s`` seconds of wall time, so a killed process loses at most that much;
:meth:`McapLogger.close` writes the summary (call it from ``finally``).

Faults (docs/logs.md, *Faults*): a log path no run can write (a folder, a device, under a
file, not writable) or one another run writes is refused before anything is written
(:class:`LogPathError`, one line); the path is held by an advisory lock
(:class:`LogLock`) until the file is finished. A write that fails during the run (a full
disk, a killed writer process) or a log that reaches ``max_bytes`` ends the run through
the machine's failure final with the outcome ``log_error`` or ``log_full``
(:meth:`~orchestrator.control_loop.ControlLoop.end_run`), the reason naming the file.
"""

from __future__ import annotations

import json
import logging
import os
import time as wall
from pathlib import Path
from typing import IO, Any

from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.exceptions import TaskRuntimeError
from orchestrator.logging.inline_writer import InlineWriter
from orchestrator.logging.link_frames import LinkFrames
from orchestrator.logging.log_batch import BatchWriter, LogWriterError, RecordLayout
from orchestrator.logging.log_formatter import LogSetup
from orchestrator.logging.log_sampler import LogSampler
from orchestrator.logging.mcap_writer import MAGIC, compressor
from orchestrator.logging.scene_view import scene_objects
from orchestrator.logging.writer_process import ProcessWriter
from orchestrator.schema.models import LoggingSpec

_log = logging.getLogger(__name__)


#: the size at which a log ends the run with ``log_full`` when nothing says otherwise
MAX_BYTES = 2 * 2**30


class LogPathError(TaskRuntimeError):
    """A log path no run can write now: a folder, a device, under a file, not writable,
    a file that is not a log, or one another run writes. The message is one line naming
    the file (``run-task`` exits 2 with it)."""


def _os_error(err: OSError) -> str:
    return f"[Errno {err.errno}] {err.strerror}" if err.errno is not None else str(err)


def check_log_path(path: Path) -> None:
    """Refuse a path a log cannot be written to; nothing is written here.

    Raises:
        LogPathError: the path is a folder or not a regular file (``/dev/full``), a folder
            on its way is a file, or it is an existing file that is not an MCAP log (a
            task file named by mistake: never replaced).
    """
    try:
        if path.is_dir():
            raise LogPathError(f"{path}: a folder, not a log file (name the .mcap file in it)")
        if path.exists() and not path.is_file():
            raise LogPathError(f"{path}: not a regular file (a device, a pipe); a log is a file")
        for folder in path.parents:  # the nearest existing one must be a folder
            if folder.exists():
                if not folder.is_dir():
                    raise LogPathError(f"{path}: {folder} is a file, not a folder")
                break
        if path.is_file() and path.stat().st_size > 0:
            with path.open("rb") as f:
                start = f.read(len(MAGIC))
            if start != MAGIC:
                raise LogPathError(
                    f"{path}: an existing file that is not an MCAP log; not replacing it"
                )
    except OSError as err:
        raise LogPathError(f"cannot write the log {path}: {_os_error(err)}") from err


class LogLock:
    """The advisory lock of a log path: ``fcntl.flock`` on ``FILE.lock`` beside the log,
    which holds the pid of the run that took it. :meth:`take` takes it before anything is
    written; :meth:`release` removes the lock file and lets go (after the file is
    finished). A forked writer process inherits the lock: a run killed before its writer
    finished still holds the path until the writer has. Without ``fcntl`` (not POSIX)
    nothing is locked.

    Attributes:
        path: the log; lock_path: the lock file.
    """

    def __init__(self, path: Path, lock_path: Path, fd: int) -> None:
        self.path, self.lock_path, self._fd = path, lock_path, fd

    @classmethod
    def take(cls, path: str | Path) -> LogLock:
        """Check ``path`` (:func:`check_log_path`), create its folder, lock it.

        Raises:
            LogPathError: the path cannot be written, or another run holds it ("FILE is
                being written by another run (pid N)").
        """
        path = Path(path)
        check_log_path(path)
        lock_path = path.with_name(path.name + ".lock")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            import fcntl
        except ImportError:
            return cls(path, lock_path, -1)
        except OSError as err:
            raise LogPathError(f"cannot write the log {path}: {_os_error(err)}") from err
        for _ in range(5):
            try:
                fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as err:
                raise LogPathError(
                    f"cannot write the log {path}: its lock file {lock_path}: {_os_error(err)}"
                ) from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # held
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise LogPathError(
                    f"{path} is being written by another run (pid {holder})"
                ) from None
            try:  # the holder may have removed the file between our open and our lock
                same = os.path.samestat(os.fstat(fd), os.stat(lock_path))
            except OSError:
                same = False
            if same:
                try:  # for the message of a run that finds it taken; the lock works without
                    os.ftruncate(fd, 0)
                    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                except OSError:
                    pass
                return cls(path, lock_path, fd)
            os.close(fd)
        raise LogPathError(f"{path}: its lock file {lock_path} keeps being replaced")

    @staticmethod
    def holder(path: str | Path) -> int | None:
        """The pid of the run writing ``path`` now (its lock held; 0 when the pid cannot
        be read), None when no run holds it."""
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock is ever taken
            return None
        path = Path(path)
        try:
            fd = os.open(path.with_name(path.name + ".lock"), os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            return None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError:  # held by a writer
                text = os.pread(fd, 32, 0).decode(errors="replace").strip()
                return int(text) if text.isdigit() else 0
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def release(self) -> None:
        """Remove the lock file and let go; safe to call twice."""
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            try:
                os.unlink(self.lock_path)  # while still held: no one locks a removed file
            except OSError:
                pass
            os.close(fd)


def open_log(path: Path) -> IO[bytes]:
    """The log's stream: ``path`` created or replaced (a warning says so).

    Raises:
        LogPathError: it cannot be opened for writing.
    """
    if path.exists():
        _log.warning("replacing the earlier log %s", path)
    try:
        return path.open("wb")
    except OSError as err:
        raise LogPathError(f"cannot write the log {path}: {_os_error(err)}") from err


def plain_strings(values: dict[str, Any]) -> dict[str, str]:
    """Metadata values as MCAP wants them: a string as it is, anything else as JSON."""
    return {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}


class McapLogger:
    """Writes one run to an MCAP file.

    Args:
        path: the log file (parent folders are created).
        loop: the control loop to observe (its machine and its ticks).
        run_info: JSON-able run metadata (task, seed, version, ...).
        telemetry_hz: rate of joint states, gripper poses and task status (<= control rate).
        links_hz: rate of ``/tf`` (0: never); world_hz: objects, liquid and grippers.
        flush_s: longest wall time between two chunk ends.
        chunk_kib: chunk size that also ends a chunk.
        compression: of the chunks, ``"zstd"`` (the default: ~9x smaller), ``"lz4"`` or
            ``""`` (none: see ``benchmarks/control_tick.py --compression``).
        writer: ``"inline"`` formats and writes on the control thread; ``"process"``
            in a forked writer process (the same messages), or inline when no process can
            be forked here. :attr:`writer_kind` says which.
        embed_meshes: attach the robot's mesh files (else the URDF's ``package://`` URIs
            are resolved by a viewer's package path).
        live_port: also serve the messages to Foxglove over WebSocket on this loopback
            port (None: no live view).
        robot_type: the robot's ``robot.type`` (names the URDF attachment).
        max_bytes: the log's size limit: reached, the run ends with ``log_full`` (the file
            is finished a little above it: the batches in flight, the summary).
        lock: the path's :class:`LogLock` when the caller took it already (the logger
            owns it from the call on); None: taken here.

    Raises:
        LogPathError: the path cannot be written or another run holds it.
    """

    @classmethod
    def from_task(
        cls,
        path: str | Path,
        loop: ControlLoop,
        run_info: dict[str, Any],
        spec: LoggingSpec,
        compression: str | None = None,
        writer: str = "inline",
        live_port: int | None = None,
        lock: LogLock | None = None,
    ) -> McapLogger:
        """A logger with the rates, chunking, compression (unless ``compression`` says
        otherwise), meshes and size limit of a task file's ``logging`` block."""
        if compression is None:
            compression = "" if spec.compression == "none" else spec.compression
        max_bytes = int(spec.max_mb * 1e6)  # logging.max_mb, MB: 10^6 bytes
        return cls(
            path,
            loop,
            run_info,
            spec.telemetry_hz,
            spec.links_hz,
            spec.world_hz,
            spec.flush_s,
            spec.chunk_kib,
            compression,
            writer,
            embed_meshes=spec.meshes == "embed",
            live_port=live_port,
            robot_type=loop.task.robot.type,
            max_bytes=max_bytes,
            lock=lock,
        )

    def __init__(
        self,
        path: str | Path,
        loop: ControlLoop,
        run_info: dict[str, Any],
        telemetry_hz: float = 100.0,
        links_hz: float = 10.0,
        world_hz: float = 20.0,
        flush_s: float = 1.0,
        chunk_kib: int = 1024,
        compression: str = "zstd",
        writer: str = "inline",
        embed_meshes: bool = False,
        live_port: int | None = None,
        robot_type: str = "robot",
        max_bytes: int = MAX_BYTES,
        lock: LogLock | None = None,
    ) -> None:
        try:
            if writer not in ("inline", "process"):
                raise ValueError(f"unknown log writer {writer!r}; valid: 'inline', 'process'")
            compressor(compression)  # an unknown one fails here, not in the writer process
        except ValueError:
            if lock is not None:
                lock.release()
            raise
        self.path = Path(path)
        self.lock = lock if lock is not None else LogLock.take(self.path)
        try:
            self.loop = loop
            robot = loop.robot
            rate = robot.rate_hz
            every = max(1, round(rate / min(telemetry_hz, rate)))
            links_every = max(1, round(rate / min(links_hz, rate))) if links_hz > 0 else 0
            world_every = max(1, round(rate / min(world_hz, rate)))
            self.offset_ns = wall.time_ns()
            arms = tuple(loop.snapshot.arms)
            joint_names = tuple(tuple(robot.arm(side).joint_names) for side in arms)
            layout = RecordLayout(arms, tuple(len(names) for names in joint_names))
            tree = robot.link_tree()
            links = LinkFrames(tree, robot.moving_link_transforms) if links_every else None
            run = {**run_info, "time_offset_ns": self.offset_ns}
            setup = LogSetup(
                layout,
                joint_names,
                self.offset_ns,
                plain_strings(run),
                flush_s,
                chunk_kib * 1024,
                compression,
                links,
                start_ns=self.offset_ns + round(loop.snapshot.time * 1e9),
                model=robot.model_files(),
                robot_type=robot_type,
                embed_meshes=embed_meshes,
                scene=scene_objects(robot.world, tree.names),
                live_port=live_port,
            )
            stream = open_log(self.path)  # the lock is ours: the file is ours to replace
            sink: BatchWriter | None = None
            if writer == "process":
                try:
                    sink = ProcessWriter(self.path, stream, setup, max_bytes)
                except LogWriterError as err:
                    _log.warning("writing the log in-process: %s", err)
            if sink is None:
                sink = InlineWriter(self.path, stream, setup, max_bytes)
            self.writer: BatchWriter = sink
            self.writer_kind = "process" if isinstance(self.writer, ProcessWriter) else "inline"
            self.sampler = LogSampler(
                loop, layout, every, world_every, links_every, self.offset_ns, self.writer
            )
            self._unsubscribe = [
                loop.machine.subscribe(self.sampler.on_transition),
                loop.subscribe_tick(self.sampler.on_tick),
            ]
        except BaseException:
            self.lock.release()
            raise

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` ran."""
        return self.sampler.closed

    @property
    def failure(self) -> LogWriterError | None:
        """The writer's failure during the run (the run was ended with its outcome)."""
        return self.sampler.failure

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """Add an attachment (the task file, a learned skill)."""
        self.sampler.attach(name, media_type, data)

    def flush(self) -> None:
        """End the current chunk and push everything to the file."""
        self.sampler.flush()

    def close(self, result: RunResult | None = None, error: str | None = None) -> None:
        """Write the ``result`` metadata and the summary, release the path; safe to call
        twice. After a :attr:`failure` there is nothing to write: it only ends the writer.

        Raises:
            LogWriterError: the writer failed now (not raised with an ``error``).
        """
        if self.closed:
            return
        data: dict[str, Any] | None = None
        if result is not None or error is not None:
            data = result.to_dict() if result is not None else {}
            if error is not None:
                data["error"] = error
                data.setdefault("outcome", "error")
        meta = None if data is None else plain_strings(data)
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        try:
            self.sampler.close(meta, quiet=error is not None)
        finally:
            self.lock.release()

    def reap(self, timeout: float = 5.0) -> None:
        """After :meth:`close`: wait for the writer process to exit (``close`` returns as
        soon as the file is finished; the process's exit takes a few ms more)."""
        if self.closed:
            self.writer.reap(timeout)
