"""Replay of a recorded mocap session as if it came live from the tracker."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from hal.exceptions import MocapError
from hal.mocap.session import MocapSession, read_session
from hal.mocap_source import MocapFrame, MocapSource

PACINGS = ("step", "wall")


class ReplaySource(MocapSource):
    """Streams a :class:`MocapSession` frame by frame at its recorded rate.

    Args:
        session: the recording, or a path to an ``.mcap`` / Vicon ``.csv`` file.
        pacing: ``"step"``: each :meth:`next_frame` returns the next frame at once (the
            control loop owns time); ``"wall"``: :meth:`next_frame` sleeps until the
            frame's time has come on the wall clock, like a live tracker.
        require: objects that must be in the recording (MocapError otherwise).
        clock, sleep: injectable for tests of the wall-clock pacing.

    Frames where an object was not seen carry a None pose for it (a dropout).
    """

    def __init__(
        self,
        session: MocapSession | str | Path,
        pacing: str = "step",
        require: tuple[str, ...] = (),
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if pacing not in PACINGS:
            raise MocapError(f"unknown pacing {pacing!r}; allowed: {', '.join(PACINGS)}")
        self.session = session if isinstance(session, MocapSession) else read_session(session)
        self.session.require(require)
        self.pacing = pacing
        self._clock = clock
        self._sleep = sleep
        self._names = self.session.objects
        # rows as plain lists (None: not seen): the filters on the hot path take floats
        self._rows: list[list[list[float] | None]] = []
        for n in self._names:
            seen = self.session.visible(n)
            rows = self.session.poses[n].tolist()
            self._rows.append([r if ok else None for r, ok in zip(rows, seen)])
        self._index = 0
        self._t0: float | None = None

    @property
    def objects(self) -> tuple[str, ...]:
        return self._names

    @property
    def rate_hz(self) -> float:
        return self.session.rate_hz

    @property
    def name(self) -> str:
        return self.session.source

    def __len__(self) -> int:
        return len(self.session)

    @property
    def index(self) -> int:
        """Index of the next frame to be returned."""
        return self._index

    def reset(self) -> None:
        self._index = 0
        self._t0 = None

    def next_frame(self) -> MocapFrame | None:
        k = self._index
        if k >= len(self.session):
            return None
        t = k / self.session.rate_hz
        if self.pacing == "wall":
            now = self._clock()
            if self._t0 is None:
                self._t0 = now - t
            wait = self._t0 + t - now
            if wait > 0:
                self._sleep(wait)
        poses = {name: rows[k] for name, rows in zip(self._names, self._rows)}
        self._index = k + 1
        return MocapFrame(k, t, poses)
