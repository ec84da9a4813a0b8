"""docs/loop.md: every command of the guide, run in order on a copy of ``tasks/``."""

from __future__ import annotations

import shlex
import shutil
import subprocess
from pathlib import Path

from .conftest import REPO, cli, cli_env

GUIDE = REPO / "docs" / "loop.md"


def guide_commands() -> list[str]:
    """The lines of the guide's plain fenced blocks (``` without a language; a block
    marked ``text`` is output, not commands)."""
    out: list[str] = []
    fence: str | None = None  # the open block's language ("" plain), None outside one
    for line in GUIDE.read_text().splitlines():
        if line.startswith("```"):
            fence = line[3:].strip() if fence is None else None
        elif fence == "" and line.strip():
            out.append(line)
    return out


def test_the_guide_has_the_loops_commands() -> None:
    commands = guide_commands()
    assert all(c.startswith("run-task ") for c in commands)
    for sub in ("teach", "learn", "replay"):
        assert any(c.startswith(f"run-task {sub} ") for c in commands)
    assert any("--from-log" in c for c in commands)


def test_every_command_of_the_guide_runs(tmp_path: Path) -> None:
    shutil.copytree(REPO / "tasks", tmp_path / "tasks", ignore=shutil.ignore_patterns("*.lock"))
    (tmp_path / "logs").mkdir()
    outcomes = []
    for command in guide_commands():
        args = shlex.split(command)[1:]
        done = subprocess.run(
            [*cli("run_task"), *args],
            capture_output=True,
            text=True,
            env=cli_env(),
            cwd=tmp_path,
            check=False,
        )
        assert "Traceback" not in done.stderr, (command, done.stderr)
        outcomes.append((command, done.returncode))
        # a run may fail (the failed world is the point of the corrections section)
        allowed = (0, 1) if args[0].startswith("tasks/") else (0,)
        assert done.returncode in allowed, (command, done.stdout, done.stderr)
    failed = next(c for c, rc in outcomes if "--log logs/failed.mcap" in c)
    assert dict(outcomes)[failed] == 1  # the world fails before its correction
    assert outcomes[-1][1] == 0  # and its replay with the correction succeeds
    taught = sorted((tmp_path / "tasks" / "demos" / "reach_glass").glob("*.mcap"))
    assert taught[-1].name == "reach_glass_14.mcap"
