"""Baxter's kinematic and collision model: :mod:`hal.sim.robot_model` with Baxter's
description (``hal/sim/robots/baxter.yaml``).

The files are located through the installed ``example-robot-data`` distribution's file
list (never a fixed path): the PyPI wheel puts them under
``cmeel.prefix/share/example-robot-data/robots/baxter_description``.
"""

from __future__ import annotations

import pinocchio as pin

from hal.robot import RobotModelFiles
from hal.sim import robot_model
from hal.sim.robot_description import builtin_description
from hal.sim.robot_model import ModelFiles


def locate_baxter() -> ModelFiles:
    """Baxter's URDF and SRDF in the installed ``example-robot-data`` distribution.

    Raises:
        HalError: the package is not installed or does not ship the Baxter description.
    """
    return robot_model.locate(builtin_description("baxter").model)


def model_files() -> RobotModelFiles:
    """Baxter's URDF for viewers, with the mesh files its ``package://`` URIs name."""
    return robot_model.model_files(builtin_description("baxter").model)


def load_model() -> pin.Model:
    """Baxter's kinematic model (all 19 joints: head pan, two arms, four fingers)."""
    return robot_model.load_model(builtin_description("baxter"))
