"""Run every benchmark in one process and write ``bench/RESULTS.md``.

    .venv/bin/python -m bench                      # all sections -> bench/RESULTS.md
    .venv/bin/python -m bench                  # the same
    .venv/bin/python -m bench --quick              # smaller sizes, fewer repetitions
    .venv/bin/python -m bench --only scale,paper   # those sections on stdout, nothing written
    .venv/bin/python -m bench --only scale --update   # re-run those, keep the other sections
    .venv/bin/python -m bench --out /tmp/R.md      # write somewhere else
    .venv/bin/python -m bench --list               # section names

The file starts with the machine (platform, CPU, cores, RAM, load), the Python and package
versions, the date and the git commit (with the tracked files that had uncommitted changes);
then one ``##`` section per benchmark module, each with the command that regenerates it and
how long it took. A module provides ``sections()`` (optionally ``sections(quick=...)``)
returning markdown lines; a module without it has its ``main()`` output captured instead.
A module missing from the checkout (e.g. ``bench/collocation.py``) gets a one-line note.

A section that fails keeps its previous text from the existing file (marked as such) and the
run exits with status 1; a module may instead note failing parts inline and list them in its
``FAILED`` attribute (bench_scale does), which also makes the run exit 1. The "History"
section at the end is carried over from the existing file and gains one row of headline
numbers (from ``bench_scale``) per run that includes it.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import importlib
import importlib.metadata as md
import inspect
import io
import os
import platform
import re
import subprocess
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RESULTS = ROOT / "bench" / "RESULTS.md"
PY = ".venv/bin/python"

# name, module, title, command, command with --quick
SECTIONS = (
    ("collocation", "collocation", "Guidance: effort against the numerical minimum",
     f"{PY} -m bench.collocation", None),
    ("guidance", "bench_guidance", "Guidance: time per hop", f"{PY} -m bench.bench_guidance",
     None),
    ("terrain", "bench_terrain", "Terrain and bounce chain", f"{PY} -m bench.bench_terrain",
     f"{PY} -m bench.bench_terrain --quick"),
    ("record", "bench_record", "Recording", f"{PY} -m bench.bench_record",
     f"{PY} -m bench.bench_record --hops 200 --repeat 1"),
    ("paper", "paper_cases", "The paper's cases (section 5) under both bounce models",
     f"{PY} -m bench.paper_cases", None),
    ("montecarlo", "bench_montecarlo", "Dispersion campaigns: batched runs per core",
     f"{PY} -m bench.bench_montecarlo", f"{PY} -m bench.bench_montecarlo --quick"),
    ("scale", "bench_scale", "Speed and scale: baseline, missions, terrain size, memory, profile",
     f"{PY} -m bench.bench_scale", f"{PY} -m bench.bench_scale --quick"),
    ("pinpoint", "bench_pinpoint", "Pinpoint: the search against brute force, the cost of a choice",
     f"{PY} -m bench.bench_pinpoint", f"{PY} -m bench.bench_pinpoint --quick"),
    ("startup", "bench_startup", "Start-up: whole commands, the pytest plugin outside the project",
     f"{PY} -m bench.bench_startup", None),
    ("plan", "bench_plan", "Whole plans: every example against a baseline commit, 1 and 2 workers",
     f"{PY} -m bench.bench_plan", None),
    ("flightpath", "bench_flight_path",
     "The plan's flight: scalar against a batch of one, every example",
     f"{PY} -m bench.bench_flight_path", f"{PY} -m bench.bench_flight_path --repeat 1"),
    ("navigation", "bench_navigation", "Navigation: knowledge errors, consistency and cost",
     f"{PY} -m bench.bench_navigation", f"{PY} -m bench.bench_navigation --quick"),
    ("flown", "bench_flown", "Flown against predicted",
     f"{PY} -m bench.bench_flown --compare", f"{PY} -m bench.bench_flown --quick"),
    ("robust", "bench_robust", "Pinpoint under dispersions: robust against nominal, campaigns",
     f"{PY} -m bench.bench_robust", f"{PY} -m bench.bench_robust --quick"),
    ("closed", "bench_closed_loop", "Closed loop: re-decision and corrections",
     f"{PY} -m bench.bench_closed_loop", f"{PY} -m bench.bench_closed_loop --quick"),
    ("contact", "bench_contact", "Bounce physics against MuJoCo",
     f"{PY} -m bench.bench_contact", f"{PY} -m bench.bench_contact --quick"),
    ("cpu", "bench_cpu", "Plans on other CPUs: the examples under emulated x86-64 levels",
     f"{PY} -m bench.bench_cpu", None),
    ("kernel", "bench_kernel", "A compiled kernel against vectorised numpy: the planned law",
     f"{PY} -m bench.bench_kernel", None),
    ("raster", "bench_raster", "Raster heightmaps: a 20,000² GeoTIFF planned in its window",
     f"{PY} -m bench.bench_raster", f"{PY} -m bench.bench_raster --repeat 3"),
)
HISTORY = "History"
SEED_HISTORY = (
    # Measured by `python -m bench --quick` while was being worked on, before the
    # RESULTS.md that first carried this table (the "before" of the profile-guided fixes):
    # at 9276a58 the drift scan's settle chains and SLSQP plans took 89 % of a mission.
    "| 2026-12-13 | 9276a582ff+dirty | quick | 116.2 | 20.6 | 5.6× | 16.58 | 19.00 | 0.99 "
    "| 0.73 |",
    "| 2026-12-13 | 725e8f8713+dirty | quick | 55.3 | 7.7 | 7.2× | 3.67 | 4.89 | 0.86 | 0.84 |",
)
"""History rows used when the existing file has no History section yet."""
HISTORY_COLUMNS = ("date", "commit", "sizes", "baseline ms/hop", "ours ms/hop", "speed-up",
                   "100 hops flat s", "100 hops heightmap s", "slope flat", "slope heightmap")


# --------------------------------------------------------------------------- environment

def _git(*args):
    try:
        p = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout.rstrip() if p.returncode == 0 else None


def commit_text():
    head = _git("rev-parse", "--short=10", "HEAD") or "unknown"
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    if not dirty:
        return head
    files = [ln[3:] for ln in dirty.splitlines() if ln.strip()]
    shown = ", ".join(f"`{f}`" for f in files[:8]) + (", ..." if len(files) > 8 else "")
    return f"{head} + uncommitted changes in {len(files)} tracked file(s): {shown}"


def _cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _ram_gib():
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 2**20
    except (OSError, ValueError, IndexError):
        pass
    return None


def _version(dist):
    try:
        return md.version(dist)
    except md.PackageNotFoundError:
        return "not installed"


def header(quick, started, elapsed):
    ram = _ram_gib()
    try:
        load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "n/a"
    pkgs = ", ".join(f"{d} {_version(d)}" for d in
                     ("numpy", "scipy", "networkx", "rerun-sdk", "pyyaml", "hopmission"))
    return [
        "# Benchmark results",
        "",
        "Generated by `.venv/bin/python -m bench`"
        + (" --quick (smaller sizes, fewer repetitions)" if quick else "")
        + f"; the run took {elapsed / 60:.1f} min. Each table comes from one run of the "
        "command above it; baselines are measured in the same run. Timings on a shared "
        "machine vary by tens of per cent between runs.",
        "",
        "| | |",
        "|---|---|",
        f"| date | {started:%Y-%m-%d %H:%M} UTC |",
        f"| commit | {commit_text()} |",
        f"| machine | {platform.platform()} |",
        f"| CPU | {_cpu_model()}, {os.cpu_count()} logical cores |",
        f"| RAM | {ram:.1f} GiB |" if ram else "| RAM | unknown |",
        f"| load average at start (1, 5, 15 min) | {load} |",
        f"| Python | {platform.python_version()} ({platform.python_implementation()}) |",
        f"| packages | {pkgs} |",
    ]


# --------------------------------------------------------------------------- sections

def _strip(lines):
    lines = [ln.rstrip() for ln in lines]
    while lines and not lines[0]:
        lines.pop(0)
    while lines and not lines[-1]:
        lines.pop()
    return lines


def call_module(mod, quick):
    """The module's markdown lines: ``sections()``, else its ``main()`` output."""
    fn = getattr(mod, "sections", None)
    if fn is not None:
        params = inspect.signature(fn).parameters
        return _strip(fn(quick=quick) if "quick" in params else fn())
    main = getattr(mod, "main", None)
    if main is None:
        raise RuntimeError(f"{mod.__name__} has neither sections() nor main()")
    buf = io.StringIO()
    saved = sys.argv
    sys.argv = [mod.__name__]
    try:
        with contextlib.redirect_stdout(buf):
            if inspect.signature(main).parameters:
                main([])
            else:
                main()
    finally:
        sys.argv = saved
    return _strip(buf.getvalue().splitlines())


