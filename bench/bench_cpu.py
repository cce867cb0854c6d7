"""Plans on other CPUs: every shipped example planned under each CPU this machine can emulate.

    .venv/bin/python -m bench.bench_cpu            # markdown on stdout

Each example mission is planned (``hopmission.run_mission``, as ``hopmission plan`` does) in a
fresh interpreter per CPU variant of :func:`bench.cpu.variants` -- this CPU, and numpy's
kernels of each lower x86-64 level (``NPY_DISABLE_CPU_FEATURES``; OpenBLAS's kernels as the
machine sets them), and the lowest level with OpenBLAS's Sandybridge kernels as well
(``OPENBLAS_CORETYPE=Sandybridge``, a BLAS of a CPU without AVX2). Against the native plan,
per mission: the hops whose choice (aim and ``γ_f`` command) differs at all, the largest
difference of the choices, of the settle points and of the final errors over every hop, and
the largest relative difference of the efforts. Then the same for seeded random hops off the
shipped waypoints, over the DEM tile (nominal and robust objective). Goal: the same choices
on every variant (or the same final error to 1 cm where a choice differs).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.cpu import numpy_runtime, variants

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted([*ROOT.glob("missions/*.yaml"), *ROOT.glob("missions/examples/*.yaml")])

_PLAN_ALL = """
import json, sys, time
import hopmission
out = {}
for p in sys.argv[1:]:
    t = time.perf_counter()
    try:
        s = hopmission.run_mission(hopmission.load_mission(p)).summary(recording=None)
    except (hopmission.InfeasibleHop, hopmission.MissionError) as exc:
        s = {"hops": [], "refused": str(exc)}
    out[p] = {"summary": s, "seconds": time.perf_counter() - t}
print(json.dumps(out))
"""
RANDOM_HOPS = 16
"""Random hops over the DEM tile: half nominal, half robust."""


def random_hops(folder: Path, n=RANDOM_HOPS, seed=2027) -> list[Path]:
    """``n`` one-hop missions over the shipped DEM tile (its terrain, robot and dispersions),
    15-40 m long from random starts, every second one with ``planner.objective: nominal``."""
    import numpy as np
    import yaml

    base = yaml.safe_load((ROOT / "missions" / "jacksboro-dem-traverse.yaml").read_text())
    base["terrain"]["file"] = str(ROOT / "missions" / "data" / "jacksboro-dem.npy")
    base.pop("expect", None)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        d, psi = rng.uniform(15, 40), rng.uniform(0, 2 * np.pi)
        x0, y0 = rng.uniform(60, 150), rng.uniform(30, 140)
        m = dict(base, name=f"random-dem-{k}", waypoints=[
            [round(float(x0), 2), round(float(y0), 2)],
            [round(float(x0 + d * np.cos(psi)), 2), round(float(y0 + d * np.sin(psi)), 2)]])
        m["planner"] = dict(base["planner"], objective="nominal" if k % 2 else "robust")
        if k % 2:  # approach hops are robust mode's
            m["planner"]["approach"] = "direct"
        p = folder / f"random-dem-{k}.yaml"
        p.write_text(yaml.safe_dump(m, sort_keys=False))
        out.append(p)
    return out


def plan_all(disable: str, blas: str | None = None, missions=MISSIONS) -> dict:
    """``{stem: {"summary": ..., "seconds": ...}}`` of ``missions`` (default every example)
    under ``disable`` (and OpenBLAS's ``blas`` kernels)."""
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=disable)
    if blas is not None:
        env["OPENBLAS_CORETYPE"] = blas
    p = subprocess.run([sys.executable, "-c", _PLAN_ALL, *map(str, missions)], env=env,
                       capture_output=True, text=True, check=True, cwd=ROOT)
    return {Path(k).stem: v for k, v in json.loads(p.stdout).items()}


