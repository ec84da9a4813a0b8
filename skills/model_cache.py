"""Trained models on disk: slots keyed by what trained them, two files a slot, checked.

A skill's models live in ``models_dir/<name>/``; each slot is ``<key>.npz`` (the learned
float arrays, read with ``allow_pickle=False``) and ``<key>.json`` (the metadata: format
version, skill type, constructor parameters, the demonstration files' names and sha256,
and ``content_sha256``), never a pickle. ``key`` is a hash of the slot's inputs: the
skill type, its parameters, the format version and the demonstrations' content (their
sha256 in order; a renamed file is the same demonstration). So switching between two
demonstration sets, or two sets of parameters, and back loads the earlier model instead of
retraining; at most :data:`MAX_SLOTS` slots a skill are kept, the least recently used
removed first.

* Written atomically: each file goes to a temporary file in the same folder, is flushed
  to disk and moved into place with :func:`os.replace`; the two moves happen under an
  exclusive :func:`fcntl.flock` of ``.<key>.lock`` and a reader holds a shared one, so
  another process sees the old pair or the new pair, never a partial file or a mix.
* Checked when read: ``content_sha256`` covers the metadata and every array (names,
  dtypes, shapes, bytes); a file that is not a regular file (a directory, a FIFO: never
  opened blocking), empty, truncated, not JSON / NPZ, of the wrong structure, edited, or
  that does not rebuild a skill is a bad entry: :func:`fetch_model` retrains it with one
  warning naming the file and the reason, and replaces it.
* :func:`fetch_model` loads the slot whose stored inputs match the task's, and trains
  (and saves) it otherwise, saying what it trains through ``announce``.

Model names are names (:mod:`skills.names`): a name that is a path is refused.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import stat
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from skills.contract import SkillContract
from skills.exceptions import SkillError
from skills.names import path_in

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]
#: version of the files' layout; a model of another version is retrained
FORMAT_VERSION = 2
#: the metadata key holding the hash of the model's content
HASH_KEY = "content_sha256"
#: a model file larger than this is not one (a 15-component pose model is ~60 KB)
MAX_MODEL_BYTES = 64 * 2**20
#: slots kept per skill (each a trained model, ~60 KB); beyond it the least recently used
#: slot is removed when a new one is saved
MAX_SLOTS = 8
#: hex digits of a slot's key (64 bits: two different inputs never meet in practice)
KEY_DIGITS = 16


class ModelNotCached(SkillError):
    """Neither file of the model exists (a first run): nothing to warn about."""


class OutdatedModel(SkillError):
    """A model written by another format version: retrained without a warning."""


def model_stem(models_dir: str | Path, name: str) -> Path:
    """``models_dir/<name>``, the folder of the skill's slots.

    Raises:
        SkillError: ``name`` is not a name (:func:`skills.names.path_in`).
    """
    return path_in(models_dir, name)


def slot_key(metadata: Mapping[str, Any]) -> str:
    """The key of the slot for a model's inputs: a hash of its format version, skill type,
    parameters and the demonstrations' sha256 (in order; not their file names)."""
    inputs = {
        "format_version": metadata.get("format_version"),
        "skill_type": metadata.get("skill_type"),
        "params": metadata.get("params"),
        "demonstrations": [d.get("sha256") for d in metadata.get("demonstrations", [])],
    }
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_DIGITS]


def slot_stem(models_dir: str | Path, name: str, metadata: Mapping[str, Any]) -> Path:
    """``models_dir/<name>/<key>``: the stem of the slot's two files."""
    return model_stem(models_dir, name) / slot_key(metadata)


def slots(models_dir: str | Path, name: str) -> list[Path]:
    """The stems of the skill's slots (those with a metadata file), most recently used
    first."""
    folder = model_stem(models_dir, name)
    try:
        found = [p for p in folder.glob("*.json") if not p.name.startswith(".")]
    except OSError:
        return []
    stamped = []
    for js in found:
        try:
            stamped.append((js.stat().st_mtime_ns, js.with_suffix("")))
        except OSError:  # removed meanwhile
            continue
    return [stem for _, stem in sorted(stamped, key=lambda item: (-item[0], item[1].name))]