def run_section(spec, quick):
    """``(status, lines, seconds)``; status is "ok", "absent" or "failed: ..."."""
    name, module, _title, _cmd, _qcmd = spec
    t0 = time.perf_counter()
    try:
        mod = importlib.import_module(f"bench.{module}")
    except ModuleNotFoundError as exc:
        if exc.name == f"bench.{module}":
            return "absent", [f"`bench/{module}.py` is not present in this checkout; section "
                              "skipped."], 0.0
        traceback.print_exc()
        return f"failed: {type(exc).__name__}: {exc}", [], time.perf_counter() - t0
    print(f"[bench] {name} ...", file=sys.stderr, flush=True)
    try:
        lines = call_module(mod, quick)
    except Exception as exc:  # noqa: BLE001 - one failing benchmark must not lose the others
        traceback.print_exc()
        return f"failed: {type(exc).__name__}: {exc}", [], time.perf_counter() - t0
    secs = time.perf_counter() - t0
    print(f"[bench] {name}: {secs:.1f} s", file=sys.stderr, flush=True)
    parts = getattr(mod, "FAILED", None)  # a module that notes its failing parts inline
    if parts:
        return f"partial: {', '.join(parts)} failed", lines, secs
    return "ok", lines, secs


def section_text(spec, quick, status, lines, secs, stamp, old=None):
    name, module, title, cmd, qcmd = spec
    command = qcmd if (quick and qcmd) else cmd
    out = [f"## {title}", "", f"    {command}", ""]
    if status == "ok":
        out += [f"_Took {secs:.0f} s on {stamp}._", ""] + lines
    elif status.startswith("partial"):
        out += [f"_Took {secs:.0f} s on {stamp}; **incomplete**: "
                f"{status.removeprefix('partial: ')} (noted below)._", ""] + lines
    elif status == "absent":
        out += lines
    else:
        out += [f"**This run failed** ({status.removeprefix('failed: ')})."]
        if old:
            out += ["The text below is kept from the previous RESULTS.md.", ""] + old
    return out


