"""Pinpoint landing: search quality against a brute-force reference, and the cost of a choice.

    .venv/bin/python -m bench.bench_pinpoint            # markdown tables
    .venv/bin/python -m bench.bench_pinpoint --quick    # fewer random hops

Quality: random hops (start, waypoint, ``γ_f`` free) over the real-terrain example's DEM. For
each, the predicted final error of

* aiming at the waypoint with the best whole-degree ``γ_f`` (the baseline the search never does
  worse than),
* the pinpoint search (:func:`hopmission.planner.decide.choose.choose_impact_angle`, nominal),
* a brute-force grid of aims (0.25 m over ±``R``, ``R`` the search's neighbourhood) × every
  whole degree, evaluated with the vectorised settle chain -- an independent reference that
  shares only the chain,

with the median and the worst case over the hops.

Cost: one choice per hop of the shipped pinpoint missions, nominal and robust (the robust one
scores every candidate pair on 64 dispersed outcomes), timed in the same run; and the whole
robust plan of the missions with ``planner.approach: auto``, against the same plan flown direct
(each approached waypoint plans its candidate via sites as two hops each).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time
from pathlib import Path

import numpy as np

from hopmission import load_mission, run_mission
from hopmission.planner.decide.choose import _Hop, choose_impact_angle
from hopmission.planner.world.bounce import BounceSettings, settle_many

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ("jacksboro-dem-traverse", "mars-points-traverse", "lunar-heightmap-traverse")


def with_objective(m, objective):
    return dataclasses.replace(m, planner=dataclasses.replace(m.planner, objective=objective))


def random_hops(m, n, seed):
    """``n`` (start, waypoint) pairs 15-30 m apart on landable patches of the mission's terrain."""
    rng = np.random.default_rng(seed)
    t = m.terrain
    x0, x1, y0, y1 = t.bounds[:4]
    lo, hi = np.array([x0, y0]) + 20.0, np.array([x1, y1]) - 20.0
    out = []
    while len(out) < n:
        s = rng.uniform(lo, hi)
        d = rng.uniform(15.0, 30.0)
        a = rng.uniform(0.0, 2.0 * math.pi)
        w = s + d * np.array([math.cos(a), math.sin(a)])
        if not (np.all(w > lo) and np.all(w < hi)):
            continue
        if float(t.slope_at(w[0], w[1])) > m.planner.max_landing_slope:
            continue
        out.append((np.array([*s, float(t.height(*s))]), np.array([*w, float(t.height(*w))])))
    return out


def brute_force(m, start, target, radius, step=0.25):
    """Least predicted final error over a grid of aims x whole degrees (vectorised chain)."""
    hop = _Hop(m, start, target)
    lo, hi = m.planner.impact_angle_range
    gammas = np.radians(np.arange(math.ceil(math.degrees(lo)), math.floor(math.degrees(hi)) + 1))
    xs = np.arange(-radius, radius + 1e-9, step)
    settings = BounceSettings.of(m.bounce)
    best = math.inf
    for dx in xs:
        r, v, hd = [], [], []
        for dy in xs:
            if dx * dx + dy * dy > radius * radius:
                continue
            a = (target[0] + dx, target[1] + dy)
            z = float(m.terrain.height(*a))
            if not math.isfinite(z):
                continue
            try:
                hop.set_aim(np.array([a[0], a[1], z]))
            except ValueError:
                continue
            if hop.slope_at_aim > m.planner.max_landing_slope or hop.state.v_land is None:
                continue
            for g in gammas:
                if hop.surface - g < math.radians(1.0):
                    continue
                c = math.cos(g)
                r.append((a[0], a[1], z))
                vl = hop.state.v_land
                v.append((vl * c * math.cos(hop.heading), vl * c * math.sin(hop.heading),
                          vl * math.sin(g)))
                hd.append(hop.heading)
        if r:
            b = settle_many(m.terrain, r, v, m.gravity, settings, heading=hd)
            e = np.hypot(b.settle[:, 0] - target[0], b.settle[:, 1] - target[1])
            e = e[b.ok]
            if e.size:
                best = min(best, float(e.min()))
    return best


