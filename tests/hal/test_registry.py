"""Plug-in registries: names, duplicates, entry points of installed packages."""

from __future__ import annotations

import importlib.metadata

import pytest

from hal.exceptions import UnknownNameError
from hal.registry import GROUPS, Registry, RegistryError


class _EntryPoint:
    """What importlib.metadata returns, for a fake installed package."""

    def __init__(self, name: str, value: object, fails: bool = False) -> None:
        self.name, self.value, self._value, self._fails = name, f"pkg:{name}", value, fails

    def load(self) -> object:
        if self._fails:
            raise ImportError("No module named 'pkg'")
        return self._value


def _registry(monkeypatch: pytest.MonkeyPatch, entries: list[_EntryPoint]) -> Registry[object]:
    def entry_points(group: str) -> list[_EntryPoint]:
        assert group == GROUPS["check"]
        return entries

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    return Registry("check")


class A:
    pass


class B:
    pass


def test_a_duplicate_name_is_refused_naming_both() -> None:
    registry: Registry[type] = Registry("check")
    registry.register("a")(A)
    registry.register("a")(A)  # the same class again (a module imported twice) is fine
    with pytest.raises(RegistryError, match=r"check 'a' is registered twice: .*\.A and .*\.B"):
        registry.register("a")(B)


def test_entry_points_add_plugins_and_a_broken_one_is_named(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    registry = _registry(monkeypatch, [_EntryPoint("b", B), _EntryPoint("bad", A, fails=True)])
    registry.register("a")(A)
    assert registry.names() == ["a", "b"]
    assert registry.get("b") is B
    with pytest.raises(UnknownNameError, match=r"'bad' failed to load: ImportError"):
        registry.get("bad")


def test_an_unknown_name_lists_the_registered_ones_and_suggests_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    registry = _registry(monkeypatch, [])
    registry.register("placed")(A)
    registry.register("upright")(B)
    with pytest.raises(
        UnknownNameError,
        match=r"unknown check 'placd'; valid checks: placed, upright; did you mean 'placed'\?",
    ):
        registry.get("placd")


def test_the_framework_registers_each_simulated_robot_under_its_own_type() -> None:
    from hal.robot import ROBOTS
    from hal.sim import SimBaxter, SimPanda

    assert ROBOTS.get("sim_baxter") is SimBaxter and ROBOTS.get("sim_panda") is SimPanda
    assert SimBaxter.description.name == "baxter" and SimPanda.description.name == "panda"
    with pytest.raises(RegistryError, match=r"robot 'sim_panda' is registered twice"):
        ROBOTS.register("sim_panda")(SimBaxter)
