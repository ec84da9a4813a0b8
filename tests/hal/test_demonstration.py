"""Demonstration files round-trip and fail clearly."""

from __future__ import annotations

import numpy as np
import pytest

from hal.demonstration import Demonstration, read_demonstration, write_demonstration
from hal.exceptions import DemonstrationError
from hal.testing.demonstrations import random_demonstration

METADATA = {"task": "grasp_bottle", "seed": 4, "mode": "cartesian"}


def test_round_trip_keeps_every_field(tmp_path) -> None:
    demo = random_demonstration(30, metadata=METADATA)
    back = read_demonstration(write_demonstration(tmp_path / "d.mcap", demo))
    for field in ("t", "position", "orientation", "linear_velocity", "angular_velocity", "q", "dq"):
        assert np.allclose(getattr(back, field), getattr(demo, field), atol=1e-9), field
    assert back.joint_names == demo.joint_names
    assert back.metadata == demo.metadata
    assert back.pose.shape == (30, 7)


def test_missing_file_is_named(tmp_path) -> None:
    with pytest.raises(DemonstrationError, match=r"nope\.mcap: demonstration file not found"):
        read_demonstration(tmp_path / "nope.mcap")


def test_garbage_file_is_refused(tmp_path) -> None:
    path = tmp_path / "junk.mcap"
    path.write_bytes(b"this is not mcap at all")
    with pytest.raises(DemonstrationError, match=r"junk\.mcap: not a readable demonstration"):
        read_demonstration(path)


def test_truncated_file_is_refused(tmp_path) -> None:
    path = write_demonstration(tmp_path / "d.mcap", random_demonstration(200, metadata=METADATA))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DemonstrationError, match=r"d\.mcap"):
        read_demonstration(path)


def test_fields_of_the_wrong_shape_are_refused() -> None:
    demo = random_demonstration(5, metadata=METADATA)
    with pytest.raises(
        DemonstrationError, match=r"'position': expected shape \(5, 3\), got \(4, 3\)"
    ):
        Demonstration(
            demo.t,
            demo.position[:4],
            demo.orientation,
            demo.linear_velocity,
            demo.angular_velocity,
            demo.joint_names,
            demo.q,
            demo.dq,
        )
