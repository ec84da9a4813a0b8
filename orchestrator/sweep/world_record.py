"""One world of a sweep: run the task with a seed and keep what the summary needs.

:func:`run_world` calls :func:`orchestrator.session.run_task` (the same wiring as
``run-task TASK.yaml --seed N``) and observes the run through ``on_loop``: the machine's
transitions give the time spent in each state and the trigger that ended the run, the
world gives where the glass started. An exception becomes an ``error`` record, never a
crash of the sweep.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.control_loop import ControlLoop
from orchestrator.machine import INTERRUPTED, TransitionRecord
from orchestrator.schema.loader import LoadedTask

#: outcome of a world whose run raised an exception
ERROR = "error"
#: cause of a world that ended in a success outcome
SUCCESS = "success"


class WorldCancelled(Exception):
    """The sweep is stopping: the world was abandoned and is not part of the summary."""


@dataclass(frozen=True)
class WorldRecord:
    """What one world did (one line of ``worlds.jsonl``).

    Attributes:
        seed: the world's seed.
        outcome: the final outcome (``done``, ``failed``, ...) or ``error``.
        success: the final outcome is marked ``success``.
        cause: ``success``, ``STATE:TRIGGER`` of the ending that failed the run
            (``pour:check_failed``), or ``error``.
        reason: why it ended (the machine's reason or the exception's message).
        time: robot time in s at the end.
        poured_ml, spilled_ml, in_bottle_ml: the liquid at the end, ml.
        state_time_s: s spent in each state (summed over retries).
        bottle_xy: (2,) where the seed put the bottle, m (base frame).
        glass_offset: (3,) the glass displacement the seed drew, m.
        glass_xy: (2,) where the glass stood at the start, m (None: the run never started).
        log: the MCAP log, relative to the sweep's output folder (None: no log).
    """

    seed: int
    outcome: str
    success: bool
    cause: str
    reason: str
    time: float = 0.0
    poured_ml: float = 0.0
    spilled_ml: float = 0.0
    in_bottle_ml: float = 0.0
    state_time_s: dict[str, float] = field(default_factory=dict)
    bottle_xy: tuple[float, float] = (0.0, 0.0)
    glass_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    glass_xy: tuple[float, float] | None = None
    log: str | None = None

    @property
    def errored(self) -> bool:
        return self.outcome == ERROR

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["bottle_xy"] = list(self.bottle_xy)
        d["glass_offset"] = list(self.glass_offset)
        d["glass_xy"] = None if self.glass_xy is None else list(self.glass_xy)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WorldRecord:
        g = d.get("glass_xy")
        return cls(
            **{
                **d,
                "bottle_xy": tuple(d["bottle_xy"]),
                "glass_offset": tuple(d["glass_offset"]),
                "glass_xy": None if g is None else tuple(g),
            }
        )


class _Observer:
    """Watches one run: time per state, the last trigger, the glass, cancellation."""

    def __init__(self, cancelled: Callable[[], bool] | None, every: int = 50) -> None:
        self.state_time: dict[str, float] = {}
        self.last: TransitionRecord | None = None
        self.glass_xy: tuple[float, float] | None = None
        self._cancelled = cancelled
        self._every = every
        self._ticks = 0

    def attach(self, loop: ControlLoop) -> None:
        glass = loop.robot.world.pose("glass")
        self.glass_xy = (round(float(glass[0, 3]), 6), round(float(glass[1, 3]), 6))
        loop.machine.subscribe(self._on_transition)
        if self._cancelled is not None:
            loop.subscribe_tick(self._on_tick)

    def _on_transition(self, record: TransitionRecord) -> None:
        self.state_time[record.source] = self.state_time.get(record.source, 0.0) + float(
            record.time_in_state
        )
        self.last = record

    def _on_tick(self, loop: ControlLoop) -> None:
        self._ticks += 1
        if self._ticks % self._every == 0 and self._cancelled is not None and self._cancelled():
            raise WorldCancelled


def run_world(
    loaded: LoadedTask,
    seed: int,
    log_path: Path | None = None,
    log_name: str | None = None,
    cancelled: Callable[[], bool] | None = None,
    argv: list[str] | None = None,
) -> WorldRecord:
    """Run ``loaded`` in the world of ``seed``.

    Args:
        log_path: write the run's MCAP log there (None: no log).
        log_name: how the record names the log (relative to the sweep's folder).
        cancelled: polled every 50 ticks; True abandons the world.

    Raises:
        WorldCancelled: ``cancelled()`` said so, or the run was interrupted by a signal.
    """
    from orchestrator.session import run_task
    from orchestrator.world_setup import draw_world

    draw = draw_world(loaded.task.robot, seed)
    observer = _Observer(cancelled)
    try:
        result, _ = run_task(
            loaded,
            seed=seed,
            log_path="" if log_path is None else log_path,
            on_loop=observer.attach,
            argv=argv,
        )
    except WorldCancelled:
        raise
    except Exception as err:
        message = f"{type(err).__name__}: {err}".splitlines()[0]
        return WorldRecord(
            seed, ERROR, False, ERROR, message,
            bottle_xy=draw.bottle_xy,
            glass_offset=draw.glass_offset,
            glass_xy=observer.glass_xy,
            log=log_name,
        )
    last = observer.last
    if last is not None and last.trigger == INTERRUPTED:
        raise WorldCancelled(result.reason)
    if result.success:
        cause = SUCCESS
    else:
        cause = f"{last.source}:{last.trigger}" if last is not None else result.outcome
    return WorldRecord(
        seed=seed,
        outcome=result.outcome,
        success=result.success,
        cause=cause,
        reason=result.reason,
        time=round(result.time, 4),
        poured_ml=round(result.poured_ml, 4),
        spilled_ml=round(result.spilled_ml, 4),
        in_bottle_ml=round(result.in_bottle_ml, 4),
        state_time_s={k: round(v, 4) for k, v in observer.state_time.items()},
        bottle_xy=draw.bottle_xy,
        glass_offset=draw.glass_offset,
        glass_xy=observer.glass_xy,
        log=log_name,
    )
