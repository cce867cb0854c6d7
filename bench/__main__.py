"""``python -m bench``: run every benchmark and write bench/RESULTS.md (see bench/run.py)."""

from bench.run import main

raise SystemExit(main())
