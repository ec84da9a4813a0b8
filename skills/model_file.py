"""One trained model on disk: its two files, written atomically, read back and checked.

A model is ``<stem>.npz`` (the learned float arrays, read with ``allow_pickle=False``) and
``<stem>.json`` (the metadata: format version, skill type, constructor parameters, what
trained it, and ``content_sha256``), never a pickle.

* Written atomically: each file goes to a temporary file in the same folder, is flushed
  to disk and moved into place with :func:`os.replace`; the two moves happen under an
  exclusive :func:`fcntl.flock` of ``.<key>.lock`` and a reader holds a shared one, so
  another process sees the old pair or the new pair, never a partial file or a mix.
* Checked when read: ``content_sha256`` covers the metadata and every array (names,
  dtypes, shapes, bytes); a file that is not a regular file (a directory, a FIFO: never
  opened blocking), empty, truncated, not JSON / NPZ, of the wrong structure, edited, or
  that does not rebuild a skill is refused with a :class:`~skills.exceptions.SkillError`
  naming the file and the reason.

Where the models live, and when one is trained again: :mod:`skills.model_cache`.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import stat
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from skills.exceptions import SkillError

FloatArray = NDArray[np.float64]

#: version of the files' layout; a model of another version is retrained
FORMAT_VERSION = 2
#: the metadata key holding the hash of the model's content
HASH_KEY = "content_sha256"
#: a model file larger than this is not one (a 15-component pose model is ~60 KB)
MAX_MODEL_BYTES = 64 * 2**20


class ModelNotCached(SkillError):
    """Neither file of the model exists (a first run): nothing to warn about."""


class OutdatedModel(SkillError):
    """A model written by another format version: retrained without a warning."""


def model_files(path_stem: str | Path) -> tuple[Path, Path]:
    """``(<stem>.npz, <stem>.json)``: the suffixes appended, never replacing a dot of the
    name (``reach.left`` and ``reach.right`` are two models)."""
    stem = Path(path_stem)
    return stem.with_name(f"{stem.name}.npz"), stem.with_name(f"{stem.name}.json")


def content_sha256(metadata: Mapping[str, Any], arrays: Mapping[str, FloatArray]) -> str:
    """Hex sha256 of a model: its metadata (as canonical JSON, without ``content_sha256``)
    and each array's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    meta = {k: v for k, v in metadata.items() if k != HASH_KEY}
    h.update(json.dumps(meta, sort_keys=True, separators=(",", ":")).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# -- writing -------------------------------------------------------------------------------
def save_skill(skill: Any, skill_type: str, path_stem: Path, metadata: dict[str, Any]) -> None:
    """Write ``<stem>.npz`` (arrays) and ``<stem>.json`` (``metadata`` with the format
    version and the content hash), each atomically, both under the model's lock.

    Raises:
        SkillError: a file cannot be written (a directory in its place, a read-only folder).
    """
    path_stem = Path(path_stem)
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in skill.to_arrays().items()}
    meta = {**metadata, "format_version": FORMAT_VERSION}
    meta[HASH_KEY] = content_sha256(meta, arrays)
    text = json.dumps(meta, indent=2, sort_keys=True).encode()
    npz, js = model_files(path_stem)
    temps: list[Path] = []
    try:
        path_stem.parent.mkdir(parents=True, exist_ok=True)
        temps.append(_write_temp(npz, lambda f: np.savez(f, **arrays)))  # type: ignore[arg-type]
        temps.append(_write_temp(js, lambda f: f.write(text)))
        with locked(path_stem, exclusive=True):
            for temp, final in zip(temps, (npz, js)):
                os.replace(temp, final)
    except OSError as err:
        raise SkillError(f"cannot write the model files {npz} and {js}: {_one_line(err)}") from err
    finally:
        for temp in temps:
            temp.unlink(missing_ok=True)  # gone once moved into place


