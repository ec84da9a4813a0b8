"""The liquid model on the pour job's motion: what is poured and spilled, and what it costs.

    python benchmarks/liquid_replay.py [--seeds 0:10,101,123,150,177,200] [--logs A.mcap ...]

Prints one JSON object. The motion is synthetic and resembles the pour job's logged one
(``run-task tasks/pour.yaml``): the glass upright (radius 4.5 cm, height 10 cm, empty,
300 ml), the bottle (3.5 cm, 22 cm, 200 ml of 250) brought in 3 s, upright, until the
gripper holding it 3 cm above its middle is 10 cm behind (-y) and 10 cm above the glass
rim, then turned about the gripper's horizontal axis toward the glass: a minimum-jerk rise
to 100.8 deg in 2.34 s, back to 90.1 deg in 0.74 s (within 2.6 deg of the logged tilt),
held 3 s; 100 Hz steps.

``nominal``: that motion. ``seeds``: per seed, the motion perturbed within the pour
state's tolerances (the gripper anywhere within 1 cm, uniform in the ball; the pour
direction +-3 deg about the vertical), the tilt +-10 % faster or slower and its peak
+-5 deg, drawn from
``numpy.random.default_rng(seed)``. ``bad``: the nominal motion offset 3 cm sideways (x)
or along the pour (+-y), the tilt 2x and 3x faster, and the bottle's pose jittered
(white noise on every step: 0.5 mm and 0.5 deg, then 1 mm and 1 deg). Each entry gives
``poured_ml`` (received by the glass), ``spilled_ml``, ``left_ml`` (in the bottle) and
``peak_ml_s`` (the bottle's largest outflow). ``update_us``: the median time of one
:meth:`LiquidModel.update` of the nominal run (both vessels), when nothing flows
(``idle``) and while the bottle pours (``pouring``).

``--logs``: also replay MCAP logs of the pour job (``run-task ... --log FILE``): the
bottle's and glass's poses from ``/world/objects`` (20 Hz, pose7), interpolated to 100 Hz
(cubic position, rotation spline), in ``logs``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hal.sim.liquid import LiquidModel, LiquidParams, Vessel

DT = 0.01
BOTTLE = dict(radius=0.035, height=0.22, capacity_ml=250.0, volume_ml=200.0)
GLASS = dict(radius=0.045, height=0.10, capacity_ml=300.0, volume_ml=0.0)
GRASP_ALONG = 0.03  # m, the gripper above the bottle's middle
GRIP_FROM_RIM = np.array([0.0, -0.10, 0.10])  # m, the gripper from the glass rim's centre
GLASS_CENTRE = np.array([0.78, 0.08, 0.05])

Poses = list[dict[str, NDArray[np.float64]]]


def _min_jerk(s: NDArray[np.float64]) -> NDArray[np.float64]:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def synthetic_pour(
    grip_offset: NDArray[np.float64] | None = None,
    yaw_deg: float = 0.0,
    speed: float = 1.0,
    peak_deg: float = 100.8,
    jitter: tuple[float, float] = (0.0, 0.0),
    seed: int = 0,
) -> Poses:
    """Poses of bottle and glass at 100 Hz: approach (3 s), settle (1 s), tilt, hold (3 s).

    ``grip_offset``: (3,) m added to the gripper's pour position; ``yaw_deg``: the pour
    direction turned about the vertical; ``speed``: the tilt ``speed`` x faster;
    ``jitter``: white noise (m, deg) added to the bottle's pose at every step (``seed``)."""
    glass = np.eye(4)
    glass[:3, 3] = GLASS_CENTRE
    rim = GLASS_CENTRE + [0.0, 0.0, GLASS["height"] / 2]
    yaw = Rotation.from_euler("z", yaw_deg, degrees=True)
    grip = rim + yaw.apply(GRIP_FROM_RIM) + (0.0 if grip_offset is None else grip_offset)
    start = grip + [-0.10, -0.35, -0.10]
    t_up, t_down = 2.34 / speed, 0.74 / speed
    t = np.arange(0.0, 4.0 + t_up + t_down + 3.0, DT)
    place = start + (grip - start) * _min_jerk(t / 3.0)[:, None]
    tau = t - 4.0
    tilt = np.radians(
        peak_deg * _min_jerk(tau / t_up) + (90.1 - peak_deg) * _min_jerk((tau - t_up) / t_down)
    )
    turns = yaw * Rotation.from_rotvec(np.outer(-tilt, [1.0, 0.0, 0.0]))  # axis tips to +y
    rng = np.random.default_rng(seed)
    if jitter[1] > 0.0:
        turns = turns * Rotation.from_rotvec(rng.normal(0.0, math.radians(jitter[1]), (len(t), 3)))
    R = turns.as_matrix()
    centres = place - GRASP_ALONG * R[:, :, 2] + rng.normal(0.0, jitter[0], (len(t), 3))
    poses = []
    for k in range(len(t)):
        bottle = np.eye(4)
        bottle[:3, :3] = R[k]
        bottle[:3, 3] = centres[k]
        poses.append({"bottle": bottle, "glass": glass})
    return poses


