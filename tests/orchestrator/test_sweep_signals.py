"""Stop signals of ``run-task sweep``: SIGTERM and SIGHUP stop it as Ctrl-C does (partial
summary, exit 128 + signal), and no worker outlives the sweep, even a SIGKILLed one."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import uuid
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import pytest

from orchestrator.exceptions import Stopped
from orchestrator.sweep.cli import report_lines
from orchestrator.sweep.process_backend import AHEAD, ProcessBackend
from orchestrator.sweep.stop_signals import StopSignals, held, stop_signal
from orchestrator.sweep.summary import summarise
from orchestrator.sweep.worker import ChunkJob

from .conftest import REPO, cli, cli_env

linux_only = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="finds the sweep's processes in /proc"
)
#: the environment variable that marks every process of one sweep (inherited by all)
TAG = "BAXTER_PBD_SWEEP_TEST_TAG"
#: polls of the bounded waits (each 0.05 s apart)
POLLS = 4000


def _tagged(tag: str) -> set[int]:
    """Live processes whose environment holds ``TAG=tag`` (zombies have none)."""
    marker = f"{TAG}={tag}".encode()
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes()
        except OSError:  # gone, or not ours to read
            continue
        if marker in environ.split(b"\0"):
            found.add(int(entry.name))
    return found


def _wait_until(condition: Any, what: str) -> None:
    """Poll ``condition()`` a bounded number of times; fail naming ``what``."""
    for _ in range(POLLS):
        if condition():
            return
        time.sleep(0.05)
    pytest.fail(f"gave up waiting: {what}")


def _logs(out: Path) -> int:
    return len(list(out.glob("logs/*-seed*.mcap")))


def _start(task: Path, out: Path, tag: str, *extra: str) -> subprocess.Popen[str]:
    """The sweep of 400 worlds on two workers, logs kept (a log opens when a world starts)."""
    return subprocess.Popen(
        [
            *cli("run_task"),
            "sweep",
            str(task),
            "--seeds",
            "0:400",
            "--workers",
            "2",
            "--out",
            str(out),
            "--quiet",
            "--keep-logs",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**cli_env(), TAG: tag},
    )


def _under_way(proc: subprocess.Popen[str], out: Path) -> None:
    """Wait until each of the two workers has ended a world and begun the next."""

    def ready() -> bool:
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended early ({proc.returncode}): {proc.communicate()[1]}")
        return _logs(out) >= 4

    _wait_until(ready, "4 worlds begun")


# -- the command line under signals ---------------------------------------------------------
@linux_only
@pytest.mark.parametrize(
    ("sig", "status"),
    [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)],
    ids=["SIGTERM", "SIGHUP", "SIGINT"],
)
def test_a_stop_signal_writes_a_partial_summary_and_leaves_no_worker(
    pour_task: Path, tmp_path: Path, sig: signal.Signals, status: int
) -> None:
    out, tag = tmp_path / "out", uuid.uuid4().hex
    proc = _start(pour_task, out, tag)
    _under_way(proc, out)
    workers = _tagged(tag) - {proc.pid}
    assert len(workers) >= 2  # the two workers (and the resource tracker)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)  # returns once nobody holds its pipes
    assert proc.returncode == status, err
    assert "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] is True and s["stopped_by"] == sig.name
    assert s["n_requested"] == 400 and 0 < s["n_worlds"] < 400
    seeds = [json.loads(line)["seed"] for line in (out / "worlds.jsonl").read_text().splitlines()]
    assert seeds == sorted(seeds) and len(seeds) == s["n_worlds"]
    _wait_until(lambda: not _tagged(tag), f"the workers {sorted(workers)} to exit")


@linux_only
def test_a_sigkill_of_the_sweep_takes_its_workers_with_it(pour_task: Path, tmp_path: Path) -> None:
    out, tag = tmp_path / "out", uuid.uuid4().hex
    proc = _start(pour_task, out, tag)
    _under_way(proc, out)
    workers = _tagged(tag) - {proc.pid}
    assert len(workers) >= 2
    proc.kill()
    assert proc.wait(timeout=60) == -signal.SIGKILL
    proc.communicate(timeout=300)  # EOF: no orphan holds the caller's pipes
    _wait_until(lambda: not _tagged(tag), f"the workers {sorted(workers)} to exit")
    assert not (out / "summary.json").exists()


@linux_only
@pytest.mark.slow
def test_sigterm_stops_a_ray_sweep_and_its_ray_processes(pour_task: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="ray is not installed (pip install '.[ray]')")
    out, tag = tmp_path / "out", uuid.uuid4().hex
    proc = _start(pour_task, out, tag, "--ray", "local")
    _under_way(proc, out)
    proc.send_signal(signal.SIGTERM)  # ray.init puts its own handler: the sweep's is back
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] is True and s["stopped_by"] == "SIGTERM"
    _wait_until(lambda: not _tagged(tag), "Ray's processes to exit")


# -- the parts ------------------------------------------------------------------------------
@pytest.mark.skipif(not hasattr(signal, "SIGHUP"), reason="POSIX signals")
def test_the_first_stop_signal_raises_later_ones_and_held_ones_are_only_remembered() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with StopSignals() as stop:
        with pytest.raises(Stopped) as info:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(POLLS):  # the handler runs between two bytecodes
                time.sleep(0.01)
        assert info.value.signum == signal.SIGTERM and isinstance(info.value, KeyboardInterrupt)
        assert stop_signal(KeyboardInterrupt()) == signal.SIGTERM  # the first one wins
        os.kill(os.getpid(), signal.SIGHUP)  # the stop is under way: remembered, not raised
        time.sleep(0.05)
        assert stop.signum == signal.SIGTERM and stop.exit_status == 143
    assert signal.getsignal(signal.SIGTERM) is before
    with StopSignals() as stop, held():
        os.kill(os.getpid(), signal.SIGHUP)
        time.sleep(0.05)
        assert stop.exit_status == 129
    assert stop_signal(KeyboardInterrupt()) == signal.SIGINT  # no handler installed


def test_the_report_names_the_signal_that_stopped_the_sweep() -> None:
    s = summarise("pour", "0:400", 400, [], interrupted=True)
    s["stopped_by"] = "SIGTERM"
    s["run"] = {"wall_s": 1.0, "worlds_per_s": 0.0, "workers": 2, "backend": "process"}
    assert report_lines(s)[0].startswith("pour: 0 worlds (seeds 0:400, interrupted by SIGTERM)")


def test_the_process_backend_takes_jobs_as_the_workers_need_them() -> None:
    class Pool:
        def submit(self, fn: Any, job: ChunkJob) -> Future[Any]:
            return Future()

    endless = (ChunkJob("task.yaml", (), (seed,)) for seed in itertools.count())
    pending: dict[Future[Any], ChunkJob] = {}
    ProcessBackend(3)._submit(Pool(), endless, pending)  # type: ignore[arg-type]
    assert len(pending) == (1 + AHEAD) * 3
    assert next(endless).seeds == ((1 + AHEAD) * 3,)  # the rest was never made


_ORPHAN = """
import os, sys, time
from orchestrator.sweep import worker
if sys.argv[2] == "poll":
    worker._parent_death_signal = lambda signum: False  # as on a platform without prctl
parent = os.getpid()
child = os.fork()
if child == 0:
    how = worker.die_with_parent(parent, poll_s=0.05)
    with open(sys.argv[1] + ".tmp", "w") as f:
        f.write(f"{os.getpid()} {how}")
    os.replace(sys.argv[1] + ".tmp", sys.argv[1])
    time.sleep(600)
    os._exit(0)
while not os.path.exists(sys.argv[1]):
    time.sleep(0.01)
os._exit(0)  # the parent dies, the child is left
"""


def _alive(pid: int) -> bool:
    """``pid`` runs (a zombie, whose parent did not reap it yet, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


@linux_only
@pytest.mark.parametrize("how", ["prctl", "poll"])
def test_a_worker_dies_with_its_parent(tmp_path: Path, how: str) -> None:
    report = tmp_path / "child"
    subprocess.run(
        [sys.executable, "-c", textwrap.dedent(_ORPHAN), str(report), how],
        check=True,
        cwd=REPO,
        env=cli_env(),
        timeout=120,
    )
    pid, used = report.read_text().split()
    assert used == how
    _wait_until(lambda: not _alive(int(pid)), f"the orphan {pid} to exit")