def _write_temp(final: Path, write: Callable[[IO[bytes]], object]) -> Path:
    """A new hidden file beside ``final`` holding what ``write`` writes, on disk."""
    temp = final.with_name(f".{final.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # mode as the umask says
    try:
        with os.fdopen(fd, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    return temp


@contextmanager
def locked(path_stem: Path, exclusive: bool) -> Iterator[None]:
    """Hold the model's lock file (``.<name>.lock``): exclusive to replace the files,
    shared to read them. Where locking is not available (not POSIX, a read-only folder
    without a lock file) it does nothing: the content hash still refuses a mixed pair."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover (Windows)
        yield
        return
    lock = path_stem.with_name(f".{path_stem.name}.lock")
    nonblock = getattr(os, "O_NONBLOCK", 0)  # a FIFO in its place must not block us
    fd = -1
    for flags in (os.O_RDWR | os.O_CREAT | nonblock, os.O_RDONLY | nonblock):
        try:
            fd = os.open(lock, flags, 0o666)
            break
        except OSError:
            continue
    try:
        if fd >= 0 and stat.S_ISREG(os.fstat(fd).st_mode):
            fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        if fd >= 0:
            os.close(fd)  # releases the lock


# -- reading -------------------------------------------------------------------------------
def read_model(path_stem: Path) -> tuple[dict[str, Any], dict[str, FloatArray]]:
    """The metadata (without the hash) and the arrays of a model, checked.

    Raises:
        ModelNotCached: neither file exists.
        OutdatedModel: the model was written by another format version.
        SkillError: a bad entry; the message names the file and what is wrong with it.
    """
    npz, js = model_files(path_stem)
    with locked(path_stem, exclusive=False):
        raw = {path: _read_regular(path) for path in (js, npz)}
    missing = [str(p) for p, data in raw.items() if data is None]
    if len(missing) == 2:
        raise ModelNotCached(f"no model files {js} and {npz}")
    if missing:
        raise SkillError(f"{missing[0]}: missing (the model's other file is there)")
    meta = _parse_metadata(js, raw[js])
    arrays = _parse_arrays(npz, raw[npz])
    if content_sha256(meta, arrays) != meta[HASH_KEY]:
        raise SkillError(f"{npz} and {js}: content hash mismatch (edited, or not written together)")
    return {k: v for k, v in meta.items() if k != HASH_KEY}, arrays


def load_skill(path_stem: Path) -> tuple[Any, dict[str, Any]]:
    """Read a model written by :func:`save_skill`; returns (skill, metadata).

    Raises:
        SkillError: missing, outdated or bad files (see :func:`read_model`), or arrays that
            do not rebuild a skill of the stored type.
    """
    meta, arrays = read_model(path_stem)
    return build_skill(Path(path_stem), meta, arrays), meta


def build_skill(path_stem: Path, meta: Mapping[str, Any], arrays: dict[str, FloatArray]) -> Any:
    """The trained skill of checked model files.

    Raises:
        SkillError: naming the files, when the type is unknown or the arrays do not fit it.
    """
    from skills.registry import skill_class

    try:
        cls = skill_class(meta["skill_type"])
        return cls.from_arrays(dict(meta["params"]), arrays)  # type: ignore[attr-defined]
    except (SkillError, TypeError, ValueError, KeyError, IndexError) as err:
        raise SkillError(
            f"{model_files(path_stem)[0]}: does not rebuild a "
            f"{meta.get('skill_type')!r} skill ({_one_line(err)})"
        ) from err


def _read_regular(path: Path) -> bytes | None:
    """The bytes of a regular file (None: it does not exist); never blocks on a FIFO."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        return None
    except OSError as err:  # a socket, no permission
        raise SkillError(f"{path}: cannot be opened ({_one_line(err)})") from err
    chunks: list[bytes] = []
    size = 0
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise SkillError(f"{path}: not a regular file (a {_kind(mode)})")
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
            size += len(chunk)
            if size > MAX_MODEL_BYTES:
                raise SkillError(f"{path}: larger than {MAX_MODEL_BYTES} bytes: not a model file")
    except OSError as err:
        raise SkillError(f"{path}: cannot be read ({_one_line(err)})") from err
    finally:
        os.close(fd)
    if size == 0:
        raise SkillError(f"{path}: empty (0 bytes)")
    return b"".join(chunks)


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "directory"),
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISSOCK, "socket"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
    ):
        if test(mode):
            return name
    return "special file"


def _parse_metadata(path: Path, data: bytes | None) -> dict[str, Any]:
    try:
        meta = json.loads(data or b"")
    except ValueError as err:  # JSONDecodeError, UnicodeDecodeError
        raise SkillError(f"{path}: not JSON ({_one_line(err)})") from err
    if not isinstance(meta, dict):
        raise SkillError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise OutdatedModel(
            f"{path}: format version {meta.get('format_version')!r}, this version writes "
            f"{FORMAT_VERSION}"
        )
    for key, kind in (("skill_type", str), ("params", dict), (HASH_KEY, str)):
        if not isinstance(meta.get(key), kind):
            raise SkillError(
                f"{path}: expected {key!r} as a JSON {'object' if kind is dict else 'string'}, "
                f"got {meta.get(key)!r}"
            )
    return meta


def _parse_arrays(path: Path, data: bytes | None) -> dict[str, FloatArray]:
    try:
        with np.load(io.BytesIO(data or b""), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    # a truncated or damaged zip raises any of BadZipFile, EOFError, ValueError, OSError,
    # zlib.error, NotImplementedError (unknown compression), KeyError
    except Exception as err:
        raise SkillError(
            f"{path}: truncated or not an NPZ file ({type(err).__name__}: {_one_line(err)})"
        ) from err
    for name, a in arrays.items():
        if a.dtype != np.float64:
            raise SkillError(f"{path}: array {name!r} of dtype {a.dtype}, expected float64")
    return arrays


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__
