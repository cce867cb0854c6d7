"""Navigation: what the robot's knowledge errors cost a hop, and what flying on them costs.

    .venv/bin/python -m bench.bench_navigation            # markdown tables on stdout
    .venv/bin/python -m bench.bench_navigation --quick    # fewer runs

The first hop of ``missions/examples/navigation-beacon-traverse.yaml`` (lunar gravity, 20 m, γ_i
55°, γ_f −65°, soft flat ground) is flown on its estimated state
(:func:`hopmission.guidance.navigation.fly_navigated_runs`) from the mission's own navigation
settings, with the attitude knowledge error (1σ per axis) and the accelerometer bias (1σ) swept,
without and with the lander beacon. Each cell is the 95th percentile over the runs of the
landing miss ``|landing - aim|``, of the navigation error at touchdown ``|r̂ - r|`` and of the
final error ``|settle - target|`` (horizontal, after the mission's bounce chain). The
consistency table gives the filter's average NEES at launch, apex and landing against the
two-sided 95 % χ² interval of that many runs.

The timing table flies the same hop un-navigated, alone (:func:`hopmission.guidance.fly`, as
``hopmission plan`` does) and in a batch (:func:`hopmission.guidance.batch.fly_batch`, as a
campaign does), and navigated alone (``plan``'s hop, with its reference flight) and in a batch
(time per run, with the reference flight a campaign needs for the navigation miss); the ratios
are to the un-navigated hops measured in the same run (medians of repeated runs, interleaved).
The campaign table flies whole campaigns of the example's beacon variant (four hops, settle
chains and knowledge at rest included) on one core, with and without its ``navigation:``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

import hopmission.planner.execute.campaign as pc
from hopmission.guidance import (
    Hop,
    Surface,
    ballistic_launch_speed,
    fly,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.batch import Runs, fly_batch
from hopmission.guidance.navigation import (
    N_STATE,
    Launches,
    NavOptions,
    fly_navigated,
    fly_navigated_batch,
    fly_navigated_runs,
)
from hopmission.planner.mission import Dispersions, load_mission
from hopmission.planner.world.bounce import LandingState, settle

__all__ = ["EXAMPLE", "FIGURE", "first_hop", "study", "study_figure", "study_table",
           "consistency_table", "timing_table", "campaign_table", "sections", "main"]

EXAMPLE = Path(__file__).resolve().parents[1] / "missions" / "examples" / \
    "navigation-beacon-traverse.yaml"
ATTITUDE_DEG = (0.0, 0.5, 1.0, 2.0)
ACCEL_BIAS = (0.0, 0.003, 0.01, 0.03)
DISP = Dispersions(launch_angle=math.radians(0.5), launch_heading=math.radians(0.25),
                   launch_speed=0.02, restitution=0.02, thrust_scale=0.02)
"""Dispersions of the campaign table (the example mission has none of its own)."""


def first_hop():
    """``(mission, law, start, target, v0)`` of the example's first hop."""
    m = load_mission(EXAMPLE)
    start, target = m.waypoints[0].position, m.waypoints[1].position
    gi = m.robot.launch_angle
    speed = ballistic_launch_speed(start, target, gi, m.gravity)
    law = prepare_hop(Hop(start, target, gi, m.planner.impact_angle), m.gravity, speed=speed)
    return m, law, start, target, launch_velocity(start, target, gi, speed)


def _runs(m, law, start, v0, settings, runs, seed=1, reference=False):
    launches = Launches(np.tile(start, (runs, 1)), np.tile(v0, (runs, 1)),
                        np.random.default_rng(seed))
    return fly_navigated_runs(law, launches, Surface(m.gravity, m.terrain.ground(),
                                                     m.terrain.height), settings,
                              NavOptions(reference=reference))


def _p95(values):
    return float(np.percentile(values, 95))


FIGURE = Path(__file__).resolve().parents[1] / "docs" / "img" / "navigation-study.svg"
"""The study's figure (landing miss and final error p95 against the attitude error)."""


def study(runs=200):
    """p95 of ``(landing miss, navigation error at touchdown, final error)`` (m) per
    ``(sensors, attitude error °, accelerometer bias m/s²)``."""
    m, law, start, target, v0 = first_hop()
    nav = m.navigation
    out = {}
    for label, beacon in (("IMU only", None), ("IMU + beacon", nav.beacon)):
        for att in ATTITUDE_DEG:
            for bias in ACCEL_BIAS:
                s = dataclasses.replace(
                    nav, beacon=beacon, imu=dataclasses.replace(nav.imu, accel_bias=bias),
                    thruster=dataclasses.replace(nav.thruster,
                                                 attitude_error=math.radians(att)))
                nb = _runs(m, law, start, v0, s, runs)
                final = []
                for rl, vl in zip(nb.landing_position, nb.landing_velocity, strict=True):
                    b = settle(m.terrain, LandingState(rl, vl, heading=law.heading), m.gravity,
                               m.bounce)
                    final.append(math.hypot(b.settle[0] - target[0], b.settle[1] - target[1]))
                miss = np.linalg.norm(nb.landing_position - law.aim, axis=1)
                out[label, att, bias] = (_p95(miss), _p95(nb.nav_error_at_landing),
                                         _p95(final))
    return out


