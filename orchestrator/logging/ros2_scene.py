"""``foxglove.SceneUpdate`` <-> ``visualization_msgs/MarkerArray`` (the fields as dicts).

Each primitive of an entity is one marker: its namespace the entity's id, its id the
primitive's index within the entity (arrows, cubes, spheres, cylinders, lines, triangles,
texts, models, in that order), action ADD. An entity replaces its earlier self, so
an update with fewer primitives also DELETEs the markers left over, and an entity with
none DELETEs marker 0 at least; those DELETE markers carry the entity's frame, a
deletion's (``deletions`` of the update: DELETE of each of the entity's markers, or
DELETEALL) carry none, which is how :func:`markers_to_scene` tells them apart.

An entity's ``metadata`` goes into the ``text`` of its markers but text markers (a JSON
object of the key-value pairs; the field is unused by the other types). Not kept: a
cylinder's taper (the marker's diameters are the larger end's), a line's
``scale_invariant`` and ``indices`` (the points are expanded), a text's ``billboard``
(markers only face the viewer), the metadata of an entity of texts alone, a model's
media type other than those of :data:`MESH_SUFFIXES`.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping
from pathlib import PurePosixPath
from typing import Any

import numpy as np

# visualization_msgs/Marker types and actions
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
TEXT_VIEW_FACING, MESH_RESOURCE, TRIANGLE_LIST = 9, 10, 11
ADD, DELETE, DELETEALL = 0, 2, 3
# foxglove.SceneEntityDeletion types and foxglove.LinePrimitive types
MATCHING_ID, ALL = 0, 1
FG_LINE_STRIP, FG_LINE_LOOP, FG_LINE_LIST = 0, 1, 2
#: a model's embedded mesh: the file suffix of its media type (for ``mesh_file.filename``)
MESH_SUFFIXES = {
    "model/stl": ".stl",
    "model/obj": ".obj",
    "model/vnd.collada+xml": ".dae",
    "model/gltf-binary": ".glb",
    "model/gltf+json": ".gltf",
}
_MEDIA_TYPES = {suffix: media for media, suffix in MESH_SUFFIXES.items()}
_KINDS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")


def ros_time(t: Mapping[str, Any] | None) -> dict[str, int]:
    """``builtin_interfaces/Time`` (or Duration) of a Foxglove ``{sec, nsec}``."""
    t = t or {}
    return {"sec": int(t.get("sec", 0)), "nanosec": int(t.get("nsec", 0))}


def time_of(t: Mapping[str, Any]) -> dict[str, int]:
    """Foxglove ``{sec, nsec}`` of a ``builtin_interfaces/Time`` (or Duration)."""
    return {"sec": t["sec"], "nsec": t["nanosec"]}


def _vec(v: Mapping[str, Any] | None, keys: str = "xyz", default: float = 0.0) -> dict[str, float]:
    v = v or {}
    return {k: float(v.get(k, default)) for k in keys}


def _pose(p: Mapping[str, Any] | None) -> dict[str, Any]:
    """A Foxglove pose (a missing orientation, or its missing w: identity, w = 1)."""
    p = p or {}
    orientation = {"w": 1.0, **(p.get("orientation") or {})}
    return {"position": _vec(p.get("position")), "orientation": _vec(orientation, "xyzw")}


def _color(c: Mapping[str, Any] | None) -> dict[str, float]:
    return _vec(c, "rgba")


def _expand(p: Mapping[str, Any], key: str) -> list[Any]:
    """A primitive's ``points`` or ``colors``, through its ``indices`` when it has any."""
    items = list(p.get(key) or [])
    indices = p.get("indices") or []
    return [items[i] for i in indices] if indices and items else items


def _arrow(p: Mapping[str, Any]) -> dict[str, Any]:
    """An arrow as two points along the pose's x (the shaft and head dimensions kept)."""
    length = float(p.get("shaft_length", 0.0)) + float(p.get("head_length", 0.0))
    return {
        "type": ARROW,
        "scale": {
            "x": float(p.get("shaft_diameter", 0.0)),
            "y": float(p.get("head_diameter", 0.0)),
            "z": float(p.get("head_length", 0.0)),
        },
        "points": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": length, "y": 0.0, "z": 0.0}],
    }


def _cylinder(p: Mapping[str, Any]) -> dict[str, Any]:
    taper = max(float(p.get("bottom_scale", 1.0)), float(p.get("top_scale", 1.0)))
    size = _vec(p.get("size"))
    return {
        "type": CYLINDER,
        "scale": {"x": size["x"] * taper, "y": size["y"] * taper, "z": size["z"]},
    }


