"""Names in a task file that must exist: scene objects, arms, grippers, frames.

A plug-in's parameter model marks such a field with a reference type,
``object: ObjectRef``; validation (:mod:`orchestrator.schema.validation`) then checks
every marked value against the scene and the robot's description, and refuses an unknown
name with the file's line, the valid names and a suggestion.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Any, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo


@dataclass(frozen=True)
class Reference:
    """Marks a string field as naming a thing of ``kind``: ``object``, ``arm`` or ``frame``
    (an object, a robot frame, or ``entry``: the state's arm at the state's entry)."""

    kind: str


ObjectRef = Annotated[str, Reference("object")]
ArmRef = Annotated[str, Reference("arm")]
FrameRef = Annotated[str, Reference("frame")]


def reference_kind(info: FieldInfo) -> str | None:
    """The kind a field's annotation marks (``ObjectRef``, ``ArmRef | None`` ...), or None."""
    for meta in info.metadata:
        if isinstance(meta, Reference):
            return meta.kind
    todo = [info.annotation]
    while todo:
        annotation = todo.pop()
        args = get_args(annotation)
        if get_origin(annotation) is Annotated:  # (type, *metadata)
            for meta in args[1:]:
                if isinstance(meta, Reference):
                    return meta.kind
        todo.extend(args)
    return None


def references(model: BaseModel) -> Iterator[tuple[tuple[str | int, ...], str, str]]:
    """Every marked value in ``model`` (recursively): (field path, kind, value)."""
    fields = type(model).model_fields
    for name, value in model:  # a model iterates over (field name, value)
        info = fields[name]
        key = info.alias or name
        kind = reference_kind(info)
        if kind is not None and isinstance(value, str):
            yield (key,), kind, value
        yield from _nested(value, (key,))


def _nested(
    value: Any, path: tuple[str | int, ...]
) -> Iterator[tuple[tuple[str | int, ...], str, str]]:
    if isinstance(value, BaseModel):
        for sub, kind, name in references(value):
            yield (*path, *sub), kind, name
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _nested(item, (*path, i))
    elif isinstance(value, dict):
        for k, item in value.items():
            yield from _nested(item, (*path, k))
