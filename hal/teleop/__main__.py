"""``python -m hal.teleop``: see :mod:`hal.teleop.cli`."""

from hal.teleop.cli import main

raise SystemExit(main())
