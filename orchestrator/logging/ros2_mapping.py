"""The ROS 2 profile's messages: the default profile's JSON to ROS 2 messages and back.

A ROS 2 message is handled here as the nested dicts of its fields (:func:`build` makes the
rosbags message of them, :func:`plain` the dicts of a decoded one). :func:`converter`
gives, per default-profile schema name, the ROS 2 type and a function from the message's
JSON text to those fields; :func:`from_ros` turns the fields of a decoded ROS 2 message
back into the default profile's JSON body and schema name.

The definitions are those of :data:`DISTRO` (rosbags' typestore); the types used here
have the same definitions and RIHS01 hashes in Humble, Jazzy and Kilted.
"""

from __future__ import annotations

import base64
import dataclasses
import json
from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from orchestrator.logging.ros2_scene import SceneToMarkers, markers_to_scene, ros_time, time_of

#: the ROS 2 distribution whose message definitions the bags carry
DISTRO = Stores.ROS2_JAZZY
STRING = "std_msgs/msg/String"
#: the ROS 2 type of each default-profile schema; any other schema becomes a
#: ``std_msgs/msg/String`` holding the message's JSON text
ROS_TYPES = {
    STRING: STRING,
    "foxglove.FrameTransforms": "tf2_msgs/msg/TFMessage",
    "foxglove.JointStates": "sensor_msgs/msg/JointState",
    "foxglove.PoseInFrame": "geometry_msgs/msg/PoseStamped",
    "foxglove.SceneUpdate": "visualization_msgs/msg/MarkerArray",
    "foxglove.Log": "rcl_interfaces/msg/Log",
}
#: the default-profile schema of the JSON topics, for a bag that does not name them
JSON_TOPICS = {
    "/task/transitions": "task.Transition",
    "/task/status": "task.Status",
    "/robot/grippers": "robot.Grippers",
    "/world/objects": "world.Objects",
    "/world/liquid": "world.Liquid",
}
#: ``rcl_interfaces/msg/Log`` level of a ``foxglove.Log`` level (1 debug .. 5 fatal)
LEVEL_STEP = 10
_JOINT_FIELDS = ("position", "velocity", "effort")
_DTYPES = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "octet": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}
_SCALARS: dict[str, Callable[..., Any]] = {
    **{name: int for name in _DTYPES},
    "bool": bool,
    "float32": float,
    "float64": float,
    "string": str,
    "wstring": str,
}


@cache
def typestore() -> Typestore:
    """The message definitions of :data:`DISTRO`."""
    return get_typestore(DISTRO)


# -- fields <-> rosbags messages ---------------------------------------------------------
def build(store: Typestore, typename: str, fields: Mapping[str, Any]) -> object:
    """The rosbags message ``typename`` of nested dicts of its fields (a field not given:
    zero, empty; a ``uint8[]`` may be bytes)."""
    _, defs = store.fielddefs[typename]
    values = {name: _value(store, desc, fields.get(name)) for name, desc in defs}
    return store.types[typename](**values)


def _value(store: Typestore, desc: Any, value: Any) -> Any:
    kind, detail = desc
    if kind == Nodetype.NAME:
        return build(store, detail, value or {})
    if kind == Nodetype.BASE:
        make = _SCALARS[detail[0]]
        return make() if value is None else make(value)
    item, size = detail
    items = [] if value is None else value
    if item[0] == Nodetype.BASE and item[1][0] in _DTYPES:
        dtype = _DTYPES[item[1][0]]
        if isinstance(items, (bytes, bytearray)):
            return np.frombuffer(items, dtype=dtype).copy()
        if kind == Nodetype.ARRAY and not len(items):
            return np.zeros(size, dtype=dtype)
        return np.asarray(items, dtype=dtype)
    if kind == Nodetype.ARRAY and not items:
        items = [None] * size
    return [_value(store, item, v) for v in items]


