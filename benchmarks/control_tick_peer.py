"""The control loop's realtime factor against an earlier commit's, measured in the same run.

    python benchmarks/control_tick_peer.py [--peer 24bae14] [--rounds 5] [--runs 3]

Issue 10 (scenes, checks and robots as plug-ins) holds the control loop to within 10 % of
the realtime factor it had before it: commit ``24bae14``, the default peer. Each round runs
``benchmarks/control_tick.py --runs RUNS`` of this tree and then the peer's own
``benchmarks/control_tick.py`` (its code, task files and demonstrations, taken from git into
a temporary folder; its own protocol), in a fresh process each, the one that goes first
alternating between rounds so that a change of the machine's load does not favour one.

Prints JSON: ``realtime_factor`` and ``peer_realtime_factor`` (the medians over the rounds
of each side's ``realtime_factor``: the whole pour job with logging), ``ratio_realtime_factor``
(ours / peer, the median of the rounds' ratios; the target is >= 0.9), the same for
``realtime_factor_no_log`` and ``realtime_factor_cpu`` (from the loop's CPU time: the
figure a shared machine disturbs least), and each round's figures in ``rounds``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("realtime_factor", "realtime_factor_no_log", "realtime_factor_cpu")


def extract(rev: str, into: Path) -> None:
    """The tree of commit ``rev`` into ``into``."""
    try:
        data = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", rev],
            check=True,
            capture_output=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as err:
        detail = getattr(err, "stderr", b"") or b""
        raise SystemExit(
            f"control_tick_peer: cannot take commit {rev!r} from git: "
            f"{detail.decode(errors='replace').strip() or err}"
        ) from err
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        if hasattr(tarfile, "data_filter"):  # Python 3.10.12+ / 3.11.4+
            tar.extractall(into, filter="data")
        else:  # (our own repository's archive)
            tar.extractall(into)


def measure(tree: Path, runs: int) -> dict[str, float]:
    """``KEYS`` of one ``control_tick.py`` run of ``tree`` (its own code, from its folder)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run(
        [sys.executable, str(tree / "benchmarks" / "control_tick.py"), "--runs", str(runs)],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    return {key: float(data[key]) for key in KEYS}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--peer", default="24bae14", help="the commit to compare with")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--runs", type=int, default=3, help="runs of each side per round")
    args = p.parse_args()
    rounds: list[dict[str, dict[str, float]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        peer = Path(tmp) / "peer"
        extract(args.peer, peer)
        for k in range(args.rounds):
            order = [("ours", ROOT), ("peer", peer)]
            if k % 2:
                order.reverse()
            rounds.append({side: measure(tree, args.runs) for side, tree in order})
    out: dict[str, object] = {"peer": args.peer, "rounds_run": args.rounds, "runs": args.runs}
    for key in KEYS:
        ours = [r["ours"][key] for r in rounds]
        theirs = [r["peer"][key] for r in rounds]
        out[key] = round(statistics.median(ours), 1)
        out[f"peer_{key}"] = round(statistics.median(theirs), 1)
        out[f"ratio_{key}"] = round(statistics.median(a / b for a, b in zip(ours, theirs)), 3)
    out["rounds"] = rounds
    print(json.dumps(out))


if __name__ == "__main__":
    main()
