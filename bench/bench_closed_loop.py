"""Benchmark: the closed loop -- fixed plan, re-decision, corrections -- on the shipped missions.

    .venv/bin/python -m bench.bench_closed_loop            # 1,000 runs per campaign
    .venv/bin/python -m bench.bench_closed_loop --quick    # 200 runs

Each mission is planned once (the nominal plan every configuration shares) and flown as four
campaigns with the same seeds: the fixed plan (every run flies the nominal aims), re-decision
(``planner.replan: true``), and re-decision with ``planner.max_corrections: 2`` at tolerances
1 m and 0.3 m. Per waypoint: the p95 of the final error at the first try and at the end, the
measured first-try rate against the plan's prediction (the fraction of its robust-mode
outcomes within the tolerance; the binomial σ of the measured rate beside it), the mean number
of corrections; per campaign the success rate (every waypoint within the tolerance), the mean
Δv per run against the fixed plan's, and the throughput (hops, corrections included, per
second per core, the flying alone, one worker in this process).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

import hopmission.planner.campaign as pc
from hopmission.planner.mission import load_mission
from hopmission.planner.results import predicted_first_try

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ("mars-points-traverse", "jacksboro-dem-traverse", "lunar-heightmap-traverse")
CONFIGS = (("fixed plan", False, 0, 1.0), ("re-decide", True, 0, 1.0),
           ("re-decide + corrections, 1 m", True, 2, 1.0),
           ("re-decide + corrections, 0.3 m", True, 2, 0.3))


def _campaign(m, nominal, runs, replan, corrections, tol):
    m = dataclasses.replace(m, planner=dataclasses.replace(
        m.planner, replan=replan, max_corrections=corrections, tolerance=tol))
    t0 = time.perf_counter()
    c = pc.run_campaign(m, runs, seed=7, workers=1, nominal=nominal)
    return c, time.perf_counter() - t0


def sections(quick=False):
    runs = 200 if quick else 1000
    lines = [f"{runs} runs per campaign, seed 7, one worker; each mission's own `dispersions:`. "
             "Final errors in m at the first try / at the end (after corrections); first try: "
             "measured (± 1 binomial σ) / predicted by the plan at the tolerance.", ""]
    for name in MISSIONS:
        m = load_mission(ROOT / "missions" / f"{name}.yaml")
        nominal = pc._nominal(m)
        out = {}
        for label, replan, corr, tol in CONFIGS:
            out[label] = _campaign(m, nominal, runs, replan, corr, tol)
        wp = [k for k, h in enumerate(nominal.hops) if h.kind == "waypoint"]
        lines += [f"### {name}", "",
                  "| configuration | every waypoint within the tolerance | success (and "
                  "`expect:`) | failed runs | Δv per run m/s (× fixed) | hops per run | "
                  "hops/s per core | worst waypoint p95 end m |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        dv0 = None
        for label, (c, secs) in out.items():
            s = c.summary()
            t = s["totals"]
            dv = t["delta_v"]["mean"]
            dv0 = dv0 or dv
            d = c.table.data
            hops = float(np.sum(c.table.hops_done) + np.nansum(d["corrections"]))
            worst = max(float(np.nanpercentile(d["end_error"][:, k], 95)) for k in wp)
            done = c.table.hops_done == len(nominal.hops)
            within = np.mean(done & np.all(d["end_error"][:, wp] <= s["tolerance"], axis=1))
            failed = sum(s["failures"].values())
            lines.append(f"| {label} (tolerance {s['tolerance']:g} m) | {100 * within:.1f} % | "
                         f"{100 * s['success_rate']:.1f} % | {failed} | "
                         f"{dv:.2f} ({dv / dv0:.3f}×) | "
                         f"{t['hops']['mean']:.3f} | {hops / secs:,.0f} | {worst:.3f} |")
        lines += ["", "| waypoint (hop) | fixed p95 | re-decide p95 | corr. 1 m: p95 end, "
                  "first try meas. / pred., corrections mean | corr. 0.3 m: p95 end, first try "
                  "meas. / pred., corrections mean |", "|---|---:|---:|---|---|"]
        for k in wp:
            h = nominal.hops[k]
            cells = [f"W{h.waypoint} ({k})"]
            for label in ("fixed plan", "re-decide"):
                d = out[label][0].table.data
                cells.append(f"{np.nanpercentile(d['final_error'][:, k], 95):.3f}")
            for label, _r, _c, tol in CONFIGS[2:]:
                c = out[label][0]
                d = c.table.data
                reached = c.table.hops_done > k
                first = float(np.mean(np.where(reached, d["final_error"][:, k] <= tol, False)))
                sig = math.sqrt(max(first * (1 - first), 1e-12) / c.runs)
                pred = predicted_first_try(h.choice, h.target, tol)
                pr = "-" if pred is None else f"{100 * pred:.1f} %"
                z = "" if pred is None else f" ({abs(first - pred) / max(sig, 1e-9):.1f} σ)"
                cells.append(f"{np.nanpercentile(d['end_error'][:, k], 95):.3f}, "
                             f"{100 * first:.1f} ± {100 * sig:.1f} % / {pr}{z}, "
                             f"{np.nanmean(np.where(reached, d['corrections'][:, k], np.nan)):.3f}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    print("\n".join(sections(quick=a.quick)))


if __name__ == "__main__":
    main()
