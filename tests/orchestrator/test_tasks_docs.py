"""docs/tasks.md, "write your own job": every file the guide shows is written and every
command it gives is run, in order, in an empty folder; its error examples give exactly the
messages it prints."""

from __future__ import annotations

import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from hal.demonstration import read_demonstration
from orchestrator.logging.log_reader import read_log

from .conftest import REPO, cli, cli_env

GUIDE = REPO / "docs" / "tasks.md"


@dataclass(frozen=True)
class Step:
    """A file to write (``path``, ``text``), a command to run (``text``), or a command that
    must fail with the message ``expected``."""

    kind: str  # "file", "run" or "fails"
    text: str
    path: str = ""
    expected: str = ""


def guide_steps(text: str) -> list[Step]:
    """The guide's steps, in order: ``yaml`` blocks whose first line is ``# <path>`` are
    files; plain blocks are commands; ``console`` blocks are ``$ command`` lines, each
    followed by the lines it prints (and exit status 2). Other blocks are shown output."""
    steps: list[Step] = []
    fence: str | None = None
    block: list[str] = []
    for line in text.splitlines():
        if not line.startswith("```"):
            if fence is not None:
                block.append(line)
            continue
        if fence is None:
            fence, block = line[3:].strip(), []
            continue
        if fence == "yaml" and block and block[0].startswith("# ") and "/" in block[0]:
            steps.append(Step("file", "\n".join(block) + "\n", path=block[0][2:].strip()))
        elif fence == "":
            steps += [Step("run", c) for c in block if c.strip()]
        elif fence == "console":
            for i, c in enumerate(block):
                if c.startswith("$ "):
                    printed = [ln for ln in block[i + 1 :] if ln.strip()]
                    upto = next((j for j, ln in enumerate(printed) if ln.startswith("$ ")), None)
                    expected = printed[:upto]
                    if not expected:
                        raise ValueError(f"docs: {c!r} shows no message")
                    steps.append(Step("fails", c[2:], expected="\n".join(expected)))
        fence = None
    return steps


def run(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``command`` as a user types it (``run-task ...`` or ``python -m ...``)."""
    args = shlex.split(command)
    if args[0] == "run-task":
        argv = [*cli("run_task"), *args[1:]]
    else:
        assert args[:2] == ["python", "-m"], command
        argv = [sys.executable, *args[1:]]
    env = cli_env()
    return subprocess.run(argv, capture_output=True, text=True, env=env, cwd=cwd, check=False)


def test_the_guide_reads_as_steps() -> None:
    steps = guide_steps(GUIDE.read_text())
    files = [s.path for s in steps if s.kind == "file"]
    assert files[:4] == [
        "mylab/scenes/lift.yaml",
        "mylab/operator/grasp_block.yaml",
        "mylab/operator/lift_block.yaml",
        "mylab/lift.yaml",
    ]
    commands = [s.text.split()[:2] for s in steps if s.kind == "run"]
    for sub in (["run-task", "teach"], ["run-task", "learn"], ["run-task", "sweep"]):
        assert sub in commands
    assert sum(s.kind == "fails" for s in steps) >= 4
    # a broken guide is caught: a console block's command with no message line
    with pytest.raises(ValueError, match="shows no message"):
        guide_steps("```console\n$ run-task x.yaml\n```\n")


def test_every_step_of_the_guide_works(tmp_path: Path) -> None:
    done: list[tuple[str, int]] = []
    for step in guide_steps(GUIDE.read_text()):
        if step.kind == "file":
            path = tmp_path / step.path
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(step.text)
            continue
        result = run(step.text, tmp_path)
        assert "Traceback" not in result.stderr, (step.text, result.stderr)
        if step.kind == "run":
            assert result.returncode == 0, (step.text, result.stdout, result.stderr)
        else:
            assert result.returncode == 2, (step.text, result.stdout, result.stderr)
            printed = [ln for ln in result.stderr.splitlines() if not ln.startswith("WARNING")]
            assert "\n".join(printed) == step.expected, step.text
        done.append((step.text, result.returncode))
    lab = tmp_path / "mylab"
    # the operator's motions were found beside the task file: taught, learned, run
    grasps = sorted((lab / "demos" / "grasp_block").glob("*.mcap"))
    assert [p.name for p in grasps] == [f"grasp_block_{i:02d}.mcap" for i in range(8)]
    meta = read_demonstration(grasps[0]).metadata
    assert meta["task"] == "grasp_block" and meta["holding"] == "block"
    assert any((lab / "models" / "lift_block").glob("*.npz"))
    logs = sorted((lab / "logs").glob("lift-*.mcap"))
    assert len(logs) == 1  # the one run with --seed 3 (the sweep keeps no logs)
    log = read_log(logs[0])
    assert log.result["success"] is True
    moves = [(t["source"], t["dest"]) for t in log.transitions]
    assert moves == [("grasp", "lift"), ("lift", "done")]
    assert log.result["holding"] == "block" and log.result["tilt_deg"] < 10
    summary = (lab / "logs" / "sweep" / "summary.json").read_text()
    assert '"success_rate"' in summary
