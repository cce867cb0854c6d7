"""Flown against predicted: does the robot come to rest where the plan said it would?

    .venv/bin/python -m bench.bench_flown            # markdown tables
    .venv/bin/python -m bench.bench_flown --quick    # 10 random hops instead of 40
    .venv/bin/python -m bench.bench_flown --compare  # and the baseline, in the same run

A prediction counts only where the flight confirms it. For every hop, the plan's predicted final
error (``predicted_final_error``: the settle chain from the landing state the plan expects) is
compared with the flown one (``final_error``: the guided flight integrated to contact, then the
settle chain from the landing state it delivered). The hops:

* every hop of every shipped example (``missions/*.yaml``, ``missions/examples/*.yaml``);
* random single hops (seeded), a third over random heightmaps (a sum of random Gaussian hills
  and pits on a 1 m grid with a random restitution field, lunar gravity), a third over the
  whole real DEM tile (heights 1-4× the example's scale, lunar gravity) and a third over random
  crops of it (the Jacksboro tile of ``missions/data``, each crop 120 m square at a random
  place, with a random height scale), restitution 0.5-0.8 (bounce chains of several metres),
  launch angle 45-70°, hops 15-40 m, ``aim: compensate``, γ_f free in [-90°, -30°], the
  nominal objective.

A hop passes when ``flown ≤ predicted + max(5 cm, 10 % of predicted)``; the tables list the
worst cases (the largest excess of flown over predicted).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "missions").glob("*.yaml")) + sorted(
    (ROOT / "missions" / "examples").glob("*.yaml"))
DEM = ROOT / "missions" / "data" / "jacksboro-dem.npy"


def allowed(predicted):
    """The flown final error a hop may reach (m): predicted + max(5 cm, 10 %)."""
    return predicted + max(0.05, 0.1 * predicted)


NOMINAL_ONLY = """\
import sys
import numpy as np
import hopmission.planner.decide.choose as choose
import hopmission.planner.decide.route as route
from hopmission.planner.io.cli import main
choose._steady_ranking = lambda hop, found, at, W, label: found
choose._steady_drift = lambda hop, gam, drift, label: drift
route._off_creases = lambda terrain, X, Y, h=0.0: np.ones(np.shape(X), bool)
sys.exit(main(sys.argv[1:]))
"""
"""The planner as it chose without the perturbed landings (the baseline of ``--compare``):
candidates ranked by their nominal chain alone, routed sites anywhere."""


def plan_json(path, nominal_only=False):
    """The JSON summary of ``hopmission plan`` of a mission file (one process, no recording);
    with ``nominal_only``, of the planner choosing on nominal chains alone."""
    head = ["-c", NOMINAL_ONLY] if nominal_only else ["-m", "hopmission"]
    out = subprocess.run([sys.executable, *head, "plan", str(path), "--json",
                          "--no-record", "-q"], capture_output=True, text=True, check=False,
                         env=dict(os.environ, HOPMISSION_PROGRESS="0"))
    if out.returncode != 0:
        return None, out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "failed"
    return json.loads(out.stdout), None


def example_rows(nominal_only=False):
    """``(mission, hop, kind, predicted, flown)`` of every hop of every shipped example."""
    rows = []
    for p in EXAMPLES:
        s, err = plan_json(p, nominal_only)
        if s is None:
            rows.append((p.stem, None, err, math.nan, math.nan))
            continue
        for h in s["hops"]:
            name = p.stem + ("" if h.get("variant") is None else f" [{h['variant']}]")
            rows.append((name, h["index"], h.get("kind", ""), h["predicted_final_error"],
                         h["final_error"]))
    return rows


def _hills(rng, n=121):
    """A random heightmap (m) on an ``n`` × ``n`` 1 m grid and its restitution grid."""
    x = np.arange(n, dtype=float)
    X, Y = np.meshgrid(x, x)
    z = np.zeros_like(X)
    for _ in range(int(rng.integers(6, 14))):
        cx, cy = rng.uniform(0, n, 2)
        r = rng.uniform(6.0, 30.0)
        z += rng.uniform(-4.0, 4.0) * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * r * r))
    mu = np.clip(0.5 + 0.1 * np.sin(X / rng.uniform(8, 30)) * np.cos(Y / rng.uniform(8, 30)),
                 0.3, 0.7)
    return z, mu


def _dem_crop(rng, n=121):
    """A random ``n`` × ``n`` crop of the real DEM (1 m cells), its heights scaled by 0.5-3×
    the shipped example's ``z_scale`` (0.012 m per unit)."""
    dem = np.load(DEM).astype(float)
    i = int(rng.integers(0, dem.shape[0] - n + 1))
    j = int(rng.integers(0, dem.shape[1] - n + 1))
    z = dem[i:i + n, j:j + n]
    return (z - z.mean()) * 0.012 * rng.uniform(0.5, 3.0), None


def _dem_tile(rng):
    """The whole DEM tile (160 × 200 cells of 1 m), heights scaled by 1-4× the shipped
    example's ``z_scale``."""
    z = np.load(DEM).astype(float)
    return (z - z.mean()) * 0.012 * rng.uniform(1.0, 4.0), None


KINDS = (("hills", _hills), ("dem", _dem_crop), ("tile", _dem_tile))
"""The random terrains, in turn."""


