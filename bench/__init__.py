"""Benchmarks (not run by CI). ``python -m bench`` regenerates ``bench/RESULTS.md``.

Each module also runs on its own (``python bench/bench_guidance.py`` ...) and exposes
``sections()``, the markdown lines of its part of RESULTS.md; ``bench/run.py`` collects them.
"""
