"""Navigation: what the robot's knowledge errors cost a hop, and what flying on them costs.

    .venv/bin/python -m bench.bench_navigation            # markdown tables on stdout
    .venv/bin/python -m bench.bench_navigation --quick    # fewer runs

The first hop of ``missions/examples/navigation-beacon-traverse.yaml`` (lunar gravity, 20 m, γ_i
55°, γ_f −65°, soft flat ground) is flown on its estimated state
(:func:`hopmission.guidance.navigation.fly_navigated_batch`) from the mission's own navigation
settings, with the attitude knowledge error (1σ per axis) and the accelerometer bias (1σ) swept,
without and with the lander beacon. Each cell is the 95th percentile over the runs of the
landing miss ``|landing - aim|``, of the navigation error at touchdown ``|r̂ - r|`` and of the
final error ``|settle - target|`` (horizontal, after the mission's bounce chain). The
consistency table gives the filter's average NEES at launch, apex and landing against the
two-sided 95 % χ² interval of that many runs.

The timing table flies the same hop un-navigated (:func:`hopmission.guidance.fly`), navigated
alone (a batch of one, as ``hopmission plan`` does), on the true state in the same sampled loop,
and navigated in a batch (time per run); the ratios are to the un-navigated hop measured in
the same run (medians of repeated runs).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from bench.bench_guidance import median_time
from hopmission.guidance import ballistic_launch_speed, fly, launch_velocity, prepare_hop
from hopmission.guidance.navigation import N_STATE, fly_navigated, fly_navigated_batch
from hopmission.planner.bounce import settle
from hopmission.planner.mission import load_mission

__all__ = ["EXAMPLE", "first_hop", "study_table", "consistency_table", "timing_table",
           "sections", "main"]

EXAMPLE = Path(__file__).resolve().parents[1] / "missions" / "examples" / \
    "navigation-beacon-traverse.yaml"
ATTITUDE_DEG = (0.0, 0.5, 1.0, 2.0)
ACCEL_BIAS = (0.0, 0.01, 0.03)


def first_hop():
    """``(mission, law, start, target, v0)`` of the example's first hop."""
    m = load_mission(EXAMPLE)
    start, target = m.waypoints[0].position, m.waypoints[1].position
    gi = m.robot.launch_angle
    speed = ballistic_launch_speed(start, target, gi, m.gravity)
    law = prepare_hop(start, target, gi, m.planner.impact_angle, m.gravity, speed=speed)
    return m, law, start, target, launch_velocity(start, target, gi, speed)


def _fly(m, law, start, v0, settings, runs, seed=1):
    return fly_navigated_batch(law, np.tile(start, (runs, 1)), np.tile(v0, (runs, 1)),
                               m.gravity, m.terrain.ground(), settings,
                               np.random.default_rng(seed))


def _p95(values):
    return float(np.percentile(values, 95))


def study_table(runs=200):
    """Miss, navigation error and final error p95 against attitude error and accelerometer bias."""
    m, law, start, target, v0 = first_hop()
    nav = m.navigation
    lines = [f"{runs} runs per cell; p95 of landing miss / navigation error at touchdown / "
             "final error (m).", "",
             "| sensors | attitude error 1σ | " + " | ".join(
                 f"accel bias {b:g} m/s²" for b in ACCEL_BIAS) + " |",
             "|---|---:|" + "---:|" * len(ACCEL_BIAS)]
    for label, beacon in (("IMU only", None), ("IMU + beacon", nav.beacon)):
        for att in ATTITUDE_DEG:
            cells = []
            for bias in ACCEL_BIAS:
                s = dataclasses.replace(
                    nav, beacon=beacon, imu=dataclasses.replace(nav.imu, accel_bias=bias),
                    thruster=dataclasses.replace(nav.thruster,
                                                 attitude_error=math.radians(att)))
                fs = _fly(m, law, start, v0, s, runs)
                final = []
                for f in fs:
                    b = settle(m.terrain, f.flight.landing_position, f.flight.landing_velocity,
                               m.gravity, m.bounce, heading=law.heading)
                    final.append(math.hypot(b.settle[0] - target[0], b.settle[1] - target[1]))
                cells.append(f"{_p95([f.flight.miss for f in fs]):.3f} / "
                             f"{_p95([f.nav_error_at_landing for f in fs]):.3f} / "
                             f"{_p95(final):.3f}")
            lines.append(f"| {label} | {att:g}° | " + " | ".join(cells) + " |")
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
        fs = _fly(m, law, start, v0, dataclasses.replace(m.navigation, beacon=beacon), runs)
        rows = [np.mean([f.nees[k(f)] for f in fs])
                for k in (lambda f: 0, lambda f: f.apex_index, lambda f: -1)]
        nis = [i.nis for f in fs for i in f.innovations]
        lines.append(f"| {label} | " + " | ".join(f"{x:.2f}" for x in rows)
                     + f" | {np.mean(nis):.2f} |" if nis else
                     f"| {label} | " + " | ".join(f"{x:.2f}" for x in rows) + " | – |")
    return lines


def timing_table(repeat=5, batch=100):
    """Time per hop: un-navigated, navigated alone, truth loop, navigated in a batch."""
    m, law, start, _, v0 = first_hop()
    g, ground, nav = m.gravity, m.terrain.ground(), m.navigation
    imu_only = dataclasses.replace(nav, beacon=None)
    base = median_time(lambda: fly(law, start, v0, g, ground), 4 * repeat)
    rows = [("un-navigated `fly` (baseline)", base, 1)]
    for label, s in (("IMU only", imu_only), ("IMU + beacon", nav)):
        rows.append((f"navigated, alone ({label})", median_time(
            lambda s=s: fly_navigated(law, start, v0, g, ground, s, np.random.default_rng(1)),
            repeat), 1))
    rows.append(("the same sampled loop on the true state", median_time(
        lambda: fly_navigated_batch(law, start[None], v0[None], g, ground, nav, truth=True),
        repeat), 1))
    rows.append(("`plan`'s navigated hop (with its reference)", median_time(
        lambda: fly_navigated(law, start, v0, g, ground, nav, np.random.default_rng(1),
                              reference=True), repeat), 1))
    for label, s in (("IMU only", imu_only), ("IMU + beacon", nav)):
        rows.append((f"navigated, batch of {batch}, per run ({label})", median_time(
            lambda s=s: _fly(m, law, start, v0, s, batch), max(1, repeat // 2)) / batch, 1))
    lines = [f"First hop of the example, {nav.imu.rate:g} Hz IMU; medians of {repeat} runs.", "",
             "| flight | ms per hop | × un-navigated |", "|---|---:|---:|"]
    for label, t, _ in rows:
        lines.append(f"| {label} | {1e3 * t:.2f} | {t / base:.1f}× |")
    return lines


def sections(quick=False):
    """The markdown lines of this benchmark."""
    runs = 60 if quick else 200
    return (["### Knowledge errors against landing accuracy", ""] + study_table(runs)
            + ["", "### Filter consistency", ""] + consistency_table(runs)
            + ["", "### Cost of a navigated hop", ""] + timing_table(3 if quick else 7))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer runs")
    args = p.parse_args(argv)
    print("\n".join(sections(args.quick)))


if __name__ == "__main__":
    main()
