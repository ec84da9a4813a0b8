"""The demonstration file's per-tick teleoperation targets: round trip, old files, checks."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hal.demonstration import (
    Demonstration,
    DemonstrationError,
    check_demonstration,
    read_demonstration,
    write_demonstration,
)


def _demo(n: int = 5, targets: bool = True) -> Demonstration:
    pose = np.tile([0.6, -0.4, 0.1, 0.0, 0.0, 0.0, 1.0], (n, 1))
    extra: dict[str, object] = {}
    if targets:
        target = pose.copy()
        target[:, 2] += 0.01
        extra = {
            "target": target,
            "desired": pose.copy(),
            "saturation": ["none", "reach", "collision", "none", "none"][:n],
        }
    return Demonstration(
        t=np.arange(n, dtype=np.float64) * 0.02,
        position=pose[:, :3].copy(),
        orientation=pose[:, 3:].copy(),
        linear_velocity=np.zeros((n, 3)),
        angular_velocity=np.zeros((n, 3)),
        joint_names=[f"j{i}" for i in range(7)],
        q=np.zeros((n, 7)),
        dq=np.zeros((n, 7)),
        **extra,  # type: ignore[arg-type]
    )


def test_the_targets_round_trip_through_the_file(tmp_path: Path) -> None:
    demo = _demo()
    back = read_demonstration(write_demonstration(tmp_path / "d.mcap", demo))
    assert back.target is not None and back.desired is not None
    np.testing.assert_array_equal(back.target, demo.target)  # type: ignore[arg-type]
    np.testing.assert_array_equal(back.desired, demo.desired)  # type: ignore[arg-type]
    assert back.saturation == demo.saturation


def test_a_file_without_targets_still_loads(tmp_path: Path) -> None:
    back = read_demonstration(write_demonstration(tmp_path / "d.mcap", _demo(targets=False)))
    assert back.target is None and back.desired is None and back.saturation is None
    assert not back.has_targets


def test_targets_come_all_three_or_none() -> None:
    with pytest.raises(DemonstrationError, match="give all three or none"):
        replace(_demo(), desired=None)


def test_a_target_that_is_not_a_unit_quaternion_is_refused() -> None:
    demo = _demo()
    assert demo.target is not None
    demo.target[2, 3:] = [0.0, 0.0, 0.0, 0.5]
    with pytest.raises(DemonstrationError, match=r"target orientation: sample 2 .* norm 0.5"):
        check_demonstration(demo, "d.mcap")


def test_an_unknown_saturation_kind_is_refused_naming_the_allowed_ones() -> None:
    demo = replace(_demo(), saturation=["none", "reach", "stuck", "none", "none"])
    with pytest.raises(DemonstrationError, match="'stuck'; allowed: none, reach, collision"):
        check_demonstration(demo, "d.mcap")


def test_a_file_with_a_bad_saturation_names_the_file_and_sample(tmp_path: Path) -> None:
    demo = replace(_demo(), saturation=["none", "reach", "stuck", "none", "none"])
    path = write_demonstration(tmp_path / "d.mcap", demo)
    with pytest.raises(DemonstrationError, match=r"d.mcap: /demo/teleop_target: sample 2"):
        read_demonstration(path)
