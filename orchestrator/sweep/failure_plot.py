"""Where in the workspace a sweep's failures happen (matplotlib, Agg, PNG).

A top view of the scene (base frame, x forward up the page, y to the robot's left drawn
to the left): the fixed objects' outlines (boxes as their footprint, cylinders and
spheres as circles, meshes as a cross), the range every varied object is drawn from, and
each world's drawn position of each varied object (one marker per object). An object
held in a gripper also gets a panel of the gripper shifts the seeds drew (cm). Successes
are small grey-green dots; every failure cause (``pour:check_failed``, ``error``) has its
own colour, drawn on top.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from orchestrator.sweep.footprint import Footprint, Varied
from orchestrator.sweep.world_record import SUCCESS, WorldRecord

#: one marker per varied object, in the scene's order
MARKERS = ("o", "^", "s", "D", "v", "P", "X", "<", ">", "h")
#: colour of the successful worlds
SUCCESS_COLOUR = (0.45, 0.7, 0.45, 0.5)
#: m of blank around what the top view shows
MARGIN = 0.05


def _groups(recs: Sequence[WorldRecord]) -> list[tuple[str, Any, list[WorldRecord], float, int]]:
    """(label, colour, records, marker size, z-order): the successes, then each cause."""
    import matplotlib.pyplot as plt

    causes = sorted({r.cause for r in recs if r.cause != SUCCESS})
    palette = plt.get_cmap("tab10")
    out = [("success", SUCCESS_COLOUR, [r for r in recs if r.cause == SUCCESS], 6.0, 2)]
    for i, cause in enumerate(causes):
        out.append((cause, palette(i % 10), [r for r in recs if r.cause == cause], 22.0, 3))
    return [g for g in out if g[2]]


def _top_view(ax: Any, scene: Footprint, recs: Sequence[WorldRecord]) -> None:
    from matplotlib.patches import Circle, Polygon, Rectangle

    xs: list[float] = []
    ys: list[float] = []
    # drawn with y on the horizontal axis (pointing left) and x up: patches take (y, x)
    for o in scene.outlines:
        style = {"facecolor": "0.93", "edgecolor": "0.5", "zorder": 1}
        if o.corners:
            ax.add_patch(Polygon([(y, x) for x, y in o.corners], closed=True, **style))
            xs += [x for x, _ in o.corners]
            ys += [y for _, y in o.corners]
        elif o.radius is not None:
            ax.add_patch(Circle((o.centre[1], o.centre[0]), o.radius, **style))
            xs += [o.centre[0] - o.radius, o.centre[0] + o.radius]
            ys += [o.centre[1] - o.radius, o.centre[1] + o.radius]
        else:
            ax.plot([o.centre[1]], [o.centre[0]], marker="x", color="0.5", zorder=1)
            xs.append(o.centre[0])
            ys.append(o.centre[1])
        top = max([x for x, _ in o.corners], default=o.centre[0] + (o.radius or 0.0))
        ax.annotate(o.name, (o.centre[1], top), xytext=(0, -2), textcoords="offset points",
                    fontsize=7, color="0.4", ha="center", va="top", zorder=1)
    markers = {v.name: MARKERS[i % len(MARKERS)] for i, v in enumerate(scene.varied)}
    for v in scene.varied:
        if v.centre is None or not any(v.range_xy):
            continue
        (cx, cy), (rx, ry) = v.centre, v.range_xy
        ax.add_patch(Rectangle((cy - ry, cx - rx), 2 * ry, 2 * rx, fill=False, ls="--",
                               edgecolor="0.3", zorder=4))
        ax.annotate(f"{v.name} range", (cy + ry, cx + rx), fontsize=7, color="0.3",
                    ha="left", va="bottom", zorder=4)
        xs += [cx - rx, cx + rx]
        ys += [cy - ry, cy + ry]
    for label, colour, group, size, z in _groups(recs):
        for v in scene.varied:
            points = [p for p in (v.drawn_xy(r.world) for r in group) if p is not None]
            if points:
                ax.scatter([p[1] for p in points], [p[0] for p in points], s=size,
                           color=colour, marker=markers[v.name], zorder=z)
                xs += [p[0] for p in points]
                ys += [p[1] for p in points]
        ax.scatter([], [], s=max(size, 12.0), color=colour, marker="o",
                   label=f"{label} ({len(group)})")
    if xs:
        ax.set_xlim(max(ys) + MARGIN, min(ys) - MARGIN)  # +y (left) drawn to the left
        ax.set_ylim(min(xs) - MARGIN, max(xs) + MARGIN)
    else:
        ax.invert_xaxis()
    ax.set_aspect("equal")
    ax.set_xlabel("y [m] (robot's left <-)")
    ax.set_ylabel("x [m] (forward)")
    names = ", ".join(f"{v.name} ({markers[v.name]})" for v in scene.varied)
    ax.set_title(f"top view: {names}" if names else "top view (nothing is drawn)")


def _shift_panel(ax: Any, held: Varied, recs: Sequence[WorldRecord]) -> None:
    from matplotlib.patches import Rectangle

    rx, ry = (100 * held.range_xy[0], 100 * held.range_xy[1])
    ax.add_patch(Rectangle((-ry, -rx), 2 * ry, 2 * rx, fill=False, ls=":", edgecolor="0.3",
                           zorder=4))
    xs, ys = [-rx, rx], [-ry, ry]
    for _, colour, group, size, z in _groups(recs):
        shifts = [s for s in (held.shift_xy(r.world) for r in group) if s is not None]
        ax.scatter([100 * s[1] for s in shifts], [100 * s[0] for s in shifts], s=size,
                   color=colour, zorder=z)
        xs += [100 * s[0] for s in shifts]
        ys += [100 * s[1] for s in shifts]
    ax.set_xlim(max(ys) * 1.1 + 0.5, min(ys) * 1.1 - 0.5)
    ax.set_ylim(min(xs) * 1.1 - 0.5, max(xs) * 1.1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{held.held_in} shift y [cm]")
    ax.set_ylabel(f"{held.held_in} shift x [cm]")
    ax.set_title(f"{held.name}: the {held.held_in} shifts drawn")


def plot_failures(
    records: Sequence[WorldRecord], scene: Footprint, path: Path, title: str
) -> Path:
    """Draw the sweep's worlds into ``path`` (PNG, 100 dpi); returns ``path``.

    Args:
        records: the worlds (error records too: they carry what their seed drew).
        scene: the scene's :class:`~orchestrator.sweep.footprint.Footprint`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = sorted(records, key=lambda r: r.seed)
    held = scene.held
    fig, axes = plt.subplots(
        1, 1 + len(held), figsize=(7 + 5 * len(held), 6), width_ratios=[1.3] + [1] * len(held),
        squeeze=False,
    )
    _top_view(axes[0][0], scene, recs)
    for ax, obj in zip(axes[0][1:], held):
        _shift_panel(ax, obj, recs)
    n_fail = sum(not r.success for r in recs)
    fig.suptitle(f"{title}: {len(recs)} worlds, {n_fail} failed")
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:  # the colours of every panel: one legend under them
        fig.legend(handles, labels, loc="lower center", ncol=min(len(handles), 4), fontsize=8,
                   frameon=False)
    rows = 1 + (len(handles) - 1) // 4 if handles else 0
    fig.tight_layout(rect=(0.0, 0.02 + 0.045 * rows, 1.0, 1.0))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
