"""The safe YAML reader: YAML 1.2 booleans, string keys, lines, refused constructs."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.exceptions import TaskFileError
from orchestrator.schema.yaml_reader import read_yaml


def _read(tmp_path: Path, text: str) -> object:
    path = tmp_path / "f.yaml"
    path.write_text(text)
    return read_yaml(path)


def test_on_yes_no_stay_strings_and_true_false_are_booleans(tmp_path: Path) -> None:
    located = _read(tmp_path, "on: {succeeded: no}\nflag: yes\nreal: true\noff: False\n")
    assert located.data == {  # type: ignore[attr-defined]
        "on": {"succeeded": "no"},
        "flag": "yes",
        "real": True,
        "off": False,
    }


def test_every_field_has_its_line(tmp_path: Path) -> None:
    located = _read(tmp_path, "a:\n  b: 1\n  c:\n    - x\n    - y\n")
    assert located.lines[("a", "b")] == 2  # type: ignore[attr-defined]
    assert located.lines[("a", "c", 1)] == 5  # type: ignore[attr-defined]
    assert located.line(("a", "c", "missing")) == 3  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("a: !!python/name:os.system x\n", r":1: YAML tag .*python/name:os.system"),
        ("a: !custom 1\n", r":1: YAML tag '!custom' is not allowed"),
        ("a: &x {b: 1}\nc:\n  <<: *x\n", r":3: merge keys"),
        ("- 1\n- 2\n", r":1: expected a mapping at the top"),
        ("a: 1\na: 2\n", r":2: field a: duplicate key 'a' \(first at line 1\)"),
    ],
)
def test_unsafe_or_ambiguous_yaml_is_refused(tmp_path: Path, text: str, pattern: str) -> None:
    with pytest.raises(TaskFileError, match=pattern):
        _read(tmp_path, text)
