"""How the simulated Baxter's motor controller turns commands into joint motion.

Per step and arm: the command becomes a joint velocity (velocity mode: the last command,
or zero once it is older than the timeout; position modes: toward the target at a limited
speed), velocities are clipped to the URDF limits, positions to the joint limits, and a
motion that collides anywhere along the step is refused for the arm that causes it. Each
of these is reported on the robot's event bus when it starts and at most once a second
while it lasts, so a log shows every episode without a flood of identical lines.

Collisions. A step moves the arms along the straight joint-space segment from the last
configuration to the new one (constant velocity over the step). The segment is checked
(:meth:`~hal.sim.collision_checker.CollisionChecker.first_collision`): one check of the new
configuration when no point moves more than
:data:`~hal.sim.collision_checker.RESOLUTION` (the normal case at 100 Hz), else checks
spaced by that resolution, so a large step (a low rate, a raw position target) cannot
jump through an obstacle. A refused arm stays where it was, and where it was is free: so
the arms' motion never ends a step in collision, whatever the rate. (Only what is not an
arm motion can put the robot in collision: a teleport, an object moved onto it, fingers
closing on an object they cannot grasp; from there the arms' motion is refused.)

``collision_every`` n > 1 lets the check be skipped, but only where it is provably not
needed: when a check finds the new configuration clear by
:data:`~hal.sim.collision_checker.CLEARANCE` (every pair that much farther apart than it
must be), the next n - 1 steps are not checked while their displacement bound from that
configuration stays below the clearance (they are then free, all along their segments);
anything else is checked as with n = 1. Near an obstacle every step is checked.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hal.arm import ControlMode, FloatArray
from hal.events import Event, EventBus, EventKind
from hal.exceptions import HalError
from hal.sim.collision_checker import CLEARANCE, RESOLUTION

if TYPE_CHECKING:
    from hal.sim.collision_checker import CollisionChecker
    from hal.sim.sim_arm import SimArm

# read every step: an enum member through its class costs ~85 ns, a module global ~5 ns
_VELOCITY, _POSITION = ControlMode.VELOCITY, ControlMode.POSITION


class EventThrottle:
    """Decides when a lasting condition (a clip, a refusal) is reported: when it starts,
    then at most once every ``period`` s while it lasts."""

    def __init__(self, period: float = 1.0) -> None:
        self.period = period
        self.active = False
        self.last = -np.inf

    def should_emit(self, happening: bool, now: float) -> bool:
        """Record whether the condition holds at ``now``; True when it should be reported."""
        if not happening:
            self.active = False
            return False
        emit = (not self.active) or now - self.last >= self.period
        self.active = True
        if emit:
            self.last = now
        return emit


class MotorController:
    """The command processing of :class:`~hal.sim.sim_baxter.SimBaxter`.

    Args:
        arms: the robot's arms, in the order of the configuration vector.
        nq: size of the robot's configuration vector.
        events: where events go.
        velocity_timeout: s after which an unrenewed velocity command counts as zero.
        collisions: the collision checker, or None to move without checking.
        collision_every: up to ``collision_every - 1`` steps in a row go unchecked while a
            clearance certificate holds (see the module docstring); 1: check every step
            that moves.
    """

    def __init__(
        self,
        arms: list[SimArm],
        nq: int,
        events: EventBus,
        velocity_timeout: float,
        collisions: CollisionChecker | None,
        collision_every: int = 10,
    ) -> None:
        if collision_every < 1:
            raise HalError(f"collision_every must be at least 1, got {collision_every}")
        self.arms = arms
        self.events = events
        self.velocity_timeout = velocity_timeout
        self.collisions = collisions
        self.collision_every = collision_every
        self._moved = np.zeros(nq)  # scratch of the displacement bound
        # the clearance certificate (collision_every > 1): a configuration found clear,
        # the checker's version then (-1: none), steps skipped since, steps until the
        # next attempt after one that failed
        self._clear_at = np.zeros(nq)
        self._clear_version = -1
        # the bytes of the last configuration found inside the certificate's ball: the
        # next step starts there (unless it was changed since, e.g. the fingers moved),
        # so its start needs no second test
        self._in_ball: bytes | None = None
        self._skipped = 0
        self._clear_retry = 0
        self._timeout_s = velocity_timeout + 1e-9
        self._zeros7 = np.zeros(7)
        self._zeros7.flags.writeable = False
        self._dq = np.zeros(nq)
        self._still: set[str] = set()  # arms whose rows of _dq are zero
        self._lower = np.full(nq, -np.inf)
        self._upper = np.full(nq, np.inf)
        for arm in arms:
            self._lower[arm.sl] = arm.lower
            self._upper[arm.sl] = arm.upper
        kinds = (
            EventKind.VELOCITY_CLIPPED,
            EventKind.POSITION_CLIPPED,
            EventKind.COLLISION_REFUSED,
        )
        self._throttles = {(arm.name, kind): EventThrottle() for arm in arms for kind in kinds}
        self._limit_active = False
        self._collision_active = False
        #: each arm's velocity limits (rad/s), their negatives and its velocity clips'
        #: throttle, looked up once (every step needs them; an arm's limits do not change)
        self._per_arm = {
            arm.name: (
                arm.velocity_limit,
                -arm.velocity_limit,
                self._throttles[(arm.name, EventKind.VELOCITY_CLIPPED)],
            )
            for arm in arms
        }
        #: external pushes: arm -> (joint velocity (7,) rad/s, until robot time s)
        self.pushes: dict[str, tuple[FloatArray, float]] = {}

    @property
    def near_obstacle(self) -> bool:
        """Whether the arms may be near something: no clearance certificate holds (the
        last checked configuration was not found :data:`CLEARANCE` clear, or the world
        changed since); always True when every step is checked (``collision_every`` 1)."""
        checker = self.collisions
        return checker is not None and self._clear_version != checker.version

    # -- one step ------------------------------------------------------------------------
    def next_configuration(self, q: FloatArray, dt: float, now: float) -> FloatArray:
        """The configuration after ``dt`` s from ``q`` (nq,), all safety rules applied."""
        dq, zeros, still = self._dq, self._zeros7, self._still
        pushes = self.pushes
        for arm in self.arms:
            velocity = self._arm_velocity(arm, q, dt, now)
            if pushes and arm.name in pushes:  # an outside hand moves the arm as well
                push, until = pushes[arm.name]
                if now < until - 1e-9:
                    velocity = velocity + push
                else:
                    del pushes[arm.name]
            if velocity is zeros:  # holding still (or timed out): the rows may be 0 already
                if arm.name in still:
                    continue
                still.add(arm.name)
            else:
                still.discard(arm.name)
            dq[arm.sl] = velocity
        q_next = q + dq * dt
        q_new = np.minimum(np.maximum(q_next, self._lower), self._upper)
        if self._limit_active or q_new.tolist() != q_next.tolist():
            self._limit_events(q_new, q_next, now)
        checker = self.collisions
        if checker is None:
            return q_new
        moved = self._moved  # in place: this runs every step
        np.subtract(q_new, q, out=moved)
        np.abs(moved, out=moved)
        bound = moved.dot(checker.reach)  # m, see CollisionChecker.displacement_bound
        if bound == 0.0:  # no arm moves (the fingers and the head do not move here)
            hit = None
        elif self.collision_every > 1:
            hit = self._check_sparsely(q, q_new, bound)
        elif bound <= RESOLUTION:  # the normal case: one check
            hit = q_new if checker.in_collision(q_new) else None
        else:
            hit = checker.first_collision(q, q_new, bound)
        if hit is not None:
            return self._refuse_colliding(q, q_new, hit, now)
        if self._collision_active:
            self._collision_active = False
            for arm in self.arms:
                self._throttles[(arm.name, EventKind.COLLISION_REFUSED)].active = False
        return q_new

    def _check_sparsely(self, q: FloatArray, q_new: FloatArray, bound: float) -> FloatArray | None:
        """:meth:`next_configuration`'s check with ``collision_every > 1``: the first
        configuration in collision on the step's segment from ``q`` to ``q_new``, or None;
        no check while the clearance certificate covers both ends (up to
        ``collision_every - 1`` steps in a row)."""
        checker = self.collisions
        assert checker is not None
        if (
            self._clear_version == checker.version
            and self._skipped < self.collision_every - 1
            and self._in_clear_ball(q_new)
            and (q.tobytes() == self._in_ball or self._in_clear_ball(q))
        ):  # the segment lies in the ball (it is convex): free
            self._skipped += 1
            self._in_ball = q_new.tobytes()
            return None
        if self._clear_retry > 0:
            self._clear_retry -= 1
        elif bound < CLEARANCE:
            if checker.is_clear(q_new):  # the segment lies in q_new's ball: free
                np.copyto(self._clear_at, q_new)
                self._clear_version = checker.version
                self._skipped = 0
                self._in_ball = q_new.tobytes()
                return None
            self._clear_retry = self.collision_every - 1  # near something: check each step
        self._clear_version = -1
        if bound <= RESOLUTION:
            return q_new if checker.in_collision(q_new) else None
        return checker.first_collision(q, q_new, bound)

    def _in_clear_ball(self, q: FloatArray) -> bool:
        """Whether ``q``'s displacement bound from the certificate's configuration is below
        :data:`CLEARANCE` (then ``q`` is free: see CollisionChecker.is_clear)."""
        checker = self.collisions
        assert checker is not None
        moved = self._moved
        np.subtract(q, self._clear_at, out=moved)
        np.abs(moved, out=moved)
        return bool(moved.dot(checker.reach) < CLEARANCE)

    def _arm_velocity(self, arm: SimArm, q: FloatArray, dt: float, now: float) -> FloatArray:
        """The joint velocity applied for ``arm`` this step, in rad/s."""
        vmax, neg_vmax, throttle = self._per_arm[arm.name]
        if arm.mode is _VELOCITY:
            if now - arm.velocity_stamp > self._timeout_s:
                if not arm.timed_out:
                    arm.timed_out = True
                    self.events.emit(
                        Event(
                            now,
                            EventKind.VELOCITY_TIMEOUT,
                            arm.name,
                            f"{arm.name} arm: no velocity command for more than "
                            f"{self.velocity_timeout} s; stopping",
                            {"last_command_time": arm.velocity_stamp},
                        )
                    )
                return self._zeros7
            command = arm.velocity_command
            clipped = np.minimum(np.maximum(command, neg_vmax), vmax)
            # lists compare in a fraction of an array comparison's time
            if throttle.active or clipped.tolist() != command.tolist():
                over = clipped != command
                if throttle.should_emit(bool(over.any()), now):
                    detail = {"requested": command.tolist(), "applied": clipped.tolist()}
                    self._clip_event(arm, EventKind.VELOCITY_CLIPPED, over, now, detail)
            return clipped
        current = q[arm.sl]
        if arm.target.tolist() == current.tolist():  # holding still: nothing to compute
            return self._zeros7
        vlim = vmax * arm.position_speed if arm.mode is _POSITION else vmax
        err = (arm.target - current) * (1.0 / dt)
        return np.minimum(np.maximum(err, -vlim), vlim)

    # -- events --------------------------------------------------------------------------
    def _clip_event(
        self, arm: SimArm, kind: EventKind, mask: FloatArray, now: float, detail: dict
    ) -> None:
        joints = [arm.joint_names[i] for i in np.flatnonzero(mask)]
        if kind is EventKind.VELOCITY_CLIPPED:
            what, action = "velocity command above the limit", "clipped"
        else:
            what, action = "joint limit reached", "held at the limit"
        self.events.emit(
            Event(
                now,
                kind,
                arm.name,
                f"{arm.name} arm: {what} for {', '.join(joints)}; {action}",
                {"joints": joints, **detail},
            )
        )

    def _limit_events(self, q_new: FloatArray, q_next: FloatArray, now: float) -> None:
        active = False
        for arm in self.arms:
            hit = q_new[arm.sl] != q_next[arm.sl]
            throttle = self._throttles[(arm.name, EventKind.POSITION_CLIPPED)]
            # position targets are clipped (and reported) when commanded; here only
            # velocity commands can run into a limit
            happening = bool(hit.any()) and arm.mode is ControlMode.VELOCITY
            if throttle.should_emit(happening, now):
                self._clip_event(arm, EventKind.POSITION_CLIPPED, hit, now, {})
            active = active or throttle.active
        self._limit_active = active

    def _refuse_colliding(
        self, q_old: FloatArray, q_new: FloatArray, hit: FloatArray, now: float
    ) -> FloatArray:
        """``q_new`` with the motion of the arm(s) causing the collision undone (they stay
        at ``q_old``); ``hit``: a configuration in collision on the step's segment."""
        checker = self.collisions
        assert checker is not None
        pairs = checker.colliding_pairs(hit)
        moved = [arm for arm in self.arms if q_new[arm.sl].tolist() != q_old[arm.sl].tolist()]
        refused = []
        if len(moved) == 2:  # blame an arm whose own motion collides
            for arm in moved:
                solo = q_old.copy()
                solo[arm.sl] = q_new[arm.sl]
                bound = checker.displacement_bound(q_old, solo)
                if checker.first_collision(q_old, solo, bound) is not None:
                    refused.append(arm)
        if not refused:  # only their motion together collides: stop both
            refused = list(moved)
        out = q_new.copy()
        self._collision_active = True
        shown = "; ".join(f"{a} with {b}" for a, b in pairs[:4])
        if len(pairs) > 4:
            shown += f"; and {len(pairs) - 4} more"
        for arm in self.arms:
            throttle = self._throttles[(arm.name, EventKind.COLLISION_REFUSED)]
            if arm not in refused:
                throttle.should_emit(False, now)
                continue
            out[arm.sl] = q_old[arm.sl]
            if throttle.should_emit(True, now):
                self.events.emit(
                    Event(
                        now,
                        EventKind.COLLISION_REFUSED,
                        arm.name,
                        f"{arm.name} arm: command refused, it would collide ({shown})",
                        {"pairs": [list(p) for p in pairs]},
                    )
                )
        return out
