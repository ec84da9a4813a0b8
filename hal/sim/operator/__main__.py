"""``python -m hal.sim.operator check FILE...``: validate operator-motion files.

Prints one JSON line per file (task, steps, nominal duration in s); exit status 0 when
every file is valid, 2 with a one-line message naming the file, the line, the field and
the allowed values otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from hal.exceptions import FrameworkError

PROG = "python -m hal.sim.operator"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check", help="validate motion files against their scenes")
    check.add_argument("files", nargs="+")
    args = parser.parse_args(argv)
    import numpy as np

    from hal.sim.operator.gripper_path import DemoScene, gripper_path
    from hal.sim.operator.motion_file import read_motion

    for name in args.files:
        try:
            motion = read_motion(name)
        except FrameworkError as err:
            print(f"{PROG}: {err}", file=sys.stderr)
            return 2
        frames = {f: np.zeros(3) for f in motion.frames_used()}
        path = gripper_path(motion, DemoScene(frames, np.zeros(3)), 1.0, 100.0)
        summary = {"file": name, "task": motion.task, "steps": len(motion.steps)}
        print(json.dumps({**summary, "duration_s": round(float(path.t[-1]) + 0.01, 3)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