def model_files(path_stem: str | Path) -> tuple[Path, Path]:
    """``(<stem>.npz, <stem>.json)``: the suffixes appended, never replacing a dot of the
    name (``reach.left`` and ``reach.right`` are two models)."""
    stem = Path(path_stem)
    return stem.with_name(f"{stem.name}.npz"), stem.with_name(f"{stem.name}.json")


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes.

    Raises:
        SkillError: the file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as err:
        raise SkillError(f"{path}: demonstration file not found or unreadable ({err})") from err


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
        with _locked(path_stem, exclusive=True):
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
def _locked(path_stem: Path, exclusive: bool) -> Iterator[None]:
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
    with _locked(path_stem, exclusive=False):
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


# -- training ------------------------------------------------------------------------------
def _metadata(skill_type: str, skill: Any, demo_paths: Sequence[str | Path]) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION,
        "skill_type": skill_type,
        "params": skill.get_params(),
        "demonstrations": [{"file": Path(p).name, "sha256": file_sha256(p)} for p in demo_paths],
    }


def train_skill(
    skill_type: str, params: Mapping[str, Any], demo_paths: Sequence[str | Path]
) -> Any:
    """Create and train a skill on demonstration MCAP files (see :mod:`hal.demonstration`).

    Each file is checked as it is read, and the set as a whole
    (:func:`skills.demonstration_set.check_demonstration_set`). Pose skills learn from
    ``Demonstration.pose`` (n, 7), the pose7 layout; a skill created with ``pose=False``
    learns from ``Demonstration.position`` (n, 3).

    Raises:
        SkillError: a file that cannot be used (naming it, the sample and why), files that
            do not belong together, or the skill's own refusal.
    """
    return _train(skill_type, params, demo_paths)[0]


def _read_demonstrations(demo_paths: Sequence[str | Path]) -> list[Any]:
    from hal.demonstration import read_demonstration
    from hal.exceptions import DemonstrationError

    try:
        return [read_demonstration(p) for p in demo_paths]
    except DemonstrationError as err:
        raise SkillError(str(err)) from err


def _train(
    skill_type: str, params: Mapping[str, Any], demo_paths: Sequence[str | Path]
) -> tuple[Any, SkillContract]:
    """The trained skill and the contract of its demonstrations."""
    from skills.demonstration_set import check_demonstration_set
    from skills.registry import create_skill

    skill = create_skill(skill_type, params)
    demos = _read_demonstrations(demo_paths)
    check_demonstration_set(list(zip(demo_paths, demos)))
    use_pose = getattr(skill, "pose", None) is not False
    Y = [d.pose if use_pose else d.position for d in demos]
    skill.imitate([d.t for d in demos], Y)
    return skill, contract_of(demos)


def contract_of(demos: Sequence[Any]) -> SkillContract:
    """The region demonstrations (:class:`hal.demonstration.Demonstration`) covered."""
    return SkillContract.from_demonstrations([d.t for d in demos], [d.position for d in demos])


def demonstration_contract(demo_paths: Sequence[str | Path]) -> SkillContract:
    """The region of demonstration files, without training on them.

    Raises:
        SkillError: a file that cannot be read (naming it).
    """
    return contract_of(_read_demonstrations(demo_paths))


def _stored_contract(meta: Mapping[str, Any], demo_paths: Sequence[str | Path]) -> SkillContract:
    """The contract kept with a model, or (a model saved before contracts were) the one
    of its demonstrations."""
    if isinstance(meta.get("contract"), Mapping):
        try:
            return SkillContract.from_dict(meta["contract"])
        except SkillError as err:
            log.warning("the stored contract is unusable (%s): taken from the demonstrations", err)
    return demonstration_contract(demo_paths)


@dataclass(frozen=True)
class CachedModel:
    """A trained skill and where it is kept.

    Attributes:
        skill: the trained skill.
        stem: its slot's stem (``<stem>.npz``, ``<stem>.json``).
        trained: True when it was trained now, False when loaded from the slot.
        metadata: the slot's inputs (type, parameters, demonstrations, format version).
        contract: the region the demonstrations covered (:mod:`skills.contract`).
        saved: False when it was trained but could not be saved (a read-only folder).
    """

    skill: Any
    stem: Path
    trained: bool
    metadata: dict[str, Any]
    contract: SkillContract
    saved: bool = True


