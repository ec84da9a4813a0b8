"""Mocap sessions from C3D marker recordings, through a mapping file (docs/mocap_import.md).

A C3D file holds 3-D points (markers) per frame, with a residual per sample (negative:
the marker was not reconstructed). The mapping names, per tracked object, either

* ``{marker: M}``: the object is at marker M; a single marker has no orientation, so the
  object's orientation is the identity (aligned with the world) in every frame it is seen;
* ``{origin: O, x_toward: X, plane: P}``: a frame built from three markers: position O,
  x axis from O toward X, z axis normal to the plane of O, X and P (``x × (P - O)``), so
  P lies on the positive-y side of the x-y plane; y = z × x. Adding ``marker: M`` puts the
  position at M instead of O (a marker on the joint, a triad on the segment).

An object is not seen (NaN row) in a frame where one of its markers is missing (residual
< 0, or a NaN coordinate) or its three markers are (nearly) collinear. Positions are
converted to metres by the file's ``POINT:UNITS`` and then to the session axes. The frame
rate is the file's ``POINT:RATE``.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError, did_you_mean
from hal.mocap.bvh_io import _check_rate
from hal.mocap.mapping import UNITS, MocapMapping
from hal.mocap.session import MAX_FRAMES, FloatArray, MocapSession
from hal.pose import align_hemisphere

logger = logging.getLogger(__name__)

#: three markers closer to a line than this (sine of the angle at the origin) make no frame
COLLINEAR_SINE = 1e-6


def read_c3d_session(path: Path, mapping: MocapMapping) -> MocapSession:
    """Read a C3D file as a mocap session, as ``mapping`` (``source: c3d``) says.

    Args:
        path: the ``.c3d`` file.
        mapping: per tracked object its markers (see the module docstring), and the axes.
            ``units`` is the file's ``POINT:UNITS``; the mapping's ``units``, if given,
            must agree (it is used only when the file does not say). ``rate_hz``, if
            given, must be the file's rate.

    Returns:
        The session at the file's rate; metadata ``{"format": "c3d", "point_units": ...,
        "mapping": ...}``.

    Raises:
        MocapError: not a readable C3D file; a marker that is not in the file (the labels are
            listed); units that disagree; a ``rate_hz`` that is not the file's.
    """
    import c3d

    path = Path(path)
    if mapping.source != "c3d":
        raise MocapError(
            f"{path}: a C3D file needs a mapping with source c3d, not {mapping.source}"
        )
    if not path.is_file():
        raise MocapError(f"{path}: C3D file not found")
    try:
        with path.open("rb") as stream, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # c3d warns about odd but readable headers
            reader = c3d.Reader(stream)
            labels = [str(s).strip() for s in reader.point_labels]
            rate = float(reader.point_rate)
            file_units = _units_param(reader)
            if reader.frame_count > MAX_FRAMES:
                raise MocapError(f"{path}: {reader.frame_count} frames; at most {MAX_FRAMES}")
            points = np.array(
                [p[:, :4] for _, p, _ in reader.read_frames(copy=True, check_nan=True)],
                dtype=float,
            ).reshape(-1, len(labels), 4)
    except MocapError:
        raise
    except Exception as err:  # the c3d package raises ValueError, struct.error, ...
        raise MocapError(f"{path}: not a readable C3D file: {err}") from err
    if points.shape[0] == 0:
        raise MocapError(f"{path}: no frames")
    for name, spec in mapping.objects.items():
        for marker in spec.markers():
            if marker not in labels:
                raise MocapError(
                    f"{path}: object {name!r} ({mapping.where('objects', name)}): marker "
                    f"{marker!r} is not in the file; markers: {', '.join(labels)}"
                    f"{did_you_mean(marker, labels)}"
                )
    scale = _scale(path, mapping, file_units)
    _check_rate(path, mapping, rate)
    xyz = points[:, :, :3] * scale
    xyz[points[:, :, 3] < 0] = np.nan  # not reconstructed
    a = mapping.axes.matrix()
    poses = {}
    for name, spec in mapping.objects.items():
        at = {m: xyz[:, labels.index(m)] for m in spec.markers()}
        if spec.origin is None:
            pose = np.full((xyz.shape[0], 7), np.nan)
            pose[:, :3] = at[str(spec.marker)]
            pose[:, 3:] = (0.0, 0.0, 0.0, 1.0)
        else:
            pose = marker_frame(
                at[spec.origin],
                at[str(spec.x_toward)],
                at[str(spec.plane)],
                at[spec.marker] if spec.marker is not None else None,
            )
        pose[:, :3] = pose[:, :3] @ a.T
        r = a @ Rotation.from_quat(np.nan_to_num(pose[:, 3:], nan=1.0)).as_matrix() @ a.T
        seen = ~np.isnan(pose).any(axis=1)
        pose[:, 3:] = np.where(seen[:, None], Rotation.from_matrix(r).as_quat(), np.nan)
        # q and -q are one rotation, but the filters compare elements: no sign flips
        pose[seen, 3:] = align_hemisphere(pose[seen, 3:])
        poses[name] = pose
    metadata: dict[str, object] = {
        "format": "c3d",
        "point_units": file_units,
        "mapping": mapping.to_dict(),
    }
    return MocapSession(str(path), rate, poses, metadata)


def marker_frame(
    origin: FloatArray, x_toward: FloatArray, plane: FloatArray, at: FloatArray | None = None
) -> FloatArray:
    """(T, 7) poses of the frame of three markers (module docstring); NaN rows where a
    marker is missing or the three are collinear.

    Args:
        origin, x_toward, plane: (T, 3) marker positions.
        at: (T, 3) position of the pose (default: ``origin``).
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        x = x_toward - origin
        x_len = np.linalg.norm(x, axis=1, keepdims=True)
        x = x / x_len
        v = plane - origin
        z = np.cross(x, v)
        z_len = np.linalg.norm(z, axis=1, keepdims=True)
        bad = (z_len[:, 0] <= COLLINEAR_SINE * np.linalg.norm(v, axis=1)) | (x_len[:, 0] == 0)
        z = z / z_len
        y = np.cross(z, x)
    bad |= np.isnan(np.hstack([origin, x_toward, plane])).any(axis=1)
    out = np.full((origin.shape[0], 7), np.nan)
    good = ~bad
    if good.any():
        r = np.stack([x[good], y[good], z[good]], axis=2)  # columns: the frame's axes
        out[good, 3:] = Rotation.from_matrix(r).as_quat()
        out[good, :3] = (origin if at is None else at)[good]
    return out


def _units_param(reader: object) -> str | None:
    """POINT:UNITS as written (stripped), or None when the file has none."""
    param = reader.get("POINT:UNITS")  # type: ignore[attr-defined]
    if param is None:
        return None
    try:
        return str(param.string_value).strip() or None
    except Exception:  # a non-string parameter: treated as absent
        return None


def _scale(path: Path, mapping: MocapMapping, file_units: str | None) -> float:
    """Metres per point unit: the file's POINT:UNITS, else the mapping's ``units``."""
    given = "units" in mapping.model_fields_set
    if file_units is None:
        if not given:
            raise MocapError(
                f"{path}: the file has no POINT:UNITS; give units in the mapping "
                f"({', '.join(UNITS)})"
            )
        return mapping.scale
    if file_units not in UNITS:
        raise MocapError(
            f"{path}: POINT:UNITS {file_units!r} is not a known unit; known: {', '.join(UNITS)}"
        )
    if given and mapping.units != file_units:
        raise MocapError(
            f"{path}: {mapping.where('units')}: units {mapping.units} but the file's "
            f"POINT:UNITS is {file_units}; remove units from the mapping (the file's is used)"
        )
    return UNITS[file_units]
