"""Mocap sessions as Vicon Tracker CSV exports.

Tracker exports the objects' global poses as::

    Objects
    100
    ,,Global Angle body:body,,,,,,Global Angle wrist_right:wrist_right,...
    Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ,RX,RY,RZ,TX,TY,TZ,...
    ,,rad,rad,rad,mm,mm,mm,rad,rad,rad,mm,mm,mm,...
    1,0,0.012,-0.004,1.571,102.3,-20.8,1311.0,...

line 2 is the frame rate in Hz; per object, ``RX RY RZ`` is the helical (axis-angle)
rotation vector and ``TX TY TZ`` the translation. Units come from the units row: ``mm``
(Tracker's default) or ``m`` for translations, ``rad`` or ``deg`` for rotations. A frame in
which an object was not tracked has empty cells. Frame numbers start at 1; a missing frame
number is a frame with nothing tracked.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap.session import MAX_FRAMES, MocapSession

_LENGTH = {"mm": 1e-3, "m": 1.0}
_ANGLE = {"rad": 1.0, "deg": math.pi / 180.0}


def _object_name(cell: str) -> str:
    name = cell.split(":")[-1].strip()
    return name.removeprefix("Global Angle ").strip()


def read_vicon_csv(path: str | Path) -> MocapSession:
    """Read a Tracker CSV export into a :class:`MocapSession` (metres, quaternions).

    Raises:
        MocapError: a missing file, not UTF-8 text, a wrong header, a short (truncated)
            row, frame numbers that do not increase, an unknown unit, an unreadable or
            infinite number; the message names the file, line and object.
    """
    path = Path(path)
    if not path.is_file():
        raise MocapError(f"{path}: mocap file not found")
    try:
        with path.open(newline="", encoding="utf-8-sig") as stream:
            lines = list(csv.reader(stream))
    except UnicodeDecodeError as err:
        raise MocapError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from err
    except csv.Error as err:  # e.g. a cell over the csv module's 128 kB field limit
        raise MocapError(f"{path}: not a readable CSV file ({err})") from err
    if len(lines) < 5 or not lines[0] or lines[0][0].strip() != "Objects":
        raise MocapError(f"{path}: not a Vicon Tracker CSV export (expected 'Objects' on line 1)")
    try:
        rate = float(lines[1][0])
    except (IndexError, ValueError) as err:
        raise MocapError(f"{path}: line 2: expected the frame rate in Hz") from err
    names_row, cols, units = lines[2], lines[3], lines[4]
    if cols[:2] != ["Frame", "Sub Frame"]:
        raise MocapError(f"{path}: line 4: expected 'Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ,...'")
    objects: list[tuple[str, int, float, float]] = []
    for start in range(2, len(cols) - 5, 6):
        name = _object_name(names_row[start]) if start < len(names_row) else ""
        if not name:
            raise MocapError(f"{path}: line 3: no object name above column {start + 1}")
        if cols[start : start + 6] != ["RX", "RY", "RZ", "TX", "TY", "TZ"]:
            raise MocapError(f"{path}: line 4: object {name!r}: expected RX,RY,RZ,TX,TY,TZ")
        rot_unit = units[start].strip() if start < len(units) else "rad"
        len_unit = units[start + 3].strip() if start + 3 < len(units) else "mm"
        if rot_unit not in _ANGLE or len_unit not in _LENGTH:
            raise MocapError(
                f"{path}: line 5: object {name!r}: unknown units {rot_unit!r}/{len_unit!r}; "
                f"allowed: rad, deg / mm, m"
            )
        objects.append((name, start, _ANGLE[rot_unit], _LENGTH[len_unit]))
    if not objects:
        raise MocapError(f"{path}: no objects in the header")
    width = 2 + 6 * len(objects)
    data = [row for row in lines[5:] if any(c.strip() for c in row)]
    frames: list[int] = []
    for lineno, row in enumerate(data, start=6):
        if len(row) < width:
            obj = objects[max(0, (len(row) - 2) // 6)][0] if len(row) > 2 else objects[0][0]
            raise MocapError(
                f"{path}: line {lineno}: object {obj!r}: row has {len(row)} of {width} "
                f"columns (truncated file?)"
            )
        try:
            frame = int(row[0])
        except ValueError as err:
            raise MocapError(f"{path}: line {lineno}: bad frame number {row[0]!r}") from err
        if frames and not frames[-1] < frame <= frames[0] + MAX_FRAMES:
            raise MocapError(
                f"{path}: line {lineno}: frame number {frame} after {frames[-1]}; expected "
                f"increasing frame numbers (at most {MAX_FRAMES} frames)"
            )
        frames.append(frame)
    first = frames[0] if frames else 1
    n = (frames[-1] - first + 1) if frames else 0
    poses = {name: np.full((n, 7), np.nan) for name, *_ in objects}
    for lineno, (frame, row) in enumerate(zip(frames, data), start=6):
        k = frame - first
        for name, start, ang, length in objects:
            cells = row[start : start + 6]
            if all(not c.strip() for c in cells):
                continue
            try:
                vals = np.array([float(c) for c in cells])
            except ValueError as err:
                raise MocapError(
                    f"{path}: line {lineno}: object {name!r}: unreadable number in {cells}"
                ) from err
            if np.isnan(vals).any():  # written as "nan" instead of empty cells: not seen
                continue
            if not np.isfinite(vals).all():
                raise MocapError(
                    f"{path}: line {lineno}: object {name!r}: infinite value in {cells}"
                )
            poses[name][k, :3] = vals[3:] * length
            poses[name][k, 3:] = Rotation.from_rotvec(vals[:3] * ang).as_quat()
    return MocapSession(str(path), rate, poses, {"format": "vicon_tracker_csv"})


def write_vicon_csv(path: str | Path, session: MocapSession) -> Path:
    """Write ``session`` as a Tracker CSV export (rad, mm; empty cells where not seen)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = session.objects
    header3 = ["", ""]
    cols = ["Frame", "Sub Frame"]
    units = ["", ""]
    for name in names:
        header3 += [f"Global Angle {name}:{name}", "", "", "", "", ""]
        cols += ["RX", "RY", "RZ", "TX", "TY", "TZ"]
        units += ["rad"] * 3 + ["mm"] * 3
    rotvecs = {}
    for name in names:
        arr = session.poses[name]
        seen = ~np.isnan(arr).any(axis=1)
        rv = np.full((len(arr), 3), np.nan)
        if seen.any():
            rv[seen] = Rotation.from_quat(arr[seen, 3:]).as_rotvec()
        rotvecs[name] = rv
    with path.open("w", newline="") as stream:
        w = csv.writer(stream)
        w.writerow(["Objects"])
        w.writerow([repr(float(session.rate_hz))])
        w.writerow(header3)
        w.writerow(cols)
        w.writerow(units)
        for k in range(len(session)):
            row: list[str] = [str(k + 1), "0"]
            for name in names:
                p = session.poses[name][k]
                if np.isnan(p).any():
                    row += [""] * 6
                else:
                    row += [repr(float(v)) for v in rotvecs[name][k]]
                    row += [repr(float(v) * 1000.0) for v in p[:3]]
            w.writerow(row)
    return path
