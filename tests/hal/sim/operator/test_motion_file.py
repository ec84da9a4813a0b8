"""Operator-motion files: validation with the file, the line, the field, the allowed values."""

from __future__ import annotations

from pathlib import Path

import pytest

from hal.sim.operator.__main__ import main
from hal.sim.operator.motion_file import MotionError, operator_motion, read_motion, task_names

MOTIONS = Path(__file__).resolve().parents[4] / "tasks" / "operator"
SCENE = Path(__file__).resolve().parents[4] / "tasks" / "scenes" / "pour.yaml"

GOOD = """\
version: 1
task: {task}
seed_stream: 9
scene: scenes/pour.yaml
gripper: right_gripper
start:
  at: {{frame: bottle}}
  orientation: {{axes: {{z: +x, x: +z}}}}
  holding: bottle
steps:
  - move: {{to: {{frame: glass, offset: [0.0, -0.13, 0.12]}}, duration: 3.5}}
  - grip: open
vary:
  positions:
    glass: [0.02, 0.02, 0.02]
"""


def _write(tmp_path: Path, text: str, task: str = "m") -> Path:
    (tmp_path / "scenes").mkdir(exist_ok=True)
    (tmp_path / "scenes" / "pour.yaml").write_text(SCENE.read_text())
    path = tmp_path / f"{task}.yaml"
    path.write_text(text)
    return path


def test_the_shipped_motions_are_in_seed_order_the_pour_jobs_three_first() -> None:
    names = task_names(MOTIONS)
    assert names[:3] == ("grasp_bottle", "reach_glass", "pour")
    streams = [operator_motion(t, MOTIONS).seed_stream for t in names]
    assert streams[:3] == [0, 1, 2] and streams == sorted(streams)


def test_a_valid_file_is_read_into_frozen_models(tmp_path: Path) -> None:
    motion = read_motion(_write(tmp_path, GOOD.format(task="m")))
    assert motion.side == "right" and motion.steps[1].grip == "open"
    assert motion.scene_path() == (tmp_path / "scenes" / "pour.yaml").resolve()
    with pytest.raises(ValueError, match="frozen"):
        motion.task = "other"  # type: ignore[misc]


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        (
            "frame: glass, offset",
            "frame: glas, offset",
            r"m\.yaml:11: field steps\.0\.move\.to\.frame: unknown frame 'glas'; allowed: "
            r"table, bottle, glass, left_gripper, right_gripper, start; did you mean 'glass'\?",
        ),
        (
            "duration: 3.5",
            "duraton: 3.5",
            r"m\.yaml:11: field steps\.0\.move\.duraton: unknown key 'duraton'; allowed: to, "
            r"duration, orientation, arrive; did you mean 'duration'\?",
        ),
        (
            "    glass: [0.02",
            "    coaster: [0.02",
            r"m\.yaml:15: field vary\.positions\.coaster: unknown frame 'coaster'; allowed: table",
        ),
        (
            "holding: bottle",
            "holding: table",
            r"m\.yaml:9: field start\.holding: unknown graspable object 'table'; allowed: bottle",
        ),
        (
            "gripper: right_gripper",
            "gripper: middle_gripper",
            r"m\.yaml:5: field gripper: unknown gripper 'middle_gripper'; allowed: "
            r"left_gripper, right_gripper",
        ),
        ("grip: open", "grip: opne", r"m\.yaml:12: field steps\.1\.grip: .*'open' or 'close'"),
        (
            "  - grip: open",
            "  - {grip: open, hold: 1}",
            r"m\.yaml:12: field steps\.1: a step is exactly one of move, turn, hold, grip "
            r"\(got hold, grip\)",
        ),
        ("{z: +x, x: +z}", "{z: +x, x: -x}", r"m\.yaml:8: field start\.orientation: .*different"),
        ("task: m", "task: other", r"m\.yaml:2: field task: 'other' is not the file's name"),
        (
            "duration: 3.5}",
            "duration: 3.5, orientation: {axis: [1, 0, 0]}}",
            r"m\.yaml:11: field steps\.0\.move\.orientation\.axis: unknown key 'axis'; allowed: "
            r"axes, rpy_deg, quaternion; did you mean 'axes'\?",
        ),
        (
            "duration: 3.5}",
            "duration: 3.5, orientation: kep}",
            r"m\.yaml:11: field steps\.0\.move\.orientation: expected keep or an orientation",
        ),
    ],
)
def test_a_bad_file_names_the_line_the_field_and_the_allowed_values(
    tmp_path: Path, old: str, new: str, pattern: str
) -> None:
    text = GOOD.format(task="m")
    assert old in text
    path = _write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(MotionError, match=pattern):
        read_motion(path)


def test_check_exits_2_with_the_line_of_an_unknown_object(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, GOOD.format(task="m").replace("frame: bottle}", "frame: botle}"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "m.yaml:7: field start.at.frame: unknown frame 'botle'" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_check_accepts_the_shipped_motions(capsys: pytest.CaptureFixture[str]) -> None:
    files = sorted(MOTIONS.glob("*.yaml"))
    assert main(["check", *(str(p) for p in files)]) == 0
    assert capsys.readouterr().out.count('"task"') == len(files) >= 3


def test_an_unknown_task_lists_the_motions(tmp_path: Path) -> None:
    with pytest.raises(MotionError, match=r"unknown task 'dance'; allowed: grasp_bottle, "):
        operator_motion("dance", MOTIONS)


def test_two_motions_with_one_seed_stream_are_refused(tmp_path: Path) -> None:
    _write(tmp_path, GOOD.format(task="a"), "a")
    _write(tmp_path, GOOD.format(task="b"), "b")
    with pytest.raises(MotionError, match=r"seed_stream 9 is also 'a''s"):
        task_names(tmp_path)
