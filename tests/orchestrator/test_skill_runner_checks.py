"""The control loop gets pose skills only: a skill that is not one stops the run before the
robot moves, with the skill's line in the task file."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file
from orchestrator.skill_runner import train_runners


def test_a_skill_that_is_not_a_pose_skill_is_refused_before_the_run(
    pour_dir: Path, tmp_path: Path
) -> None:
    loaded = load_task_file(
        pour_dir / "pour.yaml",
        ["skills.pour.params.pose=false", f"models_dir={tmp_path}"],
        check_world=False,
    )
    line = loaded.line("skills", "pour")
    with pytest.raises(
        TaskFileError,
        match=rf"pour\.yaml:{line}: field skills\.pour: the trained 'gmr_dmp' skill is not a "
        r"pose skill \(pose7 \[x, y, z, qx, qy, qz, qw\]\); the robot's control loop steps "
        r"pose skills only",
    ):
        train_runners(loaded)
