"""``python -m hopmission``: the same command line as ``hopmission``."""

from hopmission.planner.cli import main

raise SystemExit(main())