def _line(p: Mapping[str, Any]) -> dict[str, Any]:
    points = [_vec(q) for q in _expand(p, "points")]
    colors = [_color(c) for c in _expand(p, "colors")]
    kind = int(p.get("type", FG_LINE_STRIP))
    if kind == FG_LINE_LOOP and points:
        points.append(points[0])
        colors += colors[:1]
    thickness = float(p.get("thickness", 0.0))
    return {
        "type": LINE_LIST if kind == FG_LINE_LIST else LINE_STRIP,
        "scale": {"x": thickness, "y": 0.0, "z": 0.0},
        "points": points,
        "colors": colors,
    }


def _triangles(p: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "type": TRIANGLE_LIST,
        "scale": {"x": 1.0, "y": 1.0, "z": 1.0},
        "points": [_vec(q) for q in _expand(p, "points")],
        "colors": [_color(c) for c in _expand(p, "colors")],
    }


def _text(p: Mapping[str, Any]) -> dict[str, Any]:
    size = float(p.get("font_size", 0.0))
    return {
        "type": TEXT_VIEW_FACING,
        "scale": {"x": 0.0, "y": 0.0, "z": size},
        "text": str(p.get("text", "")),
    }


def _model(p: Mapping[str, Any], name: str) -> dict[str, Any]:
    """A model as MESH_RESOURCE (``mesh_resource`` its url); an embedded one in
    ``mesh_file`` (named ``name`` plus the media type's suffix when it has no url)."""
    url = str(p.get("url", ""))
    data = base64.b64decode(p.get("data") or "")
    suffix = MESH_SUFFIXES.get(str(p.get("media_type", "")), "")
    return {
        "type": MESH_RESOURCE,
        "scale": _vec(p.get("scale"), default=1.0),
        "mesh_resource": url,
        "mesh_file": {"filename": url or name + suffix, "data": data} if data else {},
        "mesh_use_embedded_materials": not p.get("override_color", False),
    }


def _primitive(kind: str, p: Mapping[str, Any], name: str) -> dict[str, Any]:
    if kind == "arrows":
        return _arrow(p)
    if kind in ("cubes", "spheres"):
        return {"type": CUBE if kind == "cubes" else SPHERE, "scale": _vec(p.get("size"))}
    if kind == "cylinders":
        return _cylinder(p)
    if kind == "lines":
        return _line(p)
    if kind == "triangles":
        return _triangles(p)
    if kind == "texts":
        return _text(p)
    return _model(p, name)


class SceneToMarkers:
    """``foxglove.SceneUpdate`` JSON texts to ``visualization_msgs/MarkerArray`` fields,
    in the order of one topic (it remembers how many markers each entity has)."""

    def __init__(self) -> None:
        self._counts: dict[str, int] = {}

    def __call__(self, text: str) -> dict[str, Any]:
        update = json.loads(text)
        markers: list[dict[str, Any]] = []
        for deletion in update.get("deletions") or []:
            header = {"stamp": ros_time(deletion.get("timestamp")), "frame_id": ""}
            if int(deletion.get("type", MATCHING_ID)) == ALL:
                markers.append({"header": header, "action": DELETEALL})
                self._counts.clear()
                continue
            eid = str(deletion.get("id", ""))
            for i in range(max(self._counts.pop(eid, 1), 1)):
                markers.append({"header": header, "ns": eid, "id": i, "action": DELETE})
        for entity in update.get("entities") or []:
            markers += self._entity(entity)
        return {"markers": markers}

    def _entity(self, entity: Mapping[str, Any]) -> list[dict[str, Any]]:
        eid = str(entity["id"])
        common = {
            "header": {"stamp": ros_time(entity.get("timestamp")), "frame_id": entity["frame_id"]},
            "ns": eid,
            "lifetime": ros_time(entity.get("lifetime")),
            "frame_locked": bool(entity.get("frame_locked", False)),
        }
        pairs = {str(kv["key"]): str(kv["value"]) for kv in entity.get("metadata") or []}
        if pairs:
            common["text"] = json.dumps(pairs)
        markers: list[dict[str, Any]] = []
        for kind in _KINDS:
            for p in entity.get(kind) or []:
                marker = {**common, "id": len(markers), "action": ADD}
                marker["pose"] = _pose(p.get("pose"))
                marker["color"] = _color(p.get("color"))
                marker |= _primitive(kind, p, f"{eid}_{len(markers)}")
                markers.append(marker)
        n = len(markers)
        for i in range(n, max(self._counts.get(eid, 0), 1 if n == 0 else 0)):
            markers.append({**common, "id": i, "action": DELETE})
        self._counts[eid] = n
        return markers


# -- back ---------------------------------------------------------------------------------
def _f32(value: float) -> float:
    """A float32 field as the shortest decimal that gives it (0.8, not 0.800000011920929)."""
    return float(str(np.float32(value)))