def compare(a: dict, b: dict) -> dict:
    """Differences of summary ``a`` from ``b`` (the native plan)."""
    ha, hb = a["hops"], b["hops"]
    out = {"hops": f"{len(ha)}" if len(ha) == len(hb) else f"{len(ha)} vs {len(hb)}",
           "moved": 0, "aim": 0.0, "gamma": 0.0, "settle": 0.0, "final": 0.0, "effort": 0.0}
    if len(ha) != len(hb):
        out["moved"] = max(len(ha), len(hb))
        return out
    for x, y in zip(ha, hb, strict=True):
        da = math.dist(x["aim"], y["aim"])
        dg = abs(x["impact_angle_cmd_deg"] - y["impact_angle_cmd_deg"])
        out["moved"] += (da, dg) != (0.0, 0.0)
        out["aim"] = max(out["aim"], da)
        out["gamma"] = max(out["gamma"], dg)
        out["settle"] = max(out["settle"], math.dist(x["settle"], y["settle"]))
        out["final"] = max(out["final"], abs(x["final_error"] - y["final_error"]))
        out["effort"] = max(out["effort"], abs(x["control_effort"] - y["control_effort"])
                            / max(abs(y["control_effort"]), 1e-12))
    return out


def sections(quick=False):
    """The markdown lines of the CPU-variant table (for ``python -m bench``)."""
    names = {n: (v, None) for n, v in variants().items()}
    lowest = list(names)[-1]
    if lowest != "native":
        names[f"{lowest} + OpenBLAS Sandybridge"] = (names[lowest][0], "Sandybridge")
    lines = ["Kernels numpy runs under each variant (a fresh interpreter's dispatch targets):", ""]
    lines += [f"- **{n}**: `NPY_DISABLE_CPU_FEATURES={v!r}` → "
              f"{', '.join(numpy_runtime(v)) or 'baseline only'}"
              + ("" if blas is None else f", `OPENBLAS_CORETYPE={blas}`")
              for n, (v, blas) in names.items()]
    lines += ["", "OpenBLAS kernels otherwise: `OPENBLAS_CORETYPE="
              f"{os.environ.get('OPENBLAS_CORETYPE', '(unset)')}` as the machine sets it.", ""]
    runs, took = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        extra = random_hops(Path(tmp), 4 if quick else RANDOM_HOPS)
        for n, (v, blas) in names.items():
            t = time.perf_counter()
            runs[n] = plan_all(v, blas, [*MISSIONS, *extra])
            took[n] = time.perf_counter() - t
    native = runs["native"]
    lines += ["| mission | variant | hops | choices differing | max Δaim m | max Δγ_f ° | "
              "max Δsettle m | max Δfinal error m | max Δeffort (rel.) | plan s |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    worst = {"moved": 0, "final": 0.0, "settle": 0.0}
    for stem in sorted(native, key=lambda s: (s.startswith("random-"), s)):
        for n in names:
            if n == "native":
                continue
            d = compare(runs[n][stem]["summary"], native[stem]["summary"])
            worst = {k: max(worst[k], d[k]) for k in worst}
            lines.append(f"| {stem} | {n} | {d['hops']} | {d['moved']} | {d['aim']:.1e} | "
                         f"{d['gamma']:.1e} | {d['settle']:.1e} | {d['final']:.1e} | "
                         f"{d['effort']:.1e} | {runs[n][stem]['seconds']:.1f} |")
    lines += ["", f"Over every mission and variant ({len(extra)} random DEM hops among them, "
              f"{sum(bool(native[p.stem]['summary']['hops']) for p in extra)} of them flyable): "
              f"{worst['moved']} hop(s) with another "
              f"choice; the settle points agree to {worst['settle']:.1e} m and the final errors "
              f"to {worst['final']:.1e} m. Planning them all took "
              + ", ".join(f"{t:.0f} s ({n})" for n, t in took.items()) + "."]
    return lines


def main():
    print("\n".join(sections()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
