"""Synthetic demonstrations of the pour job's three skills (minimum-jerk pose paths).

Stand-ins for teleoperated recordings in tests and benchmarks: each demonstration goes
from a start pose to a goal pose of the nominal world (METHOD §9), both jittered with a
seeded generator, along a minimum-jerk path (position) and a slerp with the same timing
(orientation), sampled at 50 Hz and written with :func:`hal.demonstration.write_demonstration`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hal.arm import BAXTER_JOINTS
from hal.demonstration import Demonstration, write_demonstration
from hal.pose import align_hemisphere, matrix_to_quat_s
from orchestrator.goals import FloatArray, axis_rotation

#: nominal poses (m; rotation as gripper axes in the base frame), METHOD §9 geometry.
GRASP_R = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
RIGHT_START = np.array([0.62, -0.45, 0.12])
BOTTLE_GRASP = np.array([0.75, -0.40, -0.06])
GLASS_GOAL = np.array([0.78, -0.02, 0.20])
SKILLS = ("grasp_bottle", "reach_glass", "pour")


def min_jerk_demo(
    p0: FloatArray,
    R0: FloatArray,
    p1: FloatArray,
    R1: FloatArray,
    duration: float,
    rate_hz: float = 50.0,
    noise_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Demonstration:
    """A minimum-jerk demonstration from pose ``(p0, R0)`` to ``(p1, R1)`` in ``duration`` s.

    ``noise_m``: standard deviation of white position noise [m] (teleoperation jitter).
    """
    n = round(duration * rate_hz) + 1
    t = np.linspace(0.0, duration, n)
    tau = t / duration
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    pos = p0 + s[:, None] * (p1 - p0)
    if noise_m > 0.0 and rng is not None:
        pos = pos + rng.normal(0.0, noise_m, pos.shape)
    start = matrix_to_quat_s(R0)
    ends = Rotation.from_matrix(np.stack([R0, R1]))
    ori = align_hemisphere(Slerp([0.0, 1.0], ends)(s).as_quat(), start)  # xyzw, continuous
    lin = np.vstack([np.zeros(3), np.diff(pos, axis=0) * rate_hz])
    ang = np.zeros((n, 3))
    names = [f"right_{j}" for j in BAXTER_JOINTS]
    zeros = np.zeros((n, 7))
    return Demonstration(t, pos, ori, lin, ang, names, zeros, zeros.copy())


def skill_endpoints(
    skill: str, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Jittered start and goal ``(p0, R0, p1, R1)`` of one demonstration of ``skill``."""
    j = rng.uniform(-1.0, 1.0, 6)
    if skill == "grasp_bottle":
        p0 = RIGHT_START + 0.03 * j[:3]
        p1 = BOTTLE_GRASP + np.array([0.08 * j[3], 0.08 * j[4], 0.0])
        return p0, GRASP_R, p1, GRASP_R
    if skill == "reach_glass":
        p0 = BOTTLE_GRASP + np.array([0.08 * j[0], 0.08 * j[1], 0.0])
        p1 = GLASS_GOAL + 0.04 * j[3:]
        return p0, GRASP_R, p1, GRASP_R
    p = GLASS_GOAL + 0.04 * j[:3]
    return p, GRASP_R, p, GRASP_R @ axis_rotation("z", -90.0)


def write_skill_demos(
    folder: str | Path, skill: str, n: int = 14, seed: int = 0, noise_m: float = 0.0005
) -> list[Path]:
    """Write ``n`` demonstrations of ``skill`` to ``folder/<skill>_NN.mcap``."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p0, R0, p1, R1 = skill_endpoints(skill, rng)
        duration = float(rng.uniform(1.8, 2.4))
        demo = min_jerk_demo(p0, R0, p1, R1, duration, noise_m=noise_m, rng=rng)
        demo.metadata.update({"task": skill, "arm": "right", "mode": "synthetic", "index": i})
        out.append(write_demonstration(Path(folder) / f"{skill}_{i:02d}.mcap", demo))
    return out


def write_pour_demos(root: str | Path, n: int = 14, seed: int = 0) -> dict[str, list[Path]]:
    """Demonstrations of the three pour skills under ``root/<skill>/``."""
    return {
        skill: write_skill_demos(Path(root) / skill, skill, n, seed + k)
        for k, skill in enumerate(SKILLS)
    }
