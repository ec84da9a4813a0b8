"""Every registered simulated robot passes the HAL contract suite, on every arm it
declares, with no objects and in a scene of its own (Baxter: the pour world; Panda: its
table and bottle)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hal.robot import ROBOTS
from hal.scene import ResolvedScene, read_scene
from hal.sim.operator.scene import pour_world
from hal.sim.robot_description import SimRobotDescription
from hal.sim.robot_model import locate
from hal.sim.sim_robot import SimRobot
from hal.sim.sim_robot_config import SimRobotConfig
from hal.testing.contract import Declared, DeclaredArm, RobotContract

SCENES = Path(__file__).resolve().parents[2] / "tasks" / "scenes"

#: the simulated robots registered as robot types
SIM_ROBOTS = {
    name: cls
    for name, cls in ROBOTS.items()
    if isinstance(cls, type) and issubclass(cls, SimRobot) and cls.__module__.startswith("hal.")
}


def declared_of(description: SimRobotDescription) -> Declared:
    """What a description declares: its arms' joints, and their limits as the URDF gives
    them (read here from the XML, not through Pinocchio) unless the description narrows
    them."""
    root = ET.parse(locate(description.model).urdf).getroot()
    urdf = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is not None:
            urdf[joint.get("name")] = tuple(
                float(limit.get(key, "nan")) for key in ("lower", "upper", "velocity")
            )
    arms = {}
    for name, spec in description.arms.items():
        lower, upper, velocity = zip(*(urdf[j] for j in spec.joints))
        limits = spec.limits
        arms[name] = DeclaredArm(
            spec.joints,
            limits.lower or lower,
            limits.upper or upper,
            limits.velocity or velocity,
            spec.gripper is not None,
        )
    return Declared(arms)


def _scene(robot_type: str) -> ResolvedScene | None:
    if robot_type == "sim_baxter":
        return pour_world().draw(None)
    return read_scene(SCENES / f"{robot_type.removeprefix('sim_')}_table.yaml").draw(None)


CASES = [
    pytest.param((robot_type, with_scene, arm), id=f"{robot_type}-{scene_id}-{arm}")
    for robot_type, cls in SIM_ROBOTS.items()
    for with_scene, scene_id in ((False, "empty"), (True, "scene"))
    for arm in cls.description.arms
]


def test_both_simulated_robots_are_registered() -> None:
    assert {"sim_baxter", "sim_panda"} <= set(SIM_ROBOTS)


class TestSimRobotContract(RobotContract):
    @pytest.fixture(params=CASES)
    def case(self, request: pytest.FixtureRequest) -> tuple[str, bool, str]:
        return request.param

    @pytest.fixture
    def robot(self, case: tuple[str, bool, str]) -> SimRobot:
        robot_type, with_scene, _ = case
        cls = SIM_ROBOTS[robot_type]
        return cls(SimRobotConfig(), _scene(robot_type) if with_scene else None)

    @pytest.fixture
    def declared(self, case: tuple[str, bool, str]) -> Declared:
        return declared_of(SIM_ROBOTS[case[0]].description)

    @pytest.fixture
    def arm_name(self, case: tuple[str, bool, str]) -> str:
        return case[2]