def faster_tilt(poses: Poses, factor: float) -> Poses:
    """The same motion with everything after the approach ``factor`` x faster."""
    k0 = round(4.0 / DT)
    index = [
        k if k < k0 else min(k0 + round((k - k0) * factor), len(poses) - 1)
        for k in range(len(poses))
    ]
    return [poses[k] for k in index]


def offset(poses: Poses, delta: tuple[float, float, float]) -> Poses:
    """The bottle moved by ``delta`` (m) all along."""
    moved = []
    for step in poses:
        bottle = step["bottle"].copy()
        bottle[:3, 3] += delta
        moved.append({"bottle": bottle, "glass": step["glass"]})
    return moved


def replay(
    poses: Poses, params: LiquidParams | None = None
) -> tuple[dict[str, float], list[float], list[bool]]:
    """Run the model over ``poses``: figures, the time of each update [s], and whether the
    bottle poured in it."""
    model = LiquidModel(
        [Vessel("bottle", **BOTTLE), Vessel("glass", **GLASS)], params or LiquidParams()
    )
    clock = time.perf_counter
    times, pouring = [], []
    peak = 0.0
    for step in poses:
        t0 = clock()
        model.update(DT, step)
        times.append(clock() - t0)
        rate = model.flow_rate("bottle")
        pouring.append(rate > 0.0)
        peak = max(peak, rate)
    figures = {
        "poured_ml": round(model.received("glass"), 2),
        "spilled_ml": round(model.spilled_ml, 2),
        "left_ml": round(model.volume("bottle"), 2),
        "peak_ml_s": round(peak, 1),
    }
    return figures, times, pouring


def logged_poses(path: Path) -> Poses:
    """Bottle and glass poses of a pour-job log, interpolated to 100 Hz."""
    from mcap.reader import make_reader
    from scipy.interpolate import CubicSpline
    from scipy.spatial.transform import RotationSpline

    t: list[float] = []
    pose7: dict[str, list[list[float]]] = {"bottle": [], "glass": []}
    with path.open("rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/world/objects"]):
            data = json.loads(message.data)
            t.append(data["t"])
            for name in pose7:
                pose7[name].append(data["objects"][name]["pose"])
    times = np.asarray(t)
    grid = np.arange(times[0], times[-1] + 1e-9, DT)
    tracks = {}
    for name, values in pose7.items():
        p = np.asarray(values)
        T = np.repeat(np.eye(4)[None], len(grid), axis=0)
        T[:, :3, :3] = RotationSpline(times, Rotation.from_quat(p[:, 3:]))(grid).as_matrix()
        T[:, :3, 3] = CubicSpline(times, p[:, :3])(grid)
        tracks[name] = T
    return [{name: T[k] for name, T in tracks.items()} for k in range(len(grid))]


def _seeds(text: str) -> Iterator[int]:
    for part in text.split(","):
        if ":" in part:
            a, b = part.split(":")
            yield from range(int(a), int(b))
        elif part:
            yield int(part)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0:10,101,123,150,177,200")
    parser.add_argument("--logs", nargs="*", type=Path, default=[])
    args = parser.parse_args()
    nominal, times, pouring = replay(synthetic_pour())
    seeds = []
    for seed in _seeds(args.seeds):
        rng = np.random.default_rng(seed)
        direction = rng.normal(size=3)
        grip = direction / np.linalg.norm(direction) * 0.01 * rng.uniform() ** (1 / 3)
        figures, _, _ = replay(
            synthetic_pour(
                grip_offset=grip,
                yaw_deg=float(rng.uniform(-3.0, 3.0)),
                speed=float(rng.uniform(0.9, 1.1)),
                peak_deg=100.8 + float(rng.uniform(-5.0, 5.0)),
            )
        )
        seeds.append({"seed": seed, **figures})
    base = synthetic_pour()
    bad = {
        "offset_x_3cm": replay(offset(base, (0.03, 0.0, 0.0)))[0],
        "offset_y_plus_3cm": replay(offset(base, (0.0, 0.03, 0.0)))[0],
        "offset_y_minus_3cm": replay(offset(base, (0.0, -0.03, 0.0)))[0],
        "tilt_2x_faster": replay(faster_tilt(base, 2.0))[0],
        "tilt_3x_faster": replay(faster_tilt(base, 3.0))[0],
        "jitter_0.5mm_0.5deg": replay(synthetic_pour(jitter=(0.0005, 0.5)))[0],
        "jitter_1mm_1deg": replay(synthetic_pour(jitter=(0.001, 1.0)))[0],
    }
    logs = [{"log": str(path), **replay(logged_poses(path))[0]} for path in args.logs]
    us = np.asarray(times) * 1e6
    flowing = np.asarray(pouring)
    result = {
        "params": LiquidParams().__dict__,
        "nominal": nominal,
        "seeds": seeds,
        "bad": bad,
        "update_us": {
            "idle_median": round(float(np.median(us[~flowing])), 2),
            "pouring_median": round(float(np.median(us[flowing])), 2),
            "pouring_steps": int(flowing.sum()),
            "steps": len(us),
        },
    }
    if logs:
        result["logs"] = logs
    print(json.dumps(result))


if __name__ == "__main__":
    main()
