"""Guidance benchmark: effort against the numerical minimum, accuracy, and time per hop.

    .venv/bin/python bench/bench_guidance.py            # markdown tables on stdout

The acceptance grid of issue 2 (section 5 geometry: start (30, 20, 0), aim (50, 50, 0) or
(50, 50, 3), g = 4.9 m/s², ballistic launch; γ_i 30/50/70°, γ_f −90/−70/−50/−30°) is flown with
every time-to-go mode. The reference for the effort is the numerical minimum-effort solution
for the same boundary conditions: the lower of the indirect (Pontryagin + collocation,
:mod:`guidance.reference`) solution and a fine direct transcription (24 terms, 2 % speed floor).
Hops whose reference effort is below 1e-3 (γ_f equal to the unguided arc's impact angle) are
left out of the ratios, as in the issue.

Times are medians of repeated runs in this process, each mode against the same baseline
(the same planned law integrated with ``solve_ivp``'s DOP853 at rtol 1e-10, a typical
"accurate" configuration) in the same run.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from guidance import ballistic_launch_speed, fly, fly_hop, launch_velocity, plan_hop, prepare_hop  # noqa: E402
from guidance.reference import min_effort_reference  # noqa: E402

G = 4.9
START = np.array([30.0, 20.0, 0.0])
GRID = [(gi, gf, dz) for gi in (30, 50, 70) for gf in (-90, -70, -50, -30) for dz in (0.0, 3.0)]
MODES = ("planned", "min_effort", "range")


def ramp(dz):
    def ground(x, y):
        return dz * ((x - 30.0) * 20.0 + (y - 20.0) * 30.0) / (20.0**2 + 30.0**2)

    return ground


def reference_effort(gi, gf, dz):
    aim = np.array([50.0, 50.0, dz])
    V = ballistic_launch_speed(START, aim, math.radians(gi), G)
    best = math.inf
    try:
        r = min_effort_reference(START, aim, math.radians(gi), V, math.radians(gf), G)
        if r.success:
            best = r.effort
    except Exception:  # noqa: BLE001 - a failed reference is reported by the other method
        pass
    p = plan_hop(START, aim, math.radians(gi), V, math.radians(gf), G, terms=24,
                 min_speed_fraction=0.02)
    return min(best, p.effort)


def median_time(fn, repeat=5):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def effort_table():
    rows = []
    ratios = {m: [] for m in MODES}
    worst = {m: (0.0, 0.0) for m in MODES}
    for gi, gf, dz in GRID:
        ref = reference_effort(gi, gf, dz)
        aim = np.array([50.0, 50.0, dz])
        row = [f"{gi}", f"{gf}", f"{dz:g}", f"{ref:.3f}"]
        for mode in MODES:
            f = fly_hop(START, aim, math.radians(gi), math.radians(gf), G, ground=ramp(dz),
                        time_to_go=mode)
            miss, err = f.miss, abs(math.degrees(f.impact_angle_error))
            worst[mode] = (max(worst[mode][0], miss), max(worst[mode][1], err))
            if ref >= 1e-3:
                ratios[mode].append(f.control_effort / ref)
                row.append(f"{f.control_effort / ref:.3f}")
            else:
                row.append(f"({f.control_effort:.1e})")
        rows.append(row)
    out = ["### Effort against the numerical minimum (acceptance grid, default order n = 0)", "",
           "| γ_i ° | γ_f ° | rise m | J* m²/s³ | planned | min_effort | range |",
           "|---:|---:|---:|---:|---:|---:|---:|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    out += ["", "Ratios are flown effort / J*; values in parentheses are absolute efforts of "
            "the hops whose γ_f is the unguided arc's own (J* ≈ 0).", "",
            "| mode | median ratio | max ratio | max miss m | max γ_f error ° |",
            "|---|---:|---:|---:|---:|"]
    for m in MODES:
        r = ratios[m]
        out.append(f"| {m} | {statistics.median(r):.3f} | {max(r):.3f} | {worst[m][0]:.2e} | "
                   f"{worst[m][1]:.3f} |")
    return out


def timing_table():
    out = ["", "### Time per hop (acceptance grid, 24 hops; median of 5 runs each)", "",
           "| what | median ms per hop | vs baseline |", "|---|---:|---:|"]

    def run(mode, **kw):
        for gi, gf, dz in GRID:
            fly_hop(START, np.array([50.0, 50.0, dz]), math.radians(gi), math.radians(gf), G,
                    ground=ramp(dz), time_to_go=mode, **kw)

    def prepared():
        laws = []
        for gi, gf, dz in GRID:
            aim = np.array([50.0, 50.0, dz])
            V = ballistic_launch_speed(START, aim, math.radians(gi), G)
            laws.append((prepare_hop(START, aim, math.radians(gi), math.radians(gf), G, speed=V),
                         launch_velocity(START, aim, math.radians(gi), V), ramp(dz)))
        return laws

    laws = prepared()

    def flights(**kw):
        for law, v0, gr in laws:
            fly(law, START, v0, G, gr, **kw)

    n = len(GRID)
    base = median_time(lambda: flights(method="DOP853", rtol=1e-10, atol=1e-10)) / n
    fl = median_time(lambda: flights()) / n
    plan = median_time(prepared) / n
    whole = median_time(lambda: run("planned")) / n
    me = median_time(lambda: run("min_effort")) / n
    rg = median_time(lambda: run("range")) / n
    out += [
        "| baseline: planned law, solve_ivp DOP853 rtol 1e-10 (flight only) | "
        f"{base * 1e3:.2f} | 1.00 |",
        f"| planned law, default integrator (flight only) | {fl * 1e3:.2f} | {fl / base:.2f} |",
        f"| pre-launch plan only | {plan * 1e3:.2f} | {plan / base:.2f} |",
        f"| whole hop, planned (plan + flight) | {whole * 1e3:.2f} | {whole / base:.2f} |",
        f"| whole hop, GENEX min-effort time to go | {me * 1e3:.2f} | {me / base:.2f} |",
        f"| whole hop, GENEX range/speed time to go | {rg * 1e3:.2f} | {rg / base:.2f} |",
    ]
    return out


def main():
    lines = effort_table() + timing_table()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
