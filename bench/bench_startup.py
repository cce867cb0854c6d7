"""Start-up costs: the pytest plugin in unrelated runs, ``validate``, and a whole ``plan`` process.

    .venv/bin/python -m bench.bench_startup            # markdown on stdout
    .venv/bin/python -m bench.bench_startup --repeat 3

Every figure is the median wall time of ``--repeat`` fresh processes, each against its
baseline in the same run, the commands of a table measured in turn round after round, after
one unmeasured run of each: with Python's bytecode
cache kept (``PYTHONDONTWRITEBYTECODE`` is dropped from the environment), as a user's machine
runs a command the second time (the first compiles the sources it imports; where the cache
cannot be written, every run does, which costs hopmission's ``plan`` about 0.3 s more and the
baseline script about 0.1 s):

``plugin``
    A folder with one trivial test and 40 YAML data files of ~350 KB each (no marker):
    ``pytest -q`` with the installed plugin against ``pytest -q -p no:hopmission``; and, to
    show what the marker saves, with ``-o hopmission_missions=all`` (every file parsed by the
    pre-check). Goal: unrelated runs cost < 10 % more with the plugin.
``validate``
    ``hopmission validate`` on a 100-waypoint flat mission, the whole process (start-up and
    imports included). Goal: <= 0.4 s.
``plan``
    ``hopmission plan --json --no-record`` on a 100-hop flat mission (the waypoints of
    :mod:`bench.bench_scale`, γ_i 50°, γ_f −60° on every hop, aim at the waypoint) as a whole
    process, against a plain script flying the same 100 legs with the per-hop baseline of
    :mod:`bench.bench_scale` (``baseline_flight`` + ``baseline_chain``: ``solve_ivp`` RK45 and a
    1 ms stepped chain). The same mission with γ_f chosen per hop and aim compensation
    (``bench_scale``'s flat mission, more work than the baseline does) is shown too. The
    baseline's time is the start-up such a script needs (``python -c "import numpy,
    scipy.integrate"``) plus its measured hop loop; the whole baseline process is shown too
    (it imports the bench module, which loads more). Goal: >= 10x.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.bench_scale import mission_text, serpentine

ROOT = Path(__file__).resolve().parents[1]
EXE = [sys.executable, "-m", "hopmission"]
N_FILES = 40
ROW = "  - {x: 1.25, y: -3.5, z: 0.125, tags: [a, b, c], name: sample, ok: true}\n"

#: The baseline script: the same legs as the mission, the per-hop baseline of bench_scale.
BASELINE = """\
import json, math, sys, time
import numpy as np
from bench.bench_scale import baseline_chain, baseline_flight, serpentine
from hopmission.planner.world.terrain import Terrain
t0 = time.perf_counter()
ter = Terrain.flat(restitution=0.6)
ground = ter.ground()
pts = [np.array([x, y, 0.0]) for x, y in serpentine(int(sys.argv[1]))]
for a, b in zip(pts, pts[1:]):
    r, v, _ = baseline_flight(a, b, math.radians(50), math.radians(-60), 4.9, ground)
    baseline_chain(ter, ground, r, v, 4.9, 1.0, 50)
print(json.dumps({"loop": time.perf_counter() - t0, "hops": len(pts) - 1}))
"""


FIXED = """\
name: flat-100-fixed
gravity: 4.9
terrain: {type: flat, restitution: 0.6}
robot: {launch_angle_deg: 50, launch_speed: ballistic}
bounce: {model: specular, stop_speed: 1.0, max_bounces: 50}
planner: {impact_angle_deg: -60, aim: waypoint, routing: off}
"""


def fixed_mission(n_hops):
    """The baseline's legs as a mission: γ_f −60° everywhere, aim at the waypoint."""
    return FIXED + "waypoints:\n" + "".join(f"  - [{x:g}, {y:g}]\n" for x, y in serpentine(n_hops))


def walls(cmds, repeat, cwd=ROOT, env=None):
    """Median wall times (s) of ``repeat`` runs of each of ``cmds``, measured in turn, round
    after round (a slow spell of a shared machine then falls on all of them alike), after one
    unmeasured run of each (the bytecode cache written): ``[(median s, last stdout)]``."""
    env = dict(os.environ if env is None else env)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    for cmd in cmds:  # the unmeasured first runs
        subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    times, outs = [[] for _ in cmds], [""] * len(cmds)
    for _ in range(repeat):
        for k, cmd in enumerate(cmds):
            t0 = time.perf_counter()
            p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
            times[k].append(time.perf_counter() - t0)
            if p.returncode not in (0, 5):
                raise RuntimeError(f"{' '.join(map(str, cmd))}: exit {p.returncode}: "
                                   f"{(p.stderr.strip().splitlines() or [''])[-1]}")
            outs[k] = p.stdout
    return [(statistics.median(t), o) for t, o in zip(times, outs, strict=True)]


def data_folder(d: Path) -> int:
    """One trivial test and N_FILES YAML data files; returns the size of one file (bytes)."""
    body = "kind: survey\nrows:\n" + ROW * 4850
    for i in range(N_FILES):
        (d / f"data{i:02d}.yaml").write_text(body)
    (d / "test_trivial.py").write_text("def test_one():\n    assert 1 + 1 == 2\n")
    return len(body.encode())


