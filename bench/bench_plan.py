"""Whole ``hopmission plan`` processes on every shipped example, against a baseline commit.

    .venv/bin/python -m bench.bench_plan                      # markdown on stdout
    .venv/bin/python -m bench.bench_plan --repeat 3 --baseline 679f8f2

Every example (``missions/*.yaml``, ``missions/examples/*.yaml``) is planned as a fresh
process, ``hopmission plan MISSION --no-record --json``:

``baseline``
    The planner of the commit ``--baseline`` (default ``679f8f2``), exported with ``git
    archive`` into a temporary folder and run from there (its root ``hopmission/`` package
    finds its own ``guidance/`` and ``planner/``), measured in the same run.
``1 worker`` / ``2 workers``
    This tree with ``--workers 1`` (one core) and ``--workers 2``.

With ``--narrow`` the mission planned is instead the Mars traverse cut to its first three
waypoints with ``impact_angle_range_deg: [-90, -89.999]`` (:func:`narrow_mars`), a case the
mission-file fuzz found: two of its dispersed outcomes hover in a limit cycle at their energy
ceiling.

Each figure is the median wall time of ``--repeat`` processes. The JSON of every run is
compared with the baseline's: the same hops, aims and commanded impact angles (``same
choices``). The last table is the time of one robust choice (``planner.objective: robust``)
per hop of the robust examples, in this process, one worker.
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

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "679f8f2"
GOAL_S = 5.0
GOAL_SHARE = 0.2
LAUNCH = """\
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path.insert(0, {tree!r})
try:
    import hopmission.planner.io.cli as cli
except ModuleNotFoundError:  # a baseline from before the planner's subpackages
    import hopmission.planner.cli as cli
assert cli.__file__.startswith({tree!r}), cli.__file__
sys.argv[0] = "hopmission"
raise SystemExit(cli.main())
"""


def examples():
    """The shipped example missions, in the order the table lists them."""
    return sorted([*ROOT.glob("missions/*.yaml"), *ROOT.glob("missions/examples/*.yaml")])


def narrow_mars(folder):
    """The Mars traverse cut to its first three waypoints with ``impact_angle_range_deg:
    [-90, -89.999]``, written into ``folder`` (its path)."""
    import re

    text = re.sub(r"impact_angle_range_deg: \[[^\]]*\]", "impact_angle_range_deg: [-90, -89.999]",
                  (ROOT / "missions" / "mars-points-traverse.yaml").read_text())
    head, _, rest = text.partition("waypoints:\n")
    wps = [ln for ln in rest.splitlines() if ln.startswith("  - ")][:3]
    tail = rest[rest.index("\nexpect:"):] if "\nexpect:" in rest else ""
    path = Path(folder) / "mars-narrow-range.yaml"
    path.write_text(head + "waypoints:\n" + "\n".join(wps) + "\n" + tail)
    return path


def export(commit, where):
    """The tree of ``commit`` written into the folder ``where`` (made if need be)."""
    Path(where).mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "archive", "--format=tar", commit], cwd=ROOT,
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return Path(where)


def plan(mission, tree, extra=(), repeat=1):
    """Median wall time (s) of ``repeat`` plan processes of ``mission`` with the planner of
    ``tree`` (a source folder, or None for the installed one), and the last JSON summary."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    cmd = [sys.executable, "-m", "hopmission"]
    if tree is not None:  # that tree's planner first, and not the editable install's
        cmd = [sys.executable, "-c", LAUNCH.format(tree=str(tree))]
    cmd += ["plan", str(mission), "--no-record", "--json", "-q", *extra]
    return timed_json(cmd, ROOT if tree is None else tree, env, repeat)


