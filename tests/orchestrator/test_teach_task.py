"""Teaching task files: calibrate, teleoperate from a mocap session, record a demonstration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.demonstration import read_demonstration
from hal.mocap.mcap_io import write_session_mcap
from hal.sim.human_operator import HumanOperator
from hal.teleop.simulated import demo_seed, robot_reference
from orchestrator.cli.run_task import main
from orchestrator.logging.log_reader import read_log

TASKS = Path(__file__).resolve().parents[2] / "tasks"


def _sessions(folder: Path, task: str) -> tuple[Path, Path]:
    op = HumanOperator(robot_reference(), demo_seed(0, task, 0))
    cal = write_session_mcap(folder / "calibration.mcap", op.calibration_session())
    ses = write_session_mcap(folder / f"{task}.mcap", op.task_session(task)[0])
    return cal, ses


@pytest.mark.parametrize(
    ("file", "task"), [("teach_grasp.yaml", "grasp_bottle"), ("teach_pour.yaml", "pour")]
)
def test_teaching_task_records_a_readable_demonstration(
    tmp_path: Path, file: str, task: str, capsys: pytest.CaptureFixture[str]
) -> None:
    cal, ses = _sessions(tmp_path, task)
    demo, log = tmp_path / "demo.mcap", tmp_path / "teach.mcap"
    code = main(
        [
            str(TASKS / file),
            "--log",
            str(log),
            "--quiet",
            "--set",
            f"robot.mocap.calibration={cal}",
            "--set",
            f"robot.mocap.session={ses}",
            "--set",
            f"states.teach.teach.record={demo}",
        ]
    )
    assert code == 0, capsys.readouterr().err
    recorded = read_demonstration(demo)
    assert len(recorded) > 50
    assert recorded.metadata["task"] == f"teach_{task}"
    run = read_log(log)
    assert run.result["outcome"] == "done"
    assert "recorded" in run.transitions[0]["reason"]
    assert run.counts()["/robot/right/ee_pose"] > 50  # the teaching run is logged


def test_a_teaching_task_without_sessions_is_invalid_input(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main([str(TASKS / "teach_reach.yaml"), "--set", "robot.mocap.session=missing.mcap"]) == 2
    assert "field robot.mocap." in capsys.readouterr().err


def test_shipped_teaching_task_runs_as_is_from_the_shipped_sessions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    demo, log = tmp_path / "grasp.mcap", tmp_path / "teach.mcap"
    args = [str(TASKS / "teach_grasp.yaml"), "--log", str(log), "--quiet"]
    assert main([*args, "--set", f"states.teach.teach.record={demo}"]) == 0, capsys.readouterr()
    recorded = read_demonstration(demo)
    assert recorded.metadata["session"] == "grasp_bottle"
    assert recorded.metadata["operator"] == "sim-operator"
    assert isinstance(recorded.metadata["seed"], int)
    # the operator reached for the bottle: the recorded gripper ends near the bottle
    bottle = recorded.metadata["bottle"]
    assert isinstance(bottle, list)
    assert float(np.linalg.norm(recorded.position[-1, :2] - np.asarray(bottle[:2]))) < 0.05


def test_shipped_teaching_sessions_regenerate_bit_for_bit(tmp_path: Path) -> None:
    from hal.teleop.cli import main as teleop

    args = ["sessions", "--task", "all", "--n", "1", "--start", "14", "--seed", "0"]
    assert teleop([*args, "--task-names", "--out", str(tmp_path)]) == 0
    shipped = sorted((TASKS / "sessions").glob("*.mcap"))
    assert len(shipped) == 6
    for path in shipped:
        assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name


def test_an_explicit_calibration_in_the_task_file_teaches_as_the_measured_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """robot.mocap.calibration given by value (the measured calibration's numbers, as a
    demonstration's metadata holds them) records the same demonstration."""
    import json

    cal, ses = _sessions(tmp_path, "grasp_bottle")

    def teach(calibration: str, demo: Path) -> None:
        code = main(
            [
                str(TASKS / "teach_grasp.yaml"),
                "--no-log",
                "--quiet",
                "--set",
                f"robot.mocap.calibration={calibration}",
                "--set",
                f"robot.mocap.session={ses}",
                "--set",
                f"states.teach.teach.record={demo}",
            ]
        )
        assert code == 0, capsys.readouterr().err

    teach(str(cal), tmp_path / "measured.mcap")
    measured = read_demonstration(tmp_path / "measured.mcap")
    explicit = json.dumps(measured.metadata["calibration"])  # YAML 1.2 reads JSON
    teach(explicit, tmp_path / "explicit.mcap")
    given = read_demonstration(tmp_path / "explicit.mcap")
    np.testing.assert_allclose(given.position, measured.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(given.q, measured.q, rtol=0, atol=1e-9)


def test_a_bad_explicit_calibration_is_invalid_input_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, ses = _sessions(tmp_path, "grasp_bottle")
    bad = "{right: {shoulder: [0.17, -0.05, 0.06], arm_length: 0.3}}"
    code = main(
        [
            str(TASKS / "teach_grasp.yaml"),
            "--validate",
            "--set",
            f"robot.mocap.calibration={bad}",
            "--set",
            f"robot.mocap.session={ses}",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "robot.mocap.calibration" in err and "arm_length" in err and "0.300" in err
    assert "Traceback" not in err
