"""Stop signals of a sweep: SIGINT (Ctrl-C), SIGTERM and SIGHUP all stop it the same way.

While a :class:`StopSignals` is installed (``with StopSignals() as stop:``, in the main
thread), the first stop signal raises :class:`Stopped` there: a
:class:`KeyboardInterrupt`, so whatever stops on Ctrl-C stops on it too (the backends
cancel their workers and keep the worlds that ended; the runner writes a partial summary).
Later signals are only remembered: the stop is under way and bounded. Around the writing
of the outputs the signals are :meth:`StopSignals.held` (remembered, not raised), so a
summary is never half written. The exit status is ``128 + signal``: 130 for SIGINT, 143 for
SIGTERM, 129 for SIGHUP (:meth:`StopSignals.exit_status`).

The workers do not take part: they ignore Ctrl-C, sit in their own process group and die
with the parent (:func:`orchestrator.sweep.worker.die_with_parent`).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType, TracebackType
from typing import Any

from orchestrator.exceptions import Stopped

#: the signals that stop a sweep (those this platform has)
STOP_SIGNALS: tuple[signal.Signals, ...] = tuple(
    signal.Signals[name]
    for name in ("SIGINT", "SIGTERM", "SIGHUP")
    if name in signal.Signals.__members__
)

_active: StopSignals | None = None


def signal_name(signum: int) -> str:
    """``SIGTERM`` for 15."""
    return signal.Signals(signum).name


def stop_signal(err: BaseException) -> int:
    """The signal behind the KeyboardInterrupt ``err``: the installed handler's first
    signal (a library may re-raise a :class:`Stopped` as a plain KeyboardInterrupt,
    as ``ray.wait`` does), else ``err``'s own, else SIGINT."""
    if _active is not None and _active.signum is not None:
        return int(_active.signum)
    return int(err.signum) if isinstance(err, Stopped) else int(signal.SIGINT)


class StopSignals:
    """The sweep's handler of :data:`STOP_SIGNALS` while installed (a context manager).

    Outside the main thread it installs nothing (Python delivers signals to the main
    thread only) and the signals keep their handlers.

    Attributes:
        signum: the first stop signal received (None: none yet).
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._raising = True
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        global _active
        self.install()
        _active = self
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        err: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        global _active
        for sig, old in self._previous.items():
            signal.signal(sig, old)
        self._previous.clear()
        if _active is self:
            _active = None

    def install(self) -> None:
        """Put the handler on every stop signal (again: e.g. after ``ray.init``, which
        puts its own on SIGTERM)."""
        for sig in STOP_SIGNALS:
            try:
                old = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread
                return
            self._previous.setdefault(sig, old)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:  # the stop is under way
            return
        self.signum = signum
        if self._raising:
            raise Stopped(signum)

    @contextmanager
    def held(self) -> Iterator[None]:
        """Within: a stop signal is remembered (:attr:`signum`) but not raised."""
        before, self._raising = self._raising, False
        try:
            yield
        finally:
            self._raising = before

    def hold(self) -> None:
        """From now on, only remember stop signals (the sweep is over)."""
        self._raising = False

    @property
    def exit_status(self) -> int | None:
        """``128 + signum`` once a stop signal came (130, 143, 129), else None."""
        return None if self.signum is None else 128 + int(self.signum)


def active() -> StopSignals | None:
    """The installed :class:`StopSignals`, if any."""
    return _active


@contextmanager
def held() -> Iterator[None]:
    """:meth:`StopSignals.held` of the installed handler (nothing without one)."""
    stop = _active
    if stop is None:
        yield
        return
    with stop.held():
        yield


def reinstall() -> None:
    """Put the installed handler back on the stop signals (after a library replaced it)."""
    if _active is not None:
        _active.install()
