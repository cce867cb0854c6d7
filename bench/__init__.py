"""Benchmarks (not run by CI). ``python -m bench`` regenerates ``bench/RESULTS.md``.

Each module also runs on its own (``python -m bench.bench_guidance`` ...) and exposes
``sections()``, the markdown lines of its part of RESULTS.md; ``bench/run.py`` collects them.
"""
