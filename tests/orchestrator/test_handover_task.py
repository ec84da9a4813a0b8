"""The handover job (tasks/handover.yaml): the right arm hands the bottle to the left, the
left sets it down upright on the drawn mat. Judged from the MCAP log: the states in
order, both arms moving in one state, the bottle never let go in mid-air (every release
either leaves another gripper holding it or settles it on a support, and no world sample
shows it free off its supports). Runs on a copy of the shipped task, motions and
demonstrations (its own model cache)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hal.sim.operator.__main__ import main as operator_main
from orchestrator.cli.run_task import main
from orchestrator.logging.log_reader import RunLog, read_log
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

from .conftest import copy_task

SKILLS = ("grasp_bottle", "bring_to_handover", "take_bottle", "carry_to_mat")
STATES = ["grasp_bottle", "bring_to_handover", "take_bottle", "carry_to_mat", "release"]
NOMINAL_MAT = (0.68, 0.30)
#: the bottle's centre standing on the table (top -0.20) and on the mat (top -0.195), m
RESTING_Z = (-0.09, -0.085)


@pytest.fixture(scope="module")
def task(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of tasks/handover.yaml, its scene, operator motions and demonstrations."""
    return copy_task(tmp_path_factory.mktemp("handover"), "handover", SKILLS)


@pytest.fixture(scope="module")
def logged(task: Path, tmp_path_factory: pytest.TempPathFactory) -> RunLog:
    """The MCAP log of seed 11's run."""
    path = tmp_path_factory.mktemp("handover-log") / "run.mcap"
    result, _ = run_task(load_task_file(task), seed=11, log_path=str(path))
    assert result.success, result.reason
    return read_log(path)


def test_the_task_validates(task: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(task), "--validate"]) == 0
    out = capsys.readouterr().out
    assert "valid (5 states)" in out
    for skill in SKILLS:
        assert f"{skill}: skill {skill} asked" in out


def test_the_nominal_world_hands_the_bottle_over_and_sets_it_down_on_the_mat(task: Path) -> None:
    result, _ = run_task(load_task_file(task), seed=None, log_path="")
    assert result.success and result.outcome == "done", result.reason
    assert result.states == STATES
    checks = {(c["state"], c["check"], c["reason"]): c for c in result.checks}
    assert all(c["passed"] for c in checks.values())
    placed = next(c for c in result.checks if c["check"] == "placed")["figures"]
    assert placed["error_m"] < 0.02 and abs(placed["gap_m"]) < 0.01


def test_the_log_shows_the_states_in_order_and_the_checks_figures(logged: RunLog) -> None:
    transitions = [m.data for m in logged.topic("/task/transitions")]
    assert [t["source"] for t in transitions] == STATES
    assert [t["dest"] for t in transitions] == [*STATES[1:], "done"]
    result = logged.metadata["result"]
    assert result["success"] is True and result["outcome"] == "done"
    checks = {(c["state"], c["check"]): c for c in result["checks"]}
    assert checks[("release", "placed")]["figures"]["error_m"] < 0.02
    assert checks[("release", "upright")]["figures"]["tilt_deg"] < 10.0
    assert checks[("release", "released")]["figures"]["held_by"] is None
    both = [c["reason"] for c in result["checks"] if c["state"] == "take_bottle"]
    assert both == ["the left gripper holds 'bottle'", "the right gripper holds 'bottle'"]


def _positions(log: RunLog, arm: str) -> tuple[np.ndarray, np.ndarray]:
    msgs = log.topic(f"/robot/{arm}/ee_pose")
    t = np.array([m.t for m in msgs])
    p = np.array([[m.data["pose"]["position"][k] for k in "xyz"] for m in msgs])
    return t, p


def test_both_arms_move_at_once_while_the_right_backs_off_and_the_left_carries(
    logged: RunLog,
) -> None:
    transitions = {m.data["source"]: m.data for m in logged.topic("/task/transitions")}
    end = transitions["carry_to_mat"]["time"]
    begin = end - transitions["carry_to_mat"]["time_in_state"]
    speeds = {}
    for arm in ("left", "right"):
        t, p = _positions(logged, arm)
        inside = (t >= begin) & (t <= end)
        v = np.linalg.norm(np.diff(p[inside], axis=0), axis=1) / np.diff(t[inside])
        speeds[arm] = v
    n = min(len(v) for v in speeds.values())
    together = (speeds["left"][:n] > 0.02) & (speeds["right"][:n] > 0.02)
    assert together.sum() >= 30  # 0.3 s or more with both grippers faster than 2 cm/s


def test_the_bottle_is_never_held_by_none_in_mid_air(logged: RunLog) -> None:
    events = [m.data for m in logged.topic("/events")]
    grasps = [e["name"] for e in events if e["message"].startswith("[grasp]")]
    releases = [e for e in events if e["message"].startswith("[release]")]
    assert grasps == ["right", "left"]
    assert [e["name"] for e in releases] == ["right", "left"]
    # the right lets go while the left holds it; the left lets go over the mat
    assert releases[0]["data"]["held_by"] == ["left"]
    assert "still held by the left gripper" in releases[0]["message"]
    last = releases[1]["data"]
    assert last["settled"] == "settled" and last["support"] == "mat"
    assert 0.0 <= last["drop_m"] < 0.01
    samples = [m.data["objects"]["bottle"] for m in logged.topic("/world/objects")]
    assert len(samples) > 100
    held_by = {tuple(s["held_by"]) for s in samples}
    assert ("right",) in held_by and ("left",) in held_by
    for s in samples:
        if not s["held_by"]:  # free: standing on the table or on the mat, never elsewhere
            assert min(abs(s["pose"][2] - z) for z in RESTING_Z) < 1e-3, s


