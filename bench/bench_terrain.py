"""Benchmark: terrain construction, exact arc contact and settle chains.

    python -m bench.bench_terrain            # timing table (markdown), baselines in the same run
    python -m bench.bench_terrain --paper    # the paper's cases 1, 3, 4 under both bounce models

Targets: one settle chain on a 1,000,000-patch heightmap < 1 ms median; building that terrain
< 2 s. Baselines measured in the same run: the same chain with a time-stepped contact search
(1 ms steps, vectorized height lookups, then bisection) and with the naive exact search that
solves the quadratic on every patch. The batched chain (``settle_many``) is timed per landing
against the scalar chain in a loop, on every terrain kind, in batches of 1,000 (a campaign of
1,000 runs settles its landings in one call) and 4,096 (64 pairs of 64 dispersed outcomes: the
size of a robust search's calls, whose state-weighted median is 2,600-3,800 on the DEM and Mars
traverses).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from hopmission.planner.world.bounce import (
    MODELS,
    BounceSettings,
    impact_velocity,
    settle,
    settle_ends,
    settle_many,
)
from hopmission.planner.world.terrain import Terrain

G = 0.5 * 9.8


def timed(fn, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def rough_grid(n, seed=0):
    """Gentle rolling terrain (±0.5 m) plus 5 cm roughness, on a 1 m grid."""
    rng = np.random.default_rng(seed)
    x = np.arange(n)
    X, Y = np.meshgrid(x, x)
    z = 0.5 * np.sin(X / 37.0) * np.cos(Y / 23.0) + rng.normal(0.0, 0.05, (n, n))
    return z


def time_chains(terrain, states, g):
    """Median wall time of one settle chain over ``states`` (s), and the mean bounce count."""
    per = []
    nb = []
    for r, v in states:
        t0 = time.perf_counter()
        b = settle(terrain, r, v, g)
        per.append(time.perf_counter() - t0)
        nb.append(b.bounces)
    return statistics.median(per), float(np.mean(nb))


def landing_states(terrain, count, seed=1):
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = terrain.bounds
    out = []
    while len(out) < count:
        x = rng.uniform(x0 + 100, x1 - 100)
        y = rng.uniform(y0 + 100, y1 - 100)
        gf = math.radians(rng.uniform(-80.0, -30.0))
        psi = rng.uniform(-math.pi, math.pi)
        speed = 13.4  # the paper's case-1 landing speed (γ_i = 50°, 36 m hop, g = 4.9)
        v = speed * np.array([math.cos(gf) * math.cos(psi), math.cos(gf) * math.sin(psi),
                              math.sin(gf)])
        r = np.array([x, y, float(terrain.height(x, y))])
        if v @ terrain.normal_at(x, y) < 0:
            out.append((r, v))
    return out


def contact_stepped(terrain, r0, v0, g, ground, dt=1e-3, t_cap=30.0):
    """Baseline: time-stepped search (vectorized batches of steps), then bisection."""
    t_lo = 1e-9
    batch = 256
    while t_lo < t_cap:
        t = t_lo + dt * np.arange(1, batch + 1)
        x = r0[0] + v0[0] * t
        y = r0[1] + v0[1] * t
        z = r0[2] + v0[2] * t - 0.5 * g * t * t
        f = z - terrain.height(x, y)
        bad = ~(f > 0)
        if bad.any():
            i = int(np.argmax(bad))
            if np.isnan(f[i]):
                return None
            a = t_lo if i == 0 else t[i - 1]
            b = t[i]

            def fz(tt):
                return (r0[2] + v0[2] * tt - 0.5 * g * tt * tt) - ground(r0[0] + v0[0] * tt,
                                                                         r0[1] + v0[1] * tt)

            for _ in range(60):
                m = 0.5 * (a + b)
                if fz(m) > 0:
                    a = m
                else:
                    b = m
            return b
        t_lo = t[-1]
    return None


def chain_baseline(terrain, r, v, g, search, stop=1.0, max_bounces=50):
    """The settle chain with a pluggable contact search; returns the settle point."""
    ground = terrain.ground()
    p = int(terrain.patch_at(r[0], r[1]))
    vi = tuple(v.tolist())
    pos = r.copy()
    for _ in range(max_bounces + 1):
        vo = MODELS["specular"].one(vi, tuple(terrain.normals[p].tolist()),
                                    float(terrain.restitution[p]), None)
        if math.sqrt(sum(c * c for c in vo)) < stop:
            return pos
        vo = np.array(vo)
        if search == "stepped":
            t = contact_stepped(terrain, pos, vo, g, ground)
        else:
            c = terrain.first_contact_bruteforce(pos, vo, g)
            t = None if c is None else c.t
        pos = pos + vo * t + np.array([0.0, 0.0, -0.5 * g * t * t])
        vi = (vo[0], vo[1], vo[2] - g * t)
        p = int(terrain.patch_at(pos[0], pos[1]))
    return pos


def bench(quick=False):
    n = 708  # 2 * 707**2 = 999,698 patches
    rows = []
    z = rough_grid(n)
    t_build, terrain = timed(lambda: Terrain.heightmap(z, cell_size=1.0), 3 if quick else 5)
    rows.append((f"build heightmap {n}x{n} ({terrain.n_patches:,} patches)", t_build, None))
    z2 = rough_grid(1000)
    t_big, big = timed(lambda: Terrain.heightmap(z2, cell_size=1.0), 3)
    rows.append((f"build heightmap 1000x1000 ({big.n_patches:,} patches)", t_big, None))
    big = None  # free the memory before the chains

    states = landing_states(terrain, 100 if quick else 400)
    for r, v in states[:10]:  # warm up
        settle(terrain, r, v, G)
    t_chain, mean_b = time_chains(terrain, states, G)

    few = states[: (5 if quick else 10)]
    ts_step = []
    ts_brute = []
    max_dev = 0.0
    for r, v in few:
        exact = settle(terrain, r, v, G).settle
        t0 = time.perf_counter()
        s_step = chain_baseline(terrain, r, v, G, "stepped")
        ts_step.append(time.perf_counter() - t0)
        max_dev = max(max_dev, float(np.linalg.norm(s_step - exact)))
    for r, v in few[:3]:
        t0 = time.perf_counter()
        s_brute = chain_baseline(terrain, r, v, G, "brute")
        ts_brute.append(time.perf_counter() - t0)
        assert np.linalg.norm(s_brute - settle(terrain, r, v, G).settle) < 1e-9
    t_step = statistics.median(ts_step)
    t_brute = statistics.median(ts_brute)
    rows.append((f"settle chain, exact grid walk (mean {mean_b:.1f} bounces, {len(states)} chains)",
                 t_chain, None))
    rows.append((f"settle chain, baseline: time-stepped 1 ms + bisection (settle differs by up to "
                 f"{max_dev:.1e} m)", t_step, t_chain))
    rows.append(("settle chain, baseline: quadratic on every patch (naive exact)", t_brute,
                 t_chain))

    # survey points: one arc, neighbour walk vs every patch
    rng = np.random.default_rng(4)
    pts = np.c_[rng.uniform(0, 300, (20000, 2)), rng.normal(0, 0.3, 20000)]
    t_pts, pter = timed(lambda: Terrain.points(pts), 3)
    rows.append((f"build points terrain (20,000 survey points, {pter.n_patches:,} patches)", t_pts,
                 None))
    arcs = []
    for _ in range(200):
        x, y = rng.uniform(100, 200, 2)
        ang = rng.uniform(-math.pi, math.pi)
        arcs.append((np.array([x, y, float(pter.height(x, y)) + 0.01]),
                     np.array([6 * math.cos(ang), 6 * math.sin(ang), 4.0])))
    t_walk = statistics.median([timed(lambda a=a: pter.first_contact(*a, G), 1)[0] for a in arcs])
    t_pb = statistics.median([timed(lambda a=a: pter.first_contact_bruteforce(*a, G), 1)[0]
                              for a in arcs[:20]])
    rows.append(("first_contact, points, Delaunay neighbour walk", t_walk, None))
    rows.append(("first_contact, points, baseline: quadratic on every patch", t_pb, t_walk))
    # a long arc over the big heightmap
    r0 = np.array([10.0, 20.0, 40.0])
    v0 = np.array([30.0, 22.0, 25.0])
    t_long, c = timed(lambda: terrain.first_contact(r0, v0, G), 50)
    rows.append((f"first_contact, heightmap, long arc ({math.hypot(*(c.point - r0)[:2]):.0f} m "
                 f"horizontal)", t_long, None))

    for n_batch in (1000, 4096):
        rows += many_rows(terrain, pter, n_batch)

    # scalar ground callables (the guided flight's event function)
    prof = Terrain.profile((0, 0), np.c_[np.linspace(0, 500, 200), rng.normal(0, 1, 200)],
                           heading=0.4)
    for name, ter in (("flat", Terrain.flat()), ("profile", prof), ("heightmap", terrain),
                      ("points", pter)):
        gfun = ter.ground()
        # a trajectory-like sequence: successive points close together
        seq = [(100 + 0.05 * i, 120 + 0.03 * i) for i in range(2000)]

        def run(gfun=gfun, seq=seq):
            for x, y in seq:
                gfun(x, y)

        t_g, _ = timed(run, 5)
        rows.append((f"ground() per call, {name} (along a path)", t_g / len(seq), None))
    return rows


def many_rows(grid, pts, n):
    """Per landing state: :func:`settle_many` on ``n`` landings at once vs :func:`settle` in a
    loop, on every terrain kind; checks the two agree (1e-9 m, same bounce counts)."""
    rng = np.random.default_rng(7)
    prof = Terrain.profile((0, 0), np.c_[np.linspace(0, 600, 300), rng.normal(0, 0.4, 300)],
                           half_width=300.0, heading=0.4)
    flat = Terrain.flat(restitution=0.6)
    rows = []
    for name, ter in (("flat", flat), ("profile", prof), ("heightmap", grid), ("points", pts)):
        states = landing_states(ter if name != "flat" else grid, n, seed=11)
        if name == "flat":
            states = [(np.array([r[0], r[1], 0.0]), v) for r, v in states]
        R = np.array([r for r, _ in states])
        V = np.array([v for _, v in states])
        scalar = []
        t0 = time.perf_counter()
        for r, v in states:
            try:
                scalar.append(settle(ter, r, v, G))
            except ValueError:  # TerrainExit is a ValueError
                scalar.append(None)
        t_loop = (time.perf_counter() - t0) / n
        settings = BounceSettings()
        t0 = time.perf_counter()
        for r, v in states:
            try:
                settle_ends(ter, r.tolist(), v.tolist(), G, settings)
            except ValueError:
                pass
        t_ends = (time.perf_counter() - t0) / n
        t_many, b = timed(lambda ter=ter, R=R, V=V: settle_many(ter, R, V, G), 3)
        ok = [i for i, c in enumerate(scalar) if c is not None]
        assert all(not b.ok[i] for i, c in enumerate(scalar) if c is None)
        dev = max(float(np.abs(b.settle[i] - scalar[i].settle).max()) for i in ok)
        assert dev < 1e-9 and all(b.bounces[i] == scalar[i].bounces for i in ok)
        mean_b = float(np.mean(b.bounces[b.ok]))
        per = t_many / n
        rows.append((f"settle_many, {name} ({n} landings at once, mean {mean_b:.1f} bounces, "
                     f"max |Δ| vs settle {dev:.0e} m), per landing", per, None))
        rows.append((f"settle chain, {name}, scalar settle() in a loop, per landing "
                     f"({t_loop / per:.0f}× the batch of {n})", t_loop, per))
        rows.append((f"settle chain, {name}, scalar settle_ends() (no record) in a loop, per "
                     f"landing ({t_ends / per:.0f}× the batch of {n})", t_ends, per))
    return rows


def fmt_time(s):
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.2f} ms"
    if s >= 1e-6:
        return f"{s * 1e6:.1f} µs"
    return f"{s * 1e9:.0f} ns"


def table_lines(rows):
    out = ["| benchmark | median | vs exact |", "|---|---:|---:|"]
    for name, t, ref in rows:
        sp = f"{t / ref:.0f}× slower" if ref else ""
        out.append(f"| {name} | {fmt_time(t)} | {sp} |")
    return out


def print_table(rows):
    print("\n".join(table_lines(rows)))


def sections(quick=False):
    """Markdown lines of the timing table, for ``bench/run.py`` (RESULTS.md)."""
    return table_lines(bench(quick))


# ------------------------------------------------------------------------------ paper cases

START = np.array([30.0, 20.0, 0.0])
D = math.hypot(20.0, 30.0)
E_HOP = np.array([20.0, 30.0]) / D


def slope_terrain(beta_deg, past=20.0):
    """Flat run-up, incline at β through (50, 50, 3) continuing 20 m past it, flat top."""
    tb = math.tan(math.radians(beta_deg))
    return Terrain.profile(START[:2], [[-60.0, 0.0], [D - 3.0 / tb, 0.0],
                                       [D + past, 3.0 + past * tb],
                                       [D + past + 80.0, 3.0 + past * tb]],
                           toward=(50.0, 50.0), half_width=80.0, restitution=0.6)


def paper():
    print("| case | landing | model | 1st bounce angle | bounces | drift (m) | direction | "
          "settle z (m) | time to settle (s) |")
    print("|---|---|---|---:|---:|---:|---|---:|---:|")
    cases = [("1 flat, γ_i 50°", Terrain.flat(restitution=0.6), np.array([50.0, 50, 0]), 50.0,
              [(-90.0, None), (-60.0, None), (-30.0, None)])]
    for beta in (5, 15, 25):
        cases.append((f"3 slope {beta}°, γ_i 70°", slope_terrain(beta), np.array([50.0, 50, 3]),
                      70.0, [(-60.0, None)]))
    cases.append(("4 slope 15°, γ_i 70°", slope_terrain(15), np.array([50.0, 50, 3]), 70.0,
                  [(-90.0, None), (-70.0, None), (-50.0, None), (-30.0, None)]))
    for name, ter, tgt, gi, lands in cases:
        for gf, _ in lands:
            v = impact_velocity(START, tgt, math.radians(gi), math.radians(gf), G)
            for model in ("seed", "specular"):
                b = settle(ter, tgt, v, G, BounceSettings(model))
                vo = b.v_out[0]
                ang = math.degrees(math.atan2(vo[2], float(vo[:2] @ E_HOP)))
                along = float(b.drift[:2] @ E_HOP)
                direc = "—" if b.drift_horizontal < 1e-9 else ("forward" if along > 0 else "back")
                print(f"| {name} | γ_f {gf:.0f}°, {np.linalg.norm(v):.2f} m/s | {model} | "
                      f"{ang:.1f}° | {b.bounces} | {b.drift_horizontal:.2f} | {direc} | "
                      f"{b.settle[2]:.2f} | {b.duration:.2f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paper", action="store_true", help="print the paper's cases 1, 3, 4")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args(argv)
    if args.paper:
        paper()
        return
    print_table(bench(args.quick))


if __name__ == "__main__":
    main()
