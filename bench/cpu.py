"""Other x86-64 CPUs on this one: numpy's ``NPY_DISABLE_CPU_FEATURES``.

numpy picks, at import, the fastest of its SIMD kernels the CPU supports (``X86_V4`` with
AVX-512, ``X86_V3`` with AVX2, the ``X86_V2`` baseline); their results differ in the last
bits. Setting ``NPY_DISABLE_CPU_FEATURES`` to the targets above a level makes numpy run the
kernels of a CPU that stops at that level, which is how the tests and ``bench.bench_cpu``
check that a plan does not depend on the CPU it is made on. OpenBLAS's own kernel choice
(``OPENBLAS_CORETYPE``) is left as the machine sets it.

    .venv/bin/python -m bench.cpu        # the variants this machine can emulate
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

__all__ = ["dispatch_found", "variants", "emulated_below_top"]


def _features():
    try:
        from numpy._core import _multiarray_umath as mu
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as mu
    return dict(mu.__cpu_features__), list(mu.__cpu_dispatch__)


def dispatch_found() -> list[str]:
    """numpy's dispatch targets that this CPU supports, lowest first (e.g.
    ``['X86_V3', 'X86_V4', 'AVX512_ICL']``), as numpy sees them now."""
    features, dispatch = _features()
    return [t for t in dispatch if features.get(t)]


def variants() -> dict[str, str]:
    """``{name: NPY_DISABLE_CPU_FEATURES value}`` of the CPUs this machine can stand in for:
    ``native`` (empty), then each lower level down to numpy's baseline, e.g. ``{'native': '',
    'X86_V3 (AVX2)': 'X86_V4 AVX512_ICL', 'X86_V2 (baseline)': 'X86_V3 X86_V4 AVX512_ICL'}``.
    """
    found = dispatch_found()
    out = {"native": ""}
    levels = [t for t in found if t.startswith("X86_V")]
    for top in reversed(levels):
        below = {"X86_V4": "X86_V3 (AVX2)", "X86_V3": "X86_V2 (baseline)"}.get(top, f"< {top}")
        out[below] = " ".join(found[found.index(top):])
    return out


def emulated_below_top() -> str | None:
    """The ``NPY_DISABLE_CPU_FEATURES`` value of the CPU one level below this one's highest
    (its top dispatch target and everything above it), or None on a baseline-only CPU."""
    found = dispatch_found()
    if not found:
        return None
    levels = [t for t in found if t.startswith("X86_V")]
    top = levels[-1] if levels else found[-1]
    return " ".join(found[found.index(top):])


def numpy_runtime(env_value: str) -> list[str]:
    """The dispatch targets numpy finds in a fresh interpreter under ``env_value``."""
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=env_value)
    code = ("import json; from bench.cpu import dispatch_found; "
            "print(json.dumps(dispatch_found()))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout)


def main():
    for name, value in variants().items():
        print(f"{name:18s} NPY_DISABLE_CPU_FEATURES={value!r:40s} -> {numpy_runtime(value)}")


if __name__ == "__main__":
    main()
