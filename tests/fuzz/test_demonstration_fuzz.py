"""Fuzzed demonstration files: the reader raises only DemonstrationError."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given

from hal.demonstration import read_demonstration
from hal.exceptions import DemonstrationError

from .strategies import demonstration_bytes, examples, read_or_refused


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_demos")


@examples(200)
@given(raw=demonstration_bytes())
def test_demonstrations_read_or_raise_demonstration_error(folder: Path, raw: bytes) -> None:
    demo = read_or_refused(folder / "demo.mcap", raw, read_demonstration, DemonstrationError)
    if demo is None:
        return
    n = len(demo)
    assert n >= 1 and demo.t[0] == 0.0 and np.all(np.diff(demo.t) >= 0)
    assert demo.pose.shape == (n, 7) and demo.q.shape == (n, len(demo.joint_names))
    for name in ("t", "position", "orientation", "linear_velocity", "angular_velocity", "q"):
        assert np.isfinite(getattr(demo, name)).all(), name
    assert all(isinstance(j, str) for j in demo.joint_names)
