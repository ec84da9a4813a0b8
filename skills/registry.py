"""Skill registry: skill types by name, creation from task-file parameters, trained models.

* :func:`register_skill` - class decorator, ``@register_skill("gmr_dmp")``; a second class
  under the same name is an error.
* :func:`create_skill` - ``create_skill("gmr_dmp", {"n_components": 8, ...})``: a plain dict
  from a task file; unknown keys raise :class:`SkillError` listing the allowed ones.
* :func:`params_model` - the pydantic model of a skill type's parameters (its class's
  ``Params``, a :class:`SkillParams`: one described field per constructor parameter, its
  default the constructor's, :func:`signature_defaults`), which the task-file schema
  shows and checks; None for a skill type without one (its parameters an open mapping).
* :func:`get_or_train` - the orchestrator's entry point. Returns a trained skill for
  ``name``: loaded from its slot ``models_dir/<name>/<key>.npz`` + ``.json`` when the
  stored metadata (skill type, parameters, sha256 of every demonstration file, format
  version) matches, trained from the demonstration files (and saved) otherwise. The slots
  are :mod:`skills.model_cache`'s, the model files (written atomically, hashed, checked
  when read) :mod:`skills.model_file`'s; :func:`get_or_train`, :func:`load_skill` and
  :func:`save_skill` are re-exported here.
"""

from __future__ import annotations

import inspect
import logging
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict

from hal.exceptions import UnknownNameError, did_you_mean
from hal.registry import Registry, RegistryError
from skills.exceptions import SkillError
from skills.model_cache import get_or_train, train_skill
from skills.model_file import load_skill, save_skill
from skills.skill import Skill

__all__ = [
    "SKILLS",
    "SkillParams",
    "allowed_params",
    "create_skill",
    "get_or_train",
    "load_skill",
    "params_model",
    "register_skill",
    "save_skill",
    "signature_defaults",
    "skill_class",
    "skill_types",
    "train_skill",
]
log = logging.getLogger(__name__)
S = TypeVar("S", bound=type[Skill])
#: skill types by name: the framework's and those of installed packages' entry points
#: (group ``baxter_pbd.skills``, :mod:`hal.registry`)
SKILLS: Registry[type[Skill]] = Registry("skill type", builtins=("skills.gmr_dmp",))


def register_skill(name: str) -> Callable[[S], S]:
    """Class decorator registering a skill type under ``name``; duplicates are refused."""

    def decorate(cls: S) -> S:
        try:
            SKILLS.add(name, cls)
        except RegistryError as err:
            raise SkillError(str(err)) from None
        return cls

    return decorate


def skill_types() -> list[str]:
    """Registered skill type names, sorted."""
    return SKILLS.names()


def skill_class(skill_type: str) -> type[Skill]:
    """The class registered as ``skill_type``.

    Raises:
        SkillError: no such skill type (the message lists the registered ones), or what an
            installed package registered under that name is not a :class:`skills.Skill`.
    """
    try:
        cls = SKILLS.get(skill_type)
    except UnknownNameError as err:
        raise SkillError(str(err)) from None
    if not (isinstance(cls, type) and issubclass(cls, Skill)):
        raise SkillError(
            f"skill type {skill_type!r} is {cls!r}, not a class deriving from skills.Skill "
            "(the interface every skill implements)"
        )
    return cls


def allowed_params(skill_type: str) -> list[str]:
    """Constructor parameter names of ``skill_type``, in signature order."""
    return list(inspect.signature(skill_class(skill_type)).parameters)


class SkillParams(BaseModel):
    """Base of a skill type's parameter model: immutable, unknown keys refused, strict
    types (a count is an int, not ``6.0`` nor ``true``; a gain a number, not a string),
    numbers finite. Its fields are the constructor's parameters, in order, each with a
    description; the constructor still checks the values (:func:`create_skill`)."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


def signature_defaults(cls: type) -> dict[str, Any]:
    """The constructor's default of every parameter of ``cls`` that has one, by name (a
    :class:`SkillParams` model takes its defaults from here)."""
    return {
        name: p.default
        for name, p in inspect.signature(cls).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def params_model(skill_type: str) -> type[BaseModel] | None:
    """The model of ``skill_type``'s parameters: its class's ``Params`` when its fields
    are exactly the constructor's parameters, in order; None for a skill type without one
    (its parameters an open mapping, checked by :func:`create_skill` alone), or whose
    ``Params`` does not match its constructor (one inherited by a subclass with a
    constructor of its own; a warning when the class declares it itself).

    Raises:
        SkillError: no such skill type.
    """
    cls = skill_class(skill_type)
    model = cls.Params  # Skill's None: a user's skill type may have none
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return None
    fields, wanted = list(model.model_fields), allowed_params(skill_type)
    if fields != wanted:
        if "Params" not in vars(cls):  # inherited along with a constructor it does not fit
            return None
        log.warning(
            "skill type %r: its Params %s has the fields %s, its constructor the parameters "
            "%s; its parameters are checked by the constructor alone",
            skill_type,
            model.__name__,
            ", ".join(fields),
            ", ".join(wanted),
        )
        return None
    return model


def create_skill(skill_type: str, params: Mapping[str, Any] | None = None) -> Any:
    """An untrained skill of type ``skill_type`` from plain task-file parameters.

    Raises:
        SkillError: unknown type, unknown parameter (the message lists the allowed ones),
            or a bad value (the skill's own check).
    """
    params = dict(params or {})
    allowed = allowed_params(skill_type)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        hint = did_you_mean(unknown[0], allowed) if len(unknown) == 1 else ""
        raise SkillError(
            f"unknown parameter(s) {', '.join(unknown)} for skill type {skill_type!r}; "
            f"allowed: {', '.join(allowed)}{hint}"
        )
    try:
        return skill_class(skill_type)(**params)
    except (TypeError, ValueError) as err:
        if isinstance(err, SkillError):
            raise
        raise SkillError(f"bad parameters for skill type {skill_type!r}: {err}") from err
