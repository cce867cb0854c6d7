"""Planned-law optimality off the acceptance grid: random hops against the collocation optimum.

    .venv/bin/python -m bench.bench_random_hops            # markdown table on stdout

A seeded random set of hops (γ_i 20-75°, γ_f −90…−20°, range 5-80 m, rise ±5 m, g 1.62-9.81
m/s², launch speed 0.9-1.15× the unguided arc's, the ground the plane through start and aim)
is flown with the default ``planned`` law and compared with the Hermite–Simpson collocation
optimum of :mod:`bench.collocation` (independent of :mod:`hopmission.guidance.plan`): flown
effort / J*, miss and impact-angle error, beside the acceptance grid's summary
(:func:`bench.collocation.effort_table`, with ``--grid``).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from bench.collocation import collocation_reference, effort_table
from hopmission.guidance import InfeasibleHop, ballistic_launch_speed, fly_hop

__all__ = ["draw", "random_table", "main"]

J_MIN = 1e-3
"""Hops whose optimum is below this (m²/s³, near the unguided arc) are not ratioed."""


def draw(n, seed=2026):
    """``n`` random hops ``(start, aim, γ_i, γ_f, g, launch speed)`` (SI, radians); a draw
    whose launch angle cannot reach the aim on an unguided arc is drawn again."""
    rng = np.random.default_rng(seed)
    start = np.zeros(3)
    out = []
    while len(out) < n:
        g = float(rng.uniform(1.62, 9.81))
        d, dz = float(rng.uniform(5.0, 80.0)), float(rng.uniform(-5.0, 5.0))
        aim = np.array([d, 0.0, dz])
        gi = math.radians(rng.uniform(20.0, 75.0))
        gf = math.radians(rng.uniform(-90.0, -20.0))
        k = float(rng.uniform(0.9, 1.15))
        try:
            v = ballistic_launch_speed(start, aim, gi, g)
        except InfeasibleHop:
            continue
        out.append((start, aim, gi, gf, g, k * v))
    return out


def _plane(aim):
    k = float(aim[2]) / float(aim[0])
    return lambda x, y: k * x


def random_table(n=24, seed=2026):
    """Markdown lines: the planned law's effort / J* over ``n`` random hops, and a summary."""
    t0 = time.perf_counter()
    ratios, misses, errs, skipped = [], [], [], []
    for start, aim, gi, gf, g, V in draw(n, seed):
        label = (f"γ_i {math.degrees(gi):.1f}° γ_f {math.degrees(gf):.1f}° d {aim[0]:.1f} m "
                 f"Δz {aim[2]:+.2f} m g {g:.2f}")
        try:
            f = fly_hop(start, aim, gi, gf, g, ground=_plane(aim), launch_speed=V)
        except InfeasibleHop as e:
            skipped.append(f"{label}: refused ({e})")
            continue
        ref = collocation_reference(start, aim, gi, V, gf, g)
        misses.append(f.miss)
        errs.append(abs(math.degrees(f.impact_angle_error)))
        if not ref.success:
            skipped.append(f"{label}: collocation did not converge")
        elif ref.effort >= J_MIN:
            ratios.append((f.control_effort / ref.effort, label))
    r = np.array([x for x, _ in ratios])
    worst = max(ratios)
    return [
        f"### Planned law on {n} random hops (seed {seed}) against the collocation optimum",
        "",
        "| hops ratioed | median ratio | max ratio | worst miss m | worst γ_f error ° |",
        "|---:|---:|---:|---:|---:|",
        f"| {r.size} | {np.median(r):.4f} | {r.max():.4f} | {max(misses):.2e} | "
        f"{max(errs):.4f} |",
        "",
        f"Worst ratio: {worst[1]}. Not ratioed: {len(skipped)} "
        f"({'; '.join(skipped) if skipped else 'none'}). {time.perf_counter() - t0:.1f} s.",
    ]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    lines = random_table()
    if "--grid" in argv:
        lines += ["", *effort_table()]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