def _rgba(c: Mapping[str, Any]) -> dict[str, float]:
    return {k: _f32(c[k]) for k in "rgba"}


def _xyz(v: Mapping[str, Any], keys: str = "xyz") -> dict[str, float]:
    return {k: v[k] for k in keys}


def _back(m: Mapping[str, Any]) -> tuple[str, dict[str, Any]] | None:
    """The entity list and primitive of a marker (None: a type without one)."""
    kind = m["type"]
    base = {
        "pose": {
            "position": _xyz(m["pose"]["position"]),
            "orientation": _xyz(m["pose"]["orientation"], "xyzw"),
        }
    }
    scale = m["scale"]
    color = _rgba(m["color"])
    points = [_xyz(p) for p in m["points"]]
    if kind == ARROW:
        if len(points) >= 2:
            a, b = (np.array([p[k] for k in "xyz"]) for p in points[:2])
            length = float(np.linalg.norm(b - a))
            head = scale["z"]
            dims = {"shaft_length": length - head, "shaft_diameter": scale["x"]}
            dims |= {"head_length": head, "head_diameter": scale["y"]}
        else:  # an arrow by pose: scale x is its length
            dims = {"shaft_length": 0.77 * scale["x"], "shaft_diameter": scale["y"]}
            dims |= {"head_length": 0.23 * scale["x"], "head_diameter": scale["z"]}
        return "arrows", {**base, **dims, "color": color}
    if kind in (CUBE, SPHERE):
        return ("cubes" if kind == CUBE else "spheres"), {
            **base,
            "size": _xyz(scale),
            "color": color,
        }
    if kind == CYLINDER:
        return "cylinders", {
            **base,
            "size": _xyz(scale),
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": color,
        }
    colors = [_rgba(c) for c in m["colors"]]
    if kind in (LINE_STRIP, LINE_LIST):
        return "lines", {
            "type": FG_LINE_LIST if kind == LINE_LIST else FG_LINE_STRIP,
            **base,
            "thickness": scale["x"],
            "scale_invariant": False,
            "points": points,
            "color": color,
            "colors": colors,
            "indices": [],
        }
    if kind == TRIANGLE_LIST:
        return "triangles", {
            **base,
            "points": points,
            "color": color,
            "colors": colors,
            "indices": [],
        }
    if kind == TEXT_VIEW_FACING:
        return "texts", {
            **base,
            "billboard": True,
            "font_size": scale["z"],
            "scale_invariant": False,
            "color": color,
            "text": m["text"],
        }
    if kind == MESH_RESOURCE:
        mesh = m["mesh_file"]
        data = bytes(mesh["data"])
        suffix = PurePosixPath(mesh["filename"]).suffix.lower()
        return "models", {
            **base,
            "scale": _xyz(scale),
            "color": color,
            "override_color": not m["mesh_use_embedded_materials"],
            "url": m["mesh_resource"],
            "media_type": _MEDIA_TYPES.get(suffix, "") if data else "",
            "data": base64.b64encode(data).decode(),
        }
    return None


def _pairs(text: str) -> list[dict[str, str]]:
    """An entity's metadata of the JSON object in a marker's text (none: not one)."""
    try:
        pairs = json.loads(text) if text else {}
    except ValueError:
        return []
    if not isinstance(pairs, dict):
        return []
    return [{"key": k, "value": str(v)} for k, v in pairs.items()]


def markers_to_scene(fields: Mapping[str, Any]) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of the fields of a ``visualization_msgs/MarkerArray``
    (markers of other types than those written here are skipped)."""
    deletions: list[dict[str, Any]] = []
    deleted: set[str] = set()
    entities: dict[str, dict[str, Any]] = {}
    for m in fields["markers"]:
        header = m["header"]
        stamp = time_of(header["stamp"])
        if m["action"] == DELETEALL:
            deletions.append({"timestamp": stamp, "type": ALL, "id": ""})
            continue
        ns = m["ns"]
        if m["action"] == DELETE and not header["frame_id"]:
            if ns not in deleted:
                deleted.add(ns)
                deletions.append({"timestamp": stamp, "type": MATCHING_ID, "id": ns})
            continue
        entity = entities.get(ns)
        if entity is None:
            entity = entities[ns] = {
                "timestamp": stamp,
                "frame_id": header["frame_id"],
                "id": ns,
                "lifetime": time_of(m["lifetime"]),
                "frame_locked": m["frame_locked"],
                "metadata": [],
                **{kind: [] for kind in _KINDS},
            }
        if not entity["metadata"] and m["type"] != TEXT_VIEW_FACING:
            entity["metadata"] = _pairs(m["text"])
        if m["action"] == ADD:
            primitive = _back(m)
            if primitive is not None:
                entity[primitive[0]].append(primitive[1])
    return {"deletions": deletions, "entities": list(entities.values())}
