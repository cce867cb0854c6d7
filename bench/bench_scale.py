"""Speed and scale: ours against a scipy baseline, missions of 1-1000 hops.

    .venv/bin/python -m bench.bench_scale            # all sections, markdown on stdout
    .venv/bin/python -m bench.bench_scale --quick    # smaller sizes (about a minute)
    .venv/bin/python -m bench.bench_scale --only hop,profile
    .venv/bin/python -m bench.bench_scale --only mission --sizes 1,10,100

Sections (``--only`` names):

``hop``
    Per-hop time (flight + settle chain) against the *scipy baseline*, measured in the same run on
    the same hops: GENEX (section 3.1) with gravity absorbed in the zero-effort errors and ``T =
    |R_f - R| / |V|`` (floored at 0.05 s like :class:`hopmission.guidance.GenexLaw`), projected on
    the plane normal to the velocity (the thrust is lateral), integrated by
    ``scipy.integrate.solve_ivp`` (RK45, rtol = atol = 1e-6) with a right-hand side on small numpy
    arrays, a terminal ground event and ``max_step = 0.01 s``; then a bounce chain stepped at 1 ms
    on the closed-form ballistic arc, the crossing located by linear interpolation of the height gap
    between the two steps, reflected about the patch normal (:meth:`Terrain.normal_at`) with its
    restitution, until the outgoing speed is below ``stop_speed`` (the rule of
    :func:`hopmission.planner.world.bounce.settle`). ``max_step = 0.01 s`` because ``solve_ivp``
    only sees a ground crossing as a sign change of the event between two accepted steps: a smooth
    coasting arc is otherwise integrated in steps of a second or more, and a step that dips below a
    bump and comes back out (a 2 m heightmap cell is crossed in 0.2 s at 10 m/s) would not be seen;
    0.01 s is 10 cm of travel at 10 m/s, well below the terrain features. The baseline uses the same
    scalar ``Terrain.ground()`` as ours for the event and the steps (the fast path, so the baseline
    is not slowed by the array API).
``mission``
    Whole missions of 1, 10, 100, 1000 hops generated here (a serpentine chain of 20-40 m hops on a
    flat terrain and on a 400 m x 400 m lunar-like heightmap), each size in its own subprocess:
    parse (:func:`hopmission.planner.mission.parse_mission`), plan + fly
    (:func:`hopmission.planner.execute.run.run_mission`), record
    (:func:`hopmission.planner.io.record.write_recording`), timed separately; cost per hop, growth
    exponent (log-log slope) and peak memory (``VmHWM``, the high-water mark of the subprocess).
``terrain``
    Terrain build and contact queries for about 1e3 ... 1e6 patches (heightmap and survey
    points over the same 400 m square, so finer terrains mean more patches under each arc),
    with log-log slopes.
``profile``
    cProfile of a 100-hop mission on the heightmap (plan + fly + record): the split by stage
    and the top 10 functions by cumulative and by own time.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import math
import os
import pstats
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
import tracemalloc
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from bench.bench_terrain import landing_states, time_chains, timed
from hopmission.guidance import (
    InfeasibleHop,
    ballistic_launch_speed,
    fly,
    fly_hop,
    launch_velocity,
    prepare_hop,
)
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.record import write_recording
from hopmission.planner.mission import load_mission, parse_mission
from hopmission.planner.world.bounce import BounceSettings, settle
from hopmission.planner.world.terrain import Terrain

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("hop", "mission", "terrain", "profile")
LAST: dict = {}
"""Headline numbers of the last :func:`sections` call (read by ``bench/run.py``)."""

# --------------------------------------------------------------------------- the baseline

BASE_MAX_STEP = 0.01
BASE_DT = 1e-3
BASE_T_FLOOR = 0.05
BASE_RTOL = BASE_ATOL = 1e-6


def baseline_flight(start, aim, gamma_i, gamma_f, g, ground, t_max=60.0):
    """GENEX, range/speed time to go, ``solve_ivp`` RK45 with a numpy right-hand side."""
    speed = ballistic_launch_speed(start, aim, gamma_i, g)
    v0 = launch_velocity(start, aim, gamma_i, speed)
    psi = math.atan2(aim[1] - start[1], aim[0] - start[0])
    dir_f = np.array([math.cos(gamma_f) * math.cos(psi), math.cos(gamma_f) * math.sin(psi),
                      math.sin(gamma_f)])
    gvec = np.array([0.0, 0.0, -g])

    def rhs(t, y):
        r, v = y[:3], y[3:6]
        T = max(np.linalg.norm(aim - r) / np.linalg.norm(v), BASE_T_FLOOR)
        vf = np.sqrt(max(v @ v - 2.0 * g * (aim[2] - r[2]), 0.0)) * dir_f
        zem = aim - r - v * T - 0.5 * gvec * T**2
        zev = vf - v - gvec * T
        u = (6.0 * zem - 2.0 * zev * T) / T**2
        t_hat = v / np.linalg.norm(v)
        u = u - (u @ t_hat) * t_hat  # lateral thrust: only the part normal to the velocity
        return np.concatenate([v, gvec + u, [0.5 * (u @ u)]])

    def hit(t, y):
        return y[2] - ground(y[0], y[1])

    hit.terminal = True
    hit.direction = -1.0
    y0 = np.concatenate([start, v0, [0.0]])
    sol = solve_ivp(rhs, (0.0, t_max), y0, method="RK45", rtol=BASE_RTOL, atol=BASE_ATOL,
                    max_step=BASE_MAX_STEP, events=hit)
    if sol.status != 1 or not len(sol.t_events[0]):
        raise InfeasibleHop(f"baseline flight did not land ({sol.message})")
    y = sol.y_events[0][0]
    return y[:3].copy(), y[3:6].copy(), float(y[6])


def baseline_chain(terrain, ground, r, v, g, stop, max_bounces, dt=BASE_DT, t_cap=60.0):
    """Time-stepped bounce chain: returns (settle point, bounces)."""
    pos = np.array(r, dtype=float)
    pos[2] = ground(pos[0], pos[1])
    vin = np.array(v, dtype=float)
    acc = np.array([0.0, 0.0, -0.5 * g])
    bounces = 0
    while True:
        n = terrain.normal_at(pos[0], pos[1])
        mu = float(terrain.restitution_at(pos[0], pos[1]))
        vout = mu * (vin - 2.0 * (vin @ n) * n)
        if np.linalg.norm(vout) < stop or bounces >= max_bounces:
            return pos, bounces
        t, gap_prev = 0.0, 0.0
        while True:
            t_new = t + dt
            p = pos + vout * t_new + acc * t_new**2
            gap = p[2] - ground(p[0], p[1])
            if not gap > 0.0:
                if math.isnan(gap) or t_new > t_cap:
                    raise InfeasibleHop("baseline bounce left the terrain")
                tc = t + dt * gap_prev / (gap_prev - gap)
                break
            t, gap_prev = t_new, gap
        pos = pos + vout * tc + acc * tc**2
        pos[2] = ground(pos[0], pos[1])
        vin = vout + np.array([0.0, 0.0, -g * tc])
        bounces += 1


# --------------------------------------------------------------------------- per-hop sets

class Hop:
    """One hop of a per-hop comparison set."""

    def __init__(self, start, aim, gi, gf, g, terrain, stop, max_bounces):
        self.start = np.asarray(start, float)
        self.aim = np.asarray(aim, float)
        self.gi, self.gf, self.g = math.radians(gi), math.radians(gf), float(g)
        self.terrain, self.ground = terrain, terrain.ground()
        self.stop, self.max_bounces = float(stop), int(max_bounces)
        self.heading = math.atan2(self.aim[1] - self.start[1], self.aim[0] - self.start[0])


def acceptance_set():
    """The acceptance grid of bench_guidance.py (24 hops) on its plane (flat / 3 m ramp)."""
    from bench.bench_guidance import GRID, START

    start = np.asarray(START, float)
    d = math.hypot(20.0, 30.0)
    planes = {0.0: Terrain.flat(restitution=0.6)}
    for dz in {dz for _, _, dz in GRID if dz}:
        k = dz / d
        planes[dz] = Terrain.profile(start[:2], [[-200.0, -200.0 * k], [d + 200.0, (d + 200) * k]],
                                     toward=(50.0, 50.0), half_width=200.0, restitution=0.6)
    return [Hop(start, (50.0, 50.0, dz), gi, gf, 4.9, planes[dz], 1.0, 50) for gi, gf, dz in GRID]


def lunar_set():
    """Two legs of the lunar traverse, γ_i 30/50/70° x γ_f -90/-70/-50/-30° (24 hops)."""
    m = load_mission(ROOT / "missions" / "lunar-heightmap-traverse.yaml")
    ter = m.terrain
    wp = [np.asarray(w.position, float) for w in m.waypoints]
    hops = []
    for a, b in ((wp[1], wp[2]), (wp[2], wp[3])):
        for gi in (30, 50, 70):
            for gf in (-90, -70, -50, -30):
                hops.append(Hop(a, b, gi, gf, m.gravity, ter, m.bounce.stop_speed,
                                m.bounce.max_bounces))
    return hops


def _accuracy(h, r_land, v_land):
    miss = float(np.linalg.norm(r_land - h.aim))
    gam = math.atan2(v_land[2], math.hypot(v_land[0], v_land[1]))
    return miss, abs(math.degrees(gam - h.gf))


def run_baseline(h):
    t0 = time.perf_counter()
    r, v, _ = baseline_flight(h.start, h.aim, h.gi, h.gf, h.g, h.ground)
    t1 = time.perf_counter()
    s, nb = baseline_chain(h.terrain, h.ground, r, v, h.g, h.stop, h.max_bounces)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, (r, v, s, nb)


def _ours_chain(h, f):
    return settle(h.terrain, f.landing_position, f.landing_velocity, h.g,
                  BounceSettings("specular", h.stop, h.max_bounces), heading=h.heading)


def run_ours(h, mode="planned"):
    t0 = time.perf_counter()
    f = fly_hop(h.start, h.aim, h.gi, h.gf, h.g, ground=h.ground, time_to_go=mode)
    t1 = time.perf_counter()
    b = _ours_chain(h, f)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, (f.landing_position, f.landing_velocity, b.settle, b.bounces)


def prepared(h):
    """The pre-launch part of a planned hop (not timed in the ``prepared`` row)."""
    speed = ballistic_launch_speed(h.start, h.aim, h.gi, h.g)
    law = prepare_hop(h.start, h.aim, h.gi, h.gf, h.g, speed=speed)
    return law, launch_velocity(h.start, h.aim, h.gi, speed)


def run_prepared(h, law, v0):
    t0 = time.perf_counter()
    f = fly(law, h.start, v0, h.g, h.ground)
    t1 = time.perf_counter()
    b = _ours_chain(h, f)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, (f.landing_position, f.landing_velocity, b.settle, b.bounces)


def _measure(fns, hops, repeat):
    """Per method: (flight s/hop, chain s/hop, results of the first pass); median total."""
    out = {}
    for name, fn in fns.items():
        passes = []
        for _ in range(repeat):
            fl = ch = 0.0
            res = []
            for i, h in enumerate(hops):
                a, b, r = fn(i, h)
                fl, ch = fl + a, ch + b
                res.append(r)
            passes.append((fl + ch, fl, ch, res))
        passes.sort(key=lambda p: p[0])
        tot, fl, ch, _ = passes[len(passes) // 2]
        out[name] = (fl / len(hops), ch / len(hops), passes[0][3])
    return out


def hop_table(name, hops, repeat):
    """Rows comparing the baseline and ours on one set; returns (lines, headline)."""
    ok, skipped = [], []
    for h in hops:  # keep the hops every method can fly (the same hops for all)
        try:
            run_baseline(h)
            run_ours(h, "planned")
            run_ours(h, "range")
            ok.append(h)
        except (InfeasibleHop, ValueError) as exc:
            skipped.append((h, str(exc)))
    laws = [prepared(h) for h in ok]
    fns = {
        "baseline": lambda i, h: run_baseline(h),
        "planned": lambda i, h: run_ours(h, "planned"),
        "prepared": lambda i, h: run_prepared(h, *laws[i]),
        "range": lambda i, h: run_ours(h, "range"),
    }
    m = _measure(fns, ok, repeat)
    base_tot = m["baseline"][0] + m["baseline"][1]
    labels = {
        "baseline": "baseline: GENEX range/speed, solve_ivp RK45 max_step 0.01 s + 1 ms stepped "
                    "bounces",
        "planned": "ours: fly_hop default (pre-launch plan + flight) + settle",
        "prepared": "ours: flight + settle, plan prepared beforehand",
        "range": "ours, the baseline's law: fly_hop(time_to_go='range') + settle",
    }
    lines = [f"#### {name} ({len(ok)} hops, median of {repeat} passes)", "",
             "| method | flight ms/hop | chain ms/hop | total ms/hop | speed-up vs baseline "
             "| max miss m | max γ_f error ° | bounces (mean) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for key in ("baseline", "planned", "prepared", "range"):
        fl, ch, res = m[key]
        acc = [_accuracy(h, r[0], r[1]) for h, r in zip(ok, res, strict=True)]
        tot = fl + ch
        lines.append(
            f"| {labels[key]} | {fl * 1e3:.2f} | {ch * 1e3:.2f} | {tot * 1e3:.2f} | "
            f"{base_tot / tot:.1f}× | {max(a[0] for a in acc):.2e} | "
            f"{max(a[1] for a in acc):.3f} | {statistics.mean(r[3] for r in res):.1f} |")
    # chain accuracy: the stepped chain from our landing states against the exact chain
    dev, dnb = 0.0, 0
    for h, r in zip(ok, m["planned"][2], strict=True):
        s, nb = baseline_chain(h.terrain, h.ground, r[0], r[1], h.g, h.stop, h.max_bounces)
        dev = max(dev, float(np.linalg.norm(s - r[2])))
        dnb = max(dnb, abs(nb - r[3]))
    lines += ["", f"From the same landing states the 1 ms stepped chain settles up to {dev:.2e} m "
              f"from the exact chain (bounce counts differ by up to {dnb})."]
    if skipped:
        lines.append(f"Left out ({len(skipped)}): " + "; ".join(
            f"γ_i {math.degrees(h.gi):.0f}° γ_f {math.degrees(h.gf):.0f}°: {why}"
            for h, why in skipped[:6]) + ("; ..." if len(skipped) > 6 else "") + ".")
    plan_tot = m["planned"][0] + m["planned"][1]
    prep_tot = m["prepared"][0] + m["prepared"][1]
    head = {"baseline_ms": base_tot * 1e3, "ours_ms": plan_tot * 1e3,
            "ratio": base_tot / plan_tot, "ratio_prepared": base_tot / prep_tot}
    return lines, head


def hop_section(quick=False):
    repeat = 3 if quick else 5
    lines = ["### Per hop: ours against the scipy baseline", "",
             f"Baseline (see the module docstring): GENEX with gravity-compensated zero-effort "
             f"errors and T = range/speed (floor {BASE_T_FLOOR} s), lateral part only, "
             f"`solve_ivp` RK45 rtol = atol = {BASE_RTOL:g}, numpy right-hand side, terminal "
             f"ground event with max_step = {BASE_MAX_STEP} s (so a crossing between two steps "
             f"is never stepped over: 10 cm of travel at 10 m/s), then the bounce chain stepped "
             f"at {BASE_DT * 1e3:.0f} ms with linear interpolation of the crossing and specular "
             f"reflection. Ours: the default planned law (pre-launch minimum-effort plan, "
             f"feedback in flight), the lean DP45 integrator (max_step 0.2 s), the exact "
             f"grid-walk chain. Launch at the ballistic speed for every method; times are wall "
             f"clock in this process, flight and chain timed separately.", ""]
    head = {}
    sets = [("Acceptance grid on its plane (g = 4.9, flat or 3 m ramp, μ = 0.6)",
             acceptance_set, "grid")]
    sets.append(("Lunar heightmap (g = 1.62, two legs of lunar-heightmap-traverse, mission μ)",
                 lunar_set, "lunar"))
    for title, make, key in sets:
        sub, h = hop_table(title, make(), repeat)
        lines += sub + [""]
        head[key] = h
    g = head["grid"]
    lu = head["lunar"]
    ok = min(g["ratio_prepared"], lu["ratio_prepared"]) >= 20

    def met(x):
        return "met" if x >= 20 else "not met"

    lines.append(
        f"Goal ≥ 20× the baseline per hop (flight + settle chain, the "
        f"pre-launch plan made before): {g['ratio_prepared']:.1f}× on the acceptance grid, "
        f"{lu['ratio_prepared']:.1f}× on the lunar heightmap ({'met' if ok else 'not met'}). "
        f"Counting the pre-launch plan too (work the baseline does not do): "
        f"{g['ratio']:.1f}× ({met(g['ratio'])}) and {lu['ratio']:.1f}× ({met(lu['ratio'])}).")
    LAST["hop"] = head
    return lines


# --------------------------------------------------------------------------- missions

EXTENT = 400.0


def lunar_like_grid(cell=1.0, size=EXTENT):
    """Rolling heights (±1.9 m, slopes below ~6°) on a square grid, element [0, 0] at 0, 0."""
    n = int(round(size / cell)) + 1
    x = np.arange(n) * cell
    X, Y = np.meshgrid(x, x)
    return 1.5 * np.sin(X / 41.0) * np.cos(Y / 29.0) + 0.4 * np.sin(X / 13.0 + Y / 17.0)


def serpentine(n_hops, lo=30.0, hi=EXTENT - 30.0, row=30.0, seed=3):
    """``n_hops + 1`` waypoints: rows along x, 20-40 m apart, back and forth over the square."""
    rng = np.random.default_rng(seed)
    x, y, dx, dy = lo, lo, 1.0, 1.0
    pts = [(x, y)]
    while len(pts) <= n_hops:
        step = rng.uniform(20.0, 40.0)
        if lo <= x + dx * step <= hi:
            x += dx * step
        else:
            dx = -dx
            if not lo <= y + dy * row <= hi:
                dy = -dy
            y += dy * row
        pts.append((round(x, 3), round(y, 3)))
    return pts


MISSIONS = {
    "flat": """name: scale-flat-{n}
