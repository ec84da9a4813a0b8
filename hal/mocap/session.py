"""A recorded motion-capture session: per-object pose arrays at a fixed rate.

Both file formats (:mod:`hal.mocap.mcap_io`, :mod:`hal.mocap.vicon_csv`) read into and
write from :class:`MocapSession`, ROS 2 bags, BVH and C3D files read into one through a
mapping (:mod:`hal.mocap.rosbag2_io`, :mod:`hal.mocap.bvh_io`, :mod:`hal.mocap.c3d_io`,
:mod:`hal.mocap.mapping`); :func:`read_session` picks the
reader; :class:`hal.mocap.replay.ReplaySource` streams a session.
Validation happens once, when a session is built, so that a bad file fails before any
robot moves, with a message naming the file and the object.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hal.exceptions import MocapError

if TYPE_CHECKING:
    from hal.mocap.mapping import MocapMapping

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: A position farther than this from the tracker origin (m) is taken for millimetres.
MAX_POSITION_M = 20.0
#: Largest tolerated deviation of a recorded quaternion's norm from 1.
QUATERNION_NORM_TOLERANCE = 1e-3
#: frames of one session at most (a day at 100 Hz): a larger frame number is corrupt
MAX_FRAMES = 8_640_000


@dataclass
class MocapSession:
    """Poses of tracked objects sampled at ``rate_hz``.

    Attributes:
        source: file name or session name (used in every error message).
        rate_hz: frame rate in Hz.
        poses: per object, a (T, 7) array ``[x, y, z, qx, qy, qz, qw]`` in metres with
            unit quaternions; rows of a frame where the object was not seen are NaN (a row
            with any NaN counts as not seen and is made all NaN).
        metadata: JSON-able description (operator, seed, calibration phases, ...).
    """

    source: str
    rate_hz: float
    poses: dict[str, FloatArray]
    metadata: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        rate = self.rate_hz
        if isinstance(rate, bool) or not isinstance(rate, (int, float, np.floating)):
            raise MocapError(f"{self.source}: frame rate must be a number in Hz, got {rate!r}")
        if not (math.isfinite(rate) and rate > 0):
            raise MocapError(f"{self.source}: frame rate must be positive and finite, got {rate}")
        if not self.poses:
            raise MocapError(f"{self.source}: no tracked objects")
        lengths = {
            name: np.shape(p)[0] if np.ndim(p) == 2 else -1 for name, p in self.poses.items()
        }
        n = max(lengths.values())
        for name, arr in self.poses.items():
            arr = np.asarray(arr, dtype=float)
            if arr.shape != (n, 7):
                raise MocapError(
                    f"{self.source}: object {name!r}: expected poses of shape ({n}, 7), "
                    f"got {arr.shape} (truncated recording?)"
                )
            self.poses[name] = self._validate(name, arr)

    def _validate(self, name: str, arr: FloatArray) -> FloatArray:
        """``arr`` checked (metres, unit quaternions, finite), rows with a NaN all NaN."""
        missing = np.isnan(arr)
        seen = ~missing.any(axis=1)
        if not seen.any():
            raise MocapError(f"{self.source}: object {name!r} is never visible")
        partial = ~seen & ~missing.all(axis=1)
        if partial.any():  # a NaN anywhere in a row: the object was not seen in that frame
            arr = arr.copy()
            arr[partial] = np.nan
        good = arr[seen]
        infinite = np.flatnonzero(~np.isfinite(good).all(axis=1))
        if infinite.size:
            frame = int(np.flatnonzero(seen)[infinite[0]])
            raise MocapError(
                f"{self.source}: object {name!r}: infinite value at frame {frame}: "
                f"{good[infinite[0]].tolist()}"
            )
        far = np.abs(good[:, :3]).max()
        if far > MAX_POSITION_M:
            raise MocapError(
                f"{self.source}: object {name!r}: position {far:.1f} from the origin; "
                f"positions must be in metres (millimetres given?)"
            )
        with np.errstate(over="ignore"):  # a huge element: norm inf, refused below
            norms = np.linalg.norm(good[:, 3:], axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
        if bad.size:
            frame = int(np.flatnonzero(seen)[bad[0]])
            raise MocapError(
                f"{self.source}: object {name!r}: quaternion of norm {norms[bad[0]]:.4f} at "
                f"frame {frame}; expected unit quaternions [qx, qy, qz, qw]"
            )
        return arr

    # -- queries -----------------------------------------------------------------------
    @property
    def objects(self) -> tuple[str, ...]:
        return tuple(self.poses)

    def __len__(self) -> int:
        return next(iter(self.poses.values())).shape[0]

    @property
    def times(self) -> FloatArray:
        """(T,) frame times in s from the first frame."""
        return np.arange(len(self)) / self.rate_hz

    def visible(self, name: str) -> BoolArray:
        """(T,) True where object ``name`` was seen."""
        return np.asarray(~np.isnan(self.object(name)).any(axis=1))

    def object(self, name: str) -> FloatArray:
        """(T, 7) poses of object ``name`` (NaN rows: not seen)."""
        try:
            return self.poses[name]
        except KeyError:
            valid = ", ".join(sorted(self.poses))
            raise MocapError(
                f"{self.source}: no tracked object {name!r}; objects in the file: {valid}"
            ) from None

    def require(self, names: Sequence[str]) -> None:
        """Raise :class:`MocapError` naming the file and every missing object."""
        missing = [n for n in names if n not in self.poses]
        if missing:
            raise MocapError(
                f"{self.source}: missing tracked object(s) {', '.join(map(repr, missing))}; "
                f"objects in the file: {', '.join(sorted(self.poses))}"
            )

    def slice(self, start: float, stop: float) -> MocapSession:
        """The frames with ``start <= t < stop`` (s), as a new session."""
        t = self.times
        keep = (t >= start - 1e-9) & (t < stop - 1e-9)
        return MocapSession(
            self.source,
            self.rate_hz,
            {k: v[keep].copy() for k, v in self.poses.items()},
            dict(self.metadata),
        )


def from_arrays(
    source: str,
    rate_hz: float,
    poses: Mapping[str, FloatArray],
    visible: Mapping[str, BoolArray] | None = None,
    metadata: dict[str, object] | None = None,
) -> MocapSession:
    """A session from pose arrays and optional visible flags (False: set to NaN)."""
    out = {}
    for name, arr in poses.items():
        a = np.array(arr, dtype=float, copy=True)
        if visible is not None and name in visible:
            a[~np.asarray(visible[name], dtype=bool)] = np.nan
        out[name] = a
    return MocapSession(source, rate_hz, out, dict(metadata or {}))


def read_session(
    path: str | Path, mapping: MocapMapping | str | Path | None = None
) -> MocapSession:
    """Read a session: the project's ``.mcap``, a Vicon Tracker ``.csv``, a ROS 2 bag, a
    ``.bvh`` skeleton or a ``.c3d`` marker file.

    A ROS 2 bag (a directory with ``metadata.yaml``, a ``.mcap`` file of profile ``ros2``,
    or a ``.db3`` file), a BVH or a C3D file is an outside recording: it needs ``mapping``
    (a :class:`~hal.mocap.mapping.MocapMapping` or its file) to say which topic, segment or
    markers are which object. The project's own files ignore ``mapping``.

    Raises:
        MocapError: an unknown file type, a bag without a mapping, or what the format's
            reader raises.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".bvh", ".c3d") and not path.is_dir():
        kind = {".bvh": "BVH", ".c3d": "C3D"}[suffix]
        if mapping is None:
            raise MocapError(
                f"{path}: a {kind} file needs a mapping file to say which "
                f"{'segment' if suffix == '.bvh' else 'marker'} is which tracked object "
                "(robot.mocap.mapping in a task file; docs/mocap_import.md)"
            )
        from hal.mocap.mapping import read_mapping

        if isinstance(mapping, (str, Path)):
            mapping = read_mapping(mapping)
        if suffix == ".bvh":
            from hal.mocap.bvh_io import read_bvh_session

            return read_bvh_session(path, mapping)
        from hal.mocap.c3d_io import read_c3d_session

        return read_c3d_session(path, mapping)
    if path.is_dir() or suffix == ".db3" or (suffix == ".mcap" and _mcap_profile(path) == "ros2"):
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            raise MocapError(f"{path}: a directory, but not a ROS 2 bag (no metadata.yaml)")
        if mapping is None:
            raise MocapError(
                f"{path}: a ROS 2 bag needs a mapping file to say which topic is which "
                "tracked object (robot.mocap.mapping in a task file; docs/mocap_import.md)"
            )
        from hal.mocap.mapping import read_mapping
        from hal.mocap.rosbag2_io import read_rosbag2_session

        if isinstance(mapping, (str, Path)):
            mapping = read_mapping(mapping)
        return read_rosbag2_session(path, mapping)
    if suffix == ".mcap":
        from hal.mocap.mcap_io import read_session_mcap

        return read_session_mcap(path)
    if suffix == ".csv":
        from hal.mocap.vicon_csv import read_vicon_csv

        return read_vicon_csv(path)
    if not path.exists():
        raise MocapError(f"{path}: mocap recording not found")
    raise MocapError(
        f"{path}: unknown mocap file type {path.suffix!r}; expected .mcap, .csv, .bvh, .c3d, "
        "or a ROS 2 bag (a directory with metadata.yaml, or a .db3 file)"
    )


def _mcap_profile(path: Path) -> str | None:
    """The profile in an MCAP file's header (None: not readable as MCAP)."""
    from mcap.reader import make_reader

    try:
        with path.open("rb") as stream:
            return str(make_reader(stream).get_header().profile)
    except Exception:  # unreadable: the project's reader says why
        return None