def plain(message: Any) -> Any:
    """The nested dicts of a decoded rosbags message (arrays as lists, ``uint8[]`` as
    bytes)."""
    if dataclasses.is_dataclass(message) and not isinstance(message, type):
        return {
            f.name: plain(getattr(message, f.name))
            for f in dataclasses.fields(message)
            if f.name != "__msgtype__"
        }
    if isinstance(message, np.ndarray):
        return message.tobytes() if message.dtype == np.uint8 else message.tolist()
    if isinstance(message, list):
        return [plain(v) for v in message]
    return message


# -- default profile -> ROS 2 ------------------------------------------------------------
def _vec(v: Mapping[str, Any] | None, keys: str = "xyz") -> dict[str, float]:
    v = v or {}
    return {k: float(v.get(k, 0.0)) for k in keys}


def _quat(q: Mapping[str, Any] | None) -> dict[str, float]:
    """A quaternion (w = 1 when not given, as in Foxglove's schemas)."""
    return _vec({"w": 1.0, **(q or {})}, "xyzw")


def _transforms(text: str) -> dict[str, Any]:
    return {
        "transforms": [
            {
                "header": {"stamp": ros_time(t.get("timestamp")), "frame_id": t["parent_frame_id"]},
                "child_frame_id": t["child_frame_id"],
                "transform": {
                    "translation": _vec(t.get("translation")),
                    "rotation": _quat(t.get("rotation")),
                },
            }
            for t in json.loads(text)["transforms"]
        ]
    }


def _joint_state(text: str) -> dict[str, Any]:
    """``foxglove.JointStates`` -> ``sensor_msgs/JointState``: an array of each of
    position, velocity and effort that some joint has (NaN for a joint without it)."""
    data = json.loads(text)
    joints = data["joints"]
    fields: dict[str, Any] = {
        "header": {"stamp": ros_time(data.get("timestamp")), "frame_id": ""},
        "name": [j["name"] for j in joints],
    }
    for key in _JOINT_FIELDS:
        if any(key in j for j in joints):
            fields[key] = [float(j.get(key, np.nan)) for j in joints]
    return fields


def _pose(text: str) -> dict[str, Any]:
    data = json.loads(text)
    pose = data["pose"]
    return {
        "header": {"stamp": ros_time(data.get("timestamp")), "frame_id": data["frame_id"]},
        "pose": {
            "position": _vec(pose.get("position")),
            "orientation": _quat(pose.get("orientation")),
        },
    }


def split_data(text: str) -> tuple[str, dict[str, Any] | None]:
    """A log text and the JSON object at its end (after a space), or None."""
    start = text.find(" {")
    while start >= 0:
        try:
            data = json.loads(text[start + 1 :])
        except ValueError:
            pass
        else:
            if isinstance(data, dict):
                return text[:start], data
        start = text.find(" {", start + 1)
    return text, None


def _log(text: str) -> dict[str, Any]:
    """``foxglove.Log`` -> ``rcl_interfaces/Log``: the level times ten, the data dict
    appended to the text as JSON (also when empty if the text itself ends with one)."""
    data = json.loads(text)
    message = str(data.get("message", ""))
    details = data.get("data") or {}
    if details or split_data(message)[1] is not None:
        message = f"{message} {json.dumps(details)}"
    return {
        "stamp": ros_time(data.get("timestamp")),
        "level": LEVEL_STEP * int(data.get("level", 0)),
        "name": str(data.get("name", "")),
        "msg": message,
        "file": str(data.get("file", "")),
        "function": "",
        "line": int(data.get("line", 0)),
    }


def _string(text: str) -> dict[str, Any]:
    return {"data": json.loads(text)["data"]}


def _json_text(text: str) -> dict[str, Any]:
    return {"data": text}


