"""How an outside recording becomes a mocap session: the mapping file (docs/mocap_import.md).

One YAML format for every recording the project did not write itself; ``source`` says which
importer reads it (ROS 2 bags: :mod:`hal.mocap.rosbag2_io`, BVH skeletons:
:mod:`hal.mocap.bvh_io`, C3D markers: :mod:`hal.mocap.c3d_io`)::

    version: 1
    source: ros2_bag            # allowed: ros2_bag, bvh, c3d
    rate_hz: 100                # resample to this rate (default: the recording's median rate)
    units: m                    # of the positions: m | cm | mm | in
    axes: {x: x, y: -z, z: y}   # session axis: recorded axis (a rotation: Y-up to Z-up here)
    objects:                    # tracked object of the session -> where it comes from
      body: {topic: /vrpn/Body/pose}
      wrist_left: {topic: /tf, frame: LeftWrist}

An object's keys depend on the source (:data:`OBJECT_KEYS`): ``topic`` (and ``frame``) in a
bag, ``segment`` (a joint; optionally ``orientation``, another joint whose orientation the
object takes, and ``rotation_deg``, a fixed turn of the object's frame) in a BVH skeleton,
``marker`` or the three-marker frame ``{origin, x_toward, plane}`` (with an optional
``marker`` for the position) in a C3D file. ``checks`` bounds what a human recording can
show (:mod:`hal.mocap.plausibility`). Mappings shipped with the framework
(``hal/mocap/mappings/``, e.g. ``cmu_bvh``) are read by name.

The file is read with the safe loader (YAML 1.2 booleans, no tags, no duplicate keys) into
the frozen :class:`MocapMapping`; an error names the file, the line, the field and the
allowed values.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    StringConstraints,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError, did_you_mean
from hal.mocap.session import FloatArray
from hal.mocap.yaml_lines import PathKey, line_of, load_with_lines
from hal.yaml_loader import InputFileError, read_limited

#: importers of outside recordings, by ``source``
SOURCES = ("ros2_bag", "bvh", "c3d")
#: metres per unit of the recorded positions; ``cmu``: the CMU database's skeleton unit,
#: 1/0.45 inch (its ASF files say ``length 0.45``; mocap.cs.cmu.edu FAQ)
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}
#: mapping files shipped with the framework, read by name (``read_mapping("cmu_bvh")``)
SHIPPED = Path(__file__).resolve().parent / "mappings"
#: the keys an object takes, per source
OBJECT_KEYS = {
    "ros2_bag": ("topic", "frame"),
    "bvh": ("segment", "orientation", "rotation_deg"),
    "c3d": ("marker", "origin", "x_toward", "plane"),
}
#: the three keys of a frame built from C3D markers
MARKER_FRAME = ("origin", "x_toward", "plane")
#: what a session axis may be taken from
AXIS_NAMES = ("x", "y", "z", "-x", "-y", "-z")
#: a mapping file is a few lines: refuse anything much larger
MAX_BYTES = 1_000_000

AxisName = Literal["x", "y", "z", "-x", "-y", "-z"]
ObjectName = Annotated[str, StringConstraints(pattern=r"^[^\s/]+$")]


class MappingModel(BaseModel):
    """Base of the mapping's models: immutable, unknown keys refused, numbers finite."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class ObjectSource(MappingModel):
    """Where one tracked object's poses come from in the recording.

    Which keys apply depends on the mapping's ``source`` (:data:`OBJECT_KEYS`); the mapping
    refuses the others.
    """

    topic: str = Field(
        "",  # "": not given (another source); a str keeps the bag reader's types plain
        min_length=1,
        description="ros2_bag: ROS 2 topic: geometry_msgs/msg/PoseStamped, TransformStamped, "
        "or tf2_msgs/msg/TFMessage",
    )
    frame: str | None = Field(
        None,
        min_length=1,
        description="ros2_bag: child_frame_id of the object's transforms (required on a "
        "TFMessage topic, optional on a TransformStamped one, not allowed on a PoseStamped one)",
    )
    segment: str | None = Field(
        None, min_length=1, description="bvh: the joint (ROOT or JOINT name) that is the object"
    )
    orientation: str | None = Field(
        None,
        min_length=1,
        description="bvh: the joint whose orientation the object takes (default: segment)",
    )
    rotation_deg: tuple[float, float, float] | None = Field(
        None,
        description="bvh: the object's frame in that joint's frame (both in session axes), "
        "as extrinsic x, y, z angles in degrees",
    )
    marker: str | None = Field(
        None,
        min_length=1,
        description="c3d: the marker at the object's position (alone: orientation identity)",
    )
    origin: str | None = Field(None, min_length=1, description="c3d: the frame's origin marker")
    x_toward: str | None = Field(
        None, min_length=1, description="c3d: the frame's x axis points from origin to it"
    )
    plane: str | None = Field(
        None, min_length=1, description="c3d: a marker in the frame's x-y plane (y side)"
    )

    def given(self) -> tuple[str, ...]:
        """The keys set, in field order."""
        return tuple(k for k in type(self).model_fields if getattr(self, k) not in (None, ""))

    def check(self, source: str) -> str | None:
        """What is wrong with this object for ``source`` (None: nothing)."""
        allowed = OBJECT_KEYS[source]
        wrong = [k for k in self.given() if k not in allowed]
        if wrong:
            return (
                f"key {wrong[0]!r} does not apply to source {source}; allowed: {', '.join(allowed)}"
            )
        if source == "ros2_bag" and not self.topic:
            return "missing required key 'topic'"
        if source == "bvh" and self.segment is None:
            return "missing required key 'segment'"
        if source == "c3d":
            parts = [k for k in MARKER_FRAME if getattr(self, k) is not None]
            if parts and len(parts) < 3:
                missing = [k for k in MARKER_FRAME if k not in parts]
                return (
                    f"a frame from markers needs origin, x_toward and plane; missing "
                    f"{', '.join(map(repr, missing))}"
                )
            if not parts and self.marker is None:
                return "expected 'marker', or the frame keys origin, x_toward, plane"
            if parts and len({self.origin, self.x_toward, self.plane}) < 3:
                return "origin, x_toward and plane must be three different markers"
        return None

    def frame_rotation(self) -> FloatArray:
        """(3, 3) ``rotation_deg`` as a matrix (identity if not given)."""
        if self.rotation_deg is None:
            return np.eye(3)
        return np.asarray(Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix())

    def markers(self) -> tuple[str, ...]:
        """c3d: the markers the object reads (position marker first, if any)."""
        names = (self.marker, self.origin, self.x_toward, self.plane)
        return tuple(dict.fromkeys(n for n in names if n is not None))


