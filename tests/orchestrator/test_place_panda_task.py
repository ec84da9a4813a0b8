"""The place job on the Franka Panda (tasks/place_panda.yaml): skills taught on the Panda
by the simulated operator's right hand (Cartesian teleoperation), the bottle grasped from
above, set down upright on the drawn coaster and let go; joint mapping refused on it.
Runs on a copy of the shipped task, scenes, motions and demonstrations (its own model
cache)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hal.sim.operator.__main__ import main as operator_main
from orchestrator.cli.teach import main as teach
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

from .conftest import assert_set_down, copy_task

SKILLS = ("panda_grasp_bottle", "panda_carry_to_coaster", "panda_retreat")
STATES = ("grasp_bottle", "carry_to_coaster", "retreat")


@pytest.fixture(scope="module")
def task(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of tasks/place_panda.yaml, its scene, operator motions and demonstrations."""
    return copy_task(tmp_path_factory.mktemp("place_panda"), "place_panda", SKILLS)


@pytest.mark.parametrize("seed", [None, 5003])
def test_the_panda_sets_the_bottle_down_upright_on_the_drawn_coaster_and_lets_go(
    task: Path, seed: int | None
) -> None:
    result, _ = run_task(load_task_file(task), seed=seed, log_path="")
    assert result.success and result.outcome == "done", result.reason
    assert result.states == list(STATES)
    assert_set_down(result)


@pytest.mark.parametrize("skill", SKILLS)
def test_teaching_on_the_panda_regenerates_the_shipped_demonstrations(
    task: Path, skill: str, tmp_path: Path
) -> None:
    from hal.demonstration import read_demonstration

    out = tmp_path / skill
    assert teach([str(task), "--skill", skill, "--n", "1", "--out", str(out), "--quiet"]) == 0
    name = f"{skill}_00.mcap"
    assert (out / name).read_bytes() == (task.parent / "demos" / skill / name).read_bytes()
    demo = read_demonstration(out / name)
    # recorded on the Panda's arm, steered by the operator's right hand alone
    assert demo.metadata["arm"] == "arm" and demo.joint_names[0] == "panda_joint1"
    calibration, report = demo.metadata["calibration"], demo.metadata["teleop_report"]
    assert isinstance(calibration, dict) and set(calibration) == {"right"}
    assert isinstance(report, dict) and [a["arm"] for a in report["arms"]] == ["arm"]


def test_joint_mapping_on_the_panda_is_refused_with_exit_2_and_nothing_written(
    task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "jm"
    argv = [str(task), "--skill", "panda_retreat", "--mode", "joint_mapping", "--out", str(out)]
    assert teach(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "joint_mapping teleoperation maps the operator's joint angles onto Baxter's" in err
    assert "the SimPanda arm 'arm' does not take it" in err
    assert "hal/sim/robots/panda.yaml" in err and "allowed here: cartesian" in err
    assert not out.exists() or not list(out.glob("*.mcap"))


@pytest.mark.parametrize(
    ("good", "bad", "message"),
    [
        (
            "gripper: arm_gripper",
            "gripper: right_gripper",
            "field gripper: unknown gripper 'right_gripper'; allowed: arm_gripper",
        ),
        (
            "robot: sim_panda",
            "robot: sim_pandas",
            "field robot: unknown simulated robot type 'sim_pandas'; allowed: ",
        ),
    ],
    ids=["a Baxter gripper", "an unknown robot type"],
)
def test_a_panda_motion_naming_what_the_robot_lacks_is_refused_with_the_line(
    task: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    good: str,
    bad: str,
    message: str,
) -> None:
    text = (task.parent / "operator" / "panda_retreat.yaml").read_text()
    broken = tmp_path / "operator" / "panda_retreat.yaml"
    broken.parent.mkdir()
    broken.write_text(text.replace("../scenes", str(task.parent / "scenes")).replace(good, bad))
    line = next(i for i, t in enumerate(broken.read_text().splitlines(), 1) if bad in t)
    assert operator_main(["check", str(broken)]) == 2
    err = capsys.readouterr().err
    assert f"{broken}:{line}: {message}" in err
    if "robot" in good:
        assert "sim_baxter" in err and "did you mean 'sim_panda'?" in err
