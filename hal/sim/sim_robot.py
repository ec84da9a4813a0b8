"""A simulated robot built from its description: Pinocchio kinematics on the real URDF,
a motor controller with the declared control modes, coal collision checks.

:class:`SimRobot` is generic: everything robot-specific (model files, arms, grippers,
limits, base pose, home configuration, control and collision settings) comes from its
:class:`~hal.sim.robot_description.SimRobotDescription`. A robot type is a subclass that
names its description and is registered in :data:`hal.robot.ROBOTS`
(:mod:`hal.sim.sim_baxter`, :mod:`hal.sim.sim_panda`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from types import MappingProxyType
from typing import ClassVar

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from hal.arm import Arm, FloatArray
from hal.collision_distance import CollisionDistance
from hal.diff_ik import solve_ik
from hal.events import Event, EventBus, EventKind
from hal.exceptions import CommandError, HalError, UnknownNameError
from hal.gripper import Gripper
from hal.robot import LinkTree, Robot, RobotDescription, RobotModelFiles, RobotParams
from hal.scene import ResolvedScene
from hal.sim import robot_model
from hal.sim.collision_checker import CollisionChecker, CollisionObject, object_shape
from hal.sim.link_tree import frame_names, moving_ids
from hal.sim.link_tree import link_tree as link_tree_of
from hal.sim.motor_controller import MotorController
from hal.sim.robot_description import SimRobotDescription
from hal.sim.sim_arm import SimArm
from hal.sim.sim_gripper import SimGripper
from hal.sim.sim_robot_config import SimRobotConfig, SimRobotParams
from hal.sim.sim_world import SimWorld
from hal.snapshot import ArmSnapshot, GripperSnapshot, Snapshot
from hal.snapshot import build as _new  # each step's snapshots, without a Python frame

logger = logging.getLogger(__name__)

_ZEROS7 = np.zeros(7)
_ZEROS7.flags.writeable = False


class SimRobot(Robot):
    """A robot simulated kinematically, as its motor controller would execute commands.

    Each :meth:`step`, per arm:

    1. the command becomes a joint velocity: velocity mode uses the last command, or 0 if
       it is older than ``velocity_timeout`` (a ``velocity_timeout`` event is emitted once);
       position mode moves toward the target at ``position_speed`` times the limits; raw
       position mode at the full limits;
    2. velocities beyond the limits are clipped (``velocity_clipped`` event);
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

    #: what the robot is (a subclass names its description file)
    description: ClassVar[SimRobotDescription]
    Params: ClassVar[type[RobotParams]] = SimRobotParams

    def __init__(
        self, config: SimRobotConfig | None = None, scene: ResolvedScene | None = None
    ) -> None:
        desc = self.description
        c = config or SimRobotConfig()
        timeout = c.velocity_timeout
        if timeout is None:
            timeout = desc.control.velocity_timeout
        check = desc.collision.check if c.check_collisions is None else c.check_collisions
        #: the settings, the description's defaults filled in
        self.config = c = SimRobotConfig(
            c.rate_hz,
            timeout,
            check,
            c.collision_every,
            MappingProxyType(dict(c.initial)),
            tuple(c.disturbances),
        )
        if not c.rate_hz > 0:
            raise HalError(f"rate_hz must be positive, got {c.rate_hz}")
        every = c.collision_every
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise HalError(f"collision_every must be an integer of at least 1, got {every!r}")
        unknown = (set(c.initial) | {d.arm for d in c.disturbances}) - set(desc.arms)
        if unknown:
            raise UnknownNameError("arm", sorted(unknown)[0], desc.arms)
        self._distance: CollisionDistance | None = None
        #: the pushes still to come, in time order
        self._scheduled = sorted(c.disturbances, key=lambda d: d.at_s)
        self.model = robot_model.load_model(desc)
        self.data = self.model.createData()
        self.scratch_data = self.model.createData()
        self.events = EventBus()
        #: counts changes of any gripper (its snapshot is taken again when it moves on)
        self.gripper_changes = 0
        # the gripper changes the fingers' joints and the still grippers were last seen at
        self._fingers_at = -1
        self._grippers_still_at = -1
        self._still_arms: set[str] = set()
        self._arm_snapshots: dict[str, ArmSnapshot] = {}
        self._step_events: list[Event] = []
        self.events.subscribe(self._step_events.append)
        self.q = pin.neutral(self.model)
        self._time = 0.0
        self._step_count = 0
        self._world = SimWorld(scene)
        self._gripper_poses: dict[str, FloatArray] = {}
        self._arms: dict[str, SimArm] = {}
        modes = frozenset(desc.control.modes)
        for side, spec in desc.arms.items():
            arm = SimArm(self, side, spec.joints, modes, desc.control.position_speed)
            q0 = c.initial.get(side, spec.home)
            vec = arm.as_joint_vector(q0, f"initial {side} joint positions", arm.q)
            if np.any(vec < arm.lower) or np.any(vec > arm.upper):
                raise HalError(f"initial {side} joint positions outside the joint limits: {vec}")
            self.q[arm.idx_q] = vec
            arm.target = vec.copy()
            self._arms[side] = arm
        gripping = {a: s.gripper for a, s in desc.arms.items() if s.gripper is not None}
        self._grippers = {
            side: SimGripper(self, side, g.max_width, g.speed, g.radial_tolerance)
            for side, g in gripping.items()
        }
        self._arm_list = list(self._arms.values())
        self._dt = 1.0 / c.rate_hz
        self._gripper_fids = {
            side: self.model.getFrameId(f"{side}_gripper") for side in self._grippers
        }
        model = self.model
        self._finger_ids = {
            side: [model.getJointId(j) for j in g.finger_joints] for side, g in gripping.items()
        }
        self._finger_idx = {
            side: [model.joints[j].idx_q for j in ids] for side, ids in self._finger_ids.items()
        }
        upper = self.model.upperPositionLimit
        self._fingers = [
            (self._grippers[side], [(i, float(upper[i])) for i in self._finger_idx[side]])
            for side in self._grippers
        ]
        self._gripper_frames = [
            (side, fid, self._arms[side].sl) for side, fid in self._gripper_fids.items()
        ]
        self._gripper_keys: dict[str, bytes] = {}
        self._gripper_list = list(self._grippers.values())
        self._gripper_snapshot_at = -1
        self._grippers_snapshot: Mapping[str, GripperSnapshot] = MappingProxyType({})
        self._frames = frame_names(self.model, self._gripper_frame_names())
        self._tf_data = self.model.createData()
        #: how :meth:`moving_link_transforms` composes each moving link's transform in its
        #: parent (:func:`_link_plan`; None: not planned yet)
        self._tf_plan: tuple[FloatArray, list[int], FloatArray] | tuple[()] | None = None
        self._collision_shapes = {
            name: object_shape(self._world, name) for name in self._world.object_names
        }
        self.collisions: CollisionChecker | None = (
            CollisionChecker(
                self.model,
                robot_model.collision_model(desc, self.model),
                static_joints=robot_model.static_joint_ids(desc, self.model),
            )
            if check
            else None
        )
        self.controller = MotorController(
            self._arm_list,
            self.model.nq,
            self.events,
            timeout,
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

    @classmethod
    def _gripper_frame_names(cls) -> tuple[str, ...]:
        return tuple(f"{arm}_gripper" for arm in cls.description.gripper_arms)

    # -- the plug-in side ------------------------------------------------------------
    @classmethod
    def describe(cls, params: RobotParams) -> RobotDescription:
        desc = cls.description
        frames = frame_names(robot_model.load_model(desc), cls._gripper_frame_names())
        return RobotDescription(desc.arm_names, desc.gripper_arms, frames)

    @classmethod
    def from_scene(cls, params: RobotParams, scene: ResolvedScene) -> SimRobot:
        """The robot in ``scene``; an object held in a gripper whose position is drawn
        moves that gripper (its arm's inverse kinematics)."""
        p = (
            params
            if isinstance(params, SimRobotParams)
            else cls.Params.model_validate(params.model_dump())
        )
        assert isinstance(p, SimRobotParams)
        config = SimRobotConfig(
            rate_hz=p.rate_hz,
            velocity_timeout=p.velocity_timeout,
            check_collisions=p.check_collisions,
            collision_every=p.collision_every,
            initial=dict(p.initial),
            disturbances=tuple(p.disturbances),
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
        if self._fingers_at != self.gripper_changes:  # else they are where they were
            self._fingers_at = self.gripper_changes
            for gripper, fingers in self._fingers:
                width = gripper.width / gripper.max_width
                for i, upper in fingers:
                    q[i] = width * upper
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        poses, keys = self._gripper_poses, self._gripper_keys
        still = self._still_arms  # the arms whose joints did not move
        still.clear()
        for side, fid, sl in self._gripper_frames:
            # a gripper frame moves with its arm's joints only: an arm that did not move
            # keeps its pose array (so whoever caches on it, the world too, reuses work)
            key = q[sl].tobytes()
            if keys.get(side) == key:
                still.add(side)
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
        return robot_model.model_files(self.description.model)

    def moving_link_transforms(self, configuration: FloatArray) -> FloatArray:
        model = self.model
        data = self._tf_data
        pin.forwardKinematics(model, data, np.asarray(configuration, dtype=float))
        if self._tf_plan is None:
            self._tf_plan = _link_plan(model)
        plan = self._tf_plan
        if plan:  # each link in its parent: constant @ its joint's motion @ constant
            before, joints, after = plan
            liMi = data.liMi
            return before @ np.array([liMi[j].homogeneous for j in joints]) @ after
        pin.updateFramePlacements(model, data)
        oMf = data.oMf
        parents, children = moving_ids(model)
        P = np.array([oMf[i].homogeneous for i in parents])
        C = np.array([oMf[i].homogeneous for i in children])
        return np.linalg.inv(P) @ C

    # -- the world in the collision model --------------------------------------------
    def _hand_geometry(self, side: str) -> frozenset[str]:
        """Geometry of the ``side`` hand: on the gripper frame's joint and the fingers."""
        assert self.collisions is not None
        ids = {self.model.frames[self._gripper_fids[side]].parentJoint, *self._finger_ids[side]}
        return self.collisions.geometry_names_on(ids)

    def _sync_collision_objects(self) -> None:
        """Put the world's objects into the collision model as they are now."""
        world = self._world
        self._world_version = world.version
        if self.collisions is None:
            return
        hands = {side: self._hand_geometry(side) for side in self._grippers}
        all_hands = frozenset().union(*hands.values())
        objects = []
        for name in world.object_names:
            spec = world.spec(name)
            holders = world.held_by(name)
            # a free graspable object may meet every hand (one closes around it); a held
            # one only its holders' hands and those the scene allows (a handover)
            free = spec.graspable and not holders
            allowed = world.scene.spec.allowed(name)
            objects_allowed = allowed & set(world.object_names)
            touch = (all_hands if free else frozenset()) | objects_allowed
            for other in allowed - objects_allowed:  # <arm>_gripper: its hand
                arm = other.removesuffix("_gripper")
                if arm not in hands:
                    raise HalError(
                        f"scene: allowed_contacts: {other!r} is not a gripper of the robot "
                        f"(grippers: {', '.join(f'{a}_gripper' for a in hands)})"
                    )
                touch = touch | hands[arm]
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
        last = self._arm_snapshots
        for side, arm in self._arms.items():
            snap = last.get(side)
            pose = poses[side]
            # an arm that did not move keeps its snapshot (its pose array and velocity are
            # the same read-only arrays; its joints, in the last vector, too)
            if snap is None or snap.gripper_pose is not pose or snap.dq is not arm.dq:
                snap = last[side] = _new(ArmSnapshot, (q[arm.sl], arm.dq, pose))
            arms[side] = snap
        # the grippers' mapping is kept while no gripper changed (most steps)
        if self.gripper_changes != self._gripper_snapshot_at:
            self._gripper_snapshot_at = self.gripper_changes
            self._grippers_snapshot = MappingProxyType(
                {
                    g.name: GripperSnapshot(g.width, g.holding, g.is_moving)
                    for g in self._gripper_list
                }
            )
        step_events = self._step_events
        if step_events:  # (most steps have none: nothing to copy or clear)
            events = tuple(step_events)
            step_events.clear()
        else:
            events = ()
        world = self._world
        return _new(
            Snapshot,
            (
                self._time,
                MappingProxyType(arms),
                self._grippers_snapshot,
                world.snapshot(),
                world.figures(),
                events,
                q,
            ),
        )

    def snapshot(self) -> Snapshot:
        return self._snapshot

    # -- simulation-only helpers -------------------------------------------------------
    def collision_distance(self) -> CollisionDistance | None:
        """:class:`~hal.checker_distance.CheckerDistance` on this robot's collision
        checker (None: built with ``check_collisions`` off); one per robot."""
        if self._distance is None and self.collisions is not None:
            from hal.checker_distance import collision_distance

            self._distance = collision_distance(self)
        return self._distance

    def push(self, side: str, displacement: ArrayLike, duration_s: float) -> None:
        """An outside hand moves arm ``side``'s gripper by ``displacement`` (3,) m (base
        frame) over ``duration_s`` s, on top of its commands (simulation only: a
        disturbance for tests and monitors). The push is the joint velocity that moves the
        gripper so at the configuration now (least squares, no faster than the arm's
        joints can go); joint limits and collisions apply as to any motion. Logged as a
        ``disturbance`` event.

        Raises:
            UnknownNameError: no arm ``side``. CommandError: not a (3,) finite displacement
                or a duration that is not positive.
        """
        arm = self.sim_arm(side)
        d = np.asarray(displacement, dtype=float)
        if d.shape != (3,) or not np.isfinite(d).all() or not duration_s > 0:
            raise CommandError(
                f"push: expected a displacement of 3 finite numbers (m) and a positive "
                f"duration, got {d.tolist()} over {duration_s!r} s"
            )
        J = arm.jacobian()[:3]
        dq = np.linalg.pinv(J) @ (d / float(duration_s))
        fastest = float(np.max(np.abs(dq) / arm.velocity_limit))
        if fastest > 1.0:
            dq = dq / fastest
        self.controller.pushes[side] = (dq, self._time + float(duration_s))
        self.events.emit(
            Event(
                self._time,
                EventKind.DISTURBANCE,
                side,
                f"{side} arm pushed by {np.round(d, 3).tolist()} m over {duration_s:g} s",
                {"displacement_m": d.tolist(), "duration_s": float(duration_s)},
            )
        )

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
        while self._scheduled and self._scheduled[0].at_s <= self._time + 1e-9:
            d = self._scheduled.pop(0)
            self.push(d.arm, d.displacement_m, d.duration_s)
        q_old = self.q
        self._step_count += 1
        q_new = self.controller.next_configuration(q_old, dt, self._time)
        if q_new is q_old:
            q_new = q_old.copy()
        vel = (q_new - q_old) * (1.0 / dt)
        vel.flags.writeable = False
        self.q = q_new
        self._time = self._step_count * dt
        self._update_kinematics()
        still = self._still_arms
        for side, arm in self._arms.items():  # (an arm that did not move: exactly 0)
            arm.dq = _ZEROS7 if side in still else vel[arm.sl]
        if self._grippers_still_at != self.gripper_changes:  # one may be moving
            moving = False
            for gripper in self._gripper_list:
                if gripper.is_moving:
                    gripper.step(dt)
                    moving = True
            if not moving:  # none moves until one is changed
                self._grippers_still_at = self.gripper_changes
        world.update(dt, self._gripper_poses)
        if world.version != self._world_version:
            self._sync_collision_objects()
        snap = self._snapshot = self._take_snapshot()
        return snap


def _link_plan(model: pin.Model) -> tuple[FloatArray, list[int], FloatArray] | tuple[()]:
    """For :meth:`SimRobot.moving_link_transforms`: each moving link's transform in its
    parent link is ``before @ liMi[joint] @ after``, the placements of the two frames on
    their joints around the motion of the child's joint in its parent's, when the
    parent frame sits on the child joint's parent joint (for every moving link; else
    ``()``: the transforms are computed from the frames' world placements). About a
    quarter of the time: no placement of every frame, no matrix inverse."""
    parents, children = moving_ids(model)
    frames = model.frames
    before, joints, after = [], [], []
    for p, c in zip(parents, children):
        joint = frames[c].parentJoint
        if model.parents[joint] != frames[p].parentJoint:
            return ()
        before.append(frames[p].placement.inverse().homogeneous)
        joints.append(joint)
        after.append(frames[c].placement.homogeneous)
    return np.array(before), joints, np.array(after)
