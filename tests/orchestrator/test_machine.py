"""The state machine built from a task file: transitions, defaults, retry, diagram."""

from __future__ import annotations

from orchestrator.machine import TaskMachine, TransitionRecord
from orchestrator.schema.models import TaskFile

TASK = TaskFile.model_validate(
    {
        "version": 1,
        "name": "m",
        "states": {
            "a": {"retries": 1, "on": {"succeeded": "b", "timeout": "retry"}},
            "b": {"on": {"succeeded": "done", "collision": "a"}},
        },
        "initial": "a",
        "final": {"done": "success", "gave_up": "failure"},
    }
)


def test_outcomes_follow_the_on_map_and_observers_see_every_change() -> None:
    m = TaskMachine(TASK)
    seen: list[TransitionRecord] = []
    m.subscribe(seen.append)
    m.fire("timeout", time=1.0, reason="slow", time_in_state=1.0)
    m.fire("succeeded", time=2.0, reason="ok", time_in_state=1.0)
    m.fire("collision", time=3.0, reason="bump", time_in_state=1.0)
    assert [(r.source, r.dest, r.trigger) for r in seen] == [
        ("a", "a", "timeout"),
        ("a", "b", "succeeded"),
        ("b", "a", "collision"),
    ]
    assert seen[0].to_dict()["reason"] == "slow"


def test_unmapped_outcomes_and_interrupts_go_to_the_first_failure_final() -> None:
    m = TaskMachine(TASK)
    m.fire("dropped")
    assert m.state == "gave_up" and m.finished and not m.is_success
    m2 = TaskMachine(TASK)
    m2.fire("interrupted")
    assert m2.state == "gave_up"


def test_mermaid_diagram_lists_every_transition() -> None:
    text = TaskMachine(TASK).mermaid()
    assert text.startswith("stateDiagram-v2\n    [*] --> a\n")
    assert "    a --> b: succeeded" in text
    assert "    a --> a: timeout" in text
    assert "    b --> gave_up: other" in text
