"""The simulated Baxter passes the HAL contract suite."""

import pytest

from hal.sim import SimBaxter
from hal.testing.contract import RobotContract


class TestSimBaxterContract(RobotContract):
    @pytest.fixture
    def robot(self) -> SimBaxter:
        return SimBaxter()
