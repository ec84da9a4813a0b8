"""One world of a sweep: run the task with a seed and keep what the summary needs.

:func:`run_world` calls :func:`orchestrator.session.run_task` (the same wiring as
``run-task TASK.yaml --seed N``) and observes the run through ``on_loop``: the machine's
transitions give the time spent in each state and the trigger that ended the run. The
record keeps what the seed drew (the scene's draw record, see
:meth:`hal.scene.ResolvedScene.draw_record`) and the figures the task's checks measured.
A world whose goals the run refuses before moving (out of the workspace or out of reach,
the checks of ``run-task --validate``) is an ``invalid`` record, its cause naming the
field (``invalid:states.grasp_bottle.goal``); a world where a state would ask a skill past
its ``contract.refuse`` (refused before moving, too) ends in ``outside_contract``, the
outcome the state would have had, with the request's spreads; any other exception an
``error`` record; never a crash of the sweep.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hal.exceptions import FrameworkError
from orchestrator.contracts import OUTSIDE_CONTRACT, ContractRefused
from orchestrator.control_loop import ControlLoop
from orchestrator.exceptions import TaskFileError
from orchestrator.machine import INTERRUPTED, TransitionRecord
from orchestrator.schema.loader import LoadedTask

#: outcome of a world whose run raised an exception
ERROR = "error"
#: outcome of a world a run refuses before moving (a goal out of the workspace or reach)
INVALID = "invalid"
#: cause of a world that ended in a success outcome
SUCCESS = "success"
#: the fields of a record (``from_dict`` refuses others: a summary of another format)
FIELDS = (
    "seed",
    "outcome",
    "success",
    "cause",
    "reason",
    "time",
    "state_time_s",
    "world",
    "figures",
    "log",
    "contract_spreads",
)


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
        state_time_s: s spent in each state (summed over retries).
        world: what the seed drew, drawn for error records too:
            ``{"seed": N, "objects": {name: {"position": [x, y, z], "yaw_deg": a}}}`` (base
            frame, m and degrees) and, for an object held in a gripper,
            ``{"in": gripper, "shift": [dx, dy, dz]}`` (the gripper's drawn shift, m);
            ``{"seed": N, "objects": {}}`` when the scene could not be drawn.
        figures: the run's check figures by name (``RunResult.figures``, e.g.
            ``{"poured_ml": 149.4, "holding": "bottle"}``); empty for an error, and a
            figure is missing when its check did not run.
        log: the MCAP log, relative to the sweep's output folder (None: no log).
        contract_spreads: the farthest any motion of the run was asked outside its skill's
            demonstrations (demonstration spreads, :mod:`orchestrator.contracts`; None: no
            skill was started).
    """

    seed: int
    outcome: str
    success: bool
    cause: str
    reason: str
    time: float = 0.0
    state_time_s: dict[str, float] = field(default_factory=dict)
    world: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    log: str | None = None
    contract_spreads: float | None = None

    @property
    def errored(self) -> bool:
        return self.outcome == ERROR

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WorldRecord:
        """A record from :meth:`to_dict`'s form (a line of ``worlds.jsonl``).

        Raises:
            ValueError: the mapping has fields a record has not (an older format).
        """
        unknown = sorted(set(d) - set(FIELDS))
        if unknown:
            raise ValueError(
                f"world record: unknown fields {unknown} (expected {', '.join(FIELDS)})"
            )
        return cls(**d)


def _plain(value: Any) -> Any:
    """A figure as JSON keeps it: strings, None and booleans as they are, numbers as
    Python ints and floats (numpy scalars too), anything else as its text."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return str(value)


def drawn_world(loaded: LoadedTask, seed: int) -> dict[str, Any]:
    """The draw record of ``seed``'s scene, without building the robot (an empty
    ``objects`` when the scene cannot be drawn)."""
    from orchestrator.world_setup import draw_scene

    try:
        return draw_scene(loaded, seed).draw_record()
    except FrameworkError:
        return {"seed": seed, "objects": {}}


def error_record(
    loaded: LoadedTask, seed: int, message: str, log: str | None = None
) -> WorldRecord:
    """The record of a world that raised (or whose worker died) with ``message``."""
    return WorldRecord(seed, ERROR, False, ERROR, message, world=drawn_world(loaded, seed), log=log)


class _Observer:
    """Watches one run: time per state, the last trigger, cancellation."""

    def __init__(self, cancelled: Callable[[], bool] | None, every: int = 50) -> None:
        self.state_time: dict[str, float] = {}
        self.last: TransitionRecord | None = None
        self._cancelled = cancelled
        self._every = every
        self._ticks = 0

    def attach(self, loop: ControlLoop) -> None:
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

    world = drawn_world(loaded, seed)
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
    except ContractRefused as err:  # refused before moving: the state's own outcome
        first = err.first_refused
        return WorldRecord(
            seed,
            OUTSIDE_CONTRACT,
            False,
            f"{first.state if first is not None else 'contract'}:{OUTSIDE_CONTRACT}",
            err.problems[0].message,
            world=world,
            log=log_name,
            contract_spreads=_farthest([r.to_dict() for r in err.records]),
        )
    except TaskFileError as err:  # this world's goals fail the checks (out of reach)
        problem = err.problems[0]
        return WorldRecord(
            seed,
            INVALID,
            False,
            f"{INVALID}:{problem.field}",
            problem.message,
            world=world,
            log=log_name,
        )
    except Exception as err:
        message = f"{type(err).__name__}: {err}".splitlines()[0]
        return WorldRecord(seed, ERROR, False, ERROR, message, world=world, log=log_name)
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
        state_time_s={k: round(v, 4) for k, v in observer.state_time.items()},
        world=world,
        figures={k: _plain(v) for k, v in result.figures.items()},
        log=log_name,
        contract_spreads=_farthest(result.contracts),
    )


def _farthest(contracts: list[dict[str, Any]]) -> float | None:
    """The largest request of a run's contract records, spreads (None: none)."""
    spreads = [max(c["start_spreads"], c["goal_spreads"]) for c in contracts]
    return round(max(spreads), 3) if spreads else None
