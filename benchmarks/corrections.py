"""Corrections from failures on the wide-range pour sweep: how many, and what they change.

    python benchmarks/corrections.py [--teach-seeds 0:100] [--eval-seeds 1000:1300]
                                     [--nominal-seeds 5000:5100] [--workers 2]

On a copy of ``tasks/`` (the shipped demonstrations are never touched):

1. the wide-range sweep (bottle +-30 cm, glass +-10 cm) over the *teaching* seeds, logs
   kept;
2. for every world that failed in a state with a skill, ``run-task teach --from-log`` (one
   correction each, in the world where it failed);
3. ``run-task replay LOG --models current`` of each corrected world (does it succeed now?);
4. the wide-range sweep over *held-out* seeds (worlds no correction was taught in) with the
   shipped demonstrations and with the corrected set, and the nominal sweep with the
   corrected set (nothing the corrections should break).

Prints one JSON object: the counts, the success rates before/after and the commands'
time. Every step is the command a user types (``run-task ...`` in a subprocess).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
#: the wide ranges; ``--avoid off`` (the default here) measures what the corrections teach
#: the skills themselves, without the obstacle avoidance that slides around collisions
WIDE = [
    "--set",
    "scene.objects.bottle.range.position=[0.3, 0.3]",
    "--set",
    "scene.objects.glass.range.position=[0.1, 0.1, 0.0]",
]


def run_task(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli.run_task", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )


def sweep(task: Path, seeds: str, out: Path, workers: int, *extra: str) -> dict[str, Any]:
    done = run_task(
        "sweep",
        str(task),
        "--seeds",
        seeds,
        "--workers",
        str(workers),
        "--out",
        str(out),
        "--quiet",
        *extra,
        cwd=task.parent.parent,
    )
    if done.returncode != 0:
        raise SystemExit(f"sweep {seeds} failed: {done.stderr.strip()}")
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


def brief(summary: dict[str, Any]) -> dict[str, Any]:
    return {
        "worlds": summary["n_worlds"],
        "success_rate": summary["success_rate"],
        "causes": summary["causes"],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--teach-seeds", default="0:100")
    p.add_argument("--eval-seeds", default="1000:1300")
    p.add_argument("--nominal-seeds", default="5000:5100")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--avoid",
        choices=("on", "off"),
        default="off",
        help="robot.avoid_obstacles in every run (default off: the skills alone)",
    )
    args = p.parse_args()
    WIDE.extend(["--set", f"robot.avoid_obstacles={'true' if args.avoid == 'on' else 'false'}"])
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="corrections-") as tmp:
        root = Path(tmp)
        shutil.copytree(REPO / "tasks", root / "tasks")
        task = root / "tasks" / "pour.yaml"
        out: dict[str, Any] = {"protocol": "benchmarks/corrections.py", **vars(args)}
        before_eval = sweep(task, args.eval_seeds, root / "eval-before", args.workers, *WIDE)
        taught = sweep(task, args.teach_seeds, root / "teach", args.workers, *WIDE, "--keep-logs")
        records = [
            json.loads(line) for line in (root / "teach" / "worlds.jsonl").read_text().splitlines()
        ]
        failed = [r for r in records if not r["success"] and not r["cause"].startswith("invalid")]
        corrected, refused = [], []
        for r in failed:
            log = root / "teach" / r["log"]
            done = run_task("teach", str(task), "--from-log", str(log), "--json", cwd=root)
            if done.returncode == 0:
                corrected.append((r, log, json.loads(done.stdout)))
            else:
                refused.append({"seed": r["seed"], "why": done.stderr.strip()})
        replayed_ok = 0
        for _r, log, _ in corrected:
            done = run_task(
                "replay",
                str(log),
                "--task",
                str(task),
                "--models",
                "current",
                "--no-log",
                "--json",
                cwd=root,
            )
            replayed_ok += int(done.returncode == 0)
        after_eval = sweep(task, args.eval_seeds, root / "eval-after", args.workers, *WIDE)
        nominal = sweep(task, args.nominal_seeds, root / "nominal-after", args.workers, *WIDE[-2:])
        out.update(
            {
                "teaching_worlds": brief(taught),
                "failures": len(failed),
                "invalid_worlds": sum(1 for r in records if r["cause"].startswith("invalid")),
                "corrections": len(corrected),
                "corrections_by_skill": {
                    s: sum(1 for *_, c in corrected if c["skill"] == s)
                    for s in sorted({c["skill"] for *_, c in corrected})
                },
                "corrections_refused": refused,
                "corrected_worlds_replayed_success": replayed_ok,
                "held_out_wide_before": brief(before_eval),
                "held_out_wide_after": brief(after_eval),
                "nominal_after": brief(nominal),
                "seconds": round(time.perf_counter() - started, 1),
            }
        )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
