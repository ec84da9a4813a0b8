"""Teleoperation that keeps going: out of reach, into the table, across the other arm, a
first pose in a collision; both modes, through the teaching pipeline on scripted operators."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.events import Event, EventKind
from hal.mocap.replay import ReplaySource
from hal.mocap.session import MocapSession
from hal.pose import from_pose7, to_pose7_s
from hal.sim.operator.scene import pour_world
from hal.sim.sim_baxter import SimBaxter, SimBaxterConfig
from hal.teleop.body_frame import elbow_object, wrist_object
from hal.teleop.calibration import Calibration
from hal.teleop.cartesian import CartesianConfig, CartesianTeleop
from hal.teleop.saturation import ArmSaturation, SaturationConfig
from hal.teleop.teach import TeachResult, teach

RATE = 100.0
TABLE_TOP = -0.2  # m, the pour world's table (centre z -0.225, 0.05 thick)
CAL = Calibration.explicit(
    {"left": [-0.18, 0.0, 0.2], "right": [0.18, 0.0, 0.2]}, {"left": 0.6, "right": 0.6}
)
BIG = {s: ((-3.0, 3.0), (-3.0, 3.0), (-3.0, 3.0)) for s in ("left", "right")}


FREE = np.array([0.3, -0.3, 0.0, 0.5, 0.0])  # joint mapping: the gripper above the table
IN_TABLE = np.array([0.3, 0.4, 0.0, 0.5, 0.0])  # the wrist in the table


def robot(q_right: np.ndarray | None = None) -> SimBaxter:
    config = SimBaxterConfig() if q_right is None else SimBaxterConfig(q_right=q_right.tolist())
    return SimBaxter(config, scene=pour_world().draw(None))


def _pose7(p: np.ndarray, R: np.ndarray) -> list[float]:
    return [*map(float, p), *map(float, Rotation.from_matrix(R).as_quat())]


def cartesian_session(grippers: Callable[[float], np.ndarray], duration: float) -> MocapSession:
    """Wrist poses putting the right gripper at ``grippers(t)`` (3,) m, its orientation
    and the left arm as they start."""
    rob = robot()
    mapper = CartesianTeleop(rob, CAL)
    start = {s: rob.arm(s).forward_kinematics() for s in ("left", "right")}
    times = np.arange(int(duration * RATE)) / RATE
    poses: dict[str, list[list[float]]] = {"body": []}
    for side in ("left", "right"):
        poses[elbow_object(side)] = []
        poses[wrist_object(side)] = []
    for t in times:
        poses["body"].append([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        for side in ("left", "right"):
            G = start[side].copy()
            if side == "right":
                G[:3, 3] = grippers(float(t))
            p, R = mapper.wrist_for(side, G)
            poses[wrist_object(side)].append(_pose7(p, R))
            poses[elbow_object(side)].append(_pose7(p + np.array([0.0, 0.0, 0.3]), R))
    return MocapSession("scripted", RATE, {k: np.array(v) for k, v in poses.items()})


def joint_session(joints: Callable[[float], np.ndarray], duration: float) -> MocapSession:
    """Elbow and wrist poses whose joint mapping (default intervals: the identity) is the
    right arm's ``joints(t)`` (5,) rad (S0, S1, E0, E1, W0); the left arm held."""
    times = np.arange(int(duration * RATE)) / RATE
    left = np.array([-0.3, -0.3, 0.0, 0.5, 0.0])
    poses: dict[str, list[list[float]]] = {"body": []}
    for side in ("left", "right"):
        poses[elbow_object(side)] = []
        poses[wrist_object(side)] = []
    for t in times:
        poses["body"].append([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        for side, q in (("left", left), ("right", joints(float(t)))):
            Re = Rotation.from_euler("ZXY", q[:3]).as_matrix()
            Rw = Re @ Rotation.from_euler("XZY", [q[3], q[4], 0.0]).as_matrix()
            x = 0.18 if side == "right" else -0.18
            poses[elbow_object(side)].append(_pose7(np.array([x, 0.0, -0.1]), Re))
            poses[wrist_object(side)].append(_pose7(np.array([x, 0.0, -0.35]), Rw))
    return MocapSession("scripted", RATE, {k: np.array(v) for k, v in poses.items()})


class Watch:
    """Robot-side facts of a run: a collision at any step, the refusals."""

    def __init__(self, rob: SimBaxter) -> None:
        self.robot = rob
        self.collided = False
        self.refusals: list[Event] = []
        rob.events.subscribe(self._event)

    def _event(self, event: Event) -> None:
        if event.kind is EventKind.COLLISION_REFUSED:
            self.refusals.append(event)

    def step(self) -> None:
        assert self.robot.collisions is not None
        self.collided = self.collided or self.robot.collisions.in_collision(self.robot.q)


def run(
    session: MocapSession, mode: str, config: CartesianConfig | None = None
) -> tuple[TeachResult, Watch]:
    rob = robot(np.concatenate([FREE, [0.0, 0.0]]) if mode == "joint_mapping" else None)
    watch = Watch(rob)
    res = teach(
        rob,
        CAL,
        ReplaySource(session),
        mode=mode,
        config=config,
        on_step=watch.step,  # type: ignore[arg-type]
    )
    return res, watch


def between(t0: float, t1: float, f0: np.ndarray, f1: np.ndarray) -> Callable[[float], np.ndarray]:
    """Smooth (cosine) f0 -> f1 over [t0, t1], f1 -> f0 over [t1 + 1, t1 + 1 + (t1 - t0)]."""

    def f(t: float) -> np.ndarray:
        d = t1 - t0
        if t < t0:
            s = 0.0
        elif t < t1:
            s = 0.5 - 0.5 * math.cos(math.pi * (t - t0) / d)
        elif t < t1 + 1.0:
            s = 1.0
        elif t < t1 + 1.0 + d:
            s = 0.5 + 0.5 * math.cos(math.pi * (t - t1 - 1.0) / d)
        else:
            s = 0.0
        return f0 + s * (f1 - f0)

    return f


def _kinds(res: TeachResult) -> np.ndarray:
    assert res.demonstration.saturation is not None
    return np.array(res.demonstration.saturation)


def _tracking_error(res: TeachResult) -> np.ndarray:
    d = res.demonstration
    assert d.target is not None
    return np.linalg.norm(d.position - d.target[:, :3], axis=1)


#: s, the scripted operators of the resumption tests: out (0.5-2 s), held (1 s), back to
#: the arm's start pose (by 4.5 s; the rate-limited target by 4.8 s), held to the end. The
#: arm needs more than a second to get back: when the target is reachable again (a
#: collision-free IK solution: 3.5 s from the table, 4.1 s from the stretched arm), every
#: configuration reaching the start pose is still 1.2 s (from the table) or 1.4 s (the
#: stretched elbow 2 rad from bent) away at the joint velocity limits. Tracking from 4.5 s
#: on (the last second of a 5.5 s recording) is beyond the robot; it tracks from 6.0 s and
#: 5.6 s (the tests ask for the last second, from 6.5 s).
RESUMPTION = 7.5


def _out_of_reach(duration: float = 5.5) -> tuple[TeachResult, Watch, np.ndarray]:
    start = robot().arm("right").forward_kinematics()[:3, 3]
    far = start + np.array([1.2, -0.4, 0.25])  # 1.3 m out: beyond the arm
    res, watch = run(
        cartesian_session(between(0.5, 2.0, start, far), duration),
        "cartesian",
        CartesianConfig(workspace=BIG),
    )
    return res, watch, start


def _within_velocity_limits(res: TeachResult) -> bool:
    """Whether every joint of the right arm moved within its velocity limit every tick."""
    limit = robot().arm("right").velocity_limit * CartesianConfig().period
    return bool(np.all(np.abs(np.diff(res.demonstration.q, axis=0)) <= limit + 1e-9))


def test_a_target_out_of_reach_saturates_at_the_boundary() -> None:
    res, watch, start = _out_of_reach()
    d = res.demonstration
    kinds = _kinds(res)
    assert d.target is not None and d.desired is not None
    out = np.linalg.norm(d.desired[:, :3] - d.target[:, :3], axis=1) > 0.05
    assert out.sum() > 40  # the far part is out of reach ...
    assert "none" not in set(kinds[out])  # ... and saturated (the arm's reach, mostly)
    assert np.mean(kinds[out] == "reach") > 0.5
    # at the boundary: the arm stretched toward the target, 1 cm from its saturated target
    assert np.linalg.norm(d.position - start, axis=1).max() > 0.6
    assert np.mean(_tracking_error(res)[out] < 0.01) > 0.9
    arm = robot().arm("right")
    assert np.all(d.q >= arm.lower) and np.all(d.q <= arm.upper)
    assert not watch.refusals and not watch.collided
    report = res.report
    assert report is not None and report.arm("right").saturated_reach_s > 0.8


def test_a_target_out_of_reach_is_tracked_again_once_reachable() -> None:
    """Back within reach, the stretched arm (in the singularity's local minimum, its
    orientation off) catches up at its joint velocity limits (the re-solved IK), not at
    the target's speed limit, which would never close the gap."""
    res, watch, _ = _out_of_reach(RESUMPTION)
    d = res.demonstration
    assert d.desired is not None
    assert set(_kinds(res)[-50:]) == {"none"}
    assert np.linalg.norm(d.position[-1] - d.desired[-1, :3]) < 0.01
    assert _within_velocity_limits(res)
    assert not watch.refusals and not watch.collided


def test_a_target_into_the_table_stops_at_the_last_safe_pose_and_resumes() -> None:
    """Resting on the table the arm ends wedged (links at contact, a joint at its limit,
    the straight way to the returning target blocked): it backs off the way it came in
    by until a free way opens, then catches up."""
    start = robot().arm("right").forward_kinematics()[:3, 3]
    below = np.array([start[0], start[1], TABLE_TOP - 0.25])
    res, watch = run(
        cartesian_session(between(0.5, 2.0, start, below), RESUMPTION),
        "cartesian",
        CartesianConfig(workspace=BIG),
    )
    d = res.demonstration
    assert d.desired is not None
    kinds = _kinds(res)
    assert "collision" in set(kinds)
    assert not watch.refusals and not watch.collided  # never in collision, nothing refused
    assert d.position[:, 2].min() > TABLE_TOP - 0.05  # stopped at the table (gripper frame)
    blocked = kinds == "collision"
    assert np.mean(_tracking_error(res)[blocked] < 0.01) > 0.9  # at its saturated target
    assert set(kinds[-50:]) == {"none"}
    assert np.linalg.norm(d.position[-1] - d.desired[-1, :3]) < 0.01
    assert _within_velocity_limits(res)


def test_a_target_across_the_other_arm_stops_short_of_it_and_resumes() -> None:
    rob = robot()
    start = rob.arm("right").forward_kinematics()[:3, 3]
    other = rob.arm("left").forward_kinematics()[:3, 3]
    across = other + np.array([0.0, 0.15, 0.0])  # through the left gripper
    res, watch = run(cartesian_session(between(0.5, 2.5, start, across), 7.0), "cartesian")
    kinds = _kinds(res)
    assert "collision" in set(kinds)
    assert not watch.refusals and not watch.collided
    d = res.demonstration
    assert d.desired is not None
    assert np.linalg.norm(d.position - other, axis=1).min() > 0.03
    assert set(kinds[-10:]) == {"none"}
    assert np.linalg.norm(d.position[-1] - d.desired[-1, :3]) < 0.01


def test_joint_mapping_into_the_table_stops_at_the_last_safe_configuration_and_resumes() -> None:
    res, watch = run(joint_session(between(0.5, 2.0, FREE, IN_TABLE), 5.5), "joint_mapping")
    kinds = _kinds(res)
    assert "collision" in set(kinds)
    assert not watch.refusals and not watch.collided
    d = res.demonstration
    assert d.desired is not None
    assert np.mean(_tracking_error(res) < 0.01) > 0.9
    assert set(kinds[-30:]) == {"none"}
    assert np.abs(d.q[-1, :5] - FREE).max() < 0.01  # back on the operator's angles


@pytest.mark.parametrize("mode", ["cartesian", "joint_mapping"])
def test_a_first_pose_in_a_collision_aligns_to_a_safe_configuration(mode: str) -> None:
    """The alignment stops at the table, never in collision."""
    if mode == "cartesian":
        start = robot().arm("right").forward_kinematics()[:3, 3]
        below = np.array([start[0], start[1], TABLE_TOP - 0.25])
        session = cartesian_session(between(1.0, 2.5, below, start), 5.0)
    else:
        session = joint_session(between(1.0, 2.5, IN_TABLE, FREE), 5.0)
    config = CartesianConfig(workspace=BIG) if mode == "cartesian" else None
    res, watch = run(session, mode, config)
    assert not watch.refusals and not watch.collided
    kinds = _kinds(res)
    assert kinds[0] == "collision"  # it starts saturated at the table
    assert np.mean(_tracking_error(res) < 0.01) > 0.9  # at its saturated target


#: the right arm stretched, its elbow straight at its limit (where the out-of-reach test's
#: reference leaves it), rad
STRETCHED = np.array([0.25, 0.26, 0.12, -0.05, 1.78, 0.60, 1.42])


def _reference_run(config: SaturationConfig, ticks: int = 150) -> tuple[list[str], float]:
    """The reach saturation alone (no collisions) from STRETCHED toward the robot's start
    pose (0.53 m away, reachable), the arm following its reference: the kinds and the
    final pose error."""
    rob = SimBaxter(SimBaxterConfig(check_collisions=False))
    arm = rob.arm("right")
    desired = list(to_pose7_s(arm.forward_kinematics()))
    saturation = ArmSaturation(arm, None, config)
    q = STRETCHED.copy()
    kinds = []
    for _ in range(ticks):
        tick = saturation.pose(desired, q, None, arm.velocity_limit * 0.02)
        assert np.all(tick.q_ref >= arm.lower) and np.all(tick.q_ref <= arm.upper)
        q = tick.q_ref
        kinds.append(tick.kind)
    goal = from_pose7(desired)
    reached = arm.forward_kinematics(None, q)
    error = float(np.linalg.norm(reached[:3, 3] - goal[:3, 3]))
    return kinds, error


def test_a_reference_stuck_at_the_straight_elbow_resumes_toward_a_reachable_target() -> None:
    kinds, error = _reference_run(SaturationConfig())
    assert "none" in kinds and set(kinds[kinds.index("none") :]) == {"none"}  # tracked again
    assert error < 1e-3
    # without re-solving the IK the local reference (and its orientation-held lift) stays
    # in the stretched arm's local minimum
    kinds, error = _reference_run(SaturationConfig(resume_iterations=0))
    assert "none" not in kinds and error > 0.1
