"""Benchmark: writing the recording, bulk columns against a per-sample log loop.

    python -m bench.bench_record                 # markdown table
    python -m bench.bench_record --hops 200      # a smaller synthetic case

Cases: the lunar heightmap traverse (8 hops, 23,400-patch terrain) and a synthetic mission of 1000
hops (the lunar hops tiled end to end in mission time). Each is written twice in the same run: by
:func:`hopmission.planner.io.record.write_recording` as shipped (every time series, the robot and
the event log sent with ``send_columns``), and with those same entities written by the loop a naive
logger would use, ``set_time`` x2 + ``log`` per sample. Everything else (terrain, static geometry,
candidates, summary, blueprint, footer, rename) is the same code in both, so the difference is the
bulk logging alone. Times are wall clock of the whole write, after one warm-up write (the first
write in a process pays pyarrow's lazy pandas import).

The lunar case is written as shipped: its hop records carry no plan, so the planned paths are
re-planned while recording (about 8 ms a hop). The synthetic hops carry their plan.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import rerun as rr

import hopmission.planner.io.record as record
from hopmission.planner.execute.run import Event, MissionResult, VariantRun, run_mission
from hopmission.planner.io.record import common, scene, write
from hopmission.planner.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]


def tiled(result, n_hops):
    """A one-run result of ``n_hops`` hops: the run's hops repeated, shifted in mission time.

    Each copy keeps the pre-launch plan of the hop it repeats.
    """
    (run,) = result.runs
    hops, events = [], []
    t = 0.0
    for k in range(n_hops):
        h = run.hops[k % len(run.hops)]
        shift = t - h.launch_time
        copy = dataclasses.replace(h, index=k, launch_time=h.launch_time + shift)
        hops.append(copy)
        events += [
            Event(e.time + shift, k, e.kind, e.text, e.level)
            for e in run.events
            if e.hop == h.index
        ]
        t = hops[-1].settle_time
    return MissionResult(
        mission=result.mission,
        runs=(VariantRun(label=None, mission=run.mission, hops=tuple(hops), events=tuple(events)),),
        seed=result.seed,
    )


def samples(result):
    """(time-series samples, robot samples, events) written per recording."""
    n_ts = n_robot = n_ev = 0
    for run in result.runs:
        n_ev += len(run.events)
        for h in run.hops:
            n_ts += 6 * len(h.flight.t) + 2
            n_robot += len(h.flight.t) + sum(map(len, h.bounces.arcs)) + 1
    return n_ts, n_robot, n_ev


# --------------------------------------------------------------- the per-sample baseline


def _loop_series(rec, path, t, k, values, name, colour, width=1.5):
    rec.log(path, rr.SeriesLines(names=name, colors=[colour], widths=width), static=True)
    for ti, vi in zip(np.asarray(t, float), np.asarray(values, float), strict=True):
        rec.set_time(record.TIMELINE, duration=float(ti))
        rec.set_time(record.HOP_TIMELINE, sequence=int(k))
        rec.log(path, rr.Scalars(vi))


def _loop_robot(rec, run, slug, size, scales):
    t, r, v, u, k = scene.robot_track(run)
    base = f"/world/{slug}/robot"
    rec.log(base, rr.Points3D.from_fields(colors=[common.ROBOT], radii=0.015 * size), static=True)
    for i in range(len(t)):
        rec.set_time(record.TIMELINE, duration=float(t[i]))
        rec.set_time(record.HOP_TIMELINE, sequence=int(k[i]))
        rec.log(base, rr.Points3D([r[i]]))
        rec.log(f"{base}/velocity", rr.Arrows3D(origins=[r[i]], vectors=[v[i] * scales[0]]))
        rec.log(f"{base}/thrust", rr.Arrows3D(origins=[r[i]], vectors=[u[i] * scales[1]]))


def _loop_events(rec, run, slug):
    pre = "" if run.label is None else f"[{run.label}] "
    for e in run.events:
        rec.set_time(record.TIMELINE, duration=float(e.time))
        rec.set_time(record.HOP_TIMELINE, sequence=max(e.hop, 0))
        rec.log(f"/log/{slug}", rr.TextLog(f"{pre}{e.kind}: {e.text}", level=e.level))


@contextmanager
def per_sample_logging():
    saved = write._series, scene.log_robot, write._log_events
    write._series, scene.log_robot, write._log_events = _loop_series, _loop_robot, _loop_events
    try:
        yield
    finally:
        write._series, scene.log_robot, write._log_events = saved


# --------------------------------------------------------------- timing


def time_write(result, folder, repeat):
    ts = []
    out = Path(folder) / "bench.rrd"
    for _ in range(repeat):
        t0 = time.perf_counter()
        record.write_recording(result, out)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out.stat().st_size


def table(hops=1000, repeat=3):
    """Markdown lines: both cases written with send_columns and with the per-sample loop."""
    t0 = time.perf_counter()
    lunar = run_mission(load_mission(ROOT / "missions" / "lunar-heightmap-traverse.yaml"))
    print(f"(lunar traverse flown in {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    cases = [
        ("lunar-heightmap-traverse", lunar),
        (f"synthetic {hops} hops", tiled(lunar, hops)),
    ]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        record.write_recording(lunar, Path(d) / "warmup.rrd")
        for name, res in cases:
            n_ts, n_robot, n_ev = samples(res)
            bulk, bulk_size = time_write(res, d, repeat)
            with per_sample_logging():
                rep = repeat if len(res.hops) < 100 else 1
                loop, loop_size = time_write(res, d, rep)
            rows.append(
                (name, len(res.hops), n_ts, n_robot, n_ev, bulk, loop, bulk_size, loop_size)
            )
            print(f"({name}: done)", file=sys.stderr)

    out = [
        "| case | hops | series samples | robot samples | events | send_columns (s) "
        "| per-sample log loop (s) | speed-up | file (MB) columns / loop |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, n, n_ts, n_robot, n_ev, bulk, loop, bs, ls in rows:
        out.append(
            f"| {name} | {n} | {n_ts:,} | {n_robot:,} | {n_ev:,} | {bulk:.3f} | {loop:.3f} "
            f"| {loop / bulk:.1f}× | {bs / 1e6:.2f} / {ls / 1e6:.2f} |"
        )
    out += [
        "",
        f"rerun-sdk {rr.__version__}; median of {repeat} writes (1 for the loop at "
        "≥ 100 hops); whole write_recording incl. terrain, static geometry, blueprint, footer "
        "and rename.",
    ]
    return out


def sections(quick=False):
    """Markdown lines for ``bench/run.py`` (RESULTS.md); ``quick``: 200 hops, one write."""
    return table(200, 1) if quick else table()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hops", type=int, default=1000, help="hops of the synthetic case")
    ap.add_argument("--repeat", type=int, default=3, help="writes per measurement (median)")
    args = ap.parse_args(argv)
    print("\n".join(table(args.hops, args.repeat)))


if __name__ == "__main__":
    main()