def study_figure(cells, path=FIGURE, runs=200):
    """The study as two panels (landing miss, final error) against the attitude error, one
    line per sensor set and accelerometer bias; written to ``path`` (SVG)."""
    from .svgplot import Panel, Series, line_panels

    def series(k):
        return tuple(Series(f"{label}, bias {bias:g} m/s²", ATTITUDE_DEG,
                            tuple(cells[label, a, bias][k] for a in ATTITUDE_DEG),
                            colour=j, dashed=label != "IMU only")
                     for label in ("IMU only", "IMU + beacon")
                     for j, bias in enumerate(ACCEL_BIAS))

    return line_panels(
        [Panel("landing miss, p95", "m (log scale)", series(0), refs=((0.1, "0.1 m"),),
               log=True),
         Panel("final error after the bounces, p95", "m", series(2))],
        "attitude knowledge error, 1σ per axis (°)", path,
        title=f"First hop of navigation-beacon-traverse, {runs} runs per point: "
              "accelerometer bias (colour), IMU only (solid) or IMU + lander beacon (dashed)")


def study_table(runs=200, cells=None):
    """Miss, navigation error and final error p95 against attitude error and accelerometer bias."""
    cells = study(runs) if cells is None else cells
    lines = [f"{runs} runs per cell; p95 of landing miss / navigation error at touchdown / "
             "final error (m).", "",
             "| sensors | attitude error 1σ | " + " | ".join(
                 f"accel bias {b:g} m/s²" for b in ACCEL_BIAS) + " |",
             "|---|---:|" + "---:|" * len(ACCEL_BIAS)]
    for label in ("IMU only", "IMU + beacon"):
        for att in ATTITUDE_DEG:
            row = [cells[label, att, bias] for bias in ACCEL_BIAS]
            lines.append(f"| {label} | {att:g}° | " + " | ".join(
                f"{a:.3f} / {b:.3f} / {c:.3f}" for a, b, c in row) + " |")
    return lines


def consistency_table(runs=200):
    """Average NEES at launch, apex and landing with the 95 % χ² interval of ``runs`` runs."""
    m, law, start, _, v0 = first_hop()
    lo, hi = chi2.ppf([0.025, 0.975], N_STATE * runs) / runs
    lines = [f"{runs} runs, {N_STATE} states; 95 % interval of the average NEES: "
             f"[{lo:.2f}, {hi:.2f}].", "",
             "| sensors | launch | apex | landing | average NIS (dof 3) |",
             "|---|---:|---:|---:|---:|"]
    for label, beacon in (("IMU only", None), ("IMU + beacon", m.navigation.beacon)):
        s = dataclasses.replace(m.navigation, beacon=beacon)
        launches = Launches(np.tile(start, (runs, 1)), np.tile(v0, (runs, 1)),
                            np.random.default_rng(1))
        fs = fly_navigated_batch(law, launches,
                                 Surface(m.gravity, m.terrain.ground(), m.terrain.height), s)
        rows = [np.mean([f.nees[k(f)] for f in fs])
                for k in (lambda f: 0, lambda f: f.apex_index, lambda f: -1)]
        nis = [i.nis for f in fs for i in f.innovations]
        head = f"| {label} | " + " | ".join(f"{x:.2f}" for x in rows)
        lines.append(head + (f" | {np.mean(nis):.2f} |" if nis else " | – |"))
    return lines


def _interleaved(fns, repeat):
    """Median time of each of ``fns`` (s), run in turn ``repeat`` times (a shared machine)."""
    ts = [[] for _ in fns]
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            ts[j].append(time.perf_counter() - t0)
    return [float(np.median(t)) for t in ts]