gravity: 4.9
terrain: {{type: flat, restitution: 0.6}}
robot: {{launch_angle_deg: 50, launch_speed: ballistic}}
bounce: {{model: specular, stop_speed: 1.0, max_bounces: 50}}
planner: {{impact_angle_deg: auto, impact_angle_range_deg: [-90, -20], candidates: 11,
          aim: compensate, routing: auto}}
""",
    "heightmap": """name: scale-heightmap-{n}
seed: 7
gravity: 1.62
terrain: {{type: heightmap, file: site.npy, cell_size: 1.0, origin: [0, 0],
          restitution: 0.45}}
robot:
  launch_angle_deg: 55
  launch_speed: ballistic
  max_lateral_accel: 2.0
bounce: {{model: specular, stop_speed: 0.5, max_bounces: 50}}
planner: {{impact_angle_deg: auto, impact_angle_range_deg: [-85, -35], candidates: 11,
          aim: compensate, max_landing_slope_deg: 25, routing: auto}}
""",
}
MISSION_NOTES = {
    "flat": "flat ground, g = 4.9, γ_i 50°, μ 0.6, γ_f auto in [-90°, -20°], aim compensate",
    "heightmap": f"lunar-like heightmap {EXTENT:.0f} m x {EXTENT:.0f} m at 1 m "
                 f"({2 * round(EXTENT) ** 2:,} patches), g = 1.62, "
                 "γ_i 55°, thruster limit 2 m/s², μ 0.45, stop 0.5 m/s, "
                 "γ_f auto in [-85°, -35°], aim compensate (the lunar traverse's settings)",
}


def mission_text(kind, n_hops):
    wps = "\n".join(f"  - [{x:g}, {y:g}]" for x, y in serpentine(n_hops))
    return MISSIONS[kind].format(n=n_hops) + "waypoints:\n" + wps + "\n"


def _rss_mb():
    """Peak resident set size of this process so far (MB).

    ``VmHWM`` of /proc/self/status: unlike ``ru_maxrss``, which Linux copies from the parent
    at fork and keeps through exec, it starts afresh in the worker.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def worker(kind, n_hops):
    """One mission size in this process; prints one JSON line."""
    rss0 = _rss_mb()
    with tempfile.TemporaryDirectory() as d:
        if kind == "heightmap":
            np.save(Path(d) / "site.npy", lunar_like_grid())
        text = mission_text(kind, n_hops)
        t0 = time.perf_counter()
        m = parse_mission(text, source=f"<{kind}-{n_hops}>", base_dir=d)
        t1 = time.perf_counter()
        rss1 = _rss_mb()
        res = run_mission(m)
        t2 = time.perf_counter()
        rss2 = _rss_mb()
        out = Path(d) / "scale.rrd"
        write_recording(res, out)
        t3 = time.perf_counter()
        size = out.stat().st_size
    hops = res.hops
    print(json.dumps({
        "kind": kind, "requested": n_hops, "hops": len(hops), "parse": t1 - t0, "run": t2 - t1,
        "record": t3 - t2, "rss_import": rss0, "rss_parsed": rss1, "rss_run": rss2,
        "rss_peak": _rss_mb(),
        "rrd_mb": size / 1e6, "max_final_error": max(h.final_error for h in hops),
        "bounces": sum(h.bounces.bounces for h in hops),
    }))