def parse_results(text):
    """``{title: body lines}`` of the ``##`` sections of an existing RESULTS.md."""
    parts = {}
    title = None
    for line in text.splitlines():
        m = re.match(r"^## (.+?)\s*$", line)
        if m:
            title = m.group(1)
            parts[title] = []
        elif title is not None:
            parts[title].append(line)
    return {k: _strip(v) for k, v in parts.items()}


def _body_after_command(body):
    """A section body without its command line and timing note (for keeping old text)."""
    out = list(body)
    while out and (not out[0] or out[0].startswith("    ") or out[0].startswith("_Took")
                   or out[0].startswith("**This run failed")
                   or out[0].startswith("The text below is kept")):
        out.pop(0)
    return out


def history_rows(old_parts):
    if HISTORY not in old_parts:
        return list(SEED_HISTORY)
    rows = []
    for line in old_parts.get(HISTORY, []):
        if line.startswith("|") and not line.startswith("|---") and "| date |" not in line:
            rows.append(line)
    return rows


def history_row(stamp, quick):
    try:
        scale = sys.modules["bench.bench_scale"]
        head = dict(scale.headline())
    except (KeyError, AttributeError):
        return None
    if not head:
        return None
    commit = _git("rev-parse", "--short=10", "HEAD") or "unknown"
    if _git("status", "--porcelain", "--untracked-files=no"):
        commit += "+dirty"
    vals = {"date": stamp, "commit": commit, "sizes": "quick" if quick else "full",
            "100 hops flat s": head.get("100 hops flat s"),
            "100 hops heightmap s": head.get("100 hops heightmap s"),
            "slope flat": head.get("slope flat"), "slope heightmap": head.get("slope heightmap"),
            "baseline ms/hop": head.get("baseline ms/hop"), "ours ms/hop": head.get("ours ms/hop"),
            "speed-up": head.get("speed-up")}
    return "| " + " | ".join(str(vals.get(c) or "–") for c in HISTORY_COLUMNS) + " |"


