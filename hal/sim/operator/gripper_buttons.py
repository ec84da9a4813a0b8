"""The operator's gripper buttons: a motion's grip steps played with its tracker stream.

A task session stores the motion's grip steps as metadata (``gripper_events``:
``[[t, gripper, action], ...]``, t in s from the session's first frame). The tracker
cannot see a button, so :class:`GripperButtons` wraps the session's source: when the
frame of time ``t`` is read, the robot's gripper opens or closes, as if the operator
pressed the button at that moment (a foot pedal would arrive the same way).
"""

from __future__ import annotations

from collections.abc import Sequence

from hal.exceptions import MocapError
from hal.mocap.session import MocapSession
from hal.mocap_source import MocapFrame, MocapSource
from hal.robot import Robot
from hal.sim.operator.gripper_path import GripperEvent

ACTIONS = ("open", "close")


def session_events(session: MocapSession) -> tuple[GripperEvent, ...]:
    """The gripper events of a task session's metadata (none when it has no grip steps).

    Raises:
        MocapError: malformed ``gripper_events`` (names the session and the entry).
    """
    raw = session.metadata.get("gripper_events", [])
    if not isinstance(raw, list):
        raise MocapError(
            f"{session.source}: metadata 'gripper_events': expected a list of "
            f"[t, gripper, action], got {raw!r}"
        )
    out = []
    for i, entry in enumerate(raw):
        ok = isinstance(entry, list) and len(entry) == 3
        if ok:
            t, gripper, action = entry
            ok = (
                isinstance(t, (int, float))
                and not isinstance(t, bool)
                and t >= 0
                and isinstance(gripper, str)
                and gripper.endswith("_gripper")
                and action in ACTIONS
            )
        if not ok:
            raise MocapError(
                f"{session.source}: metadata 'gripper_events' entry {i}: expected "
                f"[t >= 0 s, <side>_gripper, {' | '.join(ACTIONS)}], got {entry!r}"
            )
        out.append(GripperEvent(float(t), str(gripper), str(action)))
    return tuple(sorted(out, key=lambda e: e.t))


class GripperButtons(MocapSource):
    """``source``'s frames, with ``events`` applied to ``robot``'s grippers on the way.

    Args:
        source: the task's tracker stream.
        robot: whose grippers the buttons command (``right_gripper`` -> ``right``).
        events: the button presses, t in s from the stream's first frame.
    """

    def __init__(self, source: MocapSource, robot: Robot, events: Sequence[GripperEvent]):
        self.source = source
        self.robot = robot
        self.events = tuple(sorted(events, key=lambda e: e.t))
        for e in self.events:  # an unknown gripper fails here, not mid-demonstration
            robot.gripper(e.gripper.removesuffix("_gripper"))
        self._next = 0
        self._start: float | None = None

    @property
    def objects(self) -> tuple[str, ...]:
        return self.source.objects

    @property
    def rate_hz(self) -> float:
        return self.source.rate_hz

    @property
    def name(self) -> str:
        return self.source.name

    def next_frame(self) -> MocapFrame | None:
        frame = self.source.next_frame()
        if frame is None:
            return None
        self._start = frame.time if self._start is None else self._start
        # half a frame early: a press at t is seen with the frame stamped t
        now = frame.time - self._start + 0.5 / self.rate_hz
        while self._next < len(self.events) and self.events[self._next].t <= now:
            e = self.events[self._next]
            gripper = self.robot.gripper(e.gripper.removesuffix("_gripper"))
            if e.action == "open":
                gripper.open()
            else:
                gripper.close()
            self._next += 1
        return frame

    def reset(self) -> None:
        """Rewind the stream; the buttons are pressed again as the frames come."""
        self.source.reset()
        self._next = 0
        self._start = None


def session_source(session: MocapSession, robot: Robot) -> MocapSource:
    """The replay of a task session for teaching on ``robot``: its tracker frames, and
    its gripper button presses (``gripper_events`` metadata) applied on the way (a
    session without any is replayed as it is)."""
    from hal.mocap.replay import ReplaySource

    events = session_events(session)
    source: MocapSource = ReplaySource(session)
    return GripperButtons(source, robot, events) if events else source
