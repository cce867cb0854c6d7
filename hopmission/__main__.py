"""``python -m hopmission``: the same command line as ``hopmission``."""

from hopmission.planner.io.cli import main

raise SystemExit(main())