def run_worker(kind, n_hops):
    cmd = [sys.executable, "-m", "bench.bench_scale", "--worker", kind, str(n_hops)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        tail = (p.stderr.strip().splitlines() or ["(no output)"])[-1]
        return {"kind": kind, "requested": n_hops, "error": tail}
    return json.loads(p.stdout.strip().splitlines()[-1])


def _slope(n0, t0, n1, t1):
    return math.log(t1 / t0) / math.log(n1 / n0)


def mission_section(quick=False, sizes=None):
    if sizes is None:
        sizes = [1, 10, 100] if quick else [1, 10, 100, 1000]
    lines = ["### Whole missions: planned, flown and recorded", "",
             "Each size runs in a fresh subprocess (`bench_scale.py --worker KIND N`): parse = "
             "`parse_mission` (terrain build included), plan + fly = `run_mission`, record = "
             "`write_recording` to a temporary .rrd; one measurement per size. Waypoints: a "
             "serpentine of 20-40 m hops over a 400 m square (the same chain, truncated, for "
             "every size). Slope = log-log growth of the total against the previous size "
             "(1 = linear). Peak RSS is the subprocess's high-water mark (VmHWM); 'after "
             "import' is before the mission is parsed.", ""]
    head = {}
    mem = ["### Peak memory per mission size", "",
           "High-water marks of the resident set (VmHWM) of each mission's subprocess at each "
           "stage; per hop: (peak after the stage − after parse) / hops.", "",
           "| mission | hops | after import MB | after parse MB | after plan + fly MB | "
           "after record (peak) MB | plan + fly kB/hop | peak kB/hop | recording MB |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for kind in ("flat", "heightmap"):
        lines += [f"#### {kind}: {MISSION_NOTES[kind]}", "",
                  "| hops | parse s | plan + fly s | record s | total s | ms/hop | slope | "
                  "planned+flown ms/hop | max final error m |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        prev = None
        rows = []
        for n in sizes:
            t0 = time.perf_counter()
            r = run_worker(kind, n)
            wall = time.perf_counter() - t0
            print(f"(mission {kind} {n} hops: {wall:.1f} s)", file=sys.stderr)
            if "error" in r:
                lines.append(f"| {n} | failed: {r['error']} | | | | | | | |")
                continue
            tot = r["parse"] + r["run"] + r["record"]
            k = r["hops"]
            slope = "" if prev is None else f"{_slope(prev[0], prev[1], k, tot):.2f}"
            prev = (k, tot)
            rows.append((k, tot, r))
            note = " (one run)" if tot > 60 else ""
            lines.append(
                f"| {k} | {r['parse']:.3f} | {r['run']:.2f} | {r['record']:.2f} | "
                f"{tot:.2f}{note} | {tot / k * 1e3:.0f} | {slope} | {r['run'] / k * 1e3:.0f} | "
                f"{r['max_final_error']:.3f} |")
            run_kb = (r["rss_run"] - r["rss_parsed"]) * 1024 / k
            peak_kb = (r["rss_peak"] - r["rss_parsed"]) * 1024 / k
            mem.append(f"| {kind} | {k} | {r['rss_import']:.0f} | {r['rss_parsed']:.0f} | "
                       f"{r['rss_run']:.0f} | {r['rss_peak']:.0f} | {run_kb:.0f} | "
                       f"{peak_kb:.0f} | {r['rrd_mb']:.2f} |")
            head.setdefault(kind, {})[f"mb{k}"] = r["rss_peak"]
        if len(rows) >= 2:
            ks = np.log([r[0] for r in rows])
            ts = np.log([r[1] for r in rows])
            fit = float(np.polyfit(ks, ts, 1)[0])
            big = [r for r in rows if r[0] >= 10]
            fit10 = (float(np.polyfit(np.log([r[0] for r in big]), np.log([r[1] for r in big]),
                                      1)[0]) if len(big) >= 2 else float("nan"))
            lines += ["", f"Least-squares log-log slope of the total over all sizes: {fit:.2f}; "
                      f"from 10 hops on: {fit10:.2f}."]
            head.setdefault(kind, {})["slope"] = fit10 if len(big) >= 2 else fit
        for k, tot, _r in rows:
            if k == 100:
                head.setdefault(kind, {})["t100"] = tot
                lines.append(f"100 hops planned, flown and recorded in {tot:.2f} s (goal < 2 s: "
                             f"{'met' if tot < 2 else 'not met'}).")
        lines.append("")
    LAST["mission"] = head
    return lines + mem


# --------------------------------------------------------------------------- terrain

def smooth_z(X, Y):
    return 1.0 * np.sin(X / 37.0) * np.cos(Y / 23.0) + 0.3 * np.sin(X / 7.3 + Y / 11.1)


def heightmap_of(patches):
    m = max(2, int(round(math.sqrt(patches / 2.0))))  # cells per side: 2 m² patches
    cell = EXTENT / m
    x = np.arange(m + 1) * cell
    X, Y = np.meshgrid(x, x)
    return smooth_z(X, Y), cell


def points_of(patches, seed=5):
    """A jittered survey grid (±30 % of the spacing) over the square, about ``patches`` patches.

    Survey-like, well-shaped triangles. (Uniform random points are not used: at 500,000 of
    them Delaunay slivers trip Terrain.points' degeneracy test, whose tolerance grows with
    the number of points.)
    """
    m = max(2, int(round(math.sqrt(patches / 2.0)))) + 1  # points per side
    h = EXTENT / (m - 1)
    rng = np.random.default_rng(seed)
    g = np.arange(m) * h
    X, Y = np.meshgrid(g, g)
    X = np.clip(X + rng.uniform(-0.3, 0.3, X.shape) * h, 0.0, EXTENT)
    Y = np.clip(Y + rng.uniform(-0.3, 0.3, Y.shape) * h, 0.0, EXTENT)
    xy = np.c_[X.ravel(), Y.ravel()]
    return np.c_[xy, smooth_z(xy[:, 0], xy[:, 1])]


def _arcs(terrain, count, seed=4):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        x, y = rng.uniform(100, 300, 2)
        a = rng.uniform(-math.pi, math.pi)
        out.append((np.array([x, y, float(terrain.height(x, y)) + 0.01]),
                    np.array([6 * math.cos(a), 6 * math.sin(a), 4.0])))
    return out


def _peak_mb(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def terrain_section(quick=False):
    sizes = [1_000, 10_000, 100_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    g = 4.9
    lines = ["### Terrain build and contact queries against the number of patches", "",
             f"Both kinds cover the same {EXTENT:.0f} m square (smooth rolling ground; the "
             "points are a survey grid jittered by ±30 % of its spacing), so more "
             "patches are smaller patches and every arc crosses more of them: a query that "
             "walks only the patches under the arc grows like √N (slope 0.5), one that visits "
             "every patch like N. first_contact: median over 200 arcs of ~10 m; settle chain: "
             "median over 200 landings at 13.4 m/s (the bench_terrain.py states, g = 4.9). "
             "Build memory is the tracemalloc peak (numpy and Python allocations; Qhull's own "
             "are not traced).", "",
             "| terrain | patches | build | build peak MB | first_contact | settle chain "
             "| bounces (mean) |", "|---|---:|---:|---:|---:|---:|---:|"]
    slopes = {}
    for kind in ("heightmap", "points"):
        rows = []
        for n in sizes:
            if kind == "heightmap":
                z, cell = heightmap_of(n)

                def build(z=z, cell=cell):
                    return Terrain.heightmap(z, cell_size=cell)
            else:
                pts = points_of(n)

                def build(pts=pts):
                    return Terrain.points(pts)
            rep = 1 if n >= 1_000_000 else 3
            t_build, ter = timed(build, rep)
            mem = _peak_mb(build)
            arcs = _arcs(ter, 200)
            for a in arcs[:10]:
                ter.first_contact(*a, g)
            t_fc = statistics.median([timed(lambda a=a, t=ter: t.first_contact(*a, g), 1)[0]
                                      for a in arcs])
            t_ch, mean_b = time_chains(ter, landing_states(ter, 200), g)
            rows.append((ter.n_patches, t_build, t_fc, t_ch))
            lines.append(f"| {kind} | {ter.n_patches:,} | {_fmt(t_build)} | {mem:.1f} | "
                         f"{_fmt(t_fc)} | {_fmt(t_ch)} | {mean_b:.1f} |")
            print(f"(terrain {kind} {ter.n_patches}: done)", file=sys.stderr)
        lp = np.log([r[0] for r in rows])
        slopes[kind] = [float(np.polyfit(lp, np.log([r[i] for r in rows]), 1)[0])
                        for i in (1, 2, 3)]
    lines += ["", "Log-log slopes over the sizes (least squares; 1 = linear in patches):", "",
              "| terrain | build | first_contact | settle chain |", "|---|---:|---:|---:|"]
    for kind, (b, f, c) in slopes.items():
        lines.append(f"| {kind} | {b:.2f} | {f:.2f} | {c:.2f} |")
    LAST["terrain"] = slopes
    return lines


def _fmt(s):
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.2f} ms"
    return f"{s * 1e6:.1f} µs"


# --------------------------------------------------------------------------- profile

STAGES = (
    # label, callee file, callee function (None: any), caller file (None: any caller)
    ("choose γ_f and aim (planner/decide/choose.py choose_impact_angle)",
     "planner/decide/choose.py", "choose_impact_angle", None),
    ("of which pre-launch plans (calls from choose.py into guidance/plan.py)",
     "guidance/plan.py", None, "planner/decide/choose.py"),
    ("of which predicted chains (calls from choose.py into planner/world/bounce.py)",
     "planner/world/bounce.py", None, "planner/decide/choose.py"),
    ("flight (guidance/flight.py fly)", "guidance/flight.py", "fly", None),
    ("flown chain (calls from planner/execute/run.py into planner/world/bounce.py)",
     "planner/world/bounce.py", None, "planner/execute/run.py"),
    ("record (planner/io/record/write.py write_recording)", "planner/io/record/write.py",
     "write_recording", None),
)


def _path(k):
    return k[0].replace(os.sep, "/")


def _stage_time(st, callee, name, caller):
    """Cumulative time of the calls into ``callee[:name]`` from ``caller`` (s); None if absent.

    Summed over call edges, so a stage split over several functions of one file (e.g. a
    public function and the private one it was refactored into) is counted whole, and calls
    inside the callee file are not counted twice.
    """
    found = False
    tot = 0.0
    for k, (_cc, _nc, _tt, ct, callers) in st.stats.items():
        if not _path(k).endswith(callee) or (name is not None and k[2] != name):
            continue
        found = True
        if caller is None:
            tot += ct
        else:
            tot += sum(v[3] for c, v in callers.items() if _path(c).endswith(caller))
    return tot if found else None


def _short(k):
    f = _path(k)
    root = str(ROOT).replace(os.sep, "/") + "/"
    if f.startswith(root):
        f = f[len(root):]
    elif "site-packages/" in f:
        f = f.split("site-packages/", 1)[1]
    elif f == "~":
        return k[2]
    return f"{f}:{k[1]} {k[2]}"


def profile_section(quick=False):
    n = 20 if quick else 100
    with tempfile.TemporaryDirectory() as d:
        np.save(Path(d) / "site.npy", lunar_like_grid())
        m = parse_mission(mission_text("heightmap", n), source="<profile>", base_dir=d)
        write_recording(run_mission(parse_mission(mission_text("heightmap", 1),
                                                  base_dir=d)), Path(d) / "warm.rrd")
        pr = cProfile.Profile()
        t0 = time.perf_counter()
        pr.enable()
        res = run_mission(m)
        write_recording(res, Path(d) / "profile.rrd")
        pr.disable()
        wall = time.perf_counter() - t0
    st = pstats.Stats(pr)
    total = st.total_tt
    lines = ["### Profile", "",
             f"cProfile of the {len(res.hops)}-hop heightmap mission (run_mission + "
             f"write_recording, parse excluded): {wall:.1f} s under the profiler, {total:.1f} s "
             f"of profiled time. Regenerate: `.venv/bin/python -m bench.bench_scale --only "
             f"profile`.", "",
             "| stage | cumulative s | share |", "|---|---:|---:|"]
    shares = {}
    top_level = 0.0
    for label, path, name, caller in STAGES:
        ct = _stage_time(st, path, name, caller)
        if ct is None:
            lines.append(f"| {label} | – | – |")
            continue
        if not label.startswith("of which"):
            top_level += ct
        shares[label.strip()] = ct / total
        shown = f"↳ {label}" if label.startswith("of which") else label
        lines.append(f"| {shown} | {ct:.2f} | {100 * ct / total:.0f} % |")
    rest = max(total - top_level, 0.0)  # cumulative times overlap by profiler overhead
    lines.append(f"| everything else (routing checks, records, events, summary) | {rest:.2f} | "
                 f"{100 * rest / total:.0f} % |")
    for title, col in (("cumulative", 3), ("own (total) time", 2)):
        keys = sorted(st.stats, key=lambda k, c=col: st.stats[k][c], reverse=True)
        keys = [k for k in keys if not (k[0] == "~" and "exec" in k[2])
                and k[2] not in ("<module>",)][:10]
        lines += ["", f"Top 10 by {title}:", "",
                  "| function | calls | own s | cumulative s | share |",
                  "|---|---:|---:|---:|---:|"]
        for k in keys:
            cc, nc, tt, ct, _ = st.stats[k]
            lines.append(f"| `{_short(k)}` | {nc:,} | {tt:.2f} | {ct:.2f} | "
                         f"{100 * st.stats[k][col] / total:.0f} % |")
    top = max(((lbl, x) for lbl, x in shares.items() if not lbl.startswith("of which")),
              key=lambda x: x[1], default=None)
    if top is not None:
        subs = sorted(((lbl, x) for lbl, x in shares.items() if lbl.startswith("of which")),
                      key=lambda x: -x[1])
        detail = "; ".join(f"{lbl} {100 * x:.0f} %" for lbl, x in subs)
        lines += ["", f"Dominant stage: {top[0]}, {100 * top[1]:.0f} % of the profiled time"
                  + (f" ({detail})." if detail else ".")]
    LAST["profile"] = shares
    return lines


# --------------------------------------------------------------------------- entry points

def headline():
    """Headline numbers of the last run, as ``(column, value)`` pairs (may be empty)."""
    out = []
    h = LAST.get("hop")
    if h:
        g = h["grid"]
        out += [("baseline ms/hop", f"{g['baseline_ms']:.1f}"),
                ("ours ms/hop", f"{g['ours_ms']:.1f}"), ("speed-up", f"{g['ratio']:.1f}×")]
    mi = LAST.get("mission")
    if mi:
        for kind in ("flat", "heightmap"):
            if kind in mi and "t100" in mi[kind]:
                out.append((f"100 hops {kind} s", f"{mi[kind]['t100']:.2f}"))
            if kind in mi and "slope" in mi[kind]:
                out.append((f"slope {kind}", f"{mi[kind]['slope']:.2f}"))
    return out


PARTS = (("hop", "hop_section"), ("mission", "mission_section"),
         ("terrain", "terrain_section"), ("profile", "profile_section"))
FAILED: list = []
"""Parts of the last :func:`sections` call that raised (their text says so)."""


def iter_sections(quick=False, only=None, sizes=None):
    """Yield ``(name, lines)`` per selected part as it finishes; a failing part yields a note."""
    only = SECTIONS if only is None else tuple(only)
    unknown = set(only) - set(SECTIONS)
    if unknown:
        raise ValueError(f"unknown section(s) {sorted(unknown)}; choose from {SECTIONS}")
    LAST.clear()
    FAILED.clear()
    for name, fn_name in PARTS:
        if name not in only:
            continue
        t0 = time.perf_counter()
        kw = {"sizes": sizes} if name == "mission" else {}
        try:
            part = globals()[fn_name](quick, **kw)
        except Exception as exc:  # noqa: BLE001 - keep the other parts of a long run
            traceback.print_exc()
            FAILED.append(name)
            part = [f"**The {name} part failed** ({type(exc).__name__}: {exc})."]
        print(f"(bench_scale {name}: {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        yield name, part


def sections(quick=False, only=None, sizes=None):
    """Markdown lines of the selected parts (all by default); failures are noted inline."""
    lines = []
    for _name, part in iter_sections(quick, only, sizes):
        lines += ([""] if lines else []) + part
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, fewer repetitions")
    ap.add_argument("--only", help=f"comma-separated parts of {', '.join(SECTIONS)}")
    ap.add_argument("--sizes", help="mission sizes in hops, comma-separated (default 1,10,100,"
                                    "1000; --quick 1,10,100)")
    ap.add_argument("--worker", nargs=2, metavar=("KIND", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker[0], int(args.worker[1]))
        return 0
    only = None if not args.only else [s.strip() for s in args.only.split(",") if s.strip()]
    sizes = None if not args.sizes else [int(x) for x in args.sizes.split(",") if x.strip()]
    first = True
    for _name, part in iter_sections(args.quick, only, sizes):
        print(("" if first else "\n") + "\n".join(part), flush=True)
        first = False
    return 1 if FAILED else 0

if __name__ == "__main__":
    raise SystemExit(main())
