"""Task-file models made from the registered plug-ins' parameter models.

A check entry is ``{check: NAME, ...params}``, a monitor entry ``NAME: {params}``, the
robot block ``{type: NAME, ...params}``, a world plug-in entry ``{plugin: NAME,
...params}``, a skill ``{type: NAME, params: {...}, ...}``: the allowed keys and their
types come from the plug-in registered under that name (the framework's own and installed
packages' entry points alike). The models are built once per process, when
:mod:`orchestrator.schema.models` is imported, so ``run-task --schema`` shows every
registered plug-in's parameters with their descriptions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    SerializationInfo,
    ValidatorFunctionWrapHandler,
    WrapValidator,
    create_model,
)

from hal.exceptions import did_you_mean
from hal.registry import Registry


def tagged(
    registry: Registry[Any],
    tag: str,
    suffix: str,
    *bases: type[BaseModel],
    params_in: str | None = None,
    params_of: Callable[[str], Any] | None = None,
    default: str | None = None,
) -> list[type[BaseModel]]:
    """One model per plug-in of ``registry``: its parameters (and ``bases``) plus the
    field ``tag: Literal[name]`` that picks it (with one plug-in only, a string that must
    be its name: pydantic's message for a one-member union would not list the kind).

    Args:
        params_of: the parameters' type of the plug-in of that name (default: its
            ``Params`` model).
        params_in: put the parameters in this field (``{type: gmr_dmp, params: {...}}``)
            instead of beside the tag (``{check: holding, object: bottle}``); then
            ``params_of`` may give any type (an open mapping for a plug-in without a
            model).
        default: the plug-in an entry without ``tag`` picks (the caller fills the tag
            in before validating: a discriminated union needs it).
    """
    models: list[Any] = []
    items = list(registry.items())
    for name, plugin in items:
        params = plugin.Params if params_of is None else params_of(name)
        own = params.__doc__ if params_in is None else None  # not an open mapping's
        doc = (plugin.__doc__ or own or "").strip().split("\n\n")[0]
        tag_default: Any = name if name == default else ...
        if len(items) == 1:
            field: Any = (
                Annotated[str, AfterValidator(_only(registry, name))],
                Field(tag_default, description=doc, json_schema_extra={"enum": [name]}),
            )
        else:
            field = (Literal[name], Field(tag_default, description=doc))
        fields = {tag: field}
        if params_in is None:
            base: tuple[type[BaseModel], ...] = (params, *bases)
            model_doc = params.__doc__ or doc
        else:
            fields[params_in] = (  # none given: the defaults (or the required ones missing)
                params,
                Field({}, validate_default=True, description=f"the {registry.kind}'s parameters"),
            )
            base, model_doc = bases, doc
        model = create_model(  # type: ignore[call-overload]
            f"{_camel(name)}{suffix}",
            __base__=base[0] if len(base) == 1 else (base or None),
            __doc__=model_doc,
            **fields,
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


def tagged_union(
    registry: Registry[Any], tag: str, suffix: str, *bases: type[BaseModel], **options: Any
) -> Any:
    """The discriminated union of :func:`tagged`'s models (pydantic picks the member by
    ``tag`` and reports an unknown tag with the allowed ones); ``options`` are
    :func:`tagged`'s keyword arguments."""
    models = tagged(registry, tag, suffix, *bases, **options)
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


def kept_as(
    spec: type[BaseModel],
    union: Any,
    tag: str,
    names: Sequence[str],
    default: str | None = None,
    raw: str | None = None,
) -> Any:
    """The type of an entry checked by ``union`` (:func:`tagged_union` of the plug-ins
    ``names``, picked by ``tag``; ``default`` when an entry names none) and kept as
    ``spec`` with its values as written: what the plug-in is handed is what the file says
    (``raw``: a key carried as written whatever ``spec`` allows; a ``spec`` with
    ``extra="allow"`` keeps the parameters beside the tag). The JSON Schema is the
    union's. An entry of no plug-in in ``names`` (one registered after the models were
    made, or an unknown one, which the task's checks report with the registered names) is
    ``spec`` alone."""
    return Annotated[
        union,
        WrapValidator(_as_written(spec, tag, names, default, raw)),
        PlainSerializer(_dumped),
    ]


def _as_written(
    spec: type[BaseModel],
    tag: str,
    names: Sequence[str],
    default: str | None = None,
    raw: str | None = None,
) -> Callable[[Any, ValidatorFunctionWrapHandler], BaseModel]:
    """:func:`kept_as`'s validator (the union is its ``handler``)."""

    def validate(data: Any, handler: ValidatorFunctionWrapHandler) -> BaseModel:
        if isinstance(data, spec):
            data = data.model_dump(by_alias=True)
        if not isinstance(data, dict) or data.get(tag, default) not in names:
            return spec.model_validate(data)
        handler(data if default is None else {tag: default, **data})
        if raw is None or raw not in data:
            return spec.model_validate(data)
        kept = spec.model_validate({k: v for k, v in data.items() if k != raw})
        return kept.model_copy(update={raw: dict(data[raw])})

    return validate


def _dumped(value: BaseModel, info: SerializationInfo) -> Any:
    """``value`` (a ``spec`` kept by :func:`kept_as`, not a member of the union) as data."""
    return value.model_dump(
        mode=info.mode,
        by_alias=bool(info.by_alias),
        exclude_unset=info.exclude_unset,
        exclude_defaults=info.exclude_defaults,
        exclude_none=info.exclude_none,
    )


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.replace("-", "_").split("_"))
