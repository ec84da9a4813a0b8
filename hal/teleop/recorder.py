"""Records one arm's end-effector and joint states into a :class:`Demonstration`."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hal.arm import Arm
from hal.demonstration import Demonstration
from hal.pose import align_hemisphere
from hal.teleop.body_frame import FloatArray
from hal.teleop.saturation import TickTarget


class DemoRecorder:
    """Samples an arm at the teleoperation rate (METHOD §5).

    Each :meth:`sample` stores the time, the gripper pose (base frame), the joint state
    and, given one, the teleoperation's target of the tick (:class:`TickTarget`: desired,
    saturated, what saturated it); the targets are stored if every sample has one.
    :meth:`demonstration` derives the velocities by finite differences over ``dt``:
    ``v_k = (p_k - p_{k-1}) / dT`` with ``v_0 = 0``, and the angular velocity (rad/s, base
    axes) from the rotation vector of ``R_k R_{k-1}^T``.

    Args:
        arm: the recorded arm.
        dt: sampling period in s (0.02 at 50 Hz).
    """

    def __init__(self, arm: Arm, dt: float = 0.02) -> None:
        self.arm = arm
        self.dt = dt
        self._pose: list[FloatArray] = []
        self._q: list[FloatArray] = []
        self._dq: list[FloatArray] = []
        self._targets: list[TickTarget | None] = []

    def sample(self, target: TickTarget | None = None) -> None:
        """Store the arm's current state (and the tick's ``target``)."""
        state = self.arm.state()
        self._pose.append(self.arm.forward_kinematics())
        self._q.append(state.q)
        self._dq.append(state.dq)
        self._targets.append(target)

    @property
    def poses(self) -> list[FloatArray]:
        """The sampled gripper poses, (4, 4) each (base frame)."""
        return self._pose

    @property
    def targets(self) -> list[TickTarget | None]:
        """The tick targets of the samples (None where a sample had none)."""
        return self._targets

    def __len__(self) -> int:
        return len(self._pose)

    def demonstration(self, metadata: dict[str, object] | None = None) -> Demonstration:
        """The samples so far as a demonstration (times from 0)."""
        n = len(self._pose)
        T = np.asarray(self._pose).reshape(n, 4, 4)
        pos = T[:, :3, 3].copy()
        rot = Rotation.from_matrix(T[:, :3, :3])
        quat = rot.as_quat()
        quat[quat[:, 3] < 0] *= -1.0  # one hemisphere, then keep it continuous
        quat = align_hemisphere(quat)
        lin = np.zeros((n, 3))
        ang = np.zeros((n, 3))
        if n > 1:
            lin[1:] = np.diff(pos, axis=0) / self.dt
            ang[1:] = (rot[1:] * rot[:-1].inv()).as_rotvec() / self.dt
        targets = [t for t in self._targets if t is not None]
        teleop: dict[str, object] = {}
        if n and len(targets) == n:
            teleop = {
                "target": np.array([t.target for t in targets], dtype=float),
                "desired": np.array([t.desired for t in targets], dtype=float),
                "saturation": [t.kind for t in targets],
            }
        return Demonstration(
            t=np.arange(n, dtype=float) * self.dt,
            position=pos,
            orientation=quat,
            linear_velocity=lin,
            angular_velocity=ang,
            joint_names=list(self.arm.joint_names),
            q=np.asarray(self._q).reshape(n, 7),
            dq=np.asarray(self._dq).reshape(n, 7),
            metadata=dict(metadata or {}),
            **teleop,  # type: ignore[arg-type]
        )
