"""The simulated Baxter: Pinocchio kinematics on the real URDF, Baxter's control modes."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from hal.arm import Arm, FloatArray
from hal.diff_ik import solve_ik
from hal.events import EventBus
from hal.exceptions import CommandError, HalError
from hal.gripper import Gripper
from hal.robot import Robot
from hal.sim.baxter_model import load_model
from hal.sim.collision_checker import CollisionChecker
from hal.sim.motor_controller import MotorController
from hal.sim.sim_arm import SimArm
from hal.sim.sim_gripper import SimGripper
from hal.sim.sim_world import SimWorld, WorldConfig

logger = logging.getLogger(__name__)

#: Start pose of the right arm: gripper 0.2 m above the table, pointing forward, ready to
#: grasp a bottle from above (gripper frame at about (0.62, -0.45, 0.12) m).
RIGHT_START = (-0.513, -0.224, 0.319, 2.39, 2.028, 1.517, -0.65)
#: The left arm's pose holding the glass upright in front of the robot: gripper pointing
#: forward (its z along base x, its x along base y), frame at about (0.78, 0.08, 0.05) m.
LEFT_GLASS = (-0.422, 0.189, -0.731, 1.942, -2.738, 1.807, -0.683)


@dataclass(frozen=True)
class SimBaxterConfig:
    """Settings of the simulated robot.

    Attributes:
        rate_hz: control rate; one :meth:`SimBaxter.step` advances ``1 / rate_hz`` s.
        velocity_timeout: a velocity command not renewed within this many s decays to 0
            (Baxter's motor controller does the same; 0.2 s on the real robot).
        check_collisions: refuse motions that collide (arms, torso, head, pedestal, table).
        collision_every: check every n-th step (1: every step).
        q_left, q_right: initial joint positions in rad.
        glass_in_left: the left gripper starts holding the glass.
        world: where the table, bottle and glass are.
    """

    rate_hz: float = 100.0
    velocity_timeout: float = 0.2
    check_collisions: bool = True
    collision_every: int = 1
    q_left: Sequence[float] = LEFT_GLASS
    q_right: Sequence[float] = RIGHT_START
    glass_in_left: bool = True
    world: WorldConfig = field(default_factory=WorldConfig)


class SimBaxter(Robot):
    """Baxter simulated kinematically, as its motor controller would execute commands.

    Each :meth:`step`, per arm:

    1. the command becomes a joint velocity: velocity mode uses the last command, or 0 if
       it is older than ``velocity_timeout`` (a ``velocity_timeout`` event is emitted once);
       position mode moves toward the target at ``position_speed`` times the limits; raw
       position mode at the full limits;
    2. velocities beyond the URDF's limits are clipped (``velocity_clipped`` event);
    3. the new positions are kept inside the joint limits (``position_clipped`` event);
    4. if the new configuration collides, the offending arm's motion is refused and it
       holds still (``collision_refused`` event naming the geometry pairs).

    Then the grippers move and the world follows (attached objects, liquid).
    """

    def __init__(self, config: SimBaxterConfig | None = None) -> None:
        self.config = config or SimBaxterConfig()
        c = self.config
        if not c.rate_hz > 0:
            raise HalError(f"rate_hz must be positive, got {c.rate_hz}")
        self.model = load_model()
        self.data = self.model.createData()
        self.scratch_data = self.model.createData()
        self.events = EventBus()
        self.q = pin.neutral(self.model)
        self._time = 0.0
        self._step_count = 0
        self._world = SimWorld(c.world)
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
        if any(c.world.glass_offset):
            self._move_left_for_glass(np.asarray(c.world.glass_offset, dtype=float))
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
        self._collision_every = c.collision_every
        self._gripper_list = list(self._grippers.values())
        table = np.eye(4)
        table[:3, 3] = c.world.table_center
        self.collisions: CollisionChecker | None = (
            CollisionChecker(self.model, table, c.world.table_size) if c.check_collisions else None
        )
        self.controller = MotorController(
            self._arm_list, self.model.nq, self.events, c.velocity_timeout, self.collisions
        )
        self._update_kinematics()
        if self.collisions is not None:
            pairs = self.collisions.colliding_pairs(self.q)
            if pairs:
                raise HalError(f"initial configuration collides: {pairs}")
        if c.glass_in_left:
            self._world.place_in_gripper("glass", "left", self.gripper_pose("left"))
            self._grippers["left"].hold("glass", 2 * c.world.glass_radius)
        self._update_kinematics()
        self._world.update(0.0, self._gripper_poses)

    def _move_left_for_glass(self, offset: FloatArray) -> None:
        """Solve the left arm's joints so that its gripper (and glass) moves by ``offset``."""
        arm = self._arms["left"]
        target = arm.forward_kinematics(q=arm.q)
        target[:3, 3] += offset
        q, residual = solve_ik(arm, target, arm.q, iterations=600)
        if residual > 1e-3:
            raise HalError(
                f"glass offset {offset.tolist()} m is out of the left arm's reach "
                f"(inverse kinematics residual {residual:.3g})"
            )
        self.q[arm.sl] = q
        arm.target = q.copy()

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

    def link_transforms(self) -> dict[str, FloatArray]:
        pin.updateFramePlacements(self.model, self.data)
        out = {}
        for fid, frame in enumerate(self.model.frames):
            if frame.type == pin.FrameType.BODY:
                out[frame.name] = self.data.oMf[fid].homogeneous.copy()
        return out

    def parent_links(self) -> dict[str, str]:
        """Each body frame's parent body frame (for a transform tree), by name."""
        out = {}
        for frame in self.model.frames:
            if frame.type != pin.FrameType.BODY:
                continue
            parent = frame.parentFrame
            while parent > 0 and self.model.frames[parent].type != pin.FrameType.BODY:
                parent = self.model.frames[parent].parentFrame
            out[frame.name] = self.model.frames[parent].name if parent > 0 else "world"
        return out

    # -- simulation-only helpers -------------------------------------------------------
    def teleport(self, side: str, q: Sequence[float]) -> None:
        """Put arm ``side`` at ``q`` at once, without a command (tests, set-up)."""
        arm = self.sim_arm(side)
        vec = arm.as_joint_vector(q, "joint positions", arm.q)
        if np.any(vec < arm.lower) or np.any(vec > arm.upper):
            raise CommandError(f"{side} arm: teleport target outside the joint limits")
        self.q[arm.idx_q] = vec
        arm.target = vec.copy()
        arm.dq[:] = 0.0
        self._update_kinematics()
        self._world.update(0.0, self._gripper_poses)

    def step(self) -> None:
        dt = self._dt
        q_old = self.q
        self._step_count += 1
        check = self._step_count % self._collision_every == 0
        q_new = self.controller.next_configuration(q_old, dt, self._time, check)
        vel = (q_new - q_old) * (1.0 / dt)
        for arm in self._arm_list:
            arm.dq = vel[arm.sl]
        self.q = q_new
        self._time = self._step_count * dt
        self._update_kinematics()
        for gripper in self._gripper_list:
            if gripper.is_moving:
                gripper.step(dt)
        self._world.update(dt, self._gripper_poses)
