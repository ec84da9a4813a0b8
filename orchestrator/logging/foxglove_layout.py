"""A Foxglove layout for the run logs, built with the Foxglove SDK's layout API.

The layout shows the 3-D view (the URDF from ``/robot_description`` animated by ``/tf``,
the scene of ``/scene`` in the object frames of ``/world/tf``, the gripper poses), the
state timeline (Foxglove's State Transitions panel on ``/task/status.state`` and
``.phase``), each arm's joint positions and commanded velocities, the containers' contents
and the world's figures, and the events. ``docs/foxglove_layout.json`` is this module's
output for the pour job:

    python -m orchestrator.logging.foxglove_layout docs/foxglove_layout.json

(``--task FILE`` makes one for another task: its arms, joints and containers.)
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import foxglove.layouts as fl


def _joint_plot(topic: str, field: str, joints: Sequence[str], label: str) -> fl.PlotPanel:
    series = [
        fl.PlotSeries(value=f'{topic}.joints[:]{{name=="{name}"}}.{field}', label=name)
        for name in joints
    ]
    return fl.PlotPanel(
        title=label, config=fl.PlotConfig(paths=series, show_legend=True, y_axis_label=label)
    )


def build_layout(
    arms: Mapping[str, Sequence[str]],
    containers: Sequence[str] = (),
    figures: Sequence[str] = (),
) -> fl.Layout:
    """The layout of a run whose ``arms`` have these joints (name -> joint names), with
    these ``containers`` (``/world/liquid.liquid_ml.<name>``) and world ``figures``."""
    topics: dict[str, object] = {
        "/robot_description": fl.BaseRendererUrdfTopicSettings(
            visible=True, control_mode="transforms", display_mode="visual"
        ),
        "/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
    }
    for arm in arms:
        topics[f"/robot/{arm}/ee_pose"] = fl.BaseRendererPoseTopicSettings(visible=True)
    three_d = fl.ThreeDeePanel(
        title="robot and scene",
        config=fl.ThreeDeeConfig(
            topics=topics,  # type: ignore[arg-type]
            fixed_frame="base",
            follow_mode="follow-none",
        ),
    )
    timeline = fl.StateTransitionsPanel(
        title="task state",
        config=fl.StateTransitionsConfig(
            paths=[
                fl.StateTransitionsSeries(value="/task/status.state", label="state"),
                fl.StateTransitionsSeries(value="/task/status.phase", label="phase"),
            ],
            is_synced=True,
        ),
    )
    tabs = []
    for arm, joints in arms.items():
        positions = _joint_plot("/robot/joint_states", "position", joints, "position, rad")
        commands = _joint_plot("/robot/joint_commands", "velocity", joints, "command, rad/s")
        tabs.append(
            fl.TabItem(
                title=f"{arm} joints",
                content=fl.SplitContainer(
                    direction="column",
                    items=[fl.SplitItem(content=positions), fl.SplitItem(content=commands)],
                ),
            )
        )
    series = [
        fl.PlotSeries(value=f"/world/liquid.liquid_ml.{name}", label=f"{name}, ml")
        for name in containers
    ] + [fl.PlotSeries(value=f"/world/liquid.figures.{name}", label=name) for name in figures]
    if series:
        tabs.append(
            fl.TabItem(
                title="contents",
                content=fl.PlotPanel(
                    title="containers",
                    config=fl.PlotConfig(paths=series, show_legend=True, y_axis_label="ml"),
                ),
            )
        )
    events = fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render="/events"))
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=1, content=timeline),
            fl.SplitItem(proportion=3, content=fl.TabContainer(tabs=tabs)),
            fl.SplitItem(proportion=1, content=events),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=3, content=three_d),
                fl.SplitItem(proportion=2, content=right),
            ],
        )
    )


def layout_for_task(task_file: Path) -> fl.Layout:
    """The layout of runs of ``task_file`` (its robot's arms and joints, its containers)."""
    from orchestrator.schema.loader import load_task_file
    from orchestrator.world_setup import build_robot

    loaded = load_task_file(task_file, check_world=False)
    robot = build_robot(loaded)
    snapshot = robot.snapshot()
    arms = {side: tuple(robot.arm(side).joint_names) for side in snapshot.arms}
    containers = [n for n, o in snapshot.objects.items() if "liquid_ml" in o.properties]
    return build_layout(arms, containers, tuple(snapshot.figures))


def layout_json(layout: fl.Layout) -> str:
    """The layout file's text (stable: keys sorted, two-space indent)."""
    return json.dumps(json.loads(layout.to_json()), indent=2, sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> int:
    root = Path(__file__).resolve().parents[2]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("output", type=Path, help="the layout file to write")
    p.add_argument("--task", type=Path, default=root / "tasks" / "pour.yaml")
    args = p.parse_args(argv)
    args.output.write_text(layout_json(layout_for_task(args.task)))
    print(f"layout: {args.output}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