def quality(n, seed=1):
    m = with_objective(load_mission(ROOT / "missions" / "jacksboro-dem-traverse.yaml"),
                       "nominal")
    rows = []
    for start, target in random_hops(m, n, seed):
        try:
            c = choose_impact_angle(m, start, target)
        except ValueError:
            continue
        if c.search is None:
            continue
        brute = brute_force(m, start, target, c.search.radius)
        rows.append((c.search.baseline.error, c.predicted_final_error, brute))
    return rows


def costs():
    rows = []
    for name in MISSIONS:
        m = load_mission(ROOT / "missions" / f"{name}.yaml")
        for objective in ("nominal", "robust"):
            mm = with_objective(m, objective)
            hops = run_mission(mm).runs[0].hops
            times = []
            samples = None
            for h in hops:
                t0 = time.perf_counter()
                c = choose_impact_angle(mm, h.start, h.target, fixed=None,
                                        start_samples=samples, hop_index=h.index)
                times.append(time.perf_counter() - t0)
                samples = c.settle_samples
            rows.append((name, objective, len(hops), statistics.median(times), max(times)))
    return rows


def approach_costs():
    """``(mission, plan s direct, plan s with approach, via sites, waypoints)`` of the
    missions with ``planner.approach: auto`` (robust mode)."""
    rows = []
    for name in MISSIONS:
        m = load_mission(ROOT / "missions" / f"{name}.yaml")
        if m.planner.approach != "auto":
            continue
        walls = {}
        for approach in ("direct", "auto"):
            mm = dataclasses.replace(m, planner=dataclasses.replace(m.planner,
                                                                    approach=approach))
            t0 = time.perf_counter()
            hops = run_mission(mm).runs[0].hops
            walls[approach] = time.perf_counter() - t0
            via = sum(h.intermediate for h in hops)
        rows.append((name, walls["direct"], walls["auto"], via, len(m.waypoints) - 1))
    return rows


def sections(quick=False):
    """Markdown lines of both tables."""
    q = quality(8 if quick else 30)
    base = [r[0] for r in q]
    ours = [r[1] for r in q]
    brute = [r[2] for r in q]
    worse = [o - b for o, b in zip(ours, brute, strict=True)]
    out = [f"Random hops on the DEM: {len(q)} (15-30 m, γ_f free in [-85°, -35°]); predicted "
           "final error (m).", "",
           "| | median | worst |", "|---|---:|---:|",
           f"| aimed at the waypoint, best whole degree | {statistics.median(base):.3f} | "
           f"{max(base):.3f} |",
           f"| pinpoint search | {statistics.median(ours):.4f} | {max(ours):.4f} |",
           f"| brute force, 0.25 m × 1° grid | {statistics.median(brute):.4f} | "
           f"{max(brute):.4f} |",
           f"| search − brute force | {statistics.median(worse):+.4f} | {max(worse):+.4f} |",
           "", "| mission | objective | hops | choice median s | choice max s |",
           "|---|---|---:|---:|---:|"]
    for name, objective, n, med, mx in costs():
        out.append(f"| {name} | {objective} | {n} | {med:.3f} | {mx:.3f} |")
    out += ["", "| mission (robust) | plan s, direct | plan s, approach: auto | via sites | "
                "extra s per via site |", "|---|---:|---:|---:|---:|"]
    for name, t_d, t_a, via, n in approach_costs():
        per = (t_a - t_d) / via if via else math.nan
        out.append(f"| {name} | {t_d:.1f} | {t_a:.1f} | {via} of {n} waypoints | {per:.1f} |")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    print("\n".join(sections(ap.parse_args().quick)))


if __name__ == "__main__":
    main()