def converter(schema: str) -> tuple[str, Callable[[str], dict[str, Any]]]:
    """The ROS 2 type of the default-profile ``schema`` and a function from a message's
    JSON text to its fields (call once per channel: the scene's keeps state)."""
    convert: dict[str, Callable[[str], dict[str, Any]]] = {
        STRING: _string,
        "foxglove.FrameTransforms": _transforms,
        "foxglove.JointStates": _joint_state,
        "foxglove.PoseInFrame": _pose,
        "foxglove.SceneUpdate": SceneToMarkers(),
        "foxglove.Log": _log,
    }
    if schema in convert:
        return ROS_TYPES[schema], convert[schema]
    return STRING, _json_text


# -- ROS 2 -> default profile ------------------------------------------------------------
def _xyz(v: Mapping[str, Any], keys: str = "xyz") -> dict[str, float]:
    return {k: v[k] for k in keys}


def _from_transforms(f: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "transforms": [
            {
                "timestamp": time_of(t["header"]["stamp"]),
                "parent_frame_id": t["header"]["frame_id"],
                "child_frame_id": t["child_frame_id"],
                "translation": _xyz(t["transform"]["translation"]),
                "rotation": _xyz(t["transform"]["rotation"], "xyzw"),
            }
            for t in f["transforms"]
        ]
    }


def _from_joint_state(f: Mapping[str, Any]) -> dict[str, Any]:
    present = [k for k in _JOINT_FIELDS if len(f[k])]
    joints = [{"name": name, **{k: f[k][i] for k in present}} for i, name in enumerate(f["name"])]
    return {"timestamp": time_of(f["header"]["stamp"]), "joints": joints}


def _from_pose(f: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "timestamp": time_of(f["header"]["stamp"]),
        "frame_id": f["header"]["frame_id"],
        "pose": {
            "position": _xyz(f["pose"]["position"]),
            "orientation": _xyz(f["pose"]["orientation"], "xyzw"),
        },
    }


def _from_log(f: Mapping[str, Any]) -> dict[str, Any]:
    message, data = split_data(f["msg"])
    level = int(f["level"])
    return {
        "timestamp": time_of(f["stamp"]),
        "level": level // LEVEL_STEP if level % LEVEL_STEP == 0 and level <= 50 else 0,
        "message": message,
        "name": f["name"],
        "file": f["file"],
        "line": f["line"],
        "data": data or {},
    }


def _jsonable(value: Any) -> Any:
    """``value`` with bytes as base64 text (the fields of a type not mapped here)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    if isinstance(value, bytes):
        return base64.b64encode(value).decode()
    return value


_FROM_ROS: dict[str, Callable[[Mapping[str, Any]], dict[str, Any]]] = {
    "tf2_msgs/msg/TFMessage": _from_transforms,
    "sensor_msgs/msg/JointState": _from_joint_state,
    "geometry_msgs/msg/PoseStamped": _from_pose,
    "visualization_msgs/msg/MarkerArray": markers_to_scene,
    "rcl_interfaces/msg/Log": _from_log,
}
_SCHEMAS = {ros: schema for schema, ros in ROS_TYPES.items() if ros != STRING}


def from_ros(
    msgtype: str, fields: Mapping[str, Any], topic: str, schema: str | None = None
) -> tuple[str, Any]:
    """The default-profile schema name and JSON body of a decoded ROS 2 message.

    Args:
        msgtype: its ROS 2 type; fields: :func:`plain` of it; topic: its topic.
        schema: the source's schema of the topic when the bag names it (a
            ``std_msgs/msg/String`` of JSON text is parsed back unless it is
            ``std_msgs/msg/String``).
    """
    if msgtype == STRING:
        text = fields["data"]
        schema = schema or JSON_TOPICS.get(topic, STRING)
        if schema == STRING:
            return schema, {"data": text}
        try:
            return schema, json.loads(text)
        except ValueError:
            return schema, {"raw": text.encode().hex()}
    convert = _FROM_ROS.get(msgtype)
    if convert is None:
        return schema or msgtype, _jsonable(dict(fields))
    return schema or _SCHEMAS[msgtype], convert(fields)
