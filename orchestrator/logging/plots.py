"""Plots of a run log: the gripper's 3-D path coloured by state (thesis Fig. 6.13), its
position and orientation over time with the states shaded (Fig. 6.14) and, when the scene
has containers, what each holds and the world's liquid figures over time
(``/world/liquid``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orchestrator.logging.log_reader import RunLog


def _state_track(log: RunLog) -> tuple[np.ndarray, list[str], str | None]:
    """Times and states of ``/task/status``, and the arm the states move most often."""
    status = log.topic("/task/status")
    t = np.array([m.t for m in status])
    states = [str(m.data.get("state", "")) for m in status]
    arms = [str(a) for m in status for a in (m.data.get("arms") or [])[:1]]
    return t, states, max(sorted(set(arms)), key=arms.count) if arms else None


def _default_arm(log: RunLog) -> str:
    """The first arm with a gripper pose topic (when no state names one)."""
    for topic in sorted(log.counts()):
        if topic.startswith("/robot/") and topic.endswith("/ee_pose"):
            return topic.split("/")[2]
    raise ValueError(f"{log.path}: no /robot/<arm>/ee_pose messages to plot")


def _liquid(log: RunLog) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times and series of ``/world/liquid``: each container's ``liquid_ml`` (by name) and
    each figure (``figures.<name>``; NaN where a message lacks one)."""
    messages = log.topic("/world/liquid")
    rows = [
        {
            **dict(m.data.get("liquid_ml") or {}),
            **{f"figures.{n}": v for n, v in (m.data.get("figures") or {}).items()},
        }
        for m in messages
    ]
    names = list(dict.fromkeys(k for row in rows for k in row))
    t = np.array([m.t for m in messages])
    return t, {n: np.array([float(row.get(n, np.nan)) for row in rows]) for n in names}


def plot_run(log: RunLog, out: str | Path, arm: str | None = None) -> Path:
    """Write a PNG with ``arm``'s gripper path in 3-D (left; default: the arm the states
    move) and its position and orientation over time (right), with the liquid over time
    below them when the log has ``/world/liquid``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_state, states, main_arm = _state_track(log)
    arm = arm or main_arm or _default_arm(log)
    poses = log.topic(f"/robot/{arm}/ee_pose")
    if not poses:
        raise ValueError(f"{log.path}: no /robot/{arm}/ee_pose messages to plot")
    t = np.array([m.t for m in poses])
    P = np.array([[m.data["pose"]["position"][k] for k in "xyz"] for m in poses])
    Q = np.array([[m.data["pose"]["orientation"][k] for k in "xyzw"] for m in poses])
    if len(t_state):
        idx = np.clip(np.searchsorted(t_state, t, side="right") - 1, 0, len(states) - 1)
        label = [states[i] for i in idx]
    else:
        label = ["run"] * len(t)
    names = list(dict.fromkeys(label))
    colors = {n: plt.get_cmap("tab10")(i % 10) for i, n in enumerate(names)}
    t_liquid, liquid = _liquid(log)
    rows = 3 if liquid else 2
    fig = plt.figure(figsize=(13, 6 if rows == 2 else 8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    lab = np.array(label)
    for n in names:
        mask = lab == n
        ax.plot(P[mask, 0], P[mask, 1], P[mask, 2], ".", ms=2, color=colors[n], label=n)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{arm} gripper path by state")
    ax.legend(loc="upper left", fontsize=8)
    lab_t = {n: (t[lab == n][0], t[lab == n][-1]) for n in names if (lab == n).any()}
    for row, (data, comps) in enumerate(((P, "xyz"), (Q, "xyzw"))):
        axt = fig.add_subplot(rows, 2, 2 + 2 * row)
        for k, c in enumerate(comps):
            axt.plot(t, data[:, k], label=("" if row == 0 else "q") + c)
        for n, (a, b) in lab_t.items():
            axt.axvspan(a, b, color=colors[n], alpha=0.12)
        axt.set_ylabel("position [m]" if row == 0 else "orientation (quaternion)")
        axt.legend(fontsize=8, ncol=4)
        axt.grid(alpha=0.3)
    if liquid:
        axt = fig.add_subplot(rows, 2, 6)
        for name, values in liquid.items():
            axt.plot(t_liquid, values, label=name)
        for n, (a, b) in lab_t.items():
            axt.axvspan(a, b, color=colors[n], alpha=0.12)
        axt.set_ylabel("liquid [ml]")
        axt.legend(fontsize=8, ncol=2)
        axt.grid(alpha=0.3)
    axt.set_xlabel("time [s]")
    result = log.result
    fig.suptitle(
        f"{log.metadata.get('run', {}).get('task', '')}: {result.get('outcome', 'unfinished')}"
    )
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
