"""Build the robot and its world from a task file, drawing the random parts from a seed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hal.diff_ik import solve_ik
from hal.sim.sim_baxter import LEFT_GLASS, RIGHT_START, SimBaxter, SimBaxterConfig
from hal.sim.sim_world import WorldConfig
from orchestrator.exceptions import TaskRuntimeError
from orchestrator.schema.models import RobotSpec


@dataclass(frozen=True)
class WorldDraw:
    """What the seed chose: the bottle's position and the glass (left gripper) offset [m]."""

    seed: int | None
    bottle_xy: tuple[float, float]
    glass_offset: tuple[float, float, float]

    def to_dict(self) -> dict[str, object]:
        return {
            "seed": self.seed,
            "bottle_xy": list(self.bottle_xy),
            "glass_offset": list(self.glass_offset),
        }


def draw_world(spec: RobotSpec, seed: int | None) -> WorldDraw:
    """The world for ``seed`` (None: the nominal world): uniform within the file's ranges,
    from ``numpy.random.default_rng(seed)`` (bottle dx, dy, then glass dx, dy, dz)."""
    bottle = spec.world.bottle
    if seed is None:
        return WorldDraw(None, tuple(bottle.xy), (0.0, 0.0, 0.0))  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    db = rng.uniform(-1.0, 1.0, 2) * np.asarray(bottle.range)
    dg = rng.uniform(-1.0, 1.0, 3) * np.asarray(spec.world.glass.range)
    xy = (bottle.xy[0] + float(db[0]), bottle.xy[1] + float(db[1]))
    return WorldDraw(seed, xy, (float(dg[0]), float(dg[1]), float(dg[2])))


def build_robot(
    spec: RobotSpec, seed: int | None = None, base_dir: Path | None = None
) -> SimBaxter:
    """A simulated Baxter in the world of ``spec`` drawn with ``seed``.

    The glass offset moves the left gripper (which holds the glass) by solving its IK.

    Raises:
        TaskRuntimeError: the drawn left-arm pose cannot be reached.
    """
    return build_robot_with_draw(spec, draw_world(spec, seed), base_dir)


def build_robot_with_draw(
    spec: RobotSpec, draw: WorldDraw, base_dir: Path | None = None
) -> SimBaxter:
    """A simulated Baxter in the world ``draw`` (or, for a teaching task whose mocap
    session says where things were, in that scene; paths relative to ``base_dir``)."""
    if spec.mocap is not None and spec.mocap.scene_from_session:
        return _scene_robot(spec, base_dir or Path("."))
    bottle = spec.world.bottle
    world = WorldConfig(
        bottle_xy=draw.bottle_xy, bottle_yaw_deg=bottle.yaw_deg, liquid_ml=spec.world.liquid_ml
    )
    config = SimBaxterConfig(
        rate_hz=spec.rate_hz,
        check_collisions=spec.check_collisions,
        collision_every=spec.collision_every,
        q_left=spec.q_left or LEFT_GLASS,
        q_right=spec.q_right or RIGHT_START,
        world=world,
    )
    try:
        robot = SimBaxter(config)
    except Exception as err:
        raise TaskRuntimeError(f"cannot build the simulated robot: {err}") from err
    if any(draw.glass_offset):
        left = robot.arm("left")
        target = np.array(robot.gripper_pose("left"))
        target[:3, 3] += np.asarray(draw.glass_offset)
        q, residual = solve_ik(left, target)
        if residual > 1e-3:
            raise TaskRuntimeError(
                f"the left gripper cannot reach the glass offset {list(draw.glass_offset)} m "
                f"(IK residual {residual:.3g})"
            )
        robot.teleport("left", q.tolist())
    return robot


def _scene_robot(spec: RobotSpec, base_dir: Path) -> SimBaxter:
    from hal.exceptions import FrameworkError
    from hal.mocap.session import read_session
    from hal.sim.operator.scene import build_robot as scene_robot
    from hal.teleop.simulated import scene_from_metadata

    assert spec.mocap is not None
    path = base_dir / spec.mocap.session
    try:
        session = read_session(path)
        if "task" not in session.metadata:
            raise TaskRuntimeError(f"{path}: no scene metadata (task, bottle, glass, start)")
        task, scene, gripper_path = scene_from_metadata(session)
        return scene_robot(task, scene, gripper_path)
    except FrameworkError as err:
        if isinstance(err, TaskRuntimeError):
            raise
        raise TaskRuntimeError(f"cannot set up the scene of {path}: {err}") from err
