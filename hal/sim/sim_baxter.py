"""The simulated Baxter: Pinocchio kinematics on the real URDF, Baxter's control modes."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from pydantic import Field

from hal.arm import Arm, FloatArray
from hal.diff_ik import solve_ik
from hal.events import Event, EventBus
from hal.exceptions import CommandError, HalError, UnknownNameError
from hal.gripper import Gripper
from hal.robot import ROBOTS, LinkTree, Robot, RobotDescription, RobotModelFiles, RobotParams
from hal.scene import ResolvedScene
from hal.sim.baxter_model import load_model, model_files
from hal.sim.collision_checker import CollisionChecker, CollisionObject, object_shape
from hal.sim.link_tree import frame_names, moving_ids
from hal.sim.link_tree import link_tree as link_tree_of
from hal.sim.motor_controller import MotorController
from hal.sim.sim_arm import SimArm
from hal.sim.sim_gripper import SimGripper
from hal.sim.sim_world import SimWorld
from hal.snapshot import ArmSnapshot, GripperSnapshot, Snapshot

logger = logging.getLogger(__name__)

_ZEROS7 = np.zeros(7)
_ZEROS7.flags.writeable = False

#: Start pose of the right arm: gripper 0.2 m above the table, pointing forward, ready to
#: grasp a bottle from above (gripper frame at about (0.62, -0.45, 0.12) m).
RIGHT_START = (-0.513, -0.224, 0.319, 2.39, 2.028, 1.517, -0.65)
#: Start pose of the left arm: gripper in front of the robot, pointing forward (its z along
#: base x, its x along base y), frame at about (0.78, 0.08, 0.05) m (holds a glass upright).
LEFT_START = (-0.422, 0.189, -0.731, 1.942, -2.738, 1.807, -0.683)


@dataclass(frozen=True)
class SimBaxterConfig:
    """Settings of the simulated robot.

    Attributes:
        rate_hz: control rate; one :meth:`SimBaxter.step` advances ``1 / rate_hz`` s.
        velocity_timeout: a velocity command not renewed within this many s decays to 0
            (Baxter's motor controller does the same; 0.2 s on the real robot).
        check_collisions: refuse motions that collide (arms, torso, head, pedestal and
            the scene's objects), anywhere along a step.
        collision_every: n > 1 lets up to n - 1 steps in a row go unchecked, but only
            while a clearance certificate proves them free (far from everything; see
            :mod:`hal.sim.motor_controller`); a step never ends in collision either way.
        q_left, q_right: initial joint positions in rad.
    """

    rate_hz: float = 100.0
    velocity_timeout: float = 0.2
    check_collisions: bool = True
    collision_every: int = 1
    q_left: Sequence[float] = LEFT_START
    q_right: Sequence[float] = RIGHT_START


Joints7 = tuple[float, float, float, float, float, float, float]


class SimBaxterParams(RobotParams):
    """The simulated Baxter's parameters (``robot:`` in a task file)."""

    velocity_timeout: float = Field(
        0.2, gt=0.0, le=5.0, description="s after which an unrenewed velocity command stops"
    )
    check_collisions: bool = Field(True, description="refuse motions that collide")
    collision_every: int = Field(
        1,
        ge=1,
        le=10,
        description="skip up to n-1 collision checks in a row where a clearance proves them free",
    )
    initial: dict[Literal["left", "right"], Joints7] = Field(
        {}, description="start joint positions per arm, rad (default: the framework's)"
    )


@ROBOTS.register("sim_baxter")
class SimBaxter(Robot):
    """Baxter simulated kinematically, as its motor controller would execute commands.

    Each :meth:`step`, per arm:

    1. the command becomes a joint velocity: velocity mode uses the last command, or 0 if
       it is older than ``velocity_timeout`` (a ``velocity_timeout`` event is emitted once);
       position mode moves toward the target at ``position_speed`` times the limits; raw
       position mode at the full limits;
    2. velocities beyond the URDF's limits are clipped (``velocity_clipped`` event);
    3. the new positions are kept inside the joint limits (``position_clipped`` event);
    4. if the step's motion collides anywhere along its joint-space segment (checked by
       subdivision for large steps, :mod:`hal.sim.motor_controller`), the offending arm's
       motion is refused and it holds still (``collision_refused`` event naming the
       geometry pairs).

    Then the grippers move and the world follows (held objects, world plug-ins).

    Args:
        config: the robot's settings.
        scene: its world (None: no objects); objects held ``in`` a gripper start there.
    """

    Params = SimBaxterParams

    def __init__(
        self, config: SimBaxterConfig | None = None, scene: ResolvedScene | None = None
    ) -> None:
        self.config = config or SimBaxterConfig()
        c = self.config
        if not c.rate_hz > 0:
            raise HalError(f"rate_hz must be positive, got {c.rate_hz}")
        every = c.collision_every
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise HalError(f"collision_every must be an integer of at least 1, got {every!r}")
        self.model = load_model()
        self.data = self.model.createData()
        self.scratch_data = self.model.createData()
        self.events = EventBus()
        #: counts changes of any gripper (its snapshot is taken again when it moves on)
        self.gripper_changes = 0
        self._step_events: list[Event] = []
        self.events.subscribe(self._step_events.append)
        self.q = pin.neutral(self.model)
        self._time = 0.0
        self._step_count = 0
        self._world = SimWorld(scene)
        self._gripper_poses: dict[str, FloatArray] = {}
        self._arms: dict[str, SimArm] = {}
        for side, q0 in (("left", c.q_left), ("right", c.q_right)):
            arm = SimArm(self, side)
            vec = arm.as_joint_vector(q0, f"initial {side} joint positions", arm.q)
            if np.any(vec < arm.lower) or np.any(vec > arm.upper):
                raise HalError(f"initial {side} joint positions outside the joint limits: {vec}")
            self.q[arm.idx_q] = vec
            arm.target = vec.copy()
            self._arms[side] = arm
        self._grippers = {side: SimGripper(self, side) for side in ("left", "right")}
        self._arm_list = [self._arms["left"], self._arms["right"]]
        self._dt = 1.0 / c.rate_hz
        self._gripper_fids = {
            side: self.model.getFrameId(f"{side}_gripper") for side in ("left", "right")
        }
        self._finger_idx = {
            side: [
                self.model.joints[
                    self.model.getJointId(f"{side[0]}_gripper_{f}_finger_joint")
                ].idx_q
                for f in ("l", "r")
            ]
            for side in ("left", "right")
        }
        upper = self.model.upperPositionLimit
        self._fingers = [
            (self._grippers[side], [(i, float(upper[i])) for i in self._finger_idx[side]])
            for side in ("left", "right")
        ]
        self._gripper_frames = [
            (side, fid, self._arms[side].sl) for side, fid in self._gripper_fids.items()
        ]
        self._gripper_keys: dict[str, bytes] = {}
        self._gripper_list = list(self._grippers.values())
        self._gripper_snapshot_at = -1
        self._grippers_snapshot: Mapping[str, GripperSnapshot] = MappingProxyType({})
        self._frames = frame_names(self.model)
        self._tf_data = self.model.createData()
        self._collision_shapes = {
            name: object_shape(self._world, name) for name in self._world.object_names
        }
        self.collisions: CollisionChecker | None = (
            CollisionChecker(self.model) if c.check_collisions else None
        )
        self.controller = MotorController(
            self._arm_list,
            self.model.nq,
            self.events,
            c.velocity_timeout,
            self.collisions,
            c.collision_every,
        )
        self._update_kinematics()
        if scene is not None:
            for name, (gripper, _) in scene.held.items():
                side = self._holder_arm(name, gripper)
                self._world.place_in_gripper(name, side, self.gripper_pose(side))
                self._grippers[side].hold(name, self._world.grasp_width(name))
        self._world_version = -1
        self._sync_collision_objects()
        if self.collisions is not None:
            pairs = self.collisions.colliding_pairs(self.q)
            if pairs:
                raise HalError(f"initial configuration collides: {pairs}")
        self._update_kinematics()
        self._world.update(0.0, self._gripper_poses)
        self._snapshot = self._take_snapshot()

    # -- the plug-in side ------------------------------------------------------------
    @classmethod
    def describe(cls, params: RobotParams) -> RobotDescription:
        return RobotDescription(("left", "right"), ("left", "right"), frame_names(load_model()))

    @classmethod
    def from_scene(cls, params: RobotParams, scene: ResolvedScene) -> SimBaxter:
        """The simulated Baxter in ``scene``; an object held in a gripper whose position is
        drawn moves that gripper (its arm's inverse kinematics)."""
        p = (
            params
            if isinstance(params, SimBaxterParams)
            else SimBaxterParams.model_validate(params.model_dump())
        )
        config = SimBaxterConfig(
            rate_hz=p.rate_hz,
            velocity_timeout=p.velocity_timeout,
            check_collisions=p.check_collisions,
            collision_every=p.collision_every,
            q_left=p.initial.get("left", LEFT_START),
            q_right=p.initial.get("right", RIGHT_START),
        )
        robot = cls(config, scene)
        for name, (gripper, shift) in scene.held.items():
            if not np.any(shift):
                continue
            side = robot._holder_arm(name, gripper)
            target = np.array(robot.gripper_pose(side))
            target[:3, 3] += shift
            q, residual = solve_ik(robot.arm(side), target)
            if residual > 1e-3:
                raise HalError(
                    f"object {name!r}: the {side} gripper cannot reach the drawn shift "
                    f"{[round(float(v), 4) for v in shift]} m (IK residual {residual:.3g})"
                )
            robot.teleport(side, q.tolist())
        if robot.collisions is not None and scene.held:
            pairs = robot.collisions.colliding_pairs(robot.q)
            if pairs:
                raise HalError(f"the drawn start collides: {pairs}")
        return robot

    def _holder_arm(self, name: str, gripper: str) -> str:
        side = gripper.removesuffix("_gripper")
        if side not in self._grippers:
            raise HalError(
                f"object {name!r}: in {gripper!r}: no such gripper; grippers: "
                + ", ".join(f"{s}_gripper" for s in self._grippers)
            )
        return side

    # -- Robot interface -----------------------------------------------------------------
    @property
    def arms(self) -> Mapping[str, Arm]:
        return self._arms

    @property
    def grippers(self) -> Mapping[str, Gripper]:
        return self._grippers

    @property
    def world(self) -> SimWorld:
        return self._world

    @property
    def time(self) -> float:
        return self._time

    @property
    def rate_hz(self) -> float:
        return self.config.rate_hz

    def sim_arm(self, name: str) -> SimArm:
        """The arm called ``name`` with its simulation-only methods."""
        self.arm(name)  # raises the listing error
        return self._arms[name]

    # -- kinematics --------------------------------------------------------------------
    def _update_kinematics(self) -> None:
        q = self.q
        for gripper, fingers in self._fingers:
            width = gripper.width / gripper.max_width
            for i, upper in fingers:
                q[i] = width * upper
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        poses, keys = self._gripper_poses, self._gripper_keys
        for side, fid, sl in self._gripper_frames:
            # a gripper frame moves with its arm's joints only: an arm that did not move
            # keeps its pose array (so whoever caches on it, the world too, reuses work)
            key = q[sl].tobytes()
            if keys.get(side) == key:
                continue
            pose = pin.updateFramePlacement(model, data, fid).homogeneous
            pose.flags.writeable = False
            poses[side] = pose
            keys[side] = key

    def frame_placement(self, frame_id: int) -> FloatArray:
        """(4, 4) pose of a model frame at the current configuration."""
        return pin.updateFramePlacement(self.model, self.data, frame_id).homogeneous

    def gripper_pose(self, side: str) -> FloatArray:
        """(4, 4) pose of the ``side`` gripper frame (cheap: updated every step; read-only)."""
        return self._gripper_poses[side]

    @property
    def frames(self) -> tuple[str, ...]:
        return self._frames

    def frame_pose(self, name: str, snapshot: Snapshot | None = None) -> FloatArray:
        side = name.removesuffix("_gripper")
        if side in self._gripper_fids and name.endswith("_gripper"):
            snap = snapshot or self._snapshot
            return snap.arms[side].gripper_pose
        if name not in self._frames:
            raise UnknownNameError("frame", name, self._frames)
        q = (snapshot or self._snapshot).configuration
        data = self.scratch_data
        pin.forwardKinematics(self.model, data, q)
        return np.array(
            pin.updateFramePlacement(self.model, data, self.model.getFrameId(name)).homogeneous
        )

    def link_tree(self) -> LinkTree:
        return link_tree_of(self.model)

    def model_files(self) -> RobotModelFiles:
        return model_files()

    def moving_link_transforms(self, configuration: FloatArray) -> FloatArray:
        model = self.model
        data = self._tf_data
        pin.forwardKinematics(model, data, np.asarray(configuration, dtype=float))
        pin.updateFramePlacements(model, data)
        oMf = data.oMf
        parents, children = moving_ids(model)
        P = np.array([oMf[i].homogeneous for i in parents])
        C = np.array([oMf[i].homogeneous for i in children])
        return np.linalg.inv(P) @ C

    # -- the world in the collision model --------------------------------------------
    def _hand_geometry(self, side: str) -> frozenset[str]:
        assert self.collisions is not None
        ids = {self.model.getJointId(f"{side}_w2")} | {
            self.model.getJointId(f"{side[0]}_gripper_{f}_finger_joint") for f in ("l", "r")
        }
        return self.collisions.geometry_names_on(ids)

    def _sync_collision_objects(self) -> None:
        """Put the world's objects into the collision model as they are now."""
        world = self._world
        self._world_version = world.version
        if self.collisions is None:
            return
        hands = {side: self._hand_geometry(side) for side in self._arms}
        all_hands = frozenset().union(*hands.values())
        objects = []
        for name in world.object_names:
            spec = world.spec(name)
            holders = world.held_by(name)
            # a free graspable object may meet every hand (one closes around it); a held
            # one only its holders' hands
            free = spec.graspable and not holders
            touch = (all_hands if free else frozenset()) | world.scene.spec.allowed(name)
            pose = world.pose(name)
            joint = 0
            if holders:
                side = holders[0]
                joint = self.model.frames[self._gripper_fids[side]].parentJoint
                pose = np.linalg.inv(self.data.oMi[joint].homogeneous) @ pose
                touch = touch.union(*(hands[h] for h in holders))
            objects.append(CollisionObject(name, self._collision_shapes[name], pose, joint, touch))
        scene = world.scene.spec
        slack = {
            frozenset((name, spec.on)): scene.support_slack_m
            for name, spec in scene.objects.items()
            if spec.on is not None and world.held_by(name)
        }
        self.collisions.set_objects(objects, slack)

    # -- snapshots ---------------------------------------------------------------------
    def _take_snapshot(self) -> Snapshot:
        q = self.q
        q.flags.writeable = False
        poses = self._gripper_poses
        arms = {}
        for side, arm in self._arms.items():
            arms[side] = ArmSnapshot(q[arm.sl], arm.dq, poses[side])
        # the grippers' mapping is kept while no gripper changed (most steps)
        if self.gripper_changes != self._gripper_snapshot_at:
            self._gripper_snapshot_at = self.gripper_changes
            self._grippers_snapshot = MappingProxyType(
                {
                    g.name: GripperSnapshot(g.width, g.holding, g.is_moving)
                    for g in self._gripper_list
                }
            )
        events = tuple(self._step_events) if self._step_events else ()
        self._step_events.clear()
        world = self._world
        return Snapshot(
            self._time,
            MappingProxyType(arms),
            self._grippers_snapshot,
            world.snapshot(),
            world.figures(),
            events,
            q,
        )

    def snapshot(self) -> Snapshot:
        return self._snapshot

    # -- simulation-only helpers -------------------------------------------------------
    def teleport(self, side: str, q: ArrayLike | Mapping[str, float]) -> None:
        """Put arm ``side`` at ``q`` at once, without a command (tests, set-up).

        Collisions are not checked (a test may set up a state no motion could reach);
        from a configuration in collision, motion is refused.

        Raises:
            UnknownNameError: no arm ``side``.
            CommandError: ``q`` is not what :meth:`~hal.arm.Arm.as_joint_vector` allows
                or is outside the joint limits; the arm stays where it is and holds (a
                ``command_rejected`` event).
        """
        arm = self.sim_arm(side)
        try:
            vec = arm.as_joint_vector(q, "teleport target", arm.q)
            outside = (vec < arm.lower) | (vec > arm.upper)
            if outside.any():
                joints = ", ".join(
                    f"{arm.joint_names[i]} {vec[i]:.4g} not in [{arm.lower[i]:.4g}, "
                    f"{arm.upper[i]:.4g}]"
                    for i in np.flatnonzero(outside)
                )
                raise CommandError(
                    f"{side} arm: teleport target outside the joint limits ({joints} rad)"
                )
        except CommandError as err:
            arm.reject(err)
            raise
        self.q = self.q.copy()  # snapshots keep the old vector
        self.q[arm.idx_q] = vec
        arm.target = vec.copy()
        arm.dq = _ZEROS7
        self._update_kinematics()
        self._world.update(0.0, self._gripper_poses)
        if self._world.version != self._world_version:
            self._sync_collision_objects()
        self._snapshot = self._take_snapshot()

    def step(self) -> Snapshot:
        dt = self._dt
        world = self._world
        if world.version != self._world_version:  # moved, grasped or let go since
            self._sync_collision_objects()
        q_old = self.q
        self._step_count += 1
        q_new = self.controller.next_configuration(q_old, dt, self._time)
        if q_new is q_old:
            q_new = q_old.copy()
        vel = (q_new - q_old) * (1.0 / dt)
        vel.flags.writeable = False
        for arm in self._arm_list:
            arm.dq = vel[arm.sl]
        self.q = q_new
        self._time = self._step_count * dt
        self._update_kinematics()
        for gripper in self._gripper_list:
            if gripper.is_moving:
                gripper.step(dt)
        world.update(dt, self._gripper_poses)
        if world.version != self._world_version:
            self._sync_collision_objects()
        snap = self._snapshot = self._take_snapshot()
        return snap
