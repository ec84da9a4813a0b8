"""A sweep from start to end: load, train once, run the worlds, write the summary.

The parent process loads and checks the task file (``run-task --validate``'s checks, on
the one robot it builds: the nominal world, whose objects the failure plot draws), trains
(or loads) every skill into the task's models folder once, then copies the learned models
to ``OUT/models/``; the workers load from that snapshot through a ``models_dir`` override,
so no two processes ever train into, or read a half-written file from, the same folder.
Then the chunks of seeds run on the backend; the records are sorted by seed and summarised.

Output folder: ``summary.json``, ``failures.png``, ``worlds.jsonl`` (one record per
world, by seed), ``models/`` (the snapshot) and, with ``keep_logs``, ``logs/`` (one MCAP
log per world).

A stop signal (Ctrl-C; SIGTERM and SIGHUP too under the command line's
:class:`~orchestrator.sweep.stop_signals.StopSignals`) stops the workers; the worlds that
ended are summarised (``interrupted: true``, ``stopped_by: "SIGTERM"``), the outputs are
written with the signals held.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from orchestrator.schema.loader import LoadedTask
from orchestrator.session import package_version
from orchestrator.sweep.backend import Backend
from orchestrator.sweep.errors import SweepError
from orchestrator.sweep.footprint import Footprint, scene_footprint
from orchestrator.sweep.git_state import git_state
from orchestrator.sweep.seed_range import MAX_SEEDS, chunk_size, chunks, format_seeds
from orchestrator.sweep.stop_signals import held, signal_name
from orchestrator.sweep.worker import ChunkJob, ChunkResult
from orchestrator.sweep.world_record import WorldRecord

log = logging.getLogger(__name__)

SUMMARY, PLOT, RECORDS = "summary.json", "failures.png", "worlds.jsonl"
#: most process-pool workers per CPU (more only adds memory: ~0.3 GB a worker)
WORKERS_PER_CPU = 4
#: most workers of a Ray cluster (there they only size the chunks)
MAX_CLUSTER_WORKERS = 100_000

#: ``progress(done, total, n_success)`` after each chunk
ProgressFn = Callable[[int, int, int], None]


@dataclass(frozen=True)
class SweepOptions:
    """What to sweep and how.

    Attributes:
        task_path: the task file.
        seeds: the worlds (one per seed).
        out_dir: the output folder (created).
        workers: parallel workers (processes, or a local Ray instance's CPUs).
        ray: None (a process pool), ``local``, ``auto`` or a Ray address.
        keep_logs: write every world's MCAP log into ``out_dir/logs/``.
        overrides: ``KEY=VALUE`` task-file overrides (as ``run-task --set``).
        argv: the command line, for the logs' metadata.
    """

    task_path: Path
    seeds: range
    out_dir: Path
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    ray: str | None = None
    keep_logs: bool = False
    overrides: tuple[str, ...] = ()
    argv: tuple[str, ...] = ()


@dataclass
class SweepResult:
    """The summary (as written), the records by seed and where the files are;
    ``stop_signal``: the signal that stopped the sweep (None: every world ran)."""

    summary: dict[str, Any]
    records: list[WorldRecord]
    out_dir: Path
    stop_signal: int | None = None

    @property
    def summary_path(self) -> Path:
        return self.out_dir / SUMMARY


def snapshot_models(loaded: LoadedTask, dest: Path) -> Path:
    """Train (or load) the task's skills here, then copy their model files to ``dest``."""
    from orchestrator.skill_runner import models_dir, train_runners
    from skills.model_file import model_files

    runners = train_runners(loaded)
    src = models_dir(loaded)
    for runner in runners.values():
        if runner.model_stem is None:
            raise loaded.error(
                ("models_dir",),
                f"the model of skill {runner.name} could not be saved in {src} (see the "
                "warning): the sweep's workers load the models from files",
            )
        rel = runner.model_stem.relative_to(src)
        for path in model_files(runner.model_stem):
            target = dest / rel.parent / path.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
    return dest


def scene_ranges(loaded: LoadedTask) -> dict[str, float]:
    """The ranges the worlds were drawn from, flat: ``NAME.position.x`` (``.y``, ``.z``:
    +- m) and ``NAME.yaw_deg`` (+- degrees) of every object that varies."""
    out: dict[str, float] = {}
    for name, rng in loaded.task.scene.randomised().items():
        for axis, value in zip("xyz", rng["position"]):
            out[f"{name}.position.{axis}"] = float(value)
        out[f"{name}.yaw_deg"] = float(rng["yaw_deg"])
    return out


def max_workers(options: SweepOptions) -> int:
    """The most workers ``options`` may ask for: :data:`WORKERS_PER_CPU` per CPU here
    for processes and a local Ray instance, :data:`MAX_CLUSTER_WORKERS` on a cluster."""
    if options.ray is None or options.ray == "local":
        return WORKERS_PER_CPU * (os.cpu_count() or 1)
    return MAX_CLUSTER_WORKERS


def make_backend(options: SweepOptions, workers: int) -> Backend:
    """The process pool, or Ray when ``options.ray`` is set."""
    if options.ray is None:
        from orchestrator.sweep.process_backend import ProcessBackend

        return ProcessBackend(workers)
    from orchestrator.sweep.ray_backend import RayBackend

    return RayBackend(workers, options.ray)


def run_sweep(options: SweepOptions, progress: ProgressFn | None = None) -> SweepResult:
    """Run the sweep described by ``options`` and write its files.

    Raises:
        TaskFileError: the task file is invalid (or a skill cannot be trained).
        SweepError: bad options (workers, output folder, Ray not installed).
    """
    from orchestrator.contracts import validate_world
    from orchestrator.schema.loader import load_task_file
    from orchestrator.sweep.failure_plot import plot_failures
    from orchestrator.sweep.summary import summarise

    t0 = time.perf_counter()
    if options.workers < 1:
        raise SweepError(f"--workers: expected a positive number, got {options.workers}")
    if not 0 < len(options.seeds) <= MAX_SEEDS:
        raise SweepError(
            f"--seeds: expected 1 to {MAX_SEEDS} seeds, got {len(options.seeds)} "
            f"({format_seeds(options.seeds)})"
        )
    most = max_workers(options)
    if options.workers > most:
        where = (
            "on a cluster"
            if most == MAX_CLUSTER_WORKERS
            else f"{WORKERS_PER_CPU} per CPU on this machine"
        )
        raise SweepError(f"--workers: expected at most {most} ({where}), got {options.workers}")
    out = options.out_dir
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out: {out} exists and is not a folder")
    loaded = load_task_file(options.task_path, list(options.overrides), check_world=False)
    # run-task --validate's checks on the nominal robot, the one robot the parent builds:
    # the failure plot's footprint is drawn from it too
    robot, _ = validate_world(loaded)
    scene = scene_footprint(loaded, robot)
    del robot  # a simulator's memory, not kept through the worlds
    workers = min(options.workers, len(options.seeds))
    backend = make_backend(options, workers)
    # before anything is written: the sweep's own outputs may lie in the same work tree
    git = git_state(Path(options.task_path).resolve().parent)
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    out.mkdir(parents=True, exist_ok=True)
    snapshot = snapshot_models(loaded, out / "models")
    t_setup = time.perf_counter() - t0
    log_dir = None
    if options.keep_logs:
        log_dir = out / "logs"
        log_dir.mkdir(exist_ok=True)
    size = chunk_size(len(options.seeds), workers)
    overrides = (*options.overrides, f"models_dir={snapshot.resolve()}")
    parts = chunks(options.seeds, size)
    jobs = (  # made as the workers take them
        ChunkJob(
            str(Path(options.task_path).resolve()),
            overrides,
            tuple(seeds),
            None if log_dir is None else str(log_dir.resolve()),
            options.argv,
        )
        for seeds in parts
    )
    records: list[WorldRecord] = []
    cpu = [0.0]

    def collect(result: ChunkResult) -> None:
        new = [WorldRecord.from_dict(d) for d in result.records]
        records.extend(new)  # a chunk's records all at once, even if a signal comes
        cpu[0] += result.cpu_s
        if progress is not None:
            progress(len(records), len(options.seeds), sum(r.success for r in records))

    log.info(
        "sweep %s: %d worlds in %d chunks on %d %s workers",
        loaded.task.name,
        len(options.seeds),
        len(parts),
        workers,
        backend.name,
    )
    t1 = time.perf_counter()
    stopped = backend.run(jobs, collect)
    t_worlds = time.perf_counter() - t1
    with held():  # the outputs are written whole, whatever signal comes now
        records.sort(key=lambda r: r.seed)
        summary = summarise(
            loaded.task.name,
            format_seeds(options.seeds),
            len(options.seeds),
            records,
            interrupted=stopped is not None,
            plot=PLOT,
        )
        summary["stopped_by"] = None if stopped is None else signal_name(stopped)
        summary["ranges"] = scene_ranges(loaded)
        summary["overrides"] = list(options.overrides)
        summary["version"] = package_version()
        summary["git"] = git
        summary["run"] = {
            "backend": backend.name if options.ray is None else f"ray ({options.ray})",
            "workers": workers,
            "chunk_size": size,
            "started": started,
            "setup_s": round(t_setup, 3),
            "worlds_s": round(t_worlds, 3),
            "wall_s": round(time.perf_counter() - t0, 3),
            "worlds_per_s": round(len(records) / t_worlds, 3) if t_worlds > 0 else 0.0,
            "worker_cpu_s": round(cpu[0], 3),
            "cpu_s_per_world": round(cpu[0] / len(records), 4) if records else 0.0,
        }
        write_outputs(out, summary, records, scene, plot_failures)
    return SweepResult(summary, records, out, stopped)


def write_outputs(
    out: Path,
    summary: dict[str, Any],
    records: Sequence[WorldRecord],
    scene: Footprint,
    plot: Callable[..., Path],
) -> None:
    """``worlds.jsonl``, ``failures.png`` and ``summary.json`` (last: its presence means
    the others are complete)."""
    with (out / RECORDS).open("w", encoding="utf-8") as f:
        for r in records:
            f.write(json.dumps(r.to_dict(), sort_keys=True) + "\n")
    plot(records, scene, out / PLOT, f"{summary['task']} sweep, seeds {summary['seeds']}")
    tmp = out / (SUMMARY + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    tmp.replace(out / SUMMARY)
