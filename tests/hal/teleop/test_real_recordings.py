"""Both teleoperation modes on real CMU recordings (BVH, tests/data/mocap/cmu), with an
explicit calibration from the skeleton: no joint-limit violation, no stall longer than
0.5 s while the target is reachable (judged by this test's own IK, not by the system's
bookkeeping), the robot within 1 cm of its saturated target on >= 90 % of the ticks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.diff_ik import solve_ik
from hal.mocap import read_session
from hal.mocap.replay import ReplaySource
from hal.mocap.session import MocapSession
from hal.pose import from_pose7, relative_pose, rotation_angle
from hal.sim.operator.scene import pour_world
from hal.sim.sim_baxter import SimBaxter
from hal.teleop.calibration import Calibration
from hal.teleop.teach import teach

DATA = Path(__file__).resolve().parents[2] / "data" / "mocap" / "cmu"
RECORDINGS = [("05_12_cc.bvh", "cc_base_bvh"), ("05_18_cc.bvh", "cc_base_bvh")]
PERIOD = 0.02


def skeleton_calibration(session: MocapSession) -> Calibration:
    """The skeleton's own shoulder joint centres (body frame, mean over the recording) and
    arm lengths (shoulder-elbow plus elbow-wrist), as an explicit calibration."""
    body = session.object("body")
    shoulders, lengths = {}, {}
    for side in ("left", "right"):
        S, E, W = (
            relative_pose(body, session.object(f"{part}_{side}"))[:, :3]
            for part in ("shoulder", "elbow", "wrist")
        )
        shoulders[side] = S.mean(axis=0).tolist()
        lengths[side] = float(
            np.mean(np.linalg.norm(E - S, axis=1) + np.linalg.norm(W - E, axis=1))
        )
    return Calibration.explicit(shoulders, lengths, source=session.source)


def longest_run(flags: list[bool]) -> int:
    best = run = 0
    for flag in flags:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("mode", ["cartesian", "joint_mapping"])
@pytest.mark.parametrize(("name", "mapping"), RECORDINGS)
def test_a_real_recording_is_followed_without_stall_or_limit(
    name: str, mapping: str, mode: str, arm: str
) -> None:
    path = DATA / name
    if not path.is_file():
        pytest.skip(f"{path} not in this checkout")
    session = read_session(str(path), mapping)
    robot = SimBaxter(scene=pour_world().draw(None))
    configurations: list[np.ndarray] = []
    res = teach(
        robot,
        skeleton_calibration(session),
        ReplaySource(session),
        arm=arm,
        mode=mode,
        on_step=lambda: configurations.append(robot.q.copy()),
    )
    d = res.demonstration
    assert d.target is not None and d.desired is not None
    n = len(d)
    after_tick = np.array(configurations[-2 * n :][1::2])  # the robot after each tick
    a = robot.arm(arm)
    assert np.all(d.q >= a.lower) and np.all(d.q <= a.upper)
    within = np.linalg.norm(d.position - d.target[:, :3], axis=1) <= 0.01
    assert within.mean() >= 0.9
    # a stall: not moving, not at the operator's target, which this IK (from where the
    # arm is, collision-checked with the rest of the robot where it was) reaches
    assert robot.collisions is not None
    idx = np.array([robot.model.joints[robot.model.getJointId(j)].idx_q for j in a.joint_names])
    stalled = []
    for k in range(n):
        goal = from_pose7(d.desired[k])
        q, _ = solve_ik(a, goal, d.q[k], iterations=100)
        reached = a.forward_kinematics(None, q)
        full = after_tick[k].copy()
        full[idx] = q
        reachable = (
            np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < 0.01
            and rotation_angle(reached[:3, :3], goal[:3, :3]) < np.radians(5.0)
            and not robot.collisions.in_collision(full)
        )
        at = np.linalg.norm(d.position[k] - goal[:3, 3]) < 0.01
        moving = k > 0 and np.linalg.norm(d.position[k] - d.position[k - 1]) / PERIOD > 0.005
        stalled.append(bool(reachable and not at and not moving))
    assert longest_run(stalled) * PERIOD <= 0.5
    report = res.report
    assert report is not None and report.arm(arm).refusals == 0