def fetch_model(
    name: str,
    skill_type: str,
    params: Mapping[str, Any],
    demo_paths: Sequence[str | Path],
    models_dir: str | Path,
    announce: Callable[[str], None] | None = None,
) -> CachedModel:
    """The trained skill ``name`` for these inputs: loaded from its slot when there is
    one, else trained and saved in a new slot (the least recently used slot beyond
    :data:`MAX_SLOTS` removed).

    A bad slot (see the module) is retrained with one warning naming the file and the
    reason; a model that cannot be saved is used all the same, with a warning.

    Args:
        name: the skill's name, the folder of its slots in ``models_dir`` (e.g.
            ``"grasp_bottle"``; a name, not a path).
        skill_type: registered type, e.g. ``"gmr_dmp"``.
        params: constructor parameters from the task file.
        demo_paths: demonstration MCAP files; their bytes' sha256 choose the slot.
        models_dir: folder of the skills' slot folders.
        announce: called with one line before training (what is trained, on how many
            demonstrations, why) and one after (where the model went).

    Raises:
        SkillError: an invalid name, bad parameters, or demonstrations that cannot be used.
    """
    from skills.registry import create_skill

    fresh = create_skill(skill_type, params)
    wanted = _metadata(skill_type, fresh, demo_paths)
    stem = slot_stem(models_dir, name, wanted)
    why = "no model for these demonstrations and parameters yet"
    try:
        meta, arrays = read_model(stem)
        if slot_key(meta) == slot_key(wanted):
            skill = build_skill(stem, meta, arrays)
            contract = _stored_contract(meta, demo_paths)
            _touch(stem)
            log.info("loaded skill %s from %s", name, stem)
            return CachedModel(skill, stem, trained=False, metadata=meta, contract=contract)
        why = f"{model_files(stem)[1]} holds another model"
        log.warning("retraining skill %s: %s", name, why)
    except ModelNotCached:
        log.info("training skill %s (no model in %s yet)", name, stem.parent)
    except OutdatedModel as err:
        why = str(err)
        log.info("retraining skill %s: %s", name, err)
    except SkillError as err:
        why = str(err)
        log.warning("retraining skill %s: %s", name, err)
    if announce is not None:
        announce(f"training skill {name} ({skill_type}) on {len(demo_paths)} demonstrations: {why}")
    skill, contract = _train(skill_type, params, demo_paths)
    saved = True
    try:
        save_skill(skill, skill_type, stem, {**wanted, "contract": contract.to_dict()})
        prune_slots(models_dir, name, keep=stem)
    except SkillError as err:
        saved = False
        log.warning("skill %s trained but not cached: %s", name, err)
    if announce is not None:
        where = model_files(stem)[0] if saved else "not saved (see the warning)"
        announce(f"trained skill {name}: {where}")
    return CachedModel(skill, stem, True, wanted, contract, saved)


def get_or_train(
    name: str,
    skill_type: str,
    params: Mapping[str, Any],
    demo_paths: Sequence[str | Path],
    models_dir: str | Path,
) -> Any:
    """The trained skill of :func:`fetch_model` (loaded or trained), without where it is
    kept."""
    return fetch_model(name, skill_type, params, demo_paths, models_dir).skill


def _touch(stem: Path) -> None:
    """Mark the slot used now (its metadata file's time orders the slots for removal)."""
    try:
        os.utime(model_files(stem)[1])
    except OSError:  # a read-only cache: the order of removal is then the writing order
        pass


def prune_slots(
    models_dir: str | Path, name: str, keep: Path, limit: int | None = None
) -> None:
    """Remove the skill's least recently used slots beyond ``limit`` (default
    :data:`MAX_SLOTS`), never ``keep``.

    Each slot goes under its exclusive lock, so a process reading it finishes first.
    """
    bound = MAX_SLOTS if limit is None else limit
    stale = [stem for stem in slots(models_dir, name) if stem != keep][max(bound - 1, 0) :]
    for stem in stale:
        with _locked(stem, exclusive=True):
            for path in model_files(stem):
                path.unlink(missing_ok=True)
            stem.with_name(f".{stem.name}.lock").unlink(missing_ok=True)
        log.info("removed the least recently used model of skill %s: %s", name, stem)
