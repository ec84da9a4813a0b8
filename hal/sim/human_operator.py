"""A simulated human operator in a Vicon room, producing mocap sessions.

The operator has two 7-DoF arms (:class:`~hal.sim.operator.arm_model.HumanArm`) and a
thorax marker; they perform the calibration poses (METHOD §2) as minimum-jerk joint
motions and a task's operator motion (a motion file, ``tasks/operator/<task>.yaml``:
:mod:`hal.sim.operator.motion`) as minimum-jerk wrist motions planned so that, through
Cartesian teleoperation, the robot's steered gripper does the job in the simulated world.
The robot may be any simulated robot whose arms declare the operator's hand that steers
them (``teleop.hand`` in its description: Baxter's arms by the hands of their side, the
Panda's one arm by the right hand). The other hand holds still where the robot's other
gripper is (holding the glass in the pour world), or, steering no arm, hangs at rest. The
tracker then adds noise, dropouts and misdetection jumps.

Everything random is drawn from ``numpy.random.default_rng(seed)``: the same seed gives
the same sessions, bit for bit. Per demonstration the person's arms and stance are drawn,
then the motion file's ``vary`` block (positions in the file's order, then the time
scale), then the tracker's faults.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from hal.mocap.session import MocapSession
from hal.mocap_source import MocapFrame
from hal.sim.operator.arm_model import HumanArm
from hal.sim.operator.faults import TrackerFaults, apply_faults
from hal.sim.operator.gripper_path import DemoScene, GripperPath, gripper_path
from hal.sim.operator.min_jerk import segments
from hal.sim.operator.motion import START, OperatorMotion
from hal.sim.operator.motion_file import MotionError, operator_motion
from hal.teleop.body_frame import (
    BODY_TO_BASE,
    HAND_TO_GRIPPER_QUAT,
    SIDES,
    FloatArray,
    elbow_object,
    wrist_object,
)
from hal.teleop.calibration import ArmCalibration, Calibration
from hal.teleop.cartesian import RobotShoulder, teleop_arms

if TYPE_CHECKING:
    from hal.sim.sim_robot import SimRobot

RATE_HZ = 100.0


@dataclass(frozen=True)
class OperatorConfig:
    """The simulated person and the variation between demonstrations.

    Attributes:
        name: operator name (stored in the metadata).
        shoulder_right: (3,) right shoulder in the body frame, m (the left is mirrored).
        upper, forearm: segment lengths, m.
        length_spread: each session's segment lengths vary by up to this, m.
        misalignment_deg: largest wrist-marker mounting error per axis, degrees.
        swivel: elbow swivel of the right arm, rad (mirrored for the left).
        faults: the tracker's faults.

    What varies between demonstrations of a task (positions, durations) is the motion
    file's ``vary`` block.
    """

    name: str = "sim-operator"
    shoulder_right: tuple[float, float, float] = (0.17, -0.05, 0.06)
    upper: float = 0.30
    forearm: float = 0.27
    length_spread: float = 0.02
    misalignment_deg: float = 5.0
    swivel: float = -0.4
    faults: TrackerFaults = field(default_factory=TrackerFaults)


@dataclass(frozen=True)
class RobotReference:
    """What the operator knows of the robot: shoulders, the nominal scene and poses.

    Attributes:
        shoulders: per teleoperated robot arm, its shoulder.
        grippers: (4, 4) start pose of every gripper (``right_gripper``, ...), base frame.
        objects: (3,) nominal centre of every scene object (a held one: its gripper's
            position plus its offset), m.
        holders: held object -> the gripper holding it at the start.
        graspable: the graspable objects.
        hands: per teleoperated robot arm, the operator's hand that steers it.
    """

    shoulders: Mapping[str, RobotShoulder]
    grippers: Mapping[str, FloatArray]
    objects: Mapping[str, FloatArray]
    holders: Mapping[str, str]
    graspable: frozenset[str]
    hands: Mapping[str, str] = field(default_factory=lambda: {s: s for s in SIDES})

    @classmethod
    def of(cls, robot: SimRobot) -> RobotReference:
        """From a (fresh) simulated robot (:class:`~hal.sim.sim_robot.SimRobot`)."""
        arms = teleop_arms(robot)
        grippers = {
            f"{a}_gripper": robot.gripper_pose(a).copy() for a in robot.description.gripper_arms
        }
        objects: dict[str, FloatArray] = {}
        holders: dict[str, str] = {}
        for name in robot.world.object_names:
            spec = robot.world.spec(name)
            if spec.held_in is not None:
                holders[name] = spec.held_in
                objects[name] = grippers[spec.held_in][:3, 3] + np.asarray(spec.offset)
            else:
                objects[name] = robot.world.pose(name)[:3, 3].copy()
        graspable = frozenset(n for n in objects if robot.world.spec(n).graspable)
        shoulders = {
            a: RobotShoulder.of(robot.arm(a), spec.shoulder, spec.arm_length)
            for a, spec in arms.items()
        }
        hands = {a: spec.hand for a, spec in arms.items()}
        return cls(shoulders, grippers, objects, holders, graspable, hands)

    def arm_of(self, hand: str) -> str | None:
        """The robot arm ``hand`` steers (None: it steers none)."""
        return next((a for a, h in self.hands.items() if h == hand), None)


class HumanOperator:
    """Produces the calibration and task sessions of one demonstration.

    Args:
        robot: what the operator knows of the robot.
        seed: the demonstration's seed (draws the person's variation and the scene).
        config: the person and the variation.
    """

    def __init__(self, robot: RobotReference, seed: int, config: OperatorConfig | None = None):
        self.robot = robot
        self.seed = int(seed)
        self.config = c = config or OperatorConfig()
        self.rng = np.random.default_rng(self.seed)
        rng = self.rng
        self.arms: dict[str, HumanArm] = {}
        for side in SIDES:
            mirror = np.array([1.0 if side == "right" else -1.0, 1.0, 1.0])
            spread = rng.uniform(-c.length_spread, c.length_spread, 2)
            mis = np.radians(rng.uniform(-c.misalignment_deg, c.misalignment_deg, 3))
            self.arms[side] = HumanArm(
                side,
                np.asarray(c.shoulder_right) * mirror,
                c.upper + spread[0],
                c.forearm + spread[1],
                misalignment=mis,
            )
        self.body_position = np.array([1.5, 0.4, 1.25]) + rng.uniform(-0.2, 0.2, 3)
        self.body_yaw = float(rng.uniform(-np.pi, np.pi))
        self.swivel = {"right": c.swivel + rng.uniform(-0.1, 0.1), "left": -c.swivel}

    # -- the tracker's view ------------------------------------------------------------
    def _body(self, t: FloatArray) -> tuple[FloatArray, Rotation]:
        sway = 0.004 * np.stack([np.sin(0.7 * t), np.sin(0.5 * t + 1.0), np.sin(0.3 * t)], 1)
        yaw = self.body_yaw + 0.01 * np.sin(0.4 * t)
        return self.body_position + sway, Rotation.from_euler("z", yaw[:, None])

    def _session(
        self, name: str, t: FloatArray, markers: dict[str, FloatArray], meta: dict[str, object]
    ) -> MocapSession:
        p_body, r_body = self._body(t)
        poses = {"body": np.hstack([p_body, r_body.as_quat()])}
        for obj, pose in markers.items():
            p = p_body + r_body.apply(pose[:, :3])
            q = (r_body * Rotation.from_quat(pose[:, 3:])).as_quat()
            poses[obj] = np.hstack([p, q])
        faulty = {
            k: apply_faults(v, self.config.faults, RATE_HZ, self.rng) for k, v in poses.items()
        }
        meta = {"operator": self.config.name, "seed": self.seed, **meta}
        meta["true_calibration"] = {
            s: {
                "shoulder": a.shoulder.tolist(),
                "misalignment": a.misalignment_rotation.as_quat().tolist(),
                "arm_length": a.length,
            }
            for s, a in self.arms.items()
        }
        return MocapSession(name, RATE_HZ, faulty, meta)

    def true_calibration(self) -> Calibration:
        """The calibration a perfect procedure would find (for tests and benchmarks)."""
        return Calibration(
            {
                s: ArmCalibration(s, a.shoulder.copy(), a.misalignment_rotation.as_quat(), a.length)
                for s, a in self.arms.items()
            },
            source=f"operator{self.seed}-true",
        )

    def frame_for_angles(
        self, q: Mapping[str, FloatArray], body: FloatArray, index: int = 0
    ) -> MocapFrame:
        """A noise-free tracker frame for joint angles ``q`` (per side, (7,) rad) with the
        body object at ``body`` (7,) in the tracker's world frame (tests, benchmarks)."""
        r_body = Rotation.from_quat(body[3:])
        poses: dict[str, FloatArray | None] = {"body": np.asarray(body, dtype=float)}
        for side, arm in self.arms.items():
            elbow, wrist = arm.forward(np.asarray(q[side])[None])
            for name, m in ((elbow_object(side), elbow[0]), (wrist_object(side), wrist[0])):
                p = body[:3] + r_body.apply(m[:3])
                poses[name] = np.r_[p, (r_body * Rotation.from_quat(m[3:])).as_quat()]
        return MocapFrame(index, index / RATE_HZ, poses)

    # -- calibration ---------------------------------------------------------------------
    def calibration_session(self) -> MocapSession:
        """Rest, 'upper limb horizontal forward' / 'down' twice, then straight and still."""
        up = np.pi / 2
        knots = np.array([[0.0], [up], [0.0], [up], [0.0]])
        durations, holds = [1.2, 1.2, 1.2, 1.2], [0.5, 0.4, 0.4, 0.4]
        shoulder_end = sum(durations) + sum(holds) + 0.4
        total = shoulder_end + 1.6
        t = np.arange(round(total * RATE_HZ)) / RATE_HZ
        flex = segments(t, knots, durations, holds)[:, 0]
        markers = {}
        for side, arm in self.arms.items():
            q = np.zeros((len(t), 7))
            q[:, 1] = flex
            elbow, wrist = arm.forward(q)
            markers[elbow_object(side)] = elbow
            markers[wrist_object(side)] = wrist
        meta: dict[str, object] = {
            "kind": "calibration",
            "calibration": {
                "shoulder": [0.3, shoulder_end],
                "straight": [shoulder_end + 0.4, total],
            },
        }
        return self._session(f"operator{self.seed}-calibration", t, markers, meta)

    # -- tasks -----------------------------------------------------------------------------
    def scene(self, motion: OperatorMotion) -> DemoScene:
        """The demonstration's scene: the motion's ``vary.positions`` drawn in order."""
        ref = self.robot
        objects = {k: np.array(v, dtype=float) for k, v in ref.objects.items()}
        grippers = {k: np.array(v[:3, 3], dtype=float) for k, v in ref.grippers.items()}
        shift = np.zeros(3)
        for name, bounds in motion.vary.positions.items():
            r = np.asarray(bounds, dtype=float)
            d = np.r_[self.rng.uniform(-r, r), np.zeros(3 - len(r))]
            if name == START:
                shift = d
            elif name in grippers:  # a gripper moves what it holds
                grippers[name] = grippers[name] + d
                for held in (o for o, g in ref.holders.items() if g == name):
                    objects[held] = objects[held] + d
            elif name in ref.holders:  # an object held in a gripper moves the gripper
                grippers[ref.holders[name]] = grippers[ref.holders[name]] + d
                objects[name] = objects[name] + d
            else:
                objects[name] = objects[name] + d
        positions = {**objects, **grippers}
        other = motion.other
        if other is not None:  # set up first: the start may name it or what it holds
            at = DemoScene(positions, np.zeros(3)).at(other.at)
            positions[other.gripper] = at
            if other.holding is not None:  # it stands under its place, to be taken there
                positions[other.holding] = at - np.asarray(other.grasp_offset, dtype=float)
        start = DemoScene(positions, np.zeros(3)).at(motion.start.at) + shift
        return DemoScene(positions, start)

    def wrist_targets(
        self, arm_name: str, gripper: FloatArray, rot: Rotation
    ) -> tuple[FloatArray, Rotation]:
        """Wrist positions (T, 3) and hand rotations in the body frame that put robot arm
        ``arm_name``'s gripper at ``gripper`` (T, 3) with rotations ``rot``: the inverse
        of the scaling (of the hand that steers it)."""
        arm = self.arms[self.robot.hands[arm_name]]
        sh = self.robot.shoulders[arm_name]
        p = arm.shoulder + (gripper - sh.position) @ BODY_TO_BASE * (arm.length / sh.arm_length)
        hand = (
            Rotation.from_matrix(BODY_TO_BASE.T)
            * rot
            * Rotation.from_quat(HAND_TO_GRIPPER_QUAT).inv()
        )
        return p, hand

    def task_session(
        self, task: str | OperatorMotion
    ) -> tuple[MocapSession, DemoScene, GripperPath]:
        """The session of ``task`` (a task with a motion file, or a motion), its scene and
        the intended gripper path.

        Raises:
            MotionError: no motion file for ``task``, or a bad one.
        """
        motion = operator_motion(task)
        return self.session_in(motion, self.scene(motion))

    def scene_as_is(self, motion: OperatorMotion) -> DemoScene:
        """The scene as the robot has it now, nothing drawn: every object and gripper
        where it is, the steered gripper starting where the motion's start says (a
        correction taught in the world of a failed run)."""
        ref = self.robot
        positions = {k: np.array(v, dtype=float) for k, v in ref.objects.items()}
        positions.update({k: np.array(v[:3, 3], dtype=float) for k, v in ref.grippers.items()})
        return DemoScene(positions, DemoScene(positions, np.zeros(3)).at(motion.start.at))

    def session_in(
        self, motion: OperatorMotion, scene: DemoScene
    ) -> tuple[MocapSession, DemoScene, GripperPath]:
        """The session of ``motion`` performed in ``scene`` (its duration drawn)."""
        r = motion.vary.durations
        scale = 1.0 + self.rng.uniform(-r, r)
        path = gripper_path(motion, scene, scale, RATE_HZ)
        n = len(path.t)
        markers = {}  # the steered hand first (the tracker's faults are drawn in this order)
        steered = self.robot.hands.get(motion.side)
        if steered is None:
            raise MotionError(
                f"{motion.task}: no hand of the operator steers the {motion.side} arm "
                f"(teleoperated arms: {', '.join(self.robot.hands) or 'none'})"
            )
        for side in sorted(SIDES, key=lambda s: s != steered):
            arm = self.robot.arm_of(side)
            if arm is None:  # steering no arm: the hand hangs at rest (zero joint angles)
                elbow, wrist = self.arms[side].forward(np.zeros((n, 7)))
            else:
                if arm == motion.side:
                    pos, rot = path.position, path.rotation
                else:  # the other hand holds still where the robot's gripper is
                    frame = f"{arm}_gripper"
                    held = motion.other if motion.other and motion.other.gripper == frame else None
                    pose = self.robot.grippers[frame]
                    pos = np.repeat(scene.positions[frame][None], n, axis=0)
                    r_other = pose[:3, :3] if held is None else held.orientation.matrix()
                    rot = Rotation.from_matrix(np.repeat(r_other[None], n, axis=0))
                p, hand = self.wrist_targets(arm, pos, rot)
                swivel = np.full(n, self.swivel[side])
                elbow, wrist = self.arms[side].inverse(p, hand, swivel)
            markers[elbow_object(side)] = elbow
            markers[wrist_object(side)] = wrist
        meta: dict[str, object] = {"kind": "task", "task": motion.task}
        meta.update(scene_metadata(motion, scene, self.robot))
        meta.update(
            {
                "start": path.position[0].tolist(),
                "goal": path.goal.tolist(),
                "time_scale": scale,
            }
        )
        if path.events:
            meta["gripper_events"] = [[e.t, e.gripper, e.action] for e in path.events]
        name = f"operator{self.seed}-{motion.task}"
        return self._session(name, path.t, markers, meta), scene, path


def recorded_frames(motion: OperatorMotion, robot: RobotReference) -> tuple[str, ...]:
    """The frames whose positions a task session records: the scene objects the robot's
    set-up places (graspable, drawn or named by the motion; in the scene's order), then
    the other grippers the steps or the draws name."""
    named = {*motion.frames_used(), *motion.vary.positions, motion.start.holding}
    if motion.other is not None:
        named |= {motion.other.gripper, motion.other.holding}
    objects = [n for n in robot.objects if n in robot.graspable or n in named]
    grippers = [n for n in robot.grippers if n in named and n != motion.gripper]
    return (*objects, *grippers)


def scene_metadata(
    motion: OperatorMotion, scene: DemoScene, robot: RobotReference
) -> dict[str, list[float]]:
    """The positions a task session stores ((3,) m each, :func:`recorded_frames`)."""
    return {n: scene.positions[n].tolist() for n in recorded_frames(motion, robot)}


__all__ = ["HumanOperator", "OperatorConfig", "RobotReference", "scene_metadata"]