def test_a_seed_draws_the_mat_within_5_cm(task: Path) -> None:
    from orchestrator.world_setup import draw_scene

    loaded = load_task_file(task, check_world=False)
    drawn = np.array([draw_scene(loaded, s).poses["mat"][:2, 3] for s in range(20)])
    offset = np.abs(drawn - NOMINAL_MAT)
    assert offset.max() <= 0.05 and offset.max() > 0.025 and len(np.unique(drawn[:, 0])) == 20


def _bad_motion(task: Path, old: str, new: str, tmp_path: Path) -> tuple[Path, int]:
    """carry_to_mat.yaml with ``old`` replaced by ``new`` (in a folder beside operator/,
    so that its scene path still holds), and the line of ``new``'s first line."""
    text = (task.parent / "operator" / "carry_to_mat.yaml").read_text()
    assert text.count(old) == 1
    folder = task.parent / tmp_path.name
    folder.mkdir()
    bad = folder / "carry_to_mat.yaml"
    bad.write_text(text.replace(old, new))
    first = new.splitlines()[0]
    line = next(i for i, t in enumerate(bad.read_text().splitlines(), 1) if first in t)
    return bad, line


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "  gripper: right_gripper\n  at:",
            "  gripper: rigth_gripper\n  at:",
            "field other.gripper: unknown gripper 'rigth_gripper'; allowed: right_gripper"
            "; did you mean 'right_gripper'? (not the steered one)",
        ),
        (
            "  at: {frame: table, offset: [0.0, -0.10, 0.305]}",
            "  at: {frame: start, offset: [0.0, -0.10, 0.305]}",
            "field other.at.frame: the other gripper is set up before the start: its place "
            "cannot be relative to it",
        ),
        (
            "{action: open, gripper: right_gripper}",
            "{action: open, gripper: middle_gripper}",
            "field steps.2.grip.gripper: unknown gripper 'middle_gripper'; allowed: "
            "left_gripper, right_gripper",
        ),
    ],
)
def test_a_bad_other_gripper_set_up_is_refused_with_the_line(
    task: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    old: str,
    new: str,
    message: str,
) -> None:
    bad, line = _bad_motion(task, old, new, tmp_path)
    assert operator_main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:{line}: {message}" in err, err


@pytest.mark.parametrize(
    ("contacts", "message"),
    [
        (
            "[[bottle, mat], [bottle, middle_gripper]]",
            "allowed_contacts: 'middle_gripper' is not a gripper of the robot (grippers: "
            "left_gripper, right_gripper)",
        ),
        (
            "[[left_gripper, right_gripper]]",
            "allowed_contacts: ['left_gripper', 'right_gripper'] names two grippers, no object",
        ),
    ],
)
def test_a_hand_contact_naming_no_gripper_or_no_object_is_refused(
    task: Path, capsys: pytest.CaptureFixture[str], contacts: str, message: str
) -> None:
    code = main([str(task), "--validate", "--set", f"scene.allowed_contacts={contacts}"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert message in err and ".yaml:" in err


@pytest.mark.parametrize("skill", ["take_bottle", "carry_to_mat"])
def test_a_recorded_session_sets_the_other_gripper_up_as_the_operator_had_it(skill: str) -> None:
    from hal.sim.human_operator import HumanOperator
    from hal.sim.operator.session_scene import scene_from_session
    from hal.teleop.simulated import demo_seed, robot_reference

    op = HumanOperator(robot_reference(skill), demo_seed(0, skill, 0))
    session, scene, path = op.task_session(skill)
    assert session.metadata["right_gripper"] == scene.positions["right_gripper"].tolist()
    # the bottle stands under the right gripper's handover place: its centre 3 cm below
    assert np.allclose(scene.positions["bottle"], scene.positions["right_gripper"] - [0, 0, 0.03])
    _, rebuilt, replayed = scene_from_session(session)
    np.testing.assert_array_equal(
        rebuilt.positions["right_gripper"], scene.positions["right_gripper"]
    )
    np.testing.assert_array_equal(replayed.position, path.position)
    assert replayed.events == path.events


@pytest.mark.parametrize("skill", ["take_bottle", "carry_to_mat"])
def test_the_documented_teach_command_regenerates_the_shipped_demonstrations(
    task: Path, skill: str, tmp_path: Path
) -> None:
    # run as the documentation runs it, a command of its own: taught in this process after
    # other tests, carry_to_mat_01 (held back by the collision model for two ticks,
    # docs/handover.md) came out 4e-12 m off in its last bits; a fresh process repeats
    out = tmp_path / skill
    command = "from orchestrator.cli.run_task import main; raise SystemExit(main())"
    args = ["teach", str(task), "--skill", skill, "--n", "2", "--out", str(out), "--quiet"]
    done = subprocess.run([sys.executable, "-c", command, *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for name in (f"{skill}_00.mcap", f"{skill}_01.mcap"):
        assert (out / name).read_bytes() == (task.parent / "demos" / skill / name).read_bytes()
