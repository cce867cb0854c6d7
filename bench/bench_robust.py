"""Robust against nominal pinpointing, measured: 1,000-run campaigns of the pinpoint missions.

    .venv/bin/python -m bench.bench_robust              # markdown table on stdout
    .venv/bin/python -m bench.bench_robust --quick      # 200 runs

Every shipped mission with ``aim: compensate`` and ``dispersions:`` (the Mars points, real-DEM
and lunar heightmap traverses) is planned in both modes (``planner.objective`` ``robust``, its
default, and ``nominal``) and flown as a campaign of the same seed
(:func:`hopmission.run_campaign`, one worker). The Mars and DEM traverses have
``planner.approach: auto``, so in robust mode some waypoints are reached through a via site;
the figures are per waypoint, of the hop that lands on it. Per waypoint: the measured p95 of
the final error in both modes, their ratio, robust mode's predicted p95
(``predicted_final_error_q``) and its error against the measured one, and the share of runs
that end within 1 m of it; per mission, the share of runs with every waypoint within 1 m.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from hopmission import load_mission, run_campaign

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ("mars-points-traverse", "jacksboro-dem-traverse", "lunar-heightmap-traverse")
SEED = 11


def campaign(name, objective, runs):
    """``(summary, its hops landing on a waypoint, their final errors (runs, waypoints),
    wall s)`` of one mission in one mode."""
    m = load_mission(ROOT / "missions" / f"{name}.yaml")
    m = dataclasses.replace(m, planner=dataclasses.replace(m.planner, objective=objective))
    t0 = time.perf_counter()
    c = run_campaign(m, runs, seed=SEED, workers=1)
    s = c.summary()
    last = [k for k, h in enumerate(s["hops"]) if not h["intermediate"]]
    fe = c.table.data["final_error"]
    return s, last, fe, time.perf_counter() - t0


def sections(quick=False):
    runs = 200 if quick else 1000
    out = [f"Campaigns of {runs} runs, seed {SEED}, one worker; final error = horizontal "
           "distance from the settle point to the waypoint (m).", ""]
    for name in MISSIONS:
        rob, last_r, fe_all, t_r = campaign(name, "robust", runs)
        nom, last_n, fe_n, t_n = campaign(name, "nominal", runs)
        fe_r, fe_n = fe_all[:, last_r], fe_n[:, last_n]
        via = len(rob["hops"]) - len(last_r)
        out += [f"**{name}**: runs with every waypoint within 1 m — nominal "
                f"{np.mean(np.all(fe_n <= 1.0, axis=1)):.1%}, robust "
                f"{np.mean(np.all(fe_r <= 1.0, axis=1)):.1%}; robust mode flies {via} via "
                f"site(s) ({len(rob['hops'])} hops against {len(nom['hops'])}); success against "
                f"`expect:` nominal {nom['success_rate']:.1%}, robust {rob['success_rate']:.1%} "
                f"(wall {t_n:.0f} / {t_r:.0f} s, plan included).", "",
                "| waypoint | hop (nominal / robust) | nominal p95 | robust p95 | "
                "robust / nominal | predicted p95 | measured vs predicted | "
                "robust runs within 1 m |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for j, (kn, kr) in enumerate(zip(last_n, last_r, strict=True)):
            hn, hr = nom["hops"][kn], rob["hops"][kr]
            a, b, p = hn["final_error_q"], hr["final_error_q"], hr["predicted_final_error_q"]
            prev = rob["hops"][kr - 1] if kr else None
            through = prev is not None and prev["intermediate"] and \
                prev["waypoint"] == hr["waypoint"]
            out.append(f"| {hr['waypoint']} | {kn} / {kr}{' (via)' if through else ''} | "
                       f"{a:.3f} | {b:.3f} | {b / a:.2f} | {p:.3f} | {(b - p) / p:+.0%} | "
                       f"{np.mean(fe_r[:, j] <= 1.0):.1%} |")
        vias = [k for k, h in enumerate(rob["hops"]) if h["intermediate"]]
        if vias:
            out += ["", f"Via hops of {name} (final error to the via site): a via hop's settle "
                    "points often have a far mode of a few per cent, so its p95 can fall in the "
                    "gap between the modes; the share of runs beyond the predicted p95 "
                    "(5 % for a calibrated prediction) says how well it is predicted there.", "",
                    "| hop | for waypoint | measured p95 | predicted p95 | measured vs "
                    "predicted | runs beyond the predicted p95 |",
                    "|---:|---:|---:|---:|---:|---:|"]
            for k in vias:
                h = rob["hops"][k]
                b, p = h["final_error_q"], h["predicted_final_error_q"]
                beyond = np.mean(~(fe_all[:, k] <= p))
                out.append(f"| {k} | {h['waypoint']} | {b:.3f} | {p:.3f} | {(b - p) / p:+.0%} | "
                           f"{beyond:.1%} |")
        out.append("")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    print("\n".join(sections(ap.parse_args().quick)))


if __name__ == "__main__":
    main()
