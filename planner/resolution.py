"""The resolution at which the planner's discrete decisions compare numbers.

Every figure the planner compares -- a predicted final error, a drift, a quantile of dispersed
outcomes, a planned effort -- carries the rounding of the machine it was computed on. numpy's
SIMD kernels (AVX-512, AVX2, SSE), BLAS and libm differ in their last bits from one x86-64 CPU
to another: about 1e-13 m in a predicted settle point, 1e-10 relative in a planned effort. A
search that stepped to the raw aims it computes (``a - (s - W)``) and compared raw figures
would turn that noise into another plan: its path through the candidates forks at the first
comparison the noise decides, and the bounce chain's jumps make the fork visible.

So the decisions are made on two kinds of values that do not carry the noise:

* **Candidate pairs lie on a lattice.** Every aim the planner evaluates is snapped to a
  :data:`AIM_LATTICE` grid anchored at the hop's waypoint (the waypoint itself is a lattice
  point), every impact angle to :data:`GAMMA_LATTICE_DEG` (whole degrees and the 0.01° steps of
  the drift scan are lattice points). Two machines then evaluate the same pairs.
* **Figures are compared through keys.** :func:`error_key` counts a length in steps of
  :data:`ERROR_RESOLUTION`, :func:`effort_key` keeps :data:`EFFORT_DIGITS` significant digits.
  Figures with equal keys are equal; the tie goes to a fixed order of the candidates (their
  lattice coordinates), never to the noise.

A last-bit difference can still change a key where a figure lies within the noise of a step's
edge: about 1e-13 / 1e-6 = 1e-7 for a final error, and then only the order of two candidates
whose figures are within one step of each other changes -- two candidates a user could not tell
apart. Both steps are far finer than anything physical in a plan: the guidance lands to about
0.1 mm, the reported effort is accurate to 1e-4 relative.
"""

from __future__ import annotations

import math

__all__ = [
    "AIM_LATTICE",
    "GAMMA_LATTICE_DEG",
    "ERROR_RESOLUTION",
    "EFFORT_DIGITS",
    "snap",
    "snap_aim",
    "snap_gamma",
    "error_key",
    "effort_key",
]

AIM_LATTICE = 1e-5
"""Spacing (m) of the lattice candidate aims are snapped to, anchored at the waypoint."""
GAMMA_LATTICE_DEG = 1e-6
"""Spacing (degrees) of the lattice candidate impact angles are snapped to."""
ERROR_RESOLUTION = 1e-6
"""Lengths (final errors, drifts, quantiles; m) are compared in steps of this."""
EFFORT_DIGITS = 6
"""Planned efforts are compared to this many significant digits."""

_INF_KEY = 1 << 62


def snap(x: float, origin: float = 0.0, step: float = AIM_LATTICE) -> float:
    """``x`` moved to the nearest point ``origin + k·step`` of a lattice (same units)."""
    return origin + round((x - origin) / step) * step


def snap_aim(aim, origin) -> tuple:
    """The horizontal aim ``aim`` (m) on the :data:`AIM_LATTICE` grid anchored at ``origin``
    (the waypoint's ``(x, y)``, m): a tuple ``(x, y)`` of floats."""
    ox, oy = float(origin[0]), float(origin[1])
    return (snap(float(aim[0]), ox), snap(float(aim[1]), oy))


def snap_gamma(gamma: float) -> float:
    """The impact angle ``gamma`` (rad) on the :data:`GAMMA_LATTICE_DEG` lattice (rad).

    Whole and hundredth degrees map to themselves (``math.radians`` of the degree value).
    """
    per_degree = round(1.0 / GAMMA_LATTICE_DEG)
    # an integer count of lattice steps, divided once: the correctly rounded degree value,
    # as ``math.radians(j / 100)`` of the scan's hundredths is
    return math.radians(round(math.degrees(gamma) * per_degree) / per_degree)


def error_key(e: float) -> int:
    """A length ``e`` (m) in whole steps of :data:`ERROR_RESOLUTION`; ``inf`` and ``nan`` sort
    after every finite length."""
    if not math.isfinite(e):
        return _INF_KEY
    return round(e / ERROR_RESOLUTION)


def effort_key(j: float) -> float:
    """A planned effort ``j`` (m²/s³) rounded to :data:`EFFORT_DIGITS` significant digits;
    ``nan`` sorts after everything."""
    if math.isnan(j):
        return math.inf
    if j == 0.0 or math.isinf(j):
        return j
    return float(f"{j:.{EFFORT_DIGITS - 1}e}")