def history_section(rows):
    return [f"## {HISTORY}", "",
            "One row per full or quick run of `python -m bench` that included the scale "
            "section: the acceptance-grid hop (ours = planned fly_hop + settle) against the "
            "scipy baseline, the 100-hop missions (planned + flown + recorded) and the "
            "log-log growth of mission cost from 10 hops on.", "",
            "| " + " | ".join(HISTORY_COLUMNS) + " |",
            "|" + "|".join("---" if i < 3 else "---:" for i in range(len(HISTORY_COLUMNS)))
            + "|"] + rows


# --------------------------------------------------------------------------- main

def select(only):
    if not only:
        return list(SECTIONS)
    want = [w.strip() for w in only.split(",") if w.strip()]
    chosen = []
    for w in want:
        hit = [s for s in SECTIONS if w in (s[0], s[1])]
        if not hit:
            names = ", ".join(s[0] for s in SECTIONS)
            raise SystemExit(f"bench: unknown section {w!r}; choose from {names}")
        if hit[0] not in chosen:
            chosen.append(hit[0])
    return chosen


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m bench",
                                 description="Run the benchmarks and write bench/RESULTS.md.")
    ap.add_argument("--quick", action="store_true", help="smaller sizes, fewer repetitions")
    ap.add_argument("--only", metavar="NAME[,NAME]",
                    help="run only these sections and print them (RESULTS.md is not touched "
                         "unless --update)")
    ap.add_argument("--update", action="store_true",
                    help="with --only: replace those sections in the output file, keep the rest")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output file (default %(default)s)")
    ap.add_argument("--list", action="store_true", help="list the sections and exit")
    args = ap.parse_args(argv)
    if args.list:
        for name, module, title, _cmd, _ in SECTIONS:
            print(f"{name:12s} bench/{module}.py  {title}")
        return 0
    if args.update and not args.only:
        ap.error("--update needs --only")
    specs = select(args.only)
    started = dt.datetime.now(dt.UTC)
    stamp = f"{started:%Y-%m-%d}"
    old_text = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
    old = parse_results(old_text)
    t0 = time.perf_counter()
    done = {}
    failed = []
    for spec in specs:
        status, lines, secs = run_section(spec, args.quick)
        if status != "ok" and status != "absent":
            failed.append(spec[0])
        prev = _body_after_command(old.get(spec[2], [])) or None
        done[spec[2]] = section_text(spec, args.quick, status, lines, secs, stamp, prev)
    elapsed = time.perf_counter() - t0

    if args.only and not args.update:
        print("\n\n".join("\n".join(v) for v in done.values()))
        return 1 if failed else 0

    body = []
    for spec in SECTIONS:
        title = spec[2]
        if title in done:
            body.append(done[title])
        elif title in old:  # --update: keep what the other sections said
            body.append([f"## {title}", ""] + old[title])
    if args.update:  # sections of the old file this runner does not know stay, as they were
        known = {s[2] for s in SECTIONS} | {HISTORY}
        for title, lines in old.items():
            if title not in known:
                body.append([f"## {title}", ""] + lines)
    rows = history_rows(old)
    if "scale" in {s[0] for s in specs} and "scale" not in failed:
        row = history_row(stamp, args.quick)
        if row:
            rows.append(row)
    body.append(history_section(rows))
    text = "\n".join(header(args.quick, started, elapsed)) + "\n\n" + "\n\n".join(
        "\n".join(b) for b in body) + "\n"
    tmp = args.out.with_name(f".{args.out.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, args.out)
    print(f"[bench] wrote {args.out} in {elapsed / 60:.1f} min"
          + (f"; FAILED: {', '.join(failed)}" if failed else ""), file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
