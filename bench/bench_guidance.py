"""Guidance benchmark: effort against the numerical minimum, accuracy, and time per hop.

    .venv/bin/python -m bench.bench_guidance            # markdown tables on stdout

The acceptance grid (section 5 geometry: start (30, 20, 0), aim (50, 50, 0) or
(50, 50, 3), g = 4.9 m/s², ballistic launch; γ_i 30/50/70°, γ_f −90/−70/−50/−30°) is flown with
every time-to-go mode.

The effort table (flown effort / numerical minimum, miss, γ_f error per mode) is
:func:`bench.collocation.effort_table`: its reference J* is the Hermite–Simpson direct
collocation optimum of :mod:`bench.collocation`, independent of the planner the default mode
flies (:mod:`hopmission.guidance.plan`), and checked there against the indirect solution of
:mod:`hopmission.guidance.reference`. :func:`main` prints that table and this module's timing table;
:func:`sections` returns the timing table only, so that a runner concatenating the bench
modules' sections shows the effort table once (from :mod:`bench.collocation`).

Times are medians of repeated runs in this process, each mode against the same baseline
(the same planned law integrated with ``solve_ivp``'s DOP853 at rtol 1e-10, a typical
"accurate" configuration) in the same run.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from bench.collocation import GRID, MODES, START, G, effort_table, ramp
from hopmission.guidance import (
    Hop,
    LawSettings,
    Solver,
    Surface,
    ballistic_launch_speed,
    fly,
    fly_hop,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.batch import Runs, fly_batch

__all__ = ["G", "GRID", "MODES", "START", "ramp", "timing_table", "sections", "main"]


def median_time(fn, repeat=5):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def timing_table():
    out = ["", "### Time per hop (acceptance grid, 24 hops; median of 5 runs each)", "",
           "| what | median ms per hop | vs baseline |", "|---|---:|---:|"]

    def run(mode):
        for gi, gf, dz in GRID:
            fly_hop(Hop(START, np.array([50.0, 50.0, dz]), math.radians(gi), math.radians(gf)),
                    Surface(G, ramp(dz)), settings=LawSettings(time_to_go=mode))

    def prepared():
        laws = []
        for gi, gf, dz in GRID:
            aim = np.array([50.0, 50.0, dz])
            V = ballistic_launch_speed(START, aim, math.radians(gi), G)
            laws.append((prepare_hop(Hop(START, aim, math.radians(gi), math.radians(gf)), G,
                                     speed=V),
                         launch_velocity(START, aim, math.radians(gi), V), ramp(dz)))
        return laws

    laws = prepared()

    def flights(solver=None):
        for law, v0, gr in laws:
            fly(law, START, v0, Surface(G, gr), solver=solver)

    def batch_of_one():  # the same flights, each a batch of one run
        for law, v0, gr in laws:
            def height(x, y, gr=gr):
                return np.array([gr(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
            fly_batch(law, Runs(START[None], v0[None]), Surface(G, gr, height))

    n = len(GRID)
    base = median_time(lambda: flights(Solver(method="DOP853", rtol=1e-10, atol=1e-10))) / n
    fl = median_time(lambda: flights()) / n
    one = median_time(batch_of_one) / n
    plan = median_time(prepared) / n
    whole = median_time(lambda: run("planned")) / n
    me = median_time(lambda: run("min_effort")) / n
    rg = median_time(lambda: run("range")) / n
    out += [
        "| baseline: planned law, solve_ivp DOP853 rtol 1e-10 (flight only) | "
        f"{base * 1e3:.2f} | 1.00 |",
        f"| planned law, default integrator (flight only) | {fl * 1e3:.2f} | {fl / base:.2f} |",
        f"| the same flight as a batch of one run (`fly_batch`, N = 1) | {one * 1e3:.2f} | "
        f"{one / base:.2f} ({one / fl:.1f}× the scalar flight) |",
        f"| pre-launch plan only | {plan * 1e3:.2f} | {plan / base:.2f} |",
        f"| whole hop, planned (plan + flight) | {whole * 1e3:.2f} | {whole / base:.2f} |",
        f"| whole hop, GENEX min-effort time to go | {me * 1e3:.2f} | {me / base:.2f} |",
        f"| whole hop, GENEX range/speed time to go | {rg * 1e3:.2f} | {rg / base:.2f} |",
    ]
    return out


def sections():
    """The markdown lines of this benchmark: the timing table (effort: bench/collocation.py)."""
    return timing_table()


def main():
    print("\n".join(effort_table() + sections()))


if __name__ == "__main__":
    main()
