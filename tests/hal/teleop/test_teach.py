"""The teaching pipeline and the shipped demonstrations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.demonstration import read_demonstration
from hal.sim.operator.motion_file import operator_motion, task_names
from hal.teleop.cli import main
from hal.teleop.simulated import demo_seed, record_simulated

DEMOS = Path(__file__).resolve().parents[3] / "tasks" / "demos"
FIELDS = ("t", "position", "orientation", "linear_velocity", "angular_velocity", "q", "dq")


@pytest.mark.parametrize("task", task_names())
def test_fourteen_demonstrations_are_shipped_per_task(task: str) -> None:
    files = sorted((DEMOS / task).glob("*.mcap"))
    assert len(files) == 14
    demo = read_demonstration(files[0])
    for key in ("task", "arm", "mode", "operator", "session", "seed", "calibration", "goal"):
        assert key in demo.metadata
    # the arm the motion steers: Baxter's right, the Panda's arm
    assert demo.metadata["task"] == task and demo.metadata["arm"] == operator_motion(task).side
    assert np.allclose(demo.t[1] - demo.t[0], 0.02)


@pytest.mark.parametrize("task", task_names())
def test_regenerating_a_shipped_demonstration_gives_identical_arrays(
    task: str, tmp_path: Path
) -> None:
    index = 3
    assert (
        main(
            ["record", "--task", task, "--out", str(tmp_path), "--n", str(index + 1), "--seed", "0"]
        )
        == 0
    )
    new = read_demonstration(tmp_path / f"{task}_{index:02d}.mcap")
    old = read_demonstration(DEMOS / task / f"{task}_{index:02d}.mcap")
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name))

    assert new.metadata == old.metadata


def test_replaying_from_mcap_files_gives_the_same_demonstration(tmp_path: Path) -> None:
    seed = demo_seed(0, "grasp_bottle", 0)
    direct = record_simulated("grasp_bottle", seed).demonstration
    via = record_simulated("grasp_bottle", seed, sessions_dir=tmp_path).demonstration
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"operator{seed}-calibration.mcap",
        f"operator{seed}-grasp_bottle.mcap",
    ]
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(direct, name), getattr(via, name))


def test_demonstrations_do_the_job_in_the_simulated_world() -> None:
    for task in task_names():
        for path in sorted((DEMOS / task).glob("*.mcap")):
            m = read_demonstration(path).metadata
            assert m["final_position_error_m"] < 0.015, path  # type: ignore[operator]
            motion = operator_motion(task)
            grips = [s.grip for s in motion.steps if isinstance(s.grip, str)]
            if motion.start.holding is None and not grips:  # a grasp: closed at the end
                assert m["grasped"] == "bottle", path
            elif grips and grips[-1] == "open":  # let go of the bottle first (retreat)
                assert m["holding"] is None, path
            else:
                assert m["holding"] == "bottle", path
            if task == "pour":
                assert m["poured_ml"] > 100.0, path  # type: ignore[operator]


def test_joint_mapping_mode_records_within_the_joint_limits() -> None:
    res = record_simulated("grasp_bottle", 11, mode="joint_mapping")
    demo = res.demonstration
    assert demo.metadata["mode"] == "joint_mapping"
    from hal.sim import SimBaxter

    arm = SimBaxter().arm("right")
    assert np.all(demo.q >= arm.lower) and np.all(demo.q <= arm.upper)


def test_teach_cli_from_vicon_csv_sessions(tmp_path: Path) -> None:
    assert (
        main(
            [
                "sessions",
                "--task",
                "reach_glass",
                "--n",
                "1",
                "--seed",
                "0",
                "--out",
                str(tmp_path),
                "--format",
                "csv",
            ]
        )
        == 0
    )
    cal = next(tmp_path.glob("*-calibration.csv"))
    task_csv = next(tmp_path.glob("*-reach_glass.csv"))
    out = tmp_path / "demo.mcap"
    args = ["teach", "--calibration", str(cal), "--out", str(out)]
    assert main([*args, "--session", str(task_csv)]) == 2  # no calibration windows in a CSV
    assert not out.exists()
    assert (
        main(
            ["sessions", "--task", "reach_glass", "--n", "1", "--seed", "0", "--out", str(tmp_path)]
        )
        == 0
    )
    task_mcap = next(tmp_path.glob("*-reach_glass.mcap"))
    windows = ["--shoulder-window", "0.3", "7.2", "--straight-window", "7.6", "9.2"]
    assert main([*args, "--session", str(task_mcap), *windows]) == 0
    demo = read_demonstration(out)
    assert demo.metadata["holding"] == "bottle"
    assert demo.metadata["final_position_error_m"] < 0.015  # type: ignore[operator]
