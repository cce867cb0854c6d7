"""Raster heightmaps: a large GeoTIFF plans in the time of its window; ``validate`` stays cheap.

    .venv/bin/python -m bench.bench_raster            # markdown on stdout
    .venv/bin/python -m bench.bench_raster --repeat 3

A 20,000 x 20,000 GeoTIFF of 1 m cells (UTM 16N, float32, 256 x 256 tiles, deflate, written
sparse: only the 1024 x 1024 tiles around the mission hold data, the others are absent from
the file and read as no-data) is planned over a 3-hop window, against the same window's grid
saved as ``.npy`` with the equivalent ``cell_size`` and ``origin``:

``plan``
    ``load_mission`` + ``run_mission`` in this process (median of ``--repeat``), and the whole
    ``hopmission plan --json --no-record`` process. Goal: the raster within ~10 % (plus
    rasterio's import, ~0.1 s, in a fresh process) of the ``.npy``.
``validate``
    ``hopmission validate`` on the raster mission, the whole process (header and window only).
    Goal: <= 0.5 s.

The two plans are checked to give the same hops (to 1e-9 m).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXE = [sys.executable, "-m", "hopmission"]
SIZE = 20_000
#: The block of tiles written with data (grid points, a multiple of the tile size).
DATA = 1024
TILE = 256
E0, N0 = 600_000.0, 4_000_000.0
WAYPOINTS = [(10_000.0, 10_000.0), (10_025.0, 10_018.0), (10_050.0, 10_005.0),
             (10_072.0, 10_024.0)]

HEAD = """hopmission: 1
name: {name}
gravity: 1.62
robot: {{launch_angle_deg: 55}}
bounce: {{stop_speed: 0.5}}
planner: {{objective: nominal, aim: compensate, max_landing_slope_deg: 30}}
"""


def terrain_block(n, seed=7):
    """Smooth random relief (m) on ``n x n`` points, rows along +y."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:n, 0:n] / 40.0
    z = np.zeros((n, n))
    for k in range(1, 6):
        a, b, c, d = rng.uniform(0, 2 * np.pi, 4)
        z += (2.0 / k) * np.sin(k * xx + a) * np.cos(k * 0.7 * yy + b) + 0.3 * np.sin(
            k * 1.3 * yy + c + k * xx * 0.2 + d)
    return z


def write_big(path):
    """The sparse 20,000² GeoTIFF; returns the data block's first grid point (i, j)."""
    import rasterio
    from rasterio.transform import Affine
    from rasterio.windows import Window

    i0 = j0 = (SIZE // 2 // TILE) * TILE - DATA // 2
    t = Affine(1.0, 0.0, E0, 0.0, -1.0, N0 + SIZE)
    with rasterio.open(path, "w", driver="GTiff", width=SIZE, height=SIZE, count=1,
                       dtype="float32", crs="EPSG:32616", transform=t, nodata=-9999.0,
                       tiled=True, blockxsize=TILE, blockysize=TILE, compress="deflate",
                       sparse_ok=True, BIGTIFF="YES") as dst:
        z = terrain_block(DATA).astype(np.float32)
        # rows along +y: raster rows run from the north; grid row j is raster row SIZE-1-j
        dst.write(z[::-1], 1, window=Window(i0, SIZE - j0 - DATA, DATA, DATA))
        dst.set_band_unit(1, "metre")
    return i0, j0


def missions(d):
    """The raster mission (waypoints in map coordinates) and the same window as ``.npy``."""
    from hopmission.planner.mission import load_mission

    e, n = E0 + 0.5, N0 + 0.5  # grid point [0, 0]: the south-west pixel's centre
    wps = "".join(f"  - [{e + x:.1f}, {n + y:.1f}]\n" for x, y in WAYPOINTS)
    tif = d / "big.yaml"
    tif.write_text(HEAD.format(name="big-raster")
                   + "terrain: {type: heightmap, file: big.tif, coordinates: map}\n"
                   + "waypoints:\n" + wps)
    m = load_mission(tif)
    i0, i1, j0, j1 = m.terrain_spec["window_grid"]
    grid = m.terrain.vertices[:, 2].reshape(j1 - j0 + 1, i1 - i0 + 1)
    np.save(d / "window.npy", grid)
    npy = d / "window.yaml"
    npy.write_text(HEAD.format(name="window-npy")
                   + "terrain: {type: heightmap, file: window.npy, cell_size: 1, "
                   + f"origin: [{i0}, {j0}]}}\n"
                   + "waypoints:\n" + "".join(f"  - [{x:.1f}, {y:.1f}]\n" for x, y in WAYPOINTS))
    return tif, npy, (i1 - i0 + 1, j1 - j0 + 1)


def in_process(path, repeat):
    from hopmission.planner.execute.run import run_mission
    from hopmission.planner.mission import load_mission

    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = run_mission(load_mission(path))
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def wall(cmd, repeat, cwd):
    times, out = [], ""
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(map(str, cmd))}: exit {p.returncode}: "
                               f"{(p.stderr.strip().splitlines() or [''])[-1]}")
        out = p.stdout
    return statistics.median(times), out


