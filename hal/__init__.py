"""Hardware-abstraction layer: the only way the framework talks to a robot or a tracker."""

from hal.exceptions import (
    CommandError,
    DemonstrationError,
    FrameworkError,
    HalError,
    MocapError,
    UnknownNameError,
)

__all__ = [
    "CommandError",
    "DemonstrationError",
    "FrameworkError",
    "HalError",
    "MocapError",
    "UnknownNameError",
]
