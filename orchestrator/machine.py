"""The task's state machine on ``transitions``, built from a validated task file.

States are the task file's states plus its final outcomes (and ``aborted``, a failure,
when the file has none of that name). Triggers are the outcomes (``succeeded``,
``timeout``, ...); each state's ``on`` map gives the destination, ``retry`` re-enters the
state; an outcome the file does not map goes to the default failure final (the first final
marked ``failure``, else ``aborted``). ``interrupted`` (Ctrl-C) goes there too.

Observers (the MCAP logger, the control loop) subscribe to :meth:`TaskMachine.subscribe`
and receive a :class:`TransitionRecord` after every state change.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from transitions import EventData, Machine

from hal.events import Signal
from orchestrator.schema.models import RETRY, TaskFile, known_outcomes

INTERRUPTED = "interrupted"
ABORTED = "aborted"


@dataclass(frozen=True)
class TransitionRecord:
    """One state change, as logged on ``/task/transitions``.

    Attributes:
        time: robot time in s; trigger: the outcome that fired; source, dest: states;
        reason: why; time_in_state: s spent in ``source``; goal: the resolved goal of
        ``source`` (pose7 or None); attempt: 1 for the first entry of ``dest``, 2 on the
        first retry, ...
    """

    time: float
    trigger: str
    source: str
    dest: str
    reason: str
    time_in_state: float
    goal: list[float] | None = None
    attempt: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def outcome(self) -> str:
        return self.trigger

    def to_dict(self) -> dict[str, Any]:
        return {
            "time": self.time,
            "trigger": self.trigger,
            "source": self.source,
            "dest": self.dest,
            "outcome": self.trigger,
            "reason": self.reason,
            "time_in_state": self.time_in_state,
            "goal": self.goal,
            "attempt": self.attempt,
            **self.extra,
        }


Observer = Callable[[TransitionRecord], None]


class TaskMachine:
    """The job's states and transitions. ``state`` is the current state's name.

    The machine owns the job's bookkeeping: how often each state was entered
    (:attr:`attempts`), retries (an outcome mapped to ``retry`` re-enters the state until
    ``retries`` re-entries are used up, then becomes ``retries_exhausted``) and the final
    outcomes (``final`` states of ``transitions``).
    """

    state: str

    def __init__(self, task: TaskFile) -> None:
        self.task = task
        self.finals: dict[str, str] = dict(task.final)
        failures = [n for n, kind in self.finals.items() if kind == "failure"]
        if not failures:
            self.finals[ABORTED] = "failure"
            failures = [ABORTED]
        self.default_failure = failures[0]
        self.outcomes = (
            *known_outcomes(),
            *(o for s in task.states.values() for o in s.on if o not in known_outcomes()),
        )
        self.transitions: Signal[TransitionRecord] = Signal()
        self._last: TransitionRecord | None = None
        #: whether the machine is in a final outcome (one of ``transitions``' final states;
        #: set at each state change, read every tick: an attribute, not a property)
        self.finished = False
        #: entries of each state so far (the initial state's first entry counts)
        self.attempts: Counter[str] = Counter({task.initial: 1})
        self.visited: list[str] = [task.initial]
        self.machine = Machine(
            model=self,
            states=[
                *task.states,
                *({"name": name, "final": True} for name in self.finals),
            ],
            initial=task.initial,
            auto_transitions=False,
            send_event=True,
            after_state_change="_after_change",
        )
        for name in task.states:
            for outcome in (*self.outcomes, INTERRUPTED):
                target = self.target(name, outcome)
                dest = name if target == RETRY else target
                self.machine.add_transition(outcome, name, dest)

    def target(self, state: str, outcome: str) -> str:
        """What the file says ``outcome`` of ``state`` leads to (``retry`` kept as is)."""
        if outcome == INTERRUPTED:
            return self.default_failure
        return self.task.states[state].on.get(outcome, self.default_failure)

    @property
    def is_success(self) -> bool:
        """Whether it ended in a success outcome."""
        return self.finals.get(self.state) == "success"

    def subscribe(self, observer: Observer) -> Callable[[], None]:
        """Call ``observer(record)`` after every state change, in subscription order;
        returns a function that unsubscribes."""
        return self.transitions.subscribe(observer)

    def resolve(self, outcome: str, reason: str) -> tuple[str, str, str, int]:
        """What ``outcome`` of the current state does: ``(outcome, reason, dest,
        attempt)``; a ``retry`` with no re-entries left becomes ``retries_exhausted``."""
        name = self.state
        spec = self.task.states[name]
        if self.target(name, outcome) == RETRY and self.attempts[name] > spec.retries:
            outcome = "retries_exhausted"
            reason = f"{reason}; no retries left ({spec.retries})"
        target = self.target(name, outcome)
        dest = name if target == RETRY else target
        return outcome, reason, dest, self.attempts[dest] + 1

    def fire(self, outcome: str, reason: str = "", **context: Any) -> TransitionRecord | None:
        """End the current state with ``outcome`` (retries resolved as :meth:`resolve`
        says); ``context``: time, time_in_state, goal. Returns the transition's record."""
        outcome, reason, _, attempt = self.resolve(outcome, reason)
        self._last = None
        self.machine.events[outcome].trigger(self, reason=reason, attempt=attempt, **context)
        return self._last

    def _after_change(self, event: EventData) -> None:
        kw = dict(event.kwargs)
        transition = event.transition
        assert transition is not None
        dest = transition.dest or transition.source
        self.attempts[dest] += 1
        if dest in self.task.states:
            self.visited.append(dest)
        record = TransitionRecord(
            time=float(kw.pop("time", 0.0)),
            trigger=event.event.name,
            source=transition.source,
            dest=dest,
            reason=str(kw.pop("reason", "")),
            time_in_state=float(kw.pop("time_in_state", 0.0)),
            goal=kw.pop("goal", None),
            attempt=int(kw.pop("attempt", self.attempts[dest])),
            extra=kw,
        )
        self._last = record
        self.finished = bool(self.machine.get_state(dest).final)
        self.transitions.emit(record)

    def mermaid(self) -> str:
        """The machine as a Mermaid state diagram (from the task file's data)."""
        lines = ["stateDiagram-v2", f"    [*] --> {self.task.initial}"]
        for name, spec in self.task.states.items():
            for outcome, target in spec.on.items():
                dest = name if target == RETRY else target
                lines.append(f"    {name} --> {dest}: {outcome}")
            if any(o not in spec.on for o in self.outcomes):
                lines.append(f"    {name} --> {self.default_failure}: other")
        for name, kind in self.finals.items():
            lines.append(f"    {name} --> [*]")
            lines.append(f"    note right of {name}: {kind}")
        return "\n".join(lines) + "\n"
