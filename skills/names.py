"""Names that become file names: what they may hold, and paths that stay in their folder.

A skill's name is the stem of its model files (``models_dir/<name>.npz``), a task's name
starts its log's file name: a name is a name, never a path. :func:`name_problem` says what
is wrong with one (the task-file checks report it with the file and line);
:func:`path_in` builds ``folder/<name><suffix>`` and refuses one that would leave
``folder`` - the second line of defence, for names that did not come through a task file.

Allowed: ASCII letters, digits, ``_``, ``-`` and ``.``, not starting with ``.`` or ``-``,
1 to :data:`MAX_NAME_LENGTH` characters (``grasp_bottle``, ``pour-v2``, ``reach.left``).
"""

from __future__ import annotations

import re
from pathlib import Path

from skills.exceptions import SkillError

#: the longest name (a file name, with a suffix and a timestamp, stays below 255 bytes)
MAX_NAME_LENGTH = 100
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")
#: what a name may hold, for messages
ALLOWED = (
    f"letters, digits, '_', '-' and '.', not starting with '.' or '-', at most "
    f"{MAX_NAME_LENGTH} characters"
)


def name_problem(name: object) -> str | None:
    """Why ``name`` is not a valid name (None: it is), e.g. ``"'../x' holds '/'"``."""
    if not isinstance(name, str):
        return f"expected a name (text), got {type(name).__name__} {name!r}"
    if not name:
        return f"expected a name, got an empty one (allowed: {ALLOWED})"
    if len(name) > MAX_NAME_LENGTH:
        return f"name of {len(name)} characters, expected at most {MAX_NAME_LENGTH}"
    if NAME_PATTERN.fullmatch(name) is None:
        bad = sorted({c for c in name if not re.fullmatch(r"[A-Za-z0-9_.\-]", c)})
        why = f"holds {', '.join(repr(c) for c in bad)}" if bad else f"starts with {name[0]!r}"
        return f"{name!r} is not a name: it {why} (allowed: {ALLOWED})"
    return None


def path_in(folder: str | Path, name: str, suffix: str = "") -> Path:
    """``folder/<name><suffix>``, refused unless ``name`` is a valid name and the path,
    with ``folder`` resolved (symbolic links followed, ``..`` removed), lies directly in
    ``folder``. A link *as* the file is left to the caller: the cache replaces such a link
    (:func:`os.replace`), never writes through it.

    Raises:
        SkillError: an invalid name, or a path outside ``folder`` (names both).
    """
    problem = name_problem(name)
    if problem is not None:
        raise SkillError(f"{problem}; refusing to build a path from it in {folder}")
    root = Path(folder).resolve()
    path = root / f"{name}{suffix}"
    if path.parent != root or path.name != f"{name}{suffix}":
        raise SkillError(f"{name + suffix!r} in {root} resolves to {path}, outside it: refused")
    return Path(folder) / path.name
