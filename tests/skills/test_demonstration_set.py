"""A set of demonstrations is checked before a skill learns from it, and whether a skill is
a pose skill comes from its declaration and the data's layout, never from the numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hal.demonstration import Demonstration, read_demonstration, write_demonstration
from orchestrator.testing.synthetic_demos import write_skill_demos
from skills import GMRDMP, SkillError, get_or_train
from skills.demonstration_set import check_demonstration_set

PARAMS: dict[str, Any] = {"n_components": 4, "random_state": 0}


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """14 synthetic demonstrations of the pour skill (minimum-jerk, 50 Hz)."""
    root = tmp_path_factory.mktemp("set")
    write_skill_demos(root, "pour", n=14, seed=3)
    return root


def _set(demo_dir: Path) -> list[tuple[str, Demonstration]]:
    return [(str(p), read_demonstration(p)) for p in sorted(demo_dir.glob("*.mcap"))]


def test_a_consistent_set_passes(demo_dir: Path) -> None:
    check_demonstration_set(_set(demo_dir))


def test_a_demonstration_of_another_task_is_named(demo_dir: Path) -> None:
    demos = _set(demo_dir)
    demos[5][1].metadata["task"] = "grasp_bottle"
    with pytest.raises(
        SkillError,
        match=r"pour_05\.mcap: metadata task 'grasp_bottle', the other 13 demonstrations 'pour'",
    ):
        check_demonstration_set(demos)


def test_a_demonstration_of_the_other_arm_is_named(demo_dir: Path) -> None:
    demos = _set(demo_dir)
    d = demos[2][1]
    d.metadata["arm"] = "left"
    d.joint_names = [n.replace("right_", "left_") for n in d.joint_names]
    with pytest.raises(SkillError) as err:
        check_demonstration_set(demos)
    assert "pour_02.mcap: metadata arm 'left', the other 13 demonstrations 'right'" in str(
        err.value
    )
    assert "pour_02.mcap: joint names 'left_s0, left_s1" in str(err.value)


def test_a_set_without_a_majority_lists_every_value() -> None:
    demos = [(f"d{i}.mcap", _short(40, task="a" if i < 2 else "b")) for i in range(4)]
    with pytest.raises(
        SkillError,
        match=r"metadata task differs between the files \('a' in d0\.mcap, d1\.mcap; "
        r"'b' in d2\.mcap, d3\.mcap\)",
    ):
        check_demonstration_set(demos)


def _short(n: int, task: str = "pour", rate_hz: float = 50.0) -> Demonstration:
    t = np.arange(n) / rate_hz
    pos = np.column_stack([0.6 + 0.1 * t / t[-1], np.zeros(n), np.zeros(n)])
    ori = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    z = np.zeros((n, 7))
    names = [f"right_{j}" for j in "s0 s1 e0 e1 w0 w1 w2".split()]
    return Demonstration(
        t,
        pos,
        ori,
        np.zeros((n, 3)),
        np.zeros((n, 3)),
        names,
        z,
        z.copy(),
        metadata={"task": task, "arm": "right"},
    )


def test_a_three_sample_demonstration_among_longer_ones_is_refused(demo_dir: Path) -> None:
    demos = _set(demo_dir)
    demos.append(("tiny.mcap", _short(3)))
    with pytest.raises(SkillError) as err:
        check_demonstration_set(demos)
    assert "tiny.mcap: duration 0.04 s, expected " in str(err.value)
    assert "tiny.mcap: samples 3, expected " in str(err.value)
    assert "pour_" not in str(err.value)


def test_a_demonstration_a_million_times_slower_is_refused(demo_dir: Path) -> None:
    demos = _set(demo_dir)
    demos[0][1].t = demos[0][1].t * 1e6
    with pytest.raises(SkillError, match=r"pour_00\.mcap: duration 2\.\d+e\+06 s, expected"):
        check_demonstration_set(demos)


def test_a_position_glitch_is_named_with_its_sample(demo_dir: Path) -> None:
    demos = _set(demo_dir)
    demos[9][1].position[30] += [0.0, 0.5, 0.0]
    with pytest.raises(
        SkillError,
        match=r"pour_09\.mcap: position jumps at sample 30 \(t = 0\.\d+ s\) at 2\d\.\d m/s",
    ):
        check_demonstration_set(demos)


def _corrupt_copy(demo_dir: Path, folder: Path, k: int, norm: float) -> list[Path]:
    folder.mkdir()
    paths = []
    for p in sorted(demo_dir.glob("*.mcap")):
        demo = read_demonstration(p)
        if p.name == "pour_05.mcap":
            demo.orientation[k] *= norm
        paths.append(write_demonstration(folder / p.name, demo))
    return paths


@pytest.mark.parametrize("norm", [0.0, 0.99])
def test_one_bad_quaternion_in_fourteen_files_refuses_training_and_caches_nothing(
    demo_dir: Path, tmp_path: Path, norm: float
) -> None:
    paths = _corrupt_copy(demo_dir, tmp_path / "demos", 40, norm)
    with pytest.raises(
        SkillError, match=r"pour_05\.mcap: orientation: sample 40 \(t = 0\.\d+ s\) has a quaternion"
    ):
        get_or_train("pour", "gmr_dmp", PARAMS, paths, tmp_path / "models")
    assert not (tmp_path / "models").exists() or not any((tmp_path / "models").glob("pour.*"))


def test_a_pose_skill_is_one_by_its_layout_and_refuses_a_broken_quaternion(
    demo_dir: Path,
) -> None:
    demos = [read_demonstration(p) for p in sorted(demo_dir.glob("*.mcap"))]
    T, Y = [d.t for d in demos], [d.pose for d in demos]
    assert GMRDMP(**PARAMS).imitate(T, Y).is_pose
    Y[3] = Y[3].copy()
    Y[3][17, 3:] = 0.0
    with pytest.raises(
        SkillError,
        match=r"expected unit quaternions in columns 3-6 of pose demonstration 3, got norm 0 "
        r"at sample 17 \(pose=False learns 7 columns as plain numbers\)",
    ):
        GMRDMP(**PARAMS).imitate(T, Y)
    plain = GMRDMP(**PARAMS, pose=False).imitate(T, Y)  # declared: 7 plain numbers
    assert not plain.is_pose and plain.n_dims_ == 7
    assert not GMRDMP(**PARAMS).imitate(T, [y[:, :3] for y in Y]).is_pose


def test_a_cached_model_contradicting_its_declaration_is_refused(demo_dir: Path) -> None:
    demos = [read_demonstration(p) for p in sorted(demo_dir.glob("*.mcap"))]
    plain = GMRDMP(**PARAMS, pose=False).imitate([d.t for d in demos], [d.pose for d in demos])
    with pytest.raises(
        SkillError, match=r"stored pose=False with 7 dimensions contradicts pose=True"
    ):
        GMRDMP.from_arrays({**plain.get_params(), "pose": True}, plain.to_arrays())