def plugin_section(repeat):
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_DISABLE_PLUGIN_AUTOLOAD"}
    with tempfile.TemporaryDirectory() as d:
        size = data_folder(Path(d))
        base = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
        (off, _), (on, out), (every, _) = walls(
            [base + ["-p", "no:hopmission"], base, base + ["-o", "hopmission_missions=all"]],
            repeat, cwd=d, env=env)
    assert "1 passed" in out, out
    lines = [
        "### The pytest plugin in an unrelated folder", "",
        f"One trivial test and {N_FILES} YAML data files of {size / 1e3:.0f} KB each, no "
        f"marker; `python -m pytest -q` in that folder, median of {repeat}.", "",
        "| run | wall s | vs `-p no:hopmission` |", "|---|---:|---:|",
        f"| `-p no:hopmission` (baseline) | {off:.2f} | 1.00 |",
        f"| plugin installed (default: marked files only) | {on:.2f} | {on / off:.2f} |",
        f"| plugin, `-o hopmission_missions=all` (every file parsed, C loader) | {every:.2f} "
        f"| {every / off:.2f} |", "",
        f"Plugin overhead: {100 * (on / off - 1):+.0f} % (goal < 10 %).", ""]
    return lines, {"plugin_overhead": on / off - 1}


def validate_section(repeat):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flat-100.yaml"
        path.write_text(mission_text("flat", 100))
        (t, out), (bare, _), (numpy, _) = walls(
            [EXE + ["validate", str(path)], [sys.executable, "-c", "pass"],
             [sys.executable, "-c", "import numpy, yaml"]], repeat)
    assert out.startswith("ok: "), out
    lines = [
        "### `hopmission validate`, whole process", "",
        f"A 100-waypoint flat mission, median of {repeat}.", "",
        "| process | wall s |", "|---|---:|",
        f"| `python -c pass` | {bare:.3f} |",
        f"| `python -c \"import numpy, yaml\"` | {numpy:.3f} |",
        f"| `hopmission validate flat-100.yaml` | {t:.3f} |", "",
        f"Goal ≤ 0.4 s: {t:.2f} s.", ""]
    return lines, {"validate_s": t}


def plan_section(repeat):
    with tempfile.TemporaryDirectory() as d:
        fixed, chosen = Path(d) / "flat-100.yaml", Path(d) / "flat-100-auto.yaml"
        fixed.write_text(fixed_mission(100))
        chosen.write_text(mission_text("flat", 100))
        (ours, out), (script, sout), (start, _), (imports, _), (auto, _) = walls([
            EXE + ["plan", str(fixed), "--json", "--no-record"],
            [sys.executable, "-c", BASELINE, "100"],
            [sys.executable, "-c", "import numpy, scipy.integrate"],
            [sys.executable, "-c", "import hopmission.planner.execute.run"],
            EXE + ["plan", str(chosen), "--json", "--no-record"]], repeat)
        hops = len(json.loads(out)["hops"])
        loop = json.loads(sout)["loop"]
    base = start + loop
    lines = [
        "### A whole `plan` process against a plain scipy-per-hop script", "",
        f"A 100-hop flat mission ({hops} hops: `bench_scale`'s waypoints, γ_i 50°, γ_f −60°, "
        "aim at the waypoint), `hopmission plan --json --no-record`, against a script flying "
        f"the same legs with `bench_scale`'s per-hop baseline; median of {repeat}, the "
        "processes measured in turn round after round.", "",
        "| process | wall s | ours faster by |", "|---|---:|---:|",
        f"| baseline: start-up (`import numpy, scipy.integrate`) + hop loop "
        f"({start:.2f} + {loop:.2f}) | {base:.2f} | {base / ours:.1f}× |",
        f"| baseline script as a whole process (imports the bench module) | {script:.2f} | "
        f"{script / ours:.1f}× |",
        f"| `hopmission plan --json --no-record` | {ours:.2f} | |",
        f"| of which the imports (`python -c \"import hopmission.planner.execute.run\"`) | "
        f"{imports:.2f} | |",
        f"| the same with γ_f chosen per hop and aim compensation (`bench_scale` flat) | "
        f"{auto:.2f} | {base / auto:.1f}× |", "",
        f"Goal ≥ 10×: {base / ours:.1f}×.", ""]
    return lines, {"plan_s": ours, "baseline_s": base, "speedup": base / ours,
                   "plan_imports_s": imports}


def sections(quick=False):
    """The markdown lines of the start-up tables (for ``python -m bench``)."""
    return measure(3 if quick else 5)[0]


def measure(repeat=5):
    """``(markdown lines, headline figures)`` of every start-up table."""
    lines, head = [], {}
    for fn in (plugin_section, validate_section, plan_section):
        t0 = time.perf_counter()
        part, h = fn(repeat)
        print(f"({fn.__name__}: {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        lines += part
        head.update(h)
    return lines, head


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="processes per figure (median)")
    args = ap.parse_args(argv)
    lines, _ = measure(args.repeat)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