def random_missions(n, seed, folder):
    """``n`` single-hop mission files in ``folder``: half on random heightmaps, half on DEM
    crops; start and waypoint 15-30 m apart, on patches of at most 20° slope."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        k = len(out)
        kind, make = KINDS[k % len(KINDS)]
        z, mu = make(rng)
        gy, gx = np.gradient(z)
        slope = np.degrees(np.arctan(np.hypot(gx, gy)))
        ny, nx = z.shape
        s = rng.uniform(15.0, [nx - 16.0, ny - 16.0])
        a = rng.uniform(0.0, 2.0 * math.pi)
        w = s + rng.uniform(15.0, 40.0) * np.array([math.cos(a), math.sin(a)])
        if not np.all((w > 10.0) & (w < [nx - 11.0, ny - 11.0])):
            continue
        if max(slope[int(s[1]), int(s[0])], slope[int(w[1]), int(w[0])]) > 20.0:
            continue
        np.save(folder / f"z{k}.npy", z)
        rest = round(float(rng.uniform(0.5, 0.8)), 3)
        if mu is not None:
            np.save(folder / f"mu{k}.npy", mu + (rest - 0.5))
            rest = f"mu{k}.npy"
        launch = round(float(rng.uniform(45.0, 70.0)), 1)
        g = 1.62 if kind != "dem" else float(rng.choice([1.62, 3.71]))
        text = f"""\
hopmission: 1
name: random-{kind}-{k}
gravity: {g}
terrain: {{type: heightmap, file: z{k}.npy, cell_size: 1.0, origin: [0, 0],
          restitution: {json.dumps(rest)}}}
robot: {{launch_angle_deg: {launch}, launch_speed: ballistic, max_lateral_accel: 3.0}}
guidance: {{order: 0}}
bounce: {{model: specular, stop_speed: 0.3, max_bounces: 50}}
planner: {{impact_angle_deg: auto, impact_angle_range_deg: [-90, -30], aim: compensate,
          max_landing_slope_deg: 25, routing: off}}
waypoints: [[{s[0]:.2f}, {s[1]:.2f}], [{w[0]:.2f}, {w[1]:.2f}]]
"""
        p = folder / f"random-{k}.yaml"
        p.write_text(text)
        out.append((kind, p))
    return out


def random_rows(n, seed, nominal_only=False):
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for kind, p in random_missions(n, seed, Path(d)):
            s, err = plan_json(p, nominal_only)
            if s is None:
                rows.append((p.stem, kind, err, math.nan, math.nan))
                continue
            (h,) = s["hops"]
            rows.append((s["mission"], kind, "", h["predicted_final_error"], h["final_error"]))
    return rows


def _table(rows, title, n_worst=10):
    ok = [r for r in rows if math.isfinite(r[3])]
    excess = [r[4] - allowed(r[3]) for r in ok]
    passed = sum(e <= 0 for e in excess)
    lines = [f"#### {title}", "",
             f"{passed} of {len(ok)} hops flown within predicted + max(5 cm, 10 %)"
             + (f"; {len(rows) - len(ok)} not planned: "
                + "; ".join(f"{r[0]}: {r[2]}" for r in rows if not math.isfinite(r[3]))
                if len(ok) < len(rows) else "") + ".", "",
             "| hop | | predicted m | flown m | flown − predicted m |", "|---|---|---:|---:|---:|"]
    order = np.argsort([-(r[4] - r[3]) for r in ok])[:n_worst]
    for i in order:
        r = ok[i]
        lines.append(f"| {r[0]} {'' if r[1] is None else r[1]} | {r[2]} | {r[3]:.3f} | "
                     f"{r[4]:.3f} | {r[4] - r[3]:+.3f} |")
    return lines, passed, len(ok)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 random hops instead of 40")
    ap.add_argument("--seed", type=int, default=2027)
    ap.add_argument("--random-only", action="store_true", help="skip the shipped examples")
    ap.add_argument("--compare", action="store_true",
                    help="also the planner choosing on nominal chains alone (the baseline)")
    args = ap.parse_args(argv)
    ex = [] if args.random_only else example_rows()
    rnd = random_rows(10 if args.quick else 40, args.seed)
    out = []
    lines, p1, n1 = _table(ex, "Every hop of the shipped examples (worst 10 by flown − "
                           "predicted)")
    out += lines + [""]
    lines, p2, n2 = _table(rnd, f"Random hops, seed {args.seed} (worst 10)")
    out += lines
    if args.compare:
        out += ["", "Baseline, in the same run: the same missions planned on nominal chains "
                "alone (no perturbed landings; routed sites anywhere).", ""]
        bex = [] if args.random_only else example_rows(True)
        if bex:
            out += _table(bex, "Baseline: the shipped examples")[0] + [""]
        brnd = random_rows(10 if args.quick else 40, args.seed, True)
        out += _table(brnd, f"Baseline: random hops, seed {args.seed}")[0]
        out += ["", "#### Both, side by side (flown final error m over the planned hops)", "",
                "| hops | planner | within bound | median | p90 | max |",
                "|---|---|---:|---:|---:|---:|"]
        for name, new, old in (("shipped examples", ex, bex), ("random", rnd, brnd)):
            for who, rows in (("perturbed landings", new), ("nominal chains alone", old)):
                ok = [r for r in rows if math.isfinite(r[3])]
                if not ok:
                    continue
                f = np.array([r[4] for r in ok])
                within = sum(r[4] <= allowed(r[3]) for r in ok)
                out.append(f"| {name} | {who} | {within}/{len(ok)} | {np.median(f):.3f} | "
                           f"{np.quantile(f, 0.9):.3f} | {f.max():.3f} |")
    print("\n".join(out))
    return 0 if (p1 == n1 and p2 == n2) else 1


if __name__ == "__main__":
    sys.exit(main())
