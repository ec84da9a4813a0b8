"""A demonstration is checked when it is read: the file, the sample and what is wrong."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.demonstration import (
    QUATERNION_TOLERANCE,
    Demonstration,
    check_demonstration,
    read_demonstration,
    write_demonstration,
)
from hal.exceptions import DemonstrationError
from hal.testing.demonstrations import random_demonstration

METADATA: dict[str, object] = {"task": "pour", "arm": "right"}


def _written(tmp_path: Path, demo: Demonstration) -> Path:
    return write_demonstration(tmp_path / "d.mcap", demo)


def test_a_valid_demonstration_reads_back(tmp_path: Path) -> None:
    demo = random_demonstration(50, metadata=METADATA)
    assert len(read_demonstration(_written(tmp_path, demo))) == 50


@pytest.mark.parametrize(
    ("norm", "shown"), [(0.0, "0"), (0.99, "0.99"), (1.01, "1.01"), (2.0, "2")]
)
def test_a_quaternion_that_is_not_unit_is_refused_with_its_sample(
    tmp_path: Path, norm: float, shown: str
) -> None:
    demo = random_demonstration(60, metadata=METADATA)
    demo.orientation[40] *= norm
    with pytest.raises(
        DemonstrationError,
        match=rf"d\.mcap: orientation: sample 40 \(t = 0\.800 s\) has a quaternion of norm "
        rf"{shown}, expected a unit quaternion \(\| \|q\| - 1 \| <= 0\.001\)",
    ):
        read_demonstration(_written(tmp_path, demo))


def test_a_position_a_million_metres_away_is_refused(tmp_path: Path) -> None:
    demo = random_demonstration(60, metadata=METADATA)
    demo.position[12] = [1e6, 0.0, 0.0]
    with pytest.raises(
        DemonstrationError,
        match=r"d\.mcap: position: sample 12 \(t = 0\.240 s\) is 1e\+06 m from the base, "
        r"expected within 10 m",
    ):
        read_demonstration(_written(tmp_path, demo))


@pytest.mark.parametrize(("scale", "period"), [(1e6, "2e\\+04"), (1e-6, "2e-08")])
def test_times_in_the_wrong_unit_are_refused(tmp_path: Path, scale: float, period: str) -> None:
    demo = random_demonstration(60, metadata=METADATA)
    demo.t = demo.t * scale
    with pytest.raises(
        DemonstrationError,
        match=rf"d\.mcap: time: median sample period {period} s, expected 0\.0001 to 1 s",
    ):
        read_demonstration(_written(tmp_path, demo))


def test_a_repeated_time_is_refused(tmp_path: Path) -> None:
    demo = random_demonstration(20, metadata=METADATA)
    demo.t[7] = demo.t[6]
    with pytest.raises(
        DemonstrationError,
        match=r"d\.mcap: time: sample 7 \(t = 0\.120 s\) repeats the time of sample 6 "
        r"\(expected strictly increasing times\)",
    ):
        read_demonstration(_written(tmp_path, demo))


def test_an_in_memory_demonstration_is_checked_the_same_way() -> None:
    demo = random_demonstration(10)
    demo.dq[3, 2] = np.inf
    with pytest.raises(DemonstrationError, match=r"^recorded: dq: NaN or inf at sample 3"):
        check_demonstration(demo, "recorded")


@given(
    k=st.integers(0, 29),
    factor=st.one_of(
        st.floats(0.0, 1.0 - 2 * QUATERNION_TOLERANCE),
        st.floats(1.0 + 2 * QUATERNION_TOLERANCE, 1e3),
    ),
)
def test_any_sample_off_the_unit_sphere_is_named(k: int, factor: float) -> None:
    demo = random_demonstration(30, seed=k)
    check_demonstration(demo)  # unit quaternions pass
    demo.orientation[k] *= factor
    with pytest.raises(DemonstrationError, match=rf"orientation: sample {k} "):
        check_demonstration(demo)


@given(k=st.integers(0, 29), factor=st.floats(1.0 - 0.5 * QUATERNION_TOLERANCE, 1.0))
def test_a_quaternion_within_the_tolerance_passes(k: int, factor: float) -> None:
    demo = random_demonstration(30, seed=k)
    demo.orientation[k] *= factor
    check_demonstration(demo)
