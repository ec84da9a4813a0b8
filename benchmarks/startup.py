"""Benchmark of ``run-task``'s start-up: a whole run of the pour job in a fresh process,
cold (no trained models: the skills are trained) and warm (the model cache present).

    python benchmarks/startup.py [--task tasks/pour.yaml] [--runs 5]

Each run is ``run-task TASK --no-log --set models_dir=DIR`` in a new process (the
installed ``run-task`` script; ``python -m orchestrator.cli.run_task`` without it): cold
with a new empty ``DIR`` each time, warm with one trained by an untimed run first. The
kinds of run are interleaved (peer, cold, cold with default threading, warm, imports), so
that a change in the machine's load touches all of them alike.

Prints JSON: for each kind, ``wall_s`` (the median over ``--runs`` runs, and every run in
``wall_s_runs``) and ``cpu_s`` (the median of the child's user + system time, from
``resource.getrusage(RUSAGE_CHILDREN)``):

* ``cold`` / ``warm``: the runs above, with the fits' native thread pools limited to one
  thread (the default, :mod:`skills.gmm`);
* ``cold_default_threads``: cold with ``BAXTER_PBD_THREADS=0`` (the libraries' own thread
  pools, e.g. OpenMP's thread per core in scikit-learn's k-means);
* ``peer_python_pass``: ``python -c pass``, the interpreter's own start-up;
* ``import_run_task`` and ``import_sklearn_mixture``: ``python -c "import ..."`` of the
  CLI's module and of what training adds, to say where the time goes.

``targets`` quotes the goals (cold <= 2 s, warm <= 0.6 s wall on an idle machine) and
``met`` whether this run reached them; ``load_average`` is the machine's 1, 5 and 15 minute
load before and after (the figures mean little on a busy machine). ``exit_codes`` lists
any run that did not end in success (0).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"cold_wall_s": 2.0, "warm_wall_s": 0.6}
THREADS_ENV = "BAXTER_PBD_THREADS"  # skills.gmm.THREADS_ENV, not imported: no skills here


def run_task_command() -> list[str]:
    """The installed ``run-task`` script beside this interpreter, else ``-m``."""
    script = Path(sys.executable).with_name("run-task")
    if script.is_file():
        return [str(script)]
    found = shutil.which("run-task")
    return [found] if found else [sys.executable, "-m", "orchestrator.cli.run_task"]


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int]:
    """Run ``cmd`` to its end: (wall s, child CPU s (user + system), exit code)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        sys.stderr.write(done.stderr.decode(errors="replace"))
    return wall, cpu, done.returncode


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default=str(ROOT / "tasks" / "pour.yaml"), help="task file")
    p.add_argument("--runs", type=int, default=5, help="runs of each kind (median)")
    args = p.parse_args(argv)
    run_task = [*run_task_command(), str(Path(args.task).resolve()), "--no-log"]
    env = {k: v for k, v in os.environ.items() if k != THREADS_ENV}
    unlimited = {**env, THREADS_ENV: "0"}
    results: dict[str, list[tuple[float, float, int]]] = {}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="startup-") as scratch:
        warm_dir = Path(scratch) / "warm"
        first = timed([*run_task, "--set", f"models_dir={warm_dir}"], env)  # trains: untimed
        if first[2] != 0:
            print(json.dumps({"error": f"run-task exited with {first[2]}"}))
            return 1
        for i in range(args.runs):
            kinds: dict[str, tuple[list[str], dict[str, str]]] = {
                "peer_python_pass": ([sys.executable, "-c", "pass"], env),
                "cold": ([*run_task, "--set", f"models_dir={Path(scratch) / f'c{i}'}"], env),
                "cold_default_threads": (
                    [*run_task, "--set", f"models_dir={Path(scratch) / f'd{i}'}"],
                    unlimited,
                ),
                "warm": ([*run_task, "--set", f"models_dir={warm_dir}"], env),
                "import_run_task": (
                    [sys.executable, "-c", "import orchestrator.cli.run_task"],
                    env,
                ),
                "import_sklearn_mixture": ([sys.executable, "-c", "import sklearn.mixture"], env),
            }
            for kind, (cmd, kind_env) in kinds.items():
                results.setdefault(kind, []).append(timed(cmd, kind_env))
    out: dict[str, Any] = {"runs": args.runs, "task": args.task}
    for kind, runs in results.items():
        out[kind] = {
            "wall_s": round(statistics.median(r[0] for r in runs), 3),
            "cpu_s": round(statistics.median(r[1] for r in runs), 3),
            "wall_s_runs": [round(r[0], 3) for r in runs],
        }
    out["targets"] = TARGETS
    out["met"] = {
        "cold": out["cold"]["wall_s"] <= TARGETS["cold_wall_s"],
        "warm": out["warm"]["wall_s"] <= TARGETS["warm_wall_s"],
    }
    out["load_average"] = {
        "before": [round(v, 2) for v in load_before],
        "after": [round(v, 2) for v in os.getloadavg()],
        "cpus": os.cpu_count(),
    }
    out["exit_codes"] = {
        kind: [r[2] for r in runs] for kind, runs in results.items() if any(r[2] for r in runs)
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
