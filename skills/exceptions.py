"""Errors raised by the skills package.

Every deliberate error in ``skills`` is a :class:`SkillError`, a
:class:`hal.exceptions.FrameworkError`. Messages say what was expected and what was given,
e.g. ``expected goal with 7 elements, got 3``.
"""

from __future__ import annotations

from hal.exceptions import FrameworkError


class SkillError(FrameworkError, ValueError):
    """Bad demonstrations, bad parameters, a bad goal, or an unusable model file."""
