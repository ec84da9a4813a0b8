"""Which commit a sweep ran on: the git state of the repository holding the task file.

Recorded in the summary as ``git.commit`` and ``git.dirty`` so that a summary can be matched
with the code it describes. Asking git never fails the sweep: no git, no repository, a
repository without commits, a hung or failing git all give null fields.
"""

from __future__ import annotations

import logging
import os
import re
import subprocess
from pathlib import Path

log = logging.getLogger(__name__)

#: variables that would point git at another repository than the folder's
_REDIRECTS = ("GIT_DIR", "GIT_WORK_TREE", "GIT_INDEX_FILE")
#: seconds each git command may take
TIMEOUT_S = 5.0
_SHA = re.compile(r"[0-9a-f]{40}([0-9a-f]{24})?")  # SHA-1 or SHA-256 object names


def run_git(folder: str | Path, *args: str, timeout_s: float = TIMEOUT_S) -> str | None:
    """``git ARGS`` run in ``folder``: its standard output, or None if it did not succeed
    (no git, no repository, an error, a timeout; the report's provenance uses it too)."""
    # the folder's own repository, whatever GIT_DIR or GIT_WORK_TREE say
    env = {k: v for k, v in os.environ.items() if k not in _REDIRECTS}
    env["GIT_OPTIONAL_LOCKS"] = "0"  # `git status` must not take the index lock of a busy tree
    env["GIT_TERMINAL_PROMPT"] = "0"
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=folder,
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            encoding="utf-8",
            errors="replace",
            timeout=timeout_s,
            check=False,
        )
    except (OSError, subprocess.SubprocessError) as err:  # no git, no folder, timeout
        log.debug("git %s in %s: %s", " ".join(args), folder, err)
        return None
    if out.returncode != 0:
        log.debug("git %s in %s: exit %d: %s", " ".join(args), folder, out.returncode,
                  out.stderr.strip())
        return None
    return out.stdout


def git_state(folder: str | Path, timeout_s: float = TIMEOUT_S) -> dict[str, str | bool | None]:
    """``{"commit": <full hash of HEAD>, "dirty": <uncommitted changes?>}`` of the git work
    tree containing ``folder``.

    ``dirty`` is true when ``git status --porcelain`` lists anything (tracked changes or
    untracked files that are not ignored, anywhere in the work tree). Both are None when
    git, the folder or a repository with a commit is unavailable, ``dirty`` alone when the
    status cannot be read.
    """
    folder = Path(folder)
    head = run_git(folder, "rev-parse", "HEAD", timeout_s=timeout_s)
    commit = head.strip() if head is not None else None
    if commit is None or not _SHA.fullmatch(commit):
        return {"commit": None, "dirty": None}
    status = run_git(folder, "status", "--porcelain", timeout_s=timeout_s)
    return {"commit": commit, "dirty": None if status is None else bool(status.strip())}
