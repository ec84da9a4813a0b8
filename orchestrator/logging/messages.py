"""Fast JSON serialisation of the telemetry messages, and their JSON Schemas.

The control loop logs several messages every tick; ``json.dumps`` of a dict costs about
10 us each, a precompiled ``%`` format string with every number in it about 2 us. Each
``*_message`` function returns UTF-8 JSON bytes of a fixed layout; :data:`SCHEMAS` holds
the JSON Schema of every schema name (Foxglove's well-known names where one fits).
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _nums(n: int, fmt: str = "%.6f") -> str:
    return ",".join([fmt] * n)


_STAMP = '"timestamp":{"sec":%d,"nsec":%d}'


def stamp(ns: int) -> tuple[int, int]:
    """``(sec, nsec)`` of a time in ns."""
    return divmod(ns, 1_000_000_000)


def joint_state_template(names: Sequence[str], n_groups: int) -> str:
    """Format string of a ``baxter.JointState`` message for these joint names, with each
    of ``position``, ``velocity`` and ``command_velocity`` as ``n_groups`` ``%s`` slots
    (one per arm, filled by :class:`NumbersText`):
    ``% (sec, nsec, *positions, *velocities, *commands)``."""
    slots = ",".join(["%s"] * n_groups)
    return (
        "{"
        + _STAMP
        + ',"name":'
        + json.dumps(list(names)).replace("%", "%%")
        + f',"position":[{slots}],"velocity":[{slots}],"command_velocity":[{slots}]}}'
    )


class NumbersText:
    """The text of a fixed-size group of numbers (``%.6f``, comma-separated), formatted
    again only when their bits change (an arm holding still costs nothing).

    Args:
        n: how many numbers.
    """

    __slots__ = ("_fmt", "_key", "_text")

    def __init__(self, n: int) -> None:
        self._fmt = _nums(n)
        self._key = b""
        self._text = ""

    def __call__(self, values: FloatArray) -> str:
        """Text of the (n,) float64 array ``values``."""
        key = values.tobytes()
        if key != self._key:
            self._text = self._fmt % tuple(values.tolist())
            self._key = key
        return self._text


_STATUS = (
    '{"t":%.4f,"state":"%s","phase":"%s","arm":"%s","distance":%.5f,"goal":['
    + _nums(7)
    + '],"reference":%s}'
)


#: seven ``%.6f`` numbers, comma-separated (a pose7 in a status message)
POSE7_NUMS = _nums(7)
#: ``task.Status`` JSON (state, phase, distance to the goal [m], goal and reference) with
#: the goal's numbers as one ``%s`` (a :class:`NumbersText`):
#: ``% (t, state, phase, arm, distance, goal_text, reference_text)``
STATUS_TEMPLATE = _STATUS.replace(POSE7_NUMS, "%s", 1)


_POSE = (
    '"pose":{"position":{"x":%.6f,"y":%.6f,"z":%.6f},'
    '"orientation":{"x":%.7f,"y":%.7f,"z":%.7f,"w":%.7f}}'
)
_POSE_FMT = "{" + _STAMP + ',"frame_id":"%s",' + _POSE + "}"


def pose_formatter(frame_id: str) -> str:
    """Format string of a ``foxglove.PoseInFrame`` in ``frame_id``: ``% (sec, nsec, *pose7)``
    with pose7 ``[x, y, z, qx, qy, qz, qw]``."""
    return _POSE_FMT.replace(
        '"frame_id":"%s"', '"frame_id":' + json.dumps(frame_id).replace("%", "%%")
    )




def log_message(ns: int, level: int, name: str, message: str, data: dict[str, object]) -> bytes:
    """``foxglove.Log`` JSON (level 1 debug .. 5 fatal) with the event's details."""
    sec, nsec = stamp(ns)
    body = {
        "timestamp": {"sec": sec, "nsec": nsec},
        "level": level,
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
        "data": data,
    }
    return json.dumps(body, default=float).encode()


def json_message(body: dict[str, object]) -> bytes:
    """Plain JSON (transitions, status, grippers, liquid: a few per tick at most)."""
    return json.dumps(body, default=float, separators=(",", ":")).encode()


def _obj(props: dict[str, object], title: str) -> dict[str, object]:
    return {"title": title, "type": "object", "properties": props}


_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_NUMS = {"type": "array", "items": {"type": "number"}}
_POSE_S = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_TF_S = _obj(
    {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VEC3,
        "rotation": _QUAT,
    },
    "foxglove.FrameTransform",
)

#: JSON Schema of every schema name used in the logs.
SCHEMAS: dict[str, dict[str, object]] = {
    "foxglove.PoseInFrame": _obj(
        {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE_S},
        "foxglove.PoseInFrame",
    ),
    "foxglove.FrameTransforms": _obj(
        {"transforms": {"type": "array", "items": _TF_S}}, "foxglove.FrameTransforms"
    ),
    "foxglove.Log": _obj(
        {
            "timestamp": _TIME,
            "level": {"type": "integer", "minimum": 0, "maximum": 5},
            "message": {"type": "string"},
            "name": {"type": "string"},
            "file": {"type": "string"},
            "line": {"type": "integer"},
            "data": {"type": "object"},
        },
        "foxglove.Log",
    ),
    "baxter.JointState": _obj(
        {
            "timestamp": _TIME,
            "name": {"type": "array", "items": {"type": "string"}},
            "position": _NUMS,
            "velocity": _NUMS,
            "command_velocity": _NUMS,
        },
        "baxter.JointState",
    ),
    "task.Transition": _obj(
        {
            "time": {"type": "number", "description": "robot time in s"},
            "trigger": {"type": "string"},
            "source": {"type": "string"},
            "dest": {"type": "string"},
            "outcome": {"type": "string"},
            "reason": {"type": "string"},
            "time_in_state": {"type": "number"},
            "goal": {"type": ["array", "null"], "items": {"type": "number"}},
            "attempt": {"type": "integer"},
        },
        "task.Transition",
    ),
    "task.Status": _obj(
        {
            "t": {"type": "number"},
            "state": {"type": "string"},
            "phase": {"type": "string"},
            "arm": {"type": "string"},
            "distance": {"type": "number"},
            "goal": _NUMS,
            "reference": {"type": ["array", "null"], "items": {"type": "number"}},
        },
        "task.Status",
    ),
    "baxter.Grippers": _obj({"t": {"type": "number"}}, "baxter.Grippers"),
    "world.Objects": _obj(
        {"t": {"type": "number"}, "objects": {"type": "object"}}, "world.Objects"
    ),
    "world.Liquid": _obj(
        {k: {"type": "number"} for k in ("t", "in_bottle_ml", "poured_ml", "spilled_ml")},
        "world.Liquid",
    ),
}
