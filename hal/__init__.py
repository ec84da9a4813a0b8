"""Hardware-abstraction layer: the only way the framework talks to a robot or a tracker.

>>> from hal import SimBaxter, SimPanda  # doctest: +SKIP

The simulated robots are imported when first used (``import hal`` does not load Pinocchio
or a robot model); ``__version__`` is the installed package's version.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hal.exceptions import (
    CommandError,
    DemonstrationError,
    FrameworkError,
    HalError,
    MocapError,
    UnknownNameError,
)

if TYPE_CHECKING:
    from hal.sim import SimBaxter, SimPanda

    __version__: str

__all__ = [
    "CommandError",
    "DemonstrationError",
    "FrameworkError",
    "HalError",
    "MocapError",
    "SimBaxter",
    "SimPanda",
    "UnknownNameError",
    "__version__",
]

#: the installed distribution that holds ``hal`` (and ``skills``, ``orchestrator``)
DISTRIBUTION = "baxter-pbd"


def _package_version() -> str:
    """The installed distribution's version ("unknown" when run from a bare checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return "unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        value: Any = _package_version()
    elif name == "SimBaxter":
        from hal.sim import SimBaxter as value
    elif name == "SimPanda":
        from hal.sim import SimPanda as value
    else:
        raise AttributeError(f"module 'hal' has no attribute {name!r}")
    globals()[name] = value
    return value
