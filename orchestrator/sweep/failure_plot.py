"""Where in the workspace a sweep's failures happen (matplotlib, Agg, PNG).

Two panels: a top view of the table (base frame, x forward, y to the robot's left) with
every world's bottle and glass positions, and the glass offsets the seeds drew. Successes
are small grey-green dots, every failure cause (``pour:check_failed``, ``error``) has its
own colour, drawn on top.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from orchestrator.sweep.world_record import SUCCESS, WorldRecord


@dataclass(frozen=True)
class Scene:
    """The nominal world, for the drawing (m, base frame).

    Attributes:
        table_xy: (2,) centre of the table top; table_size: (2,) its x and y extent.
        bottle_xy: (2,) the nominal bottle; bottle_range: (2,) +- its draw.
        glass_xy: (2,) the nominal glass; glass_range: (3,) +- the glass offset's draw.
    """

    table_xy: tuple[float, float]
    table_size: tuple[float, float]
    bottle_xy: tuple[float, float]
    bottle_range: tuple[float, float]
    glass_xy: tuple[float, float]
    glass_range: tuple[float, float, float]


def nominal_scene(loaded: object) -> Scene:
    """The :class:`Scene` of a task's nominal world (builds the simulated robot once)."""
    from orchestrator.schema.loader import LoadedTask
    from orchestrator.world_setup import build_robot

    assert isinstance(loaded, LoadedTask)
    spec = loaded.task.robot
    world = build_robot(spec).world
    table, glass = world.pose("table"), world.pose("glass")
    dims = world.dimensions("table")
    return Scene(
        table_xy=(float(table[0, 3]), float(table[1, 3])),
        table_size=(float(dims["size_x"]), float(dims["size_y"])),
        bottle_xy=(float(spec.world.bottle.xy[0]), float(spec.world.bottle.xy[1])),
        bottle_range=tuple(float(v) for v in spec.world.bottle.range),  # type: ignore[arg-type]
        glass_xy=(float(glass[0, 3]), float(glass[1, 3])),
        glass_range=tuple(float(v) for v in spec.world.glass.range),  # type: ignore[arg-type]
    )


def plot_failures(records: Sequence[WorldRecord], scene: Scene, path: Path, title: str) -> Path:
    """Draw the sweep's worlds into ``path`` (PNG, 100 dpi); returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    recs = sorted(records, key=lambda r: r.seed)
    causes = sorted({r.cause for r in recs if r.cause != SUCCESS})
    palette = plt.get_cmap("tab10")
    colour = {c: palette(i % 10) for i, c in enumerate(causes)}
    fig, (top, offs) = plt.subplots(1, 2, figsize=(12, 6), width_ratios=[1.3, 1])

    tx, ty = scene.table_xy
    sx, sy = scene.table_size
    # top view: y (left) on the horizontal axis pointing left, x (forward) up
    top.add_patch(Rectangle((ty - sy / 2, tx - sx / 2), sy, sx, facecolor="0.93",
                            edgecolor="0.5", label="table"))
    bx, by = scene.bottle_xy
    rx, ry = scene.bottle_range
    top.add_patch(Rectangle((by - ry, bx - rx), 2 * ry, 2 * rx, fill=False, ls="--",
                            edgecolor="0.3", zorder=4, label="bottle range"))
    gx, gy = scene.glass_xy
    grx, gry = scene.glass_range[:2]
    top.add_patch(Rectangle((gy - gry, gx - grx), 2 * gry, 2 * grx, fill=False, ls=":",
                            edgecolor="0.3", zorder=4, label="glass range"))

    def scatter(group: list[WorldRecord], c: object, label: str, size: float, z: int) -> None:
        if not group:
            return
        top.scatter([r.bottle_xy[1] for r in group], [r.bottle_xy[0] for r in group],
                    s=size, color=c, marker="o", zorder=z, label=f"{label} ({len(group)})")
        glass = [r for r in group if r.glass_xy is not None]
        top.scatter([r.glass_xy[1] for r in glass], [r.glass_xy[0] for r in glass],  # type: ignore[index]
                    s=size, color=c, marker="^", zorder=z)
        offs.scatter([r.glass_offset[1] * 100 for r in group],
                     [r.glass_offset[0] * 100 for r in group],
                     s=size, color=c, zorder=z, label=f"{label} ({len(group)})")

    ok = [r for r in recs if r.cause == SUCCESS]
    scatter(ok, (0.45, 0.7, 0.45, 0.5), "success", 6, 2)
    for cause in causes:
        scatter([r for r in recs if r.cause == cause], colour[cause], cause, 22, 3)

    top.set_xlim(ty + sy / 2 + 0.05, ty - sy / 2 - 0.05)  # +y (left) drawn to the left
    top.set_ylim(tx - sx / 2 - 0.05, tx + sx / 2 + 0.05)
    top.set_aspect("equal")
    top.set_xlabel("y [m] (robot's left <-)")
    top.set_ylabel("x [m] (forward)")
    top.set_title("top view: bottles (o) and glasses (^)")
    top.legend(loc="lower left", fontsize=7)
    offs.add_patch(Rectangle((-gry * 100, -grx * 100), 2 * gry * 100, 2 * grx * 100,
                             fill=False, ls=":", edgecolor="0.3", zorder=4))
    offs.set_xlim(gry * 100 * 1.1 + 0.5, -gry * 100 * 1.1 - 0.5)
    offs.set_ylim(-grx * 100 * 1.1 - 0.5, grx * 100 * 1.1 + 0.5)
    offs.set_aspect("equal")
    offs.set_xlabel("glass offset y [cm]")
    offs.set_ylabel("glass offset x [cm]")
    offs.set_title("glass offsets drawn")
    offs.legend(loc="lower left", fontsize=7)
    n_fail = len(recs) - len(ok)
    fig.suptitle(f"{title}: {len(recs)} worlds, {n_fail} failed")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
