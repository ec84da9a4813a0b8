"""GMRDMP's parameter model is its constructor's: the same parameters in the same order,
each described, the constructor's defaults, and a value of the constructor's declared
type is accepted by the model exactly when the constructor accepts it."""

from __future__ import annotations

import inspect
import logging
import types
import typing
from typing import Any

import pytest
from pydantic import ValidationError, create_model

from skills import GMRDMP, SkillError, create_skill
from skills.gmr_dmp import _CHOICES, GMRDMPParams
from skills.registry import SKILLS, SkillParams, allowed_params, params_model
from skills.schedule import SCHEDULES

#: values of each declared type the agreement test tries (ints count as floats too: YAML
#: writes ``kp: 100``)
_STRINGS = ["", "x", "bic", "auto", *SCHEDULES, *(v for c in _CHOICES.values() for v in c)]
PROBES: dict[Any, list[Any]] = {
    int: [-1, 0, 1, 2, 3, 15, 200],
    float: [-1.0, 0.0, 1e-9, 0.5, 2.0, 100.0, 7],
    str: _STRINGS,
    bool: [True, False],
    type(None): [None],
}


def _probes(hint: Any) -> list[Any]:
    members = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
    return [v for m in members for v in PROBES[m]]


def _constructor_accepts(name: str, value: Any) -> bool:
    try:
        create_skill("gmr_dmp", {name: value})
    except SkillError:
        return False
    return True


def _model_accepts(name: str, value: Any) -> bool:
    try:
        GMRDMPParams.model_validate({name: value})
    except ValidationError:
        return False
    return True


def test_every_constructor_parameter_is_a_described_field_with_its_default() -> None:
    parameters = inspect.signature(GMRDMP).parameters
    fields = GMRDMPParams.model_fields
    assert list(fields) == list(parameters)  # a new parameter needs its field here
    for name, parameter in parameters.items():
        assert fields[name].description, name
        assert fields[name].default == parameter.default, name
    assert params_model("gmr_dmp") is GMRDMPParams


def test_the_model_accepts_a_well_typed_value_exactly_when_the_constructor_does() -> None:
    hints = typing.get_type_hints(GMRDMP.__init__)
    disagree = [
        (name, value)
        for name in allowed_params("gmr_dmp")
        for value in _probes(hints[name])
        if _model_accepts(name, value) != _constructor_accepts(name, value)
    ]
    assert disagree == []
    refused = [(n, v) for n in _CHOICES for v in _STRINGS if not _model_accepts(n, v)]
    assert refused and ("formulation", "x") in refused  # the probes do reach refusals


@pytest.mark.parametrize(
    ("name", "value"),
    [("kp", "100"), ("n_samples", 200.0), ("n_components", True), ("pose", "yes"), ("kd", None)],
)
def test_the_model_refuses_a_value_of_another_type(name: str, value: Any) -> None:
    with pytest.raises(ValidationError, match=name):
        GMRDMPParams.model_validate({name: value})


def test_every_registered_model_lists_its_constructors_parameters_with_descriptions() -> None:
    for name, _ in SKILLS.items():
        model = params_model(name)
        if model is not None:
            assert list(model.model_fields) == allowed_params(name), name
            assert all(f.description for f in model.model_fields.values()), name


def test_a_model_out_of_step_with_its_constructor_is_not_used(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    partial = create_model("PartialParams", __base__=SkillParams, n_components=(int, 8))
    monkeypatch.setattr(GMRDMP, "Params", partial)
    with caplog.at_level(logging.WARNING, logger="skills.registry"):
        assert params_model("gmr_dmp") is None
    assert "its Params PartialParams has the fields n_components, its constructor" in caplog.text
