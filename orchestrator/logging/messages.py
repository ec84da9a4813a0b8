"""Fast JSON serialisation of the log's messages, and their JSON Schemas.

The log holds several messages per control tick; ``json.dumps`` of a dict costs about
10 us each, a precompiled ``%`` format string with every number in it about 2 us. The
``*_template`` functions build such format strings for a run's layout (its joints, its
objects, its containers), the ``*_message`` functions return UTF-8 JSON bytes of the rarer
messages; :data:`SCHEMAS` holds the JSON Schema of every schema name (Foxglove's
well-known names where one fits).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def _nums(n: int, fmt: str = "%.6f") -> str:
    return ",".join([fmt] * n)


#: topics written once at the start, which a late subscriber still gets (a live viewer on
#: subscribing, a ROS 2 node through transient_local durability)
LATCHED = frozenset({"/robot_description", "/tf_static"})

_STAMP = '"timestamp":{"sec":%d,"nsec":%d}'


def stamp(ns: int) -> tuple[int, int]:
    """``(sec, nsec)`` of a time in ns."""
    return divmod(ns, 1_000_000_000)


def joint_states_chunk(names: Sequence[str], velocity_only: bool = False) -> str:
    """Format string of the ``joints`` items of a ``foxglove.JointStates`` message for
    these joints: ``% (position_0, velocity_0, position_1, ...)`` (rad, rad/s), or with
    ``velocity_only`` ``% (velocity_0, velocity_1, ...)`` (a commanded velocity)."""
    if velocity_only:
        item = '{"name":%s,"velocity":%%.6f}'
    else:
        item = '{"name":%s,"position":%%.6f,"velocity":%%.6f}'
    return ",".join(item % _key(name) for name in names)


#: ``foxglove.JointStates`` JSON: ``% (sec, nsec, joints)``, ``joints`` the items' text
JOINT_STATES_TEMPLATE = "{" + _STAMP + ',"joints":[%s]}'


class CachedText:
    """The text of a format string with a fixed number of values, formatted again only
    when the values change (an arm holding still costs nothing).

    Args:
        fmt: the format string (``%`` slots).
    """

    __slots__ = ("_fmt", "_key", "_text")

    def __init__(self, fmt: str) -> None:
        self._fmt = fmt
        self._key: tuple[float, ...] | None = None
        self._text = ""

    def __call__(self, values: tuple[float, ...]) -> str:
        """Text of ``values``."""
        if values != self._key:
            self._text = self._fmt % values
            self._key = values
        return self._text


#: seven ``%.6f`` numbers, comma-separated (a pose7 in a status message)
POSE7_NUMS = _nums(7)
#: ``task.Status`` JSON: ``% (t, state, phase, arms, distance, goal, reference)``, the
#: state, phase and arms as JSON texts, distance in m, goal and reference as JSON texts
#: (``[x, y, z, qx, qy, qz, qw]`` or ``null``)
STATUS_TEMPLATE = (
    '{"t":%.4f,"state":%s,"phase":%s,"arms":%s,"distance":%.5f,"goal":%s,"reference":%s}'
)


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


def _key(name: str) -> str:
    """``name`` as a JSON object key, safe inside a ``%`` template."""
    return json.dumps(name).replace("%", "%%")


def objects_template(names: Sequence[str]) -> str:
    """Format string of a ``world.Objects`` message of these objects:
    ``% (t, *[*pose7, held_by_json] for each object)``."""
    body = ",".join(f'{_key(n)}:{{"pose":[{_nums(7)}],"held_by":%s}}' for n in names)
    return '{"t":%.4f,"objects":{' + body + "}}"


def liquid_template(containers: Sequence[str], figures: Sequence[str]) -> str:
    """Format string of a ``world.Liquid`` message: ``% (t, *liquid_ml of each container,
    *each figure)`` (ml, and the world figures' own units)."""
    held = ",".join(f"{_key(n)}:%.4f" for n in containers)
    totals = ",".join(f"{_key(n)}:%.4f" for n in figures)
    return '{"t":%.4f,"liquid_ml":{' + held + '},"figures":{' + totals + "}}"


def _plain(value: object) -> object:
    """JSON for what ``json`` does not know: arrays as lists, other numbers as floats."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    return float(value)  # type: ignore[arg-type]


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
    return json.dumps(body, default=_plain).encode()


def json_message(body: dict[str, object]) -> bytes:
    """Plain JSON (transitions, grippers: a few per tick at most)."""
    return json.dumps(body, default=_plain, separators=(",", ":")).encode()


def _obj(props: dict[str, object], title: str) -> dict[str, object]:
    return {"title": title, "type": "object", "properties": props}


_NUMS = {"type": "array", "items": {"type": "number"}}
_FOXGLOVE_DIR = Path(__file__).with_name("foxglove_schemas")


def _foxglove(name: str) -> dict[str, object]:
    """Foxglove's published JSON Schema of ``foxglove.<name>`` (shipped with the package:
    see ``foxglove_schemas/README.md``)."""
    schema: dict[str, object] = json.loads((_FOXGLOVE_DIR / f"{name}.json").read_text())
    return schema


#: every schema name of the logs: Foxglove's published schemas for the ``foxglove.*``
#: messages the viewers know, and the project's own for the rest
SCHEMAS: dict[str, dict[str, object]] = {
    "foxglove.PoseInFrame": _foxglove("PoseInFrame"),
    "foxglove.FrameTransforms": _foxglove("FrameTransforms"),
    "foxglove.JointStates": _foxglove("JointStates"),
    "foxglove.SceneUpdate": _foxglove("SceneUpdate"),
    "foxglove.Log": _foxglove("Log"),
    "std_msgs/msg/String": _obj({"data": {"type": "string"}}, "std_msgs/msg/String"),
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
            "t": {"type": "number", "description": "robot time in s"},
            "state": {"type": "string"},
            "phase": {"type": "string"},
            "arms": {"type": "array", "items": {"type": "string"}},
            "distance": {"type": "number", "description": "m, the farthest motion's"},
            "goal": {"type": ["array", "null"], "items": {"type": "number"}},
            "reference": {"type": ["array", "null"], "items": {"type": "number"}},
        },
        "task.Status",
    ),
    "robot.Grippers": {
        **_obj({"t": {"type": "number"}}, "robot.Grippers"),
        "additionalProperties": _obj(
            {
                "width": {"type": "number", "description": "m"},
                "holding": {"type": ["string", "null"]},
                "moving": {"type": "boolean"},
            },
            "robot.Gripper",
        ),
    },
    "world.Objects": _obj(
        {
            "t": {"type": "number"},
            "objects": {
                "type": "object",
                "additionalProperties": _obj(
                    {
                        "pose": {**_NUMS, "description": "pose7 [x, y, z, qx, qy, qz, qw], m"},
                        "held_by": {"type": "array", "items": {"type": "string"}},
                    },
                    "world.Object",
                ),
            },
        },
        "world.Objects",
    ),
    "world.Liquid": _obj(
        {
            "t": {"type": "number"},
            "liquid_ml": {
                "type": "object",
                "description": "what each container holds, ml",
                "additionalProperties": {"type": "number"},
            },
            "figures": {
                "type": "object",
                "description": "the world's figures (spilled_ml, liquid_ml: all liquid)",
                "additionalProperties": {"type": "number"},
            },
        },
        "world.Liquid",
    ),
}
