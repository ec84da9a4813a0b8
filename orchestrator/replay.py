"""Replaying a logged run: its world, seed and overrides, with its task file or another.

A run's log holds what it ran with: the task file and its included files (attachments
``task/...``), the learned models (``skills/<name>.json``: type, parameters, arrays), and
in the ``run`` metadata the seed, the overrides and the world the seed drew. :func:`replay`
runs them again:

* the task: the logged one (its files written to a temporary folder) or ``task``, another
  task file (then the logged world is imposed on its scene, object by object);
* the models: ``logged`` (rebuilt from the log's arrays, bit for bit) or ``current`` (the
  task file's skills, trained or loaded from its cache as a run does).

The same inputs give the same log, message for message: the simulation is deterministic,
and the time stamps are robot time from the run's start (each log's absolute times differ
by its start's wall clock only).
"""

from __future__ import annotations

import json
import struct
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Literal

import numpy as np
from mcap.exceptions import McapError

from orchestrator.control_loop import RunResult
from orchestrator.exceptions import TaskRuntimeError
from orchestrator.schema.loader import LoadedTask
from orchestrator.skill_runner import SkillRunner

Models = Literal["logged", "current"]


class ReplayError(TaskRuntimeError):
    """A log that cannot be replayed (not a run's log, truncated, missing its task)."""


@dataclass(frozen=True)
class LoggedRun:
    """What a run's log says it ran with.

    Attributes:
        path: the log; task: the task's name; task_file: the task file's path as the run
            gave it.
        seed: the world's seed (None: nominal); overrides: the ``--set`` overrides.
        world: the draw record of its start poses; files: ``task/...`` attachments' texts
            by their path relative to the task file's folder (the task file first).
        models: ``skills/<name>.json`` attachments, parsed; result: the ``result``
            metadata (strings, as logged).
    """

    path: Path
    task: str
    task_file: str
    seed: int | None
    overrides: Any
    world: dict[str, Any]
    files: dict[str, str]
    models: dict[str, dict[str, Any]]
    result: dict[str, str]


def read_logged_run(log: Path) -> LoggedRun:
    """The inputs of the run that wrote ``log``.

    Raises:
        ReplayError: not an MCAP log of a run, or one without its task file.
    """
    try:
        meta, attachments = _records(log)
    except (OSError, McapError, ValueError, EOFError, struct.error) as err:
        raise ReplayError(f"{log}: not a readable MCAP log ({err or type(err).__name__})") from err
    run = meta.get("run")
    if run is None:
        raise ReplayError(
            f"{log}: no 'run' metadata: not the log of a run, or one cut short (task-log "
            "recover LOG rebuilds a cut log's index, not what it never wrote)"
        )
    task_file = run.get("task_file", "")
    main = f"task/{PurePosixPath(task_file).name}"
    if main not in attachments:
        raise ReplayError(f"{log}: the task file {task_file!r} is not attached")
    files = {main.removeprefix("task/"): attachments[main].decode()}
    for name, data in attachments.items():
        if name.startswith("task/") and name != main:
            files[name.removeprefix("task/")] = data.decode()
    models = {
        name.removeprefix("skills/").removesuffix(".json"): json.loads(data)
        for name, data in attachments.items()
        if name.startswith("skills/") and name.endswith(".json")
    }
    seed = run.get("seed", "None")
    return LoggedRun(
        path=log,
        task=run.get("task", ""),
        task_file=task_file,
        seed=None if seed in ("None", "null", "") else int(seed),
        overrides=json.loads(run["overrides"]) if "overrides" in run else [],
        world=json.loads(run.get("world", "{}")),
        files=files,
        models=models,
        result=meta.get("result", {}),
    )