class Axes(MappingModel):
    """Per session axis, the recorded axis it is (a sign flips it); a proper rotation."""

    x: AxisName = "x"
    y: AxisName = "y"
    z: AxisName = "z"

    @model_validator(mode="after")
    def _a_rotation(self) -> Axes:
        det = float(np.linalg.det(self.matrix()))
        given = f"{{x: {self.x}, y: {self.y}, z: {self.z}}}"
        if round(det) == 0:
            raise ValueError(
                f"axes {given} is not a rotation: each of x, y, z must appear exactly once"
            )
        if round(det) < 0:
            raise ValueError(
                f"axes {given} is a mirror (determinant -1), not a rotation; flip the sign "
                "of one axis (a left-handed recording cannot be imported)"
            )
        return self

    def matrix(self) -> FloatArray:
        """(3, 3) rotation taking recorded vectors to session vectors."""
        out = np.zeros((3, 3))
        for row, name in enumerate((self.x, self.y, self.z)):
            out[row, "xyz".index(name[-1])] = -1.0 if name.startswith("-") else 1.0
        return out

    @property
    def identity(self) -> bool:
        return (self.x, self.y, self.z) == ("x", "y", "z")


class Checks(MappingModel):
    """What a recording of a person can show (:mod:`hal.mocap.plausibility`); a mapping with
    wrong units, axes or objects gives values outside these."""

    arm_length_m: tuple[float, float] = Field(
        (0.30, 1.00),
        description="shoulder_<side> to elbow plus elbow to wrist (needs shoulder objects), m",
    )
    forearm_length_m: tuple[float, float] = Field(
        (0.12, 0.50), description="elbow_<side> to wrist_<side>, m"
    )
    max_body_tilt_deg: float = Field(
        60.0, ge=0.0, le=180.0, description="median angle of body's z axis from vertical, deg"
    )


