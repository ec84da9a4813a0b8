"""Plots of a run log: the gripper's 3-D path coloured by state (thesis Fig. 6.13) and its
position and orientation over time with the states shaded (Fig. 6.14)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orchestrator.logging.log_reader import RunLog


def _state_track(log: RunLog) -> tuple[np.ndarray, list[str], str]:
    status = log.topic("/task/status")
    if not status:
        return np.zeros(0), [], "right"
    t = np.array([m.t for m in status])
    states = [str(m.data.get("state", "")) for m in status]
    arms = [str(m.data.get("arm", "right")) for m in status]
    arm = max(set(arms), key=arms.count)
    return t, states, arm


def plot_run(log: RunLog, out: str | Path, arm: str | None = None) -> Path:
    """Write a PNG with the 3-D path (left) and position/orientation over time (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_state, states, main_arm = _state_track(log)
    arm = arm or main_arm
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
    fig = plt.figure(figsize=(13, 6))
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
    for row, (data, comps, _unit) in enumerate(((P, "xyz", "m"), (Q, "xyzw", ""))):
        axt = fig.add_subplot(2, 2, 2 + 2 * row)
        for k, c in enumerate(comps):
            axt.plot(t, data[:, k], label=("" if row == 0 else "q") + c)
        for n in names:
            mask = lab == n
            if mask.any():
                axt.axvspan(t[mask][0], t[mask][-1], color=colors[n], alpha=0.12)
        axt.set_ylabel("position [m]" if row == 0 else "orientation (quaternion)")
        axt.legend(fontsize=8, ncol=4)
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
