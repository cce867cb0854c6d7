"""Planned-law optimality off the acceptance grid: random hops against the collocation optimum.

    .venv/bin/python -m bench.bench_random_hops            # markdown tables on stdout
    .venv/bin/python -m bench.bench_random_hops --grid     # and the acceptance grid's
    .venv/bin/python -m bench.bench_random_hops --seed 11  # and a third set, of that seed

Two seeded random sets of hops (γ_i 20-75°, γ_f −90…−20°, range 5-80 m, rise ±5 m, g 1.62-9.81
m/s², launch speed 0.9-1.15× the unguided arc's, the ground the plane through start and aim)
are flown with the default ``planned`` law and compared with the Hermite–Simpson collocation
optimum of :mod:`bench.collocation` (independent of :mod:`hopmission.guidance.plan`) under the
same speed floor as the plan (so the comparison is of one problem), the better of its starts from
the ballistic arc and from the plan (the effort can have two local minima in the flight time):
flown effort / J*, miss, impact-angle error, the reported effort against a tight re-integration,
the floor's cost and the time :func:`~hopmission.guidance.plan_hop` takes per hop (median and
slowest: the hops where the speed floor binds are the slow ones), beside the acceptance grid's
summary (:func:`bench.collocation.effort_table`, with ``--grid``).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from bench.collocation import ACCURATE, collocation_reference, effort_table
from hopmission.guidance import (
    Hop,
    InfeasibleHop,
    Launch,
    Surface,
    ballistic_launch_speed,
    fly_hop,
    plan_hop,
)
from hopmission.guidance.plan import HopToPlan

__all__ = ["draw", "random_table", "main"]

J_MIN = 1e-3
"""Hops whose optimum is below this (m²/s³, near the unguided arc) are not ratioed."""
PLAN_FLOOR = 0.1
"""The speed floor of the default plan (``min_speed_fraction`` of
:func:`hopmission.guidance.plan_hop`), imposed on the reference too."""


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


def _reference(start, aim, gi, V, gf, g, plan):
    """The collocation optimum under the plan's speed floor (the better of the starts from the
    ballistic arc and from the plan), and the optimum without a floor."""
    floor = PLAN_FLOOR
    refs = [collocation_reference(start, aim, gi, V, gf, g, min_speed_fraction=floor, guess=q)
            for q in (None, plan)]
    refs = [r for r in refs if r.success]
    free = collocation_reference(start, aim, gi, V, gf, g)
    return (min(refs, key=lambda r: r.effort) if refs else None), free


def random_table(n=60, seed=7):
    """Markdown lines: the planned law's effort / J* over ``n`` random hops, and a summary.

    J* is the collocation optimum under the same speed floor as the plan
    (:data:`PLAN_FLOOR` of the launch speed at every node); its cost against the optimum
    without a floor is reported beside. The reported effort is checked against the same
    flight integrated with DOP853 at rtol 1e-11 (:data:`bench.collocation.ACCURATE`).
    """
    t0 = time.perf_counter()
    ratios, misses, errs, skipped, acc, cost, times = [], [], [], [], [], [], []
    for start, aim, gi, gf, g, V in draw(n, seed):
        label = (f"γ_i {math.degrees(gi):.1f}° γ_f {math.degrees(gf):.1f}° d {aim[0]:.1f} m "
                 f"Δz {aim[2]:+.2f} m g {g:.2f} V₀ {V:.2f} m/s")
        hop, surface, launch = Hop(start, aim, gi, gf), Surface(g, _plane(aim)), Launch(V)
        try:
            f = fly_hop(hop, surface, launch=launch)
            tp = time.perf_counter()
            plan = plan_hop(HopToPlan(start, aim, gi, V, g), gf)
            times.append(time.perf_counter() - tp)
        except InfeasibleHop as e:
            skipped.append(f"{label}: refused ({e})")
            continue
        fine = fly_hop(hop, surface, launch=launch, solver=ACCURATE)
        ref, free = _reference(start, aim, gi, V, gf, g, plan)
        misses.append(f.miss)
        errs.append(abs(math.degrees(f.impact_angle_error)))
        if ref is None:
            skipped.append(f"{label}: collocation did not converge")
        elif ref.effort >= J_MIN:
            ratios.append((f.control_effort / ref.effort, label))
            acc.append(abs(f.control_effort / fine.control_effort - 1.0))
            if free.success:
                cost.append(ref.effort / free.effort)
    r = np.array([x for x, _ in ratios])
    worst = max(ratios)
    floor = f"{PLAN_FLOOR:g}"
    return [
        f"### Planned law on {n} random hops (seed {seed}) against the collocation optimum",
        "",
        f"J* under the plan's speed floor ({floor} V₀ at every node); the floor's own cost is "
        "J*/J*_free, the optimum without it; effort error: reported against DOP853 at rtol 1e-11.",
        "",
        "| hops ratioed | median ratio | max ratio | worst miss m | worst γ_f error ° | "
        "max effort error | max J*/J*_free | plan ms/hop median | plan ms max |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        f"| {r.size} | {np.median(r):.4f} | {r.max():.4f} | {max(misses):.2e} | "
        f"{max(errs):.4f} | {max(acc):.1e} | {max(cost):.4f} | {1e3 * np.median(times):.1f} | "
        f"{1e3 * max(times):.0f} |",
        "",
        f"Worst ratio {worst[0]:.4f}: {worst[1]}. Ratios above 1.01: "
        f"{int(np.sum(r > 1.01))}. Not ratioed: {len(skipped)} "
        f"({'; '.join(skipped) if skipped else 'none'}). {time.perf_counter() - t0:.1f} s.",
    ]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    lines = random_table(60, 7) + [""] + random_table(60, 2026)
    if "--seed" in argv:
        lines += ["", *random_table(60, int(argv[argv.index("--seed") + 1]))]
    if "--grid" in argv:
        lines += ["", *effort_table()]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