def timing_table(repeat=5, batch=512):
    """Time per hop: un-navigated and navigated, alone and in a batch."""
    m, law, start, _, v0 = first_hop()
    g, ground, height, nav = m.gravity, m.terrain.ground(), m.terrain.height, m.navigation
    imu_only = dataclasses.replace(nav, beacon=None)
    R, V = np.tile(start, (batch, 1)), np.tile(v0, (batch, 1))
    rows = [
        ("un-navigated `fly`, alone (`plan`'s hop)", 1,
         lambda: fly(law, start, v0, Surface(g, ground))),
        (f"un-navigated `fly_batch`, batch of {batch} (a campaign's hop)", batch,
         lambda: fly_batch(law, Runs(R, V), Surface(g, height=height))),
        ("navigated alone, with its reference (`plan`'s hop, IMU + beacon)", 1,
         lambda: fly_navigated(law, Launches.one(start, v0, np.random.default_rng(1)),
                               Surface(g, ground), nav, NavOptions(reference=True))),
    ]
    for label, s in (("IMU only", imu_only), ("IMU + beacon", nav)):
        rows.append((f"navigated, batch of {batch}, with the reference ({label})", batch,
                     lambda s=s: _runs(m, law, start, v0, s, batch, reference=True)))
    rows.append((f"navigated, batch of {batch}, no reference (IMU + beacon)", batch,
                 lambda: _runs(m, law, start, v0, nav, batch)))
    rows.append((f"navigated, batch of {batch}, full histories (IMU + beacon)", batch,
                 lambda: fly_navigated_batch(law, Launches(R, V, np.random.default_rng(1)),
                                             Surface(g, ground, height), nav)))
    ts = _interleaved([fn for _, _, fn in rows], repeat)
    per = [t / n for t, (_, n, _) in zip(ts, rows, strict=True)]
    lines = [f"First hop of the example, {nav.imu.rate:g} Hz IMU "
             f"({int(math.ceil(law.plan.t_f * nav.imu.rate))} samples); medians of {repeat} "
             "interleaved runs.", "",
             "| flight | ms per hop | × `fly` alone | × `fly_batch` per run |",
             "|---|---:|---:|---:|"]
    for (label, _, _), t in zip(rows, per, strict=True):
        lines.append(f"| {label} | {1e3 * t:.3f} | {t / per[0]:.2f}× | {t / per[1]:.2f}× |")
    return lines


def _campaign_kits():
    m = load_mission(EXAMPLE)
    beacon = next(v.mission for v in m.variants if v.label == "beacon")
    beacon = dataclasses.replace(beacon, dispersions=DISP)
    nominal = pc._nominal(beacon)
    nav_kit = pc._kit(beacon, nominal)
    return beacon, nav_kit, dataclasses.replace(nav_kit, navigation=None)


def campaign_table(runs=512, repeat=3):
    """Hops per second per core of a whole campaign chunk, with and without navigation."""
    m, nav_kit, plain_kit = _campaign_kits()
    seeds = [pc.run_seed(1, i) for i in range(runs)]
    idx = np.arange(runs)
    H = len(nav_kit.hops)
    out = {}

    def one(kit, key):
        def go():
            out[key] = pc.fly_runs(kit, idx, seeds)
        return go

    ts = _interleaved([one(plain_kit, "plain"), one(nav_kit, "nav")], repeat)
    done = {k: int(t.hops_done.sum()) for k, t in out.items()}
    lines = [f"`{m.name}` (beacon variant, {H} hops, dispersions: launch angle 0.5°, heading "
             "0.25°, speed 0.02 m/s, restitution 0.02, thrust scale 2 %), one chunk of "
             f"{runs} runs on one core (`fly_runs`, flights + settle chains + knowledge at "
             f"rest); medians of {repeat} interleaved runs.", "",
             "| campaign | hops flown | s | hops/s per core | µs per hop | × un-navigated |",
             "|---|---:|---:|---:|---:|---:|"]
    base = ts[0] / max(done["plain"], 1)
    for label, key, t in (("un-navigated (no `navigation:`)", "plain", ts[0]),
                          ("navigated (IMU + beacon, EKF, reference flight)", "nav", ts[1])):
        per = t / max(done[key], 1)
        lines.append(f"| {label} | {done[key]} | {t:.2f} | {1 / per:,.0f} | {1e6 * per:.0f} | "
                     f"{per / base:.2f}× |")
    d = out["nav"].data
    lines += ["", "Navigation figures of that campaign, per hop (p50 / p95 / max, m):", "",
              "| hop | navigation error at landing | landing miss due to navigation |",
              "|---:|---:|---:|"]
    for k in range(H):
        def q(x):
            x = x[np.isfinite(x)]
            return " / ".join(f"{v:.3f}" for v in (*np.percentile(x, [50, 95]), x.max()))
        lines.append(f"| {k} | {q(d['nav_error_at_landing'][:, k])} | {q(d['nav_miss'][:, k])} |")
    return lines


def sections(quick=False):
    """The markdown lines of this benchmark."""
    runs = 60 if quick else 200
    cells = study(runs)
    figure = []
    if not quick:  # the figure of the full study, beside the recordings' images
        study_figure(cells, runs=runs)
        figure = ["", f"![the study as a figure](../docs/img/{FIGURE.name})"]
    return (["### Knowledge errors against landing accuracy", ""]
            + study_table(runs, cells) + figure
            + ["", "### Filter consistency", ""] + consistency_table(runs)
            + ["", "### Cost of a navigated hop", ""]
            + timing_table(3 if quick else 7, 128 if quick else 512)
            + ["", "### Campaign throughput with navigation", ""]
            + campaign_table(128 if quick else 512, 1 if quick else 3))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer runs")
    args = p.parse_args(argv)
    print("\n".join(sections(args.quick)))


if __name__ == "__main__":
    main()
