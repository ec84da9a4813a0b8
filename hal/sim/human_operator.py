"""A simulated human operator in a Vicon room, producing mocap sessions.

The operator has two 7-DoF arms (:class:`~hal.sim.operator.arm_model.HumanArm`) and a
thorax marker; they perform the calibration poses (METHOD §2) as minimum-jerk joint
motions and the three tasks (METHOD §9) as minimum-jerk wrist motions planned so that,
through Cartesian teleoperation, the robot's right gripper does the job in the simulated
world. The left hand holds still where the robot's left gripper holds the glass. The
tracker then adds noise, dropouts and misdetection jumps.

Everything random is drawn from ``numpy.random.default_rng(seed)``: the same seed gives
the same sessions, bit for bit. Per demonstration the bottle moves within ``±5 cm``, the
start pose within ``±5 cm`` (grasp) and the durations within ``±15 %``; for reach and pour
the glass (left hand) moves within ``±2 cm`` and the pour position within ``±1 cm``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from hal.mocap.session import MocapSession
from hal.mocap_source import MocapFrame
from hal.sim.operator.arm_model import HumanArm
from hal.sim.operator.faults import TrackerFaults, apply_faults
from hal.sim.operator.min_jerk import segments
from hal.sim.operator.task_motions import TASKS, GripperPath, Scene, grasp_pose, gripper_path
from hal.sim.operator.task_motions import reach_goal as _reach_goal
from hal.teleop.body_frame import (
    BODY_TO_BASE,
    HAND_TO_GRIPPER_QUAT,
    SIDES,
    FloatArray,
    elbow_object,
    wrist_object,
)
from hal.teleop.calibration import ArmCalibration, Calibration
from hal.teleop.cartesian import RobotShoulder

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
        bottle_range, start_range, glass_range, pour_range: ± variations, m.
        duration_range: ± relative variation of the durations.
        faults: the tracker's faults.
    """

    name: str = "sim-operator"
    shoulder_right: tuple[float, float, float] = (0.17, -0.05, 0.06)
    upper: float = 0.30
    forearm: float = 0.27
    length_spread: float = 0.02
    misalignment_deg: float = 5.0
    swivel: float = -0.4
    bottle_range: float = 0.05
    start_range: float = 0.05
    glass_range: float = 0.02
    pour_range: float = 0.01
    duration_range: float = 0.15
    faults: TrackerFaults = field(default_factory=TrackerFaults)


@dataclass(frozen=True)
class RobotReference:
    """What the operator knows of the robot: shoulders, the nominal scene and poses."""

    shoulders: Mapping[str, RobotShoulder]
    bottle: FloatArray
    right_start: FloatArray
    left_pose: FloatArray

    @classmethod
    def of(cls, robot: object) -> RobotReference:
        """From a (fresh) :class:`~hal.sim.sim_baxter.SimBaxter`."""
        from hal.sim.sim_baxter import SimBaxter

        assert isinstance(robot, SimBaxter)
        return cls(
            {s: RobotShoulder.of(robot.arm(s)) for s in SIDES},
            robot.world.pose("bottle")[:3, 3].copy(),
            robot.gripper_pose("right").copy(),
            robot.gripper_pose("left").copy(),
        )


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
    def scene(self, task: str) -> Scene:
        """The demonstration's scene (draws the bottle, start and glass variation)."""
        c, rng, ref = self.config, self.rng, self.robot
        bottle = ref.bottle + np.r_[rng.uniform(-c.bottle_range, c.bottle_range, 2), 0.0]
        start = ref.right_start[:3, 3] + rng.uniform(-c.start_range, c.start_range, 3)
        glass = ref.left_pose[:3, 3].copy()
        if task in ("reach_glass", "pour"):
            glass = glass + rng.uniform(-c.glass_range, c.glass_range, 3)
        if task == "pour":
            start = _reach_goal(Scene(bottle, glass, start)) + rng.uniform(
                -c.pour_range, c.pour_range, 3
            )
        return Scene(bottle, glass, start)

    def wrist_targets(
        self, side: str, gripper: FloatArray, rot: Rotation
    ) -> tuple[FloatArray, Rotation]:
        """Wrist positions (T, 3) and hand rotations in the body frame for gripper
        positions ``gripper`` (T, 3) and rotations ``rot``: the inverse of the scaling."""
        arm, sh = self.arms[side], self.robot.shoulders[side]
        p = arm.shoulder + (gripper - sh.position) @ BODY_TO_BASE * (arm.length / sh.arm_length)
        hand = (
            Rotation.from_matrix(BODY_TO_BASE.T)
            * rot
            * Rotation.from_quat(HAND_TO_GRIPPER_QUAT).inv()
        )
        return p, hand

    def task_session(self, task: str) -> tuple[MocapSession, Scene, GripperPath]:
        """The session of ``task``, its scene and the intended gripper path."""
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(TASKS)}")
        c = self.config
        scene = self.scene(task)
        scale = 1.0 + self.rng.uniform(-c.duration_range, c.duration_range)
        path = gripper_path(task, scene, scale, RATE_HZ)
        n = len(path.t)
        left = np.repeat(self.robot.left_pose[None], n, axis=0)
        left[:, :3, 3] = scene.glass
        markers = {}
        for side, pos, rot in (
            ("right", path.position, path.rotation),
            ("left", left[:, :3, 3], Rotation.from_matrix(left[:, :3, :3])),
        ):
            p, hand = self.wrist_targets(side, pos, rot)
            swivel = np.full(n, self.swivel[side])
            elbow, wrist = self.arms[side].inverse(p, hand, swivel)
            markers[elbow_object(side)] = elbow
            markers[wrist_object(side)] = wrist
        meta: dict[str, object] = {
            "kind": "task",
            "task": task,
            "bottle": scene.bottle.tolist(),
            "glass": scene.glass.tolist(),
            "start": path.position[0].tolist(),
            "goal": path.goal.tolist(),
            "time_scale": scale,
        }
        return self._session(f"operator{self.seed}-{task}", path.t, markers, meta), scene, path


__all__ = ["HumanOperator", "OperatorConfig", "RobotReference", "grasp_pose"]
