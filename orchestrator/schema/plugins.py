"""Task-file models made from the registered plug-ins' parameter models.

A check entry is ``{check: NAME, ...params}``, a monitor entry ``NAME: {params}``, the
robot block ``{type: NAME, ...params}``: the allowed keys and their types come from the
plug-in registered under that name (the framework's own and installed packages' entry
points alike). The models are built once per process, when
:mod:`orchestrator.schema.models` is imported, so ``run-task --schema`` shows every
registered plug-in's parameters with their descriptions.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, create_model

from hal.exceptions import did_you_mean
from hal.registry import Registry


def tagged(
    registry: Registry[Any], tag: str, suffix: str, *bases: type[BaseModel]
) -> list[type[BaseModel]]:
    """One model per plug-in of ``registry``: its ``Params`` (and ``bases``) plus the
    field ``tag: Literal[name]`` that picks it (with one plug-in only, a string that must
    be its name: pydantic's message for a one-member union would not list the kind)."""
    models: list[Any] = []
    items = list(registry.items())
    for name, plugin in items:
        params: type[BaseModel] = plugin.Params
        doc = (plugin.__doc__ or params.__doc__ or "").strip().split("\n\n")[0]
        if len(items) == 1:
            field: Any = (
                Annotated[str, AfterValidator(_only(registry, name))],
                Field(description=doc, json_schema_extra={"enum": [name]}),
            )
        else:
            field = (Literal[name], Field(description=doc))
        model = create_model(  # type: ignore[call-overload]
            f"{_camel(name)}{suffix}",
            __base__=(params, *bases) if bases else params,
            __doc__=params.__doc__ or doc,
            **{tag: field},
        )
        models.append(model)
    return models


def _only(registry: Registry[Any], name: str) -> Any:
    def check(value: str) -> str:
        if value != name:
            raise ValueError(
                f"unknown {registry.kind} {value!r} (allowed: {name}){did_you_mean(value, [name])}"
            )
        return value

    return check


def tagged_union(registry: Registry[Any], tag: str, suffix: str, *bases: type[BaseModel]) -> Any:
    """The discriminated union of :func:`tagged`'s models (pydantic picks the member by
    ``tag`` and reports an unknown tag with the allowed ones)."""
    models = tagged(registry, tag, suffix, *bases)
    if len(models) == 1:
        return models[0]
    return Annotated[Union[tuple(models)], Field(discriminator=tag)]  # noqa: UP007


def keyed(registry: Registry[Any], name: str, doc: str) -> type[BaseModel]:
    """A model with one optional field per plug-in (its ``Params``), unknown keys
    refused: ``{holding: {object: bottle}, tracking_error: {max_m: 0.2}}``."""
    fields: dict[str, Any] = {}
    for plugin_name, plugin in registry.items():
        first = (plugin.__doc__ or "").strip().split("\n\n")[0]
        fields[plugin_name] = (plugin.Params | None, Field(None, description=first))
    return create_model(  # type: ignore[call-overload, no-any-return]
        name,
        __config__=ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False),
        __doc__=doc,
        **fields,
    )


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.replace("-", "_").split("_"))
