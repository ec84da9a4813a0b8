"""The simulated Baxter passes the HAL contract suite (in the pour world)."""

import pytest

from hal.sim import SimBaxter
from hal.sim.operator.scene import pour_world
from hal.testing.contract import RobotContract


class TestSimBaxterContract(RobotContract):
    @pytest.fixture
    def robot(self) -> SimBaxter:
        return SimBaxter(scene=pour_world().draw(None))


class TestSimBaxterWithoutObjectsContract(RobotContract):
    @pytest.fixture
    def robot(self) -> SimBaxter:
        return SimBaxter()
