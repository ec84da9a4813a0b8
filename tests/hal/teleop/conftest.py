"""Shared fixtures: the simulated operator's robot reference (built once)."""

from __future__ import annotations

import pytest

from hal.sim.human_operator import RobotReference
from hal.teleop.simulated import robot_reference


@pytest.fixture(scope="session")
def reference() -> RobotReference:
    return robot_reference()