def _records(log: Path) -> tuple[dict[str, dict[str, str]], dict[str, bytes]]:
    """The metadata and attachments of a log: through its index, or, for a log cut short
    (no footer), read in order up to where it stops."""
    from mcap.reader import make_reader
    from mcap.records import Attachment, Metadata
    from mcap.stream_reader import StreamReader

    try:
        with open(log, "rb") as stream:
            reader = make_reader(stream)
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            return meta, {a.name: bytes(a.data) for a in reader.iter_attachments()}
    except (McapError, ValueError, EOFError, struct.error):
        pass
    meta, attachments = {}, {}
    with open(log, "rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Metadata):
                    meta[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    attachments[record.name] = bytes(record.data)
        except (McapError, ValueError, EOFError, struct.error):
            pass  # where the log stops
    if not meta and not attachments:
        raise McapError("no metadata or attachment before it stops")
    return meta, attachments


def write_task_files(run: LoggedRun, folder: Path) -> Path:
    """Write the logged task file and its included files into ``folder``; returns the
    task file's path there.

    Raises:
        ReplayError: an attachment's name leaves the folder.
    """
    for rel, text in run.files.items():
        path = PurePosixPath(rel)
        if path.is_absolute() or ".." in path.parts:
            raise ReplayError(f"{run.path}: attachment task/{rel} is not a path in its folder")
        target = folder / Path(*path.parts)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    return folder / next(iter(run.files))


@contextmanager
def replayed_task(run: LoggedRun) -> Iterator[LoadedTask]:
    """The logged task file (and its included files, written to a temporary folder for
    the time of the block) loaded with the logged overrides, demonstrations not needed."""
    from orchestrator.schema.loader import load_task_file

    with tempfile.TemporaryDirectory(prefix="replay-") as tmp:
        path = write_task_files(run, Path(tmp))
        yield load_task_file(path, run.overrides, check_world=False, check_demos=False)


def logged_runners(run: LoggedRun) -> dict[str, SkillRunner]:
    """The skills of the log, rebuilt from their logged parameters and arrays.

    Raises:
        ReplayError: a model that does not rebuild (names it).
    """
    from skills import SkillError
    from skills.contract import SkillContract
    from skills.registry import skill_class

    out = {}
    for name, model in run.models.items():
        try:
            cls = skill_class(model["type"])
            arrays = {k: np.asarray(v, dtype=np.float64) for k, v in model["arrays"].items()}
            skill = cls.from_arrays(dict(model["params"]), arrays)
            stored = model.get("contract")
            contract = SkillContract.from_dict(stored) if stored is not None else None
        except (SkillError, KeyError, TypeError, ValueError) as err:
            raise ReplayError(
                f"{run.path}: the logged model of {name!r} does not rebuild: {err}"
            ) from err
        out[name] = SkillRunner(name, skill, model["type"], contract=contract)
    return out


@dataclass(frozen=True)
class Replayed:
    """A replay: the logged run's inputs and result, and the new run's."""

    logged: LoggedRun
    result: RunResult
    log: Path | None


def replay(
    log: Path,
    task: Path | None = None,
    models: Models = "logged",
    log_path: str | Path | None = None,
    argv: list[str] | None = None,
) -> Replayed:
    """Run the logged run again (see the module).

    Args:
        task: another task file (None: the logged one).
        models: the log's models or the task file's current ones.
        log_path: the new run's log (``""``: none; None: the default).

    Raises:
        ReplayError: the log cannot be replayed; TaskFileError: the task file (the logged
            one included) does not load with the logged overrides.
    """
    from orchestrator.schema.loader import load_task_file
    from orchestrator.session import run_task

    run = read_logged_run(log)
    given = task is not None  # another task file: the logged world is imposed on its scene
    if task is None and models == "current":
        if not Path(run.task_file).is_file():
            raise ReplayError(
                f"--models current: the logged task file {run.task_file} is not here to "
                "train from; give it with --task"
            )
        task = Path(run.task_file)
    with ExitStack() as stack:
        if task is None:
            loaded = stack.enter_context(replayed_task(run))
        else:
            check = models == "current"
            loaded = load_task_file(task, run.overrides, check_world=False, check_demos=check)
        runners = logged_runners(run) if models == "logged" else None
        if runners is not None:  # the task file's limits on them
            for name, runner in runners.items():
                if name in loaded.task.skills:
                    runner.limits = loaded.task.skills[name].contract
            missing = sorted(set(loaded.task.skills) - set(runners))
            if missing:
                raise ReplayError(
                    f"{log}: no logged model for skill {missing[0]!r} of {loaded.path} "
                    "(replay with --models current)"
                )
        result, out = run_task(
            loaded,
            seed=run.seed,
            log_path=log_path,
            argv=argv,
            world=run.world if given else None,
            runners=runners,
            replay_of=str(log),
        )
    return Replayed(run, result, out)