def measure(repeat=5):
    """Markdown lines of the raster tables."""
    with tempfile.TemporaryDirectory() as dd:
        d = Path(dd)
        t0 = time.perf_counter()
        write_big(d / "big.tif")
        t_write = time.perf_counter() - t0
        size = (d / "big.tif").stat().st_size
        tif, npy, shape = missions(d)
        # warm both (imports, caches), then time
        in_process(tif, 1)
        in_process(npy, 1)
        t_tif, r_tif = in_process(tif, repeat)
        t_npy, r_npy = in_process(npy, repeat)
        a = [h.settle for h in r_tif.runs[0].hops]
        b = [h.settle for h in r_npy.runs[0].hops]
        same = max(float(np.abs(x - y).max()) for x, y in zip(a, b, strict=True))
        p_tif, _ = wall(EXE + ["plan", tif.name, "--json", "--no-record"], repeat, d)
        p_npy, _ = wall(EXE + ["plan", npy.name, "--json", "--no-record"], repeat, d)
        v_tif, out = wall(EXE + ["validate", tif.name], repeat, d)
        v_npy, _ = wall(EXE + ["validate", npy.name], repeat, d)
    hops = len(r_tif.runs[0].hops)
    lines = [
        f"A {SIZE:,} x {SIZE:,} GeoTIFF of 1 m cells ({SIZE * SIZE / 1e6:.0f} M points, "
        f"float32, {TILE}² tiles, deflate, sparse: {DATA}² points hold data; "
        f"{size / 1e6:.1f} MB on disk, written in {t_write:.1f} s), {hops} hops in map "
        f"coordinates, default window {shape[0]} x {shape[1]} points; against the same "
        f"window as `.npy`. Median of {repeat}. Same settle points: max difference "
        f"{same:.1e} m.",
        "",
        "| | raster (GeoTIFF window) | `.npy` (the window) | ratio |",
        "|---|---:|---:|---:|",
        f"| load + plan in process | {t_tif:.3f} s | {t_npy:.3f} s | {t_tif / t_npy:.2f} |",
        f"| `hopmission plan --json --no-record` process | {p_tif:.3f} s | {p_npy:.3f} s | "
        f"{p_tif / p_npy:.2f} |",
        f"| `hopmission validate` process (goal <= 0.5 s) | {v_tif:.3f} s | {v_npy:.3f} s | "
        f"{v_tif / v_npy:.2f} |",
        "",
        f"`validate` says: `{out.strip()}`",
    ]
    return lines


def sections(quick=False):
    """The markdown lines of the raster tables (for ``python -m bench``)."""
    return measure(3 if quick else 5)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per figure (median)")
    args = ap.parse_args(argv)
    print("\n".join(measure(args.repeat)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
