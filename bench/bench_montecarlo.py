"""Benchmark: dispersion campaigns, guided hops with settle chains per second per core.

    .venv/bin/python -m bench.bench_montecarlo            # markdown tables
    .venv/bin/python -m bench.bench_montecarlo --quick    # fewer runs
    .venv/bin/python -m bench.bench_montecarlo --chunks   # chunk sizes of whole campaigns

For each mission, the runs of a campaign are flown hop by hop in chunks of
``hopmission.planner.execute.campaign.CHUNK`` runs
(:func:`hopmission.planner.execute.campaign.fly_runs`: the batched planned law plus the exact settle
chain of every run), on ONE core, in this process: the figure is hops (flight + landing + settle
chain) per second. The baseline in the same run is the same runs flown one at a time with the scalar
flight (:func:`hopmission.guidance.fly`, the integrator ``hopmission plan`` uses) and the same
settle chains, which is what a campaign would cost without batching. Then the whole command (nominal
plan + campaign, no recording) with 1 and 2 local workers, and the agreement of the batched runs
with the one-at-a-time runs.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import hopmission.planner.execute.campaign as pc
from hopmission.guidance import Surface, Thruster, fly
from hopmission.planner.execute.run import run_mission
from hopmission.planner.mission import Dispersions, load_mission
from hopmission.planner.world.bounce import LandingState, settle

ROOT = Path(__file__).resolve().parents[1]
DISP = Dispersions(launch_angle=math.radians(1.0), launch_heading=math.radians(0.5),
                   launch_speed=0.1, restitution=0.03, start_position=0.1, thrust_scale=0.05)
MISSIONS = ("mars-points-traverse", "lunar-heightmap-traverse", "profile-ridge-traverse")


def _kit(name):
    m = load_mission(ROOT / "missions" / f"{name}.yaml")
    if m.robot.launch_dispersion is not None:  # a campaign draws its own errors
        import dataclasses

        m = dataclasses.replace(m, robot=dataclasses.replace(m.robot, launch_dispersion=None))
    nominal = run_mission(m)
    kit = pc._kit(m, nominal)
    if m.dispersions is None:
        import dataclasses

        kit = dataclasses.replace(kit, dispersions=DISP)
    return m, nominal, kit


def _scalar_runs(kit, seeds, table):
    """The baseline: every run alone, scalar flight + settle (same draws as the campaign).

    Each hop is flown from the start the campaign's run had for it, so the landings compare
    the two integrations of the same flight (a settle chain can amplify a 1e-10 m difference
    into centimetres a few hops later: bounce sequences are sensitive to where they start).
    Returns the landing points, ``(R, H, 3)``.
    """
    d = kit.dispersions
    terrain = kit.terrain
    ground = terrain.ground()
    out = np.full((len(seeds), len(kit.hops), 3), np.nan)
    gi = kit.robot.launch_angle
    for j, s in enumerate(seeds):
        _, Z, _ = pc._draws(s, len(kit.hops))
        for k, h in enumerate(kit.hops):
            pos = table.data["start"][j, k]
            if not np.all(np.isfinite(pos)):
                break
            z = Z[k]
            law = kit.law(h)
            psi = math.atan2(h.aim[1] - pos[1], h.aim[0] - pos[0]) + d.launch_heading * z[1]
            gam = gi + d.launch_angle * z[0]
            V = max(h.speed + d.launch_speed * z[2], 0.01 * h.speed)
            v0 = V * np.array([math.cos(gam) * math.cos(psi), math.cos(gam) * math.sin(psi),
                               math.sin(gam)])
            f = fly(law, pos, v0, Surface(kit.g, ground),
                    thruster=Thruster(kit.robot.max_lateral_accel,
                                      scale=max(1.0 + d.thrust_scale * z[4], 0.05)))
            if not f.landed:
                break
            try:
                settle(terrain, LandingState(f.landing_position, f.landing_velocity,
                                          heading=float(law.heading),
                                          restitution_shift=float(d.restitution * z[3])),
                       kit.g, kit.bounce)
            except Exception:  # noqa: BLE001 - a failed run stops, as in the campaign
                break
            out[j, k] = f.landing_position
    return out


def sections(quick=False):
    runs = 512 if quick else 1024
    base_runs = 16 if quick else 48
    lines = [
        f"Campaign runs flown on one core in this process, chunks of {pc.CHUNK} runs; "
        "dispersions σ: launch angle 1°, heading 0.5°, speed 0.1 m/s, restitution 0.03, "
        "start 0.1 m, thrust scale 5 % (the Mars mission's own `dispersions:`; the same values "
        "for the others). A hop = guided flight to contact + the exact settle chain. The "
        "baseline flies every hop of the same runs alone with the scalar integrator of "
        "`hopmission plan`, from the same start; the last column compares the two landings.",
        "",
        "| mission | hops/run | runs | batched: hops/s per core | µs per hop | baseline "
        "(one run at a time): hops/s | speed-up | alone vs batched: max landing diff m |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name in MISSIONS:
        m, nominal, kit = _kit(name)
        H = len(kit.hops)
        seeds = [pc.run_seed(1, i) for i in range(runs)]
        pc.fly_runs(kit, np.arange(8), seeds[:8])  # warm-up
        t0 = time.perf_counter()
        table = _fly_chunked(kit, seeds, pc.CHUNK)
        dt = time.perf_counter() - t0
        hops = int(np.sum(table.hops_done))
        t0 = time.perf_counter()
        ref = _scalar_runs(kit, seeds[:base_runs], table)
        db = time.perf_counter() - t0
        base_hops = int(np.sum(np.isfinite(ref[:, :, 0])))
        diff = np.nanmax(np.abs(ref - table.data["landing"][:base_runs]))
        rate, brate = hops / dt, base_hops / db
        lines.append(f"| {name} | {H} | {runs} | {rate:,.0f} | {1e6 / rate:.0f} | "
                     f"{brate:,.0f} | {rate / brate:.1f}× | {diff:.1e} |")
    # the whole command, 1 vs 2 workers (includes the nominal plan and the pool start)
    lines += ["", "Whole campaign (`run_campaign`: nominal plan + runs, no recording), Mars "
              f"mission, {2 * pc.CHUNK if quick else 4 * pc.CHUNK} runs:", "",
              "| workers | wall s | runs/s | identical JSON to 1 worker |", "|---:|---:|---:|---|"]
    m = load_mission(ROOT / "missions" / "mars-points-traverse.yaml")
    n = 2 * pc.CHUNK if quick else 4 * pc.CHUNK
    ref = None
    for w in (1, 2):
        t0 = time.perf_counter()
        c = pc.run_campaign(m, n, seed=1, workers=w)
        dt = time.perf_counter() - t0
        import json

        text = json.dumps(c.summary(rows=True), sort_keys=True)
        same = "-" if ref is None else ("yes" if text == ref else "NO")
        ref = ref or text
        lines.append(f"| {w} | {dt:.2f} | {n / dt:,.0f} | {same} |")
    return lines


def _fly_chunked(kit, seeds, size):
    """The runs of ``seeds`` flown in this process in chunks of ``size``, as one table."""
    n = len(seeds)
    return pc.RunTable.concat([pc.fly_runs(kit, np.arange(a, min(a + size, n)), seeds[a:a + size])
                               for a in range(0, n, size)])


def tenth_chunks(runs):
    """The chunk size before :func:`~hopmission.planner.execute.campaign.chunk_size`: a tenth of
    the campaign, 16 to 512 runs (the baseline of :func:`chunk_sections`)."""
    return min(512, max(16, -(-runs // 10)))


def chunk_sections(quick=False):
    """Whole campaigns' flights on one core (the nominal plan made once, outside the timing),
    chunked as :func:`~hopmission.planner.execute.campaign.chunk_size` does against
    :func:`tenth_chunks`, in turn; every run's figures compared."""
    names = ("jacksboro-dem-traverse", "mars-points-traverse", "lunar-heightmap-traverse")
    sizes = (200,) if quick else (200, 1000)
    lines = ["Campaign flights on one core in this process (`fly_runs` over the chunks of a "
             "campaign, the nominal plan made beforehand), chunked by `chunk_size` (a tenth of "
             f"the runs within {pc.CHUNK_MIN}-{pc.CHUNK}) against a tenth within 16-512; "
             "median of 3, the two measured in turn; every run's figures compared.", "",
             "| mission | runs | tenth, 16-512: chunk | s | `chunk_size`: chunk | s | faster by "
             "| same figures |", "|---|---:|---:|---:|---:|---:|---:|---|"]
    for name in names:
        m = load_mission(ROOT / "missions" / f"{name}.yaml")
        kit = pc._kit(m, pc._nominal(m))
        for runs in sizes:
            seeds = [pc.run_seed(11, i) for i in range(runs)]
            rules = (tenth_chunks(runs), pc.chunk_size(runs))
            times, tables = ([], []), [None, None]
            for _ in range(3):
                for k, size in enumerate(rules):
                    t0 = time.perf_counter()
                    tables[k] = _fly_chunked(kit, seeds, size)
                    times[k].append(time.perf_counter() - t0)
            old, new = (float(np.median(t)) for t in times)
            same = all(np.array_equal(tables[0].data[key], tables[1].data[key], equal_nan=True)
                       for key in tables[0].data)
            lines.append(f"| {name} | {runs} | {rules[0]} | {old:.2f} | {rules[1]} | {new:.2f} "
                         f"| {old / new:.1f}× | {'yes' if same else 'NO'} |")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--chunks", action="store_true",
                    help="only the chunk-size comparison (chunk_sections)")
    a = ap.parse_args()
    print("\n".join(chunk_sections(a.quick) if a.chunks else sections(quick=a.quick)))


if __name__ == "__main__":
    main()
