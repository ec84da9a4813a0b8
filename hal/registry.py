"""Registries of plug-ins found by name: the framework's own and installed packages'.

Every extension point of the framework (robots, world plug-ins, skills, checks, monitors)
keeps one :class:`Registry`. A plug-in is registered

* by the decorator, ``@ROBOTS.register("sim_baxter")`` (a second plug-in under the same
  name is an error), when its module is imported; the framework's own plug-ins are
  imported the first time a registry is asked for a name (``builtins``);
* or by an installed package's entry point in the registry's group, e.g. in the
  package's ``pyproject.toml``::

      [project.entry-points."baxter_pbd.checks"]
      dry = "my_lab.checks:DryCheck"

  The entry point's name is the plug-in's name; loading it imports the module (which
  may register itself with the decorator) and returns the class.

Task files only ever name plug-ins; they never hold import paths.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import logging
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Generic, TypeVar

from hal.exceptions import HalError, UnknownNameError

log = logging.getLogger(__name__)

T = TypeVar("T")

#: the entry-point groups, one per kind of plug-in
GROUPS = {
    "robot": "baxter_pbd.robots",
    "world plugin": "baxter_pbd.world_plugins",
    "skill type": "baxter_pbd.skills",
    "check": "baxter_pbd.checks",
    "monitor": "baxter_pbd.monitors",
}


class RegistryError(HalError):
    """A plug-in that cannot be registered (a duplicate name, a broken entry point)."""


class Registry(Generic[T]):
    """Plug-ins of one kind by name.

    Args:
        kind: what the plug-ins are (``"check"``), for messages; its entry-point group is
            :data:`GROUPS` ``[kind]``.
        builtins: modules of the framework that register plug-ins of this kind when
            imported (imported on the first look-up).
    """

    def __init__(self, kind: str, builtins: Sequence[str] = ()) -> None:
        self.kind = kind
        self.group = GROUPS[kind]
        self._builtins = tuple(builtins)
        self._items: dict[str, T] = {}
        self._loaded = False
        self._lock = threading.RLock()
        #: entry points that failed to load: name -> the error's text
        self.broken: dict[str, str] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Class decorator: register the class under ``name``."""

        def decorate(obj: T) -> T:
            self.add(name, obj)
            return obj

        return decorate

    def add(self, name: str, obj: T) -> None:
        """Register ``obj`` as ``name``.

        Raises:
            RegistryError: ``name`` is taken by another plug-in.
        """
        if not name or not isinstance(name, str):
            raise RegistryError(f"a {self.kind} needs a non-empty name, got {name!r}")
        current = self._items.get(name)
        if current is not None and current is not obj:
            raise RegistryError(
                f"{self.kind} {name!r} is registered twice: {_where(current)} and {_where(obj)}"
            )
        self._items[name] = obj

    def _load(self) -> None:
        if self._loaded:
            return
        with self._lock:
            if self._loaded:
                return
            for module in self._builtins:
                importlib.import_module(module)
            for entry in importlib.metadata.entry_points(group=self.group):
                if entry.name in self._items:  # the framework's own (or an earlier one)
                    owner = _where(self._items[entry.name])
                    if entry.value.split(":")[0] != owner.rsplit(".", 1)[0]:
                        log.warning(
                            "%s %r of entry point %s is not loaded: %s has that name",
                            self.kind,
                            entry.name,
                            entry.value,
                            owner,
                        )
                    continue
                try:
                    obj = entry.load()
                except Exception as err:  # a broken third-party package: named, not fatal
                    self.broken[entry.name] = f"{type(err).__name__}: {err}"
                    log.warning(
                        "%s %r (entry point %s) cannot be loaded: %s",
                        self.kind,
                        entry.name,
                        entry.value,
                        err,
                    )
                    continue
                if entry.name not in self._items:
                    self.add(entry.name, obj)
            self._loaded = True

    def get(self, name: str) -> T:
        """The plug-in called ``name``.

        Raises:
            UnknownNameError: no such plug-in (the message lists the registered names,
                suggests a close one and names entry points that failed to load).
        """
        self._load()
        try:
            return self._items[name]
        except KeyError:
            err = UnknownNameError(self.kind, name, self._items)
            if name in self.broken:
                err.args = (
                    f"{err.args[0]} ({self.kind} {name!r} failed to load: {self.broken[name]})",
                )
            raise err from None

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._items

    def names(self) -> list[str]:
        """Registered names, sorted."""
        self._load()
        return sorted(self._items)

    def items(self) -> Iterator[tuple[str, T]]:
        """(name, plug-in) pairs, sorted by name."""
        self._load()
        for name in sorted(self._items):
            yield name, self._items[name]


def _where(obj: object) -> str:
    module = getattr(obj, "__module__", "?")
    return f"{module}.{getattr(obj, '__qualname__', type(obj).__name__)}"
