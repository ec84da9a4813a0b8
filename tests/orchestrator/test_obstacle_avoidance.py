"""Obstacle-aware execution: near the scene's geometry a skill's steps slide along it
(the robot's collision distance) instead of being refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

WIDE = [
    "scene.objects.bottle.range.position=[0.3, 0.3]",
    "scene.objects.glass.range.position=[0.1, 0.1, 0.0]",
]


def test_a_reach_the_hal_refuses_slides_past_the_glass_with_avoidance(shipped: Path) -> None:
    # seed 8 of the wide range: the bottle starts 30 cm nearer the glass than demonstrated
    off, _ = run_task(
        load_task_file(shipped, [*WIDE, "robot.avoid_obstacles=false"], check_world=False),
        seed=8,
        log_path="",
    )
    assert not off.success and off.reason == "the right arm's motion was refused (collision)"
    on, _ = run_task(load_task_file(shipped, WIDE, check_world=False), seed=8, log_path="")
    assert on.success, on.reason
    assert on.figures["poured_ml"] == pytest.approx(200.0, abs=1.0)


def test_far_from_everything_the_motions_are_as_without_avoidance(shipped: Path) -> None:
    results = [
        run_task(
            load_task_file(shipped, [f"robot.avoid_obstacles={flag}"], check_world=False),
            seed=5,
            log_path="",
        )[0]
        for flag in ("true", "false")
    ]
    assert all(r.success for r in results)
    assert results[0].time == results[1].time
    assert results[0].figures == results[1].figures