class MocapMapping(MappingModel):
    """A mapping file, validated (see the module docstring and docs/mocap_import.md).

    Attributes:
        version: format version (1).
        source: the importer, one of :data:`SOURCES`.
        rate_hz: frame rate of the session in Hz (None: the recording's median rate).
        units: unit of the recorded positions, one of :data:`UNITS`.
        axes: the axis conversion (default: none).
        objects: tracked object name -> where its poses come from.
    """

    version: Literal[1] = Field(description="format version")
    source: Literal["ros2_bag", "bvh", "c3d"] = Field(description="the importer")
    rate_hz: float | None = Field(None, gt=0.0, le=10_000.0, description="frame rate, Hz")
    units: Literal["m", "cm", "mm", "in", "cmu"] = Field("m", description="position unit")
    axes: Axes = Field(Axes(), description="session axis: recorded axis")
    objects: dict[ObjectName, ObjectSource] = Field(
        min_length=1, description="tracked object -> source"
    )
    checks: Checks = Field(Checks(), description="plausibility bounds of the result")

    @field_validator("objects")
    @classmethod
    def _keys_fit_source(
        cls, objects: dict[str, ObjectSource], info: ValidationInfo
    ) -> dict[str, ObjectSource]:
        source = info.data.get("source")
        if source is None:  # the source itself is wrong: that error is reported
            return objects
        for name, spec in objects.items():
            problem = spec.check(source)
            if problem:
                raise PydanticCustomError(
                    "object_keys", "{problem}", {"name": name, "problem": problem}
                )
        return objects

    _file: Path | None = PrivateAttr(None)
    _lines: dict[PathKey, int] = PrivateAttr(default_factory=dict)

    @property
    def file(self) -> Path | None:
        """The mapping file (None for a mapping built in memory)."""
        return self._file

    @property
    def scale(self) -> float:
        """Metres per recorded position unit."""
        return UNITS[self.units]

    def where(self, *key: str | int) -> str:
        """``FILE:LINE`` of field ``key`` (or of its nearest parent), for messages."""
        name = str(self._file) if self._file is not None else "<mapping>"
        p: PathKey = tuple(key)
        while p and p not in self._lines:
            p = p[:-1]
        line = self._lines.get(p)
        return f"{name}:{line}" if line else name

    def require(self, names: Sequence[str], purpose: str) -> None:
        """Raise :class:`MocapError` unless every object of ``names`` is mapped.

        ``purpose`` says who needs them (``"teaching"``), for the message.
        """
        missing = [n for n in names if n not in self.objects]
        if missing:
            raise MocapError(
                f"{self.where('objects')}: field objects: no {', '.join(map(repr, missing))}; "
                f"{purpose} needs {', '.join(names)}; mapped: {', '.join(self.objects)}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (the session metadata's ``mapping``), with the file name."""
        out: dict[str, Any] = {"file": str(self._file) if self._file is not None else None}
        out.update(self.model_dump(mode="json", exclude_none=True))
        for spec in out["objects"].values():
            if spec.get("topic") == "":
                del spec["topic"]
        return out


def shipped_mappings() -> tuple[str, ...]:
    """Names of the mappings in :data:`SHIPPED` (``cmu_bvh``, ...)."""
    return tuple(sorted(p.stem for p in SHIPPED.glob("*.yaml")))


def read_mapping(path: str | Path) -> MocapMapping:
    """Read and validate a mapping file, or a shipped mapping by name (``"cmu_bvh"``).

    Raises:
        MocapError: a missing or unreadable file, a YAML error, a tag, a duplicate key, an
            unknown key, a bad value (an unknown ``source``, axes that are not a rotation);
            the message is ``FILE:LINE: field F: what is wrong; allowed: ...``.
    """
    path = Path(path)
    name = str(path)
    if not path.exists() and path.suffix == "" and len(path.parts) == 1:
        if name not in shipped_mappings():
            names = shipped_mappings()
            raise MocapError(
                f"{name}: no such mapping file, and not a shipped mapping; shipped: "
                f"{', '.join(names)}{did_you_mean(name, names)}"
            )
        path = SHIPPED / f"{name}.yaml"
    try:
        raw = read_limited(path, MAX_BYTES, "mapping file")  # never a FIFO or a device
    except FileNotFoundError:
        raise MocapError(f"{path}: mapping file not found") from None
    except InputFileError as err:
        raise MocapError(f"{path}: {err}") from err
    except OSError as err:
        raise MocapError(f"{path}: cannot read the mapping file ({err.strerror})") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise MocapError(f"{path}: not UTF-8 text ({err.reason})") from err
    data, lines = load_with_lines(path, text)
    try:
        mapping = MocapMapping.model_validate(data)
    except ValidationError as err:
        # an unknown key first: it is usually the misspelt name of the missing one
        first = min(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
        loc: PathKey = tuple(first["loc"])
        if first["type"] == "object_keys":  # raised for the objects: point at the object
            loc = (*loc, first["ctx"]["name"])
        line = line_of(lines, loc)
        where = f"{path}:{line}" if line else str(path)
        field = ".".join(str(p) for p in loc if p != "[key]") or "(top)"
        source = data.get("source") if data.get("source") in SOURCES else None
        raise MocapError(f"{where}: field {field}: {_message(first, loc, source)}") from err
    mapping._file = path
    mapping._lines = lines
    return mapping


def _allowed_keys(parent: PathKey, source: str | None) -> tuple[str, ...]:
    """The keys a mapping at ``parent`` takes (an object's: those of ``source``)."""
    if parent == ():
        model: type[BaseModel] = MocapMapping
    elif parent == ("axes",):
        model = Axes
    elif parent == ("checks",):
        model = Checks
    elif source is not None:
        return OBJECT_KEYS[source]
    else:
        model = ObjectSource
    return tuple(model.model_fields)


def _message(error: Any, loc: PathKey, source: str | None = None) -> str:
    """One pydantic error as a sentence with the allowed values."""
    kind, value = error["type"], error.get("input")
    if kind == "extra_forbidden":
        allowed = _allowed_keys(loc[:-1], source)
        return (
            f"unknown key {loc[-1]!r}; allowed: {', '.join(allowed)}"
            f"{did_you_mean(loc[-1], allowed)}"
        )
    if kind == "missing":
        return f"missing required key {loc[-1]!r}"
    if kind == "string_pattern_mismatch" and loc[-1] == "[key]":
        return f"object name {value!r}: expected a name without '/' or spaces"
    if kind == "too_short" and loc == ("objects",):
        return "no objects: expected at least one tracked object and where it comes from"
    if kind == "literal_error":
        allowed = {
            "version": ("1",),
            "source": SOURCES,
            "units": tuple(UNITS),
        }.get(str(loc[-1]), AXIS_NAMES)
        return (
            f"unknown value {value!r}; allowed: {', '.join(allowed)}{did_you_mean(value, allowed)}"
        )
    return str(error["msg"]).removeprefix("Value error, ")
