"""Exception root of the framework and the HAL's own errors.

Every error the framework raises on purpose derives from :class:`FrameworkError`, so a
command-line entry point can catch that one class and print a single clean message. Each
package area has its own root below it (``HalError`` here, ``SkillError`` in ``skills``,
``TaskFileError`` in ``orchestrator``).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def did_you_mean(name: object, allowed: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` when one of ``allowed`` is close to ``name``, else ``""``.

    Close means :func:`difflib.get_close_matches` with ``cutoff=0.6``; ``name`` itself is
    never suggested. Meant to follow a list of the allowed names in a message.
    """
    candidates = [a for a in allowed if a != str(name)]
    close = difflib.get_close_matches(str(name), candidates, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


class FrameworkError(Exception):
    """Base of every error the framework raises deliberately."""


class HalError(FrameworkError):
    """An error in the hardware-abstraction layer (robot, grippers, world, mocap)."""


class UnknownNameError(HalError, KeyError):
    """A name (arm, joint, frame, object, topic) that does not exist.

    The message lists the valid names, e.g.
    ``unknown arm 'middle'; valid arms: left, right``, followed by a suggestion when a
    valid name is close (``; did you mean 'left'?``).
    """

    def __init__(self, kind: str, name: object, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        listed = ", ".join(self.valid) or "none"
        super().__init__(
            f"unknown {kind} {name!r}; valid {kind}s: {listed}{did_you_mean(name, self.valid)}"
        )

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class CommandError(HalError, ValueError):
    """A command that cannot be executed as given (wrong length, NaN or inf, not real
    numbers, bad mode)."""


class UnknownJointError(UnknownNameError, CommandError):
    """A command that names a joint the arm does not have: both an unknown name (the
    message lists the valid joints) and a rejected command.

    The message starts with the arm and the command's argument, e.g.
    ``right arm: joint positions: unknown joint 'right_e7'; valid joints: right_e0, ...``.
    """

    def __init__(self, arm: str, what: str, name: object, valid: Iterable[str]) -> None:
        super().__init__("joint", name, valid)
        self.args = (f"{arm} arm: {what}: {self.args[0]}",)


class MocapError(HalError):
    """A motion-capture recording that cannot be read or used (names file and object)."""


class DemonstrationError(HalError):
    """A demonstration file that cannot be read or written."""