def timed_json(cmd, cwd, env, repeat):
    """Median wall time (s) of ``repeat`` processes ``cmd`` and the last one's JSON output."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd[:1] + cmd[-6:])}: exit {p.returncode}: "
                               f"{(p.stderr.strip().splitlines() or [''])[-1]}")
        out = json.loads(p.stdout)
    return statistics.median(times), out


def choices(summary):
    """The decisions of a plan: per hop its target, aim and commanded ``γ_f``."""
    return [(h["index"], h["variant"], h["intermediate"], tuple(h["target"]), tuple(h["aim"]),
             h["impact_angle_cmd_deg"]) for h in summary["hops"]]


def same_choices(a, b, tol=1e-7):
    """Whether two summaries make the same choices (aims and ``γ_f`` within ``tol``)."""
    ca, cb = choices(a), choices(b)
    if len(ca) != len(cb):
        return False
    for x, y in zip(ca, cb, strict=True):
        if x[:3] != y[:3] or any(abs(p - q) > tol for p, q in zip(x[3] + x[4], y[3] + y[4],
                                                                  strict=True)):
            return False
        if abs(x[5] - y[5]) > tol:
            return False
    return True


def _timed(fn, times):
    """``fn`` appending the wall time (s) of each call to ``times``."""
    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            times.append(time.perf_counter() - t0)
    return timed


def robust_choices():
    """Median and largest time (s) of one robust choice per hop of each robust example."""
    from hopmission.planner.decide import route
    from hopmission.planner.execute.run import run_mission
    from hopmission.planner.mission import load_mission

    rows = []
    for path in examples():
        m = load_mission(path)
        if m.dispersions is None or m.planner.aim != "compensate":
            continue
        times = []
        orig = route.choose_impact_angle
        route.choose_impact_angle = _timed(orig, times)
        try:
            run_mission(m, workers=1)
        finally:
            route.choose_impact_angle = orig
        rows.append((path.stem, len(times), statistics.median(times), max(times)))
    return rows


def measure(repeat=1, baseline=BASELINE, narrow=False):
    """``(markdown lines, headline figures)``; ``narrow``: :func:`narrow_mars` alone."""
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tree = export(baseline, Path(d) / "tree")
        for path in ([narrow_mars(d)] if narrow else examples()):
            t_base, s_base = plan(path, tree, repeat=repeat)
            t1, s1 = plan(path, None, ("--workers", "1"), repeat)
            t2, s2 = plan(path, None, ("--workers", "2"), repeat)
            same = same_choices(s_base, s1) and same_choices(s1, s2) and s1 == s2
            rows.append((path.relative_to(ROOT / "missions") if not narrow else Path(path.name),
                         t_base, t1, t2, same))
            print(f"({path.stem}: {t_base:.1f} / {t1:.1f} / {t2:.1f} s)", file=sys.stderr)
    slow = [r for r in rows if r[1] > GOAL_S]
    what = "The narrow-range Mars case" if narrow else "Every example"
    lines = [
        f"### {what}, `hopmission plan M --no-record --json`, whole process", "",
        f"Baseline: the planner of `{baseline}` run from a `git archive` of it, in the same "
        f"run; median of {repeat}.", "",
        "| mission | baseline s | 1 worker s | vs baseline | 2 workers s | 2 vs 1 worker | "
        "same choices |",
        "|---|---:|---:|---:|---:|---:|---|"]
    for name, tb, t1, t2, same in rows:
        lines.append(f"| {name} | {tb:.2f} | {t1:.2f} | {t1 / tb:.2f} | {t2:.2f} | "
                     f"{t1 / t2:.2f}× | {'yes' if same else 'NO'} |")
    worst = max(r[2] for r in rows)
    if narrow:
        return lines + [""], {"slowest_s": worst, "all_same": all(r[4] for r in rows)}
    lines += ["", f"Goal every example ≤ {GOAL_S:g} s on one core: slowest {worst:.1f} s; "
              f"the slow ones (baseline > {GOAL_S:g} s) ≤ {GOAL_SHARE:g} of the baseline: "
              + ", ".join(f"{r[0].stem} {r[2] / r[1]:.2f}" for r in slow) + ".", ""]
    rob = robust_choices()
    lines += ["### One robust choice per hop (one worker)", "",
              "| mission | hops | median s | max s |", "|---|---:|---:|---:|"]
    lines += [f"| {n} | {k} | {med:.3f} | {mx:.3f} |" for n, k, med, mx in rob]
    med = statistics.median(m for _, _, m, _ in rob)
    lines += ["", f"Goal ≤ 0.1 s per hop (median): {med:.2f} s.", ""]
    head = {"slowest_s": worst, "robust_median_s": med,
            "all_same": all(r[4] for r in rows)}
    return lines, head


def sections(quick=False):
    """The markdown lines of the tables (for ``python -m bench``)."""
    return measure(1)[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="processes per figure (median)")
    ap.add_argument("--baseline", default=BASELINE, help="the commit compared against")
    ap.add_argument("--narrow", action="store_true",
                    help="plan the narrow-range Mars case (narrow_mars) instead of the examples")
    args = ap.parse_args(argv)
    lines, _ = measure(args.repeat, args.baseline, args.narrow)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
