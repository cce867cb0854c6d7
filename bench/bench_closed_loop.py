"""Benchmark: the closed loop -- fixed plan, re-decision, corrections -- on the shipped missions.

    .venv/bin/python -m bench.bench_closed_loop            # 1,000 runs per campaign
    .venv/bin/python -m bench.bench_closed_loop --quick    # 200 runs

Each mission is planned once (the nominal plan every configuration shares) and flown as four
campaigns with the same seeds: the fixed plan (every run flies the nominal aims), re-decision
(``planner.replan: true``), and re-decision with ``planner.max_corrections: 2`` at tolerances
1 m and 0.3 m. Per waypoint: the p95 of the final error at the first try and at the end, the
measured first-try rate against the plan's prediction (the fraction of its robust-mode
outcomes within the tolerance; the binomial σ of the measured rate beside it, and how many σ
of the difference the two are apart: ``√(p(1−p)(1/runs + 1/outcomes))`` at the predicted
rate ``p``, kept within half an outcome of 0 and 1), the mean number
of corrections; per campaign the success rate (every waypoint within the tolerance), the mean
Δv per run against the fixed plan's, and the throughput (hops, corrections included, per
second per core, one worker in this process: the runs alone, and the whole campaign with its
nominal plan).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

import hopmission.planner.execute.campaign as pc
from hopmission.planner.execute.results import predicted_first_try
from hopmission.planner.mission import load_mission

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
        t0 = time.perf_counter()
        nominal = pc._nominal(m)
        plan_s = time.perf_counter() - t0
        out = {}
        for label, replan, corr, tol in CONFIGS:
            out[label] = _campaign(m, nominal, runs, replan, corr, tol)
        wp = [k for k, h in enumerate(nominal.hops) if h.kind == "waypoint"]
        lines += [f"### {name}", "",
                  "| configuration | every waypoint within the tolerance | success (and "
                  "`expect:`) | failed runs | Δv per run m/s (× fixed) | hops per run | "
                  "hops/s per core (plan included) | worst waypoint p95 end m |",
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
                         f"{t['hops']['mean']:.3f} | {hops / secs:,.0f} "
                         f"({hops / (secs + plan_s):,.0f}) | {worst:.3f} |")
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
                sig = math.sqrt(first * (1 - first) / c.runs)
                pred = predicted_first_try(h.choice, h.target, tol)
                pr = "-" if pred is None else f"{100 * pred:.1f} %"
                z = ""
                if pred is not None:  # σ of the difference of two binomial fractions
                    n_pred = len(h.choice.settle_samples)
                    q = min(max(pred, 0.5 / n_pred), 1 - 0.5 / n_pred)
                    sd = math.sqrt(q * (1 - q) * (1 / c.runs + 1 / n_pred))
                    z = f" ({abs(first - pred) / sd:.1f} σ)"
                cells.append(f"{np.nanpercentile(d['end_error'][:, k], 95):.3f}, "
                             f"{100 * first:.1f} ± {100 * sig:.1f} % / {pr}{z}, "
                             f"{np.nanmean(np.where(reached, d['corrections'][:, k], np.nan)):.3f}")
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", f"The nominal plan took {plan_s:.1f} s.", ""]
    return lines + policy_lines(10 if quick else 20) + navigation_lines(runs)


def policy_lines(starts=20, draws=64):
    """The re-decision policy against a full choice from the same start.

    For each example, the hop onto a waypoint whose runs start most widely (a 200-run
    re-deciding campaign's starts), ``starts`` of those starts; from each, the hop re-decided by
    the policy (:func:`hopmission.planner.decide.policy.redecide`) and chosen in full
    (:func:`hopmission.planner.decide.choose.choose_impact_angle`, the mission's objective, the
    start known exactly), both flown with the same ``draws`` dispersed launches (the campaign's
    own flight and settle, :func:`hopmission.planner.execute.campaign._fly_group`), from the start
    put on the map (the map's error is drawn for the landing only).
    """
    from hopmission.guidance import prepare_hop
    from hopmission.guidance.laws.base import Moves
    from hopmission.planner.decide.choose import choose_impact_angle
    from hopmission.planner.decide.policy import redecide
    from hopmission.planner.decide.robust import REPORT_SAMPLES

    lines = ["### The re-decision policy against a full choice from the same start", "",
             f"{starts} starts of the hop onto a waypoint whose runs start most widely, each "
             f"flown {draws} times with the same dispersed launches by the policy's plan and "
             "by a full choice's; final error in m (p95 over the launches, then the mean and "
             "the worst over the starts where neither has a failed launch in its top 5 %), "
             "the launches that failed (a flight that does not land, a chain that leaves the "
             "terrain), and the time of one decision (the policy for one run alone; in a "
             "campaign it decides every run of a hop at once).", "",
             "| mission | hop | start spread m (p95) | policy: mean / worst p95 | full choice: "
             "mean / worst p95 | policy better or equal at | failed launches: policy / full "
             "choice | policy per run µs | full choice s |",
             "|---|---:|---:|---|---|---:|---:|---:|---:|"]
    for name in MISSIONS:
        m = load_mission(ROOT / "missions" / f"{name}.yaml")
        nominal = pc._nominal(m)
        mm = dataclasses.replace(m, planner=dataclasses.replace(m.planner, replan=True))
        c = pc.run_campaign(mm, 200, seed=11, workers=1, nominal=nominal)
        kit = pc._kit(mm, nominal)
        d = c.table.data
        spread = {k: float(np.nanpercentile(np.hypot(*(d["start"][:, k, :2]
                                                       - nominal.hops[k].start[:2]).T), 95))
                  for k, h in enumerate(nominal.hops) if h.kind == "waypoint" and k > 0}
        k = max(spread, key=spread.get)
        h, kh = nominal.hops[k], kit.hops[k]
        disp = kit.dispersions
        seeds = [pc.run_seed(5, i) for i in range(draws)]
        Z = np.array([pc._draws(sd, 1)[1][0] for sd in seeds])
        ZT = np.array([pc._draws(sd, 1)[2][0] for sd in seeds])
        rows = np.arange(draws)
        pol, full, t_pol, t_full, failed, failed_full = [], [], 0.0, 0.0, [], []
        fixed = m.waypoints[h.waypoint].impact_angle
        for b in d["start"][:starts, k]:
            b = np.array([b[0], b[1], float(m.terrain.height(b[:1], b[1:2])[0])])  # on the map
            pos = np.tile(b, (draws, 1))
            t0 = time.perf_counter()
            rd = redecide(b[None, :], start=kh.start, aim=kh.aim, target=kh.predicted,
                          gamma_f=kh.gamma_f, speed=kh.speed,
                          g=kit.g, terrain=m.terrain, bounce=m.bounce,
                          compensate=kit.compensate)
            t_pol += time.perf_counter() - t0
            mv = Moves(np.repeat(rd.moves.rotation, draws), np.repeat(rd.moves.shift, draws, 0))
            g1 = pc._fly_group(kit, kit.law(kh), rows, pos, None, None, Z,
                               disp.terrain_height * ZT, np.zeros(draws), np.zeros(draws),
                               aim=np.repeat(rd.aim, draws, 0), target=kh.target,
                               gamma_f=kh.gamma_f, speed=kh.speed, label=f"hop {k}", moves=mv)
            t0 = time.perf_counter()
            ch = choose_impact_angle(m, b, h.target, fixed=fixed, label=f"hop {k}",
                                     start_samples=np.tile(b, (REPORT_SAMPLES, 1)),
                                     hop_index=k)
            t_full += time.perf_counter() - t0
            law = prepare_hop(b, ch.aim, m.robot.launch_angle, ch.gamma_f, kit.g,
                              speed=ch.launch_speed, time_to_go=m.guidance.time_to_go,
                              order=m.guidance.order,
                              max_lateral_accel=m.robot.max_lateral_accel, plan=ch.plan)
            g2 = pc._fly_group(kit, law, rows, pos, None, None, Z, disp.terrain_height * ZT,
                               np.zeros(draws), np.zeros(draws),
                               aim=np.tile(ch.aim, (draws, 1)), target=h.target,
                               gamma_f=ch.gamma_f, speed=ch.launch_speed, label=f"hop {k}")
            for g, out, bad in ((g1, pol, failed), (g2, full, failed_full)):
                fe = [g.figures[j]["final_error"] if j in g.figures else np.inf for j in rows]
                bad.append(len(g.failure))
                out.append(float(np.percentile(fe, 95, method="higher")))  # inf: a failure
        pol, full = np.array(pol), np.array(full)
        ok = np.isfinite(pol) & np.isfinite(full)
        lines.append(f"| {name} | {k} (W{h.waypoint}) | {spread[k]:.2f} | "
                     f"{pol[ok].mean():.3f} / {pol[ok].max():.3f} | "
                     f"{full[ok].mean():.3f} / {full[ok].max():.3f} | "
                     f"{np.sum(pol <= full + 1e-3)} of {starts} | {sum(failed)} / "
                     f"{sum(failed_full)} | {1e6 * t_pol / starts:,.0f} | "
                     f"{t_full / starts:.2f} |")
    return lines + [""]


def navigation_lines(runs):
    """The navigation example's two variants, fixed plan against the closed loop (tolerance
    0.5 m, re-decided from the estimate, ≤ 2 corrections), judged on the truth."""
    m0 = load_mission(ROOT / "missions" / "examples" / "navigation-beacon-traverse.yaml")
    lines = ["### navigation-beacon-traverse (decisions from the estimate, success on the truth)",
             "", f"{runs} runs, seed 7, tolerance 0.5 m (the example aims at its waypoints and "
             "drifts 1.1 m at each landing).", "",
             "| variant | loop | every waypoint within 0.5 m | reached per waypoint | "
             "corrections per run | Δv per run m/s | NEES at landing per hop (15 dof) |",
             "|---|---|---:|---|---:|---:|---|"]
    for v in m0.variants:
        for name, replan, corr in (("fixed plan", False, 0), ("closed loop", True, 2)):
            m = dataclasses.replace(v.mission, planner=dataclasses.replace(
                v.mission.planner, replan=replan, max_corrections=corr, tolerance=0.5))
            c = pc.run_campaign(m, runs, seed=7, workers=1)
            s = c.summary()
            d = c.table.data
            wp = [k for k, h in enumerate(c.nominal.hops) if h.kind == "waypoint"]
            done = c.table.hops_done == len(c.nominal.hops)
            within = float(np.mean(done & np.all(d["end_error"][:, wp] <= 0.5, axis=1)))
            reached = ", ".join(f"{100 * w['reached_rate']:.1f} %" for w in s["waypoints"])
            nees = ", ".join("-" if h["nees_mean"]["landing"] is None
                             else f"{h['nees_mean']['landing']:.1f}" for h in s["hops"])
            lines.append(f"| {v.label} | {name} | {100 * within:.1f} % | {reached} | "
                         f"{np.nansum(d['corrections']) / c.runs:.2f} | "
                         f"{s['totals']['delta_v']['mean']:.2f} | {nees} |")
    return lines + [""]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    print("\n".join(sections(quick=a.quick)))


if __name__ == "__main__":
    main()
