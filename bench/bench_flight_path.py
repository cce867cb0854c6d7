"""The plan's flight: the scalar integrator against the batched one on a batch of one run.

    .venv/bin/python -m bench.bench_flight_path              # markdown on stdout
    .venv/bin/python -m bench.bench_flight_path --repeat 3

Every example (``missions/*.yaml``, ``missions/examples/*.yaml``) is planned as a fresh
process, ``hopmission plan MISSION --no-record --json -q --workers 1``, twice:

``scalar``
    As shipped: each hop's flight (and its nominal twin) through
    :func:`hopmission.planner.world.hops.fly_one`, which flies one un-navigated launch by
    :func:`hopmission.guidance.flight.fly`, the scalar Dormand-Prince driver.
``batch of one``
    The same process with that call replaced by
    :func:`hopmission.planner.world.hops.fly_rows` on the one row, recorded
    (:func:`hopmission.guidance.batch.fly_batch`, the batched driver), i.e. what the plan
    would cost without a scalar flight of its own.

Each figure is the median wall time of ``--repeat`` processes, and the process's CPU time
beside it; ``same choices`` compares the two plans' aims and commanded impact angles (the two
integrators step alike but not to the last bit). Then the CPU time of the plans' flights alone,
both ways, in one process: what they add to the scalar plans' CPU total decides whether the
scalar flight is worth keeping (the batched pipeline would be taken for the plan if it added
at most 10 %).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

from bench.bench_plan import ROOT, examples, same_choices

LIMIT = 0.10
"""The batch of one may cost at most this share more than the scalar flight, in total."""

BATCH_OF_ONE = """\
import sys
import hopmission.planner.execute.run as run
from hopmission.planner.world.hops import fly_rows


def _fly_as_a_batch_of_one(law, launches, world, vehicle):
    return fly_rows(law, launches, world, vehicle, record=True, reference=True)


run.fly_one = _fly_as_a_batch_of_one
import hopmission.planner.io.cli as cli
sys.argv[0] = "hopmission"
raise SystemExit(cli.main())
"""


def timed_cpu(cmd, cwd, env, repeat):
    """``(median wall s, median CPU s, last JSON)`` of ``repeat`` processes ``cmd``."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd[-7:])}: exit {p.returncode}: "
                               f"{(p.stderr.strip().splitlines() or [''])[-1]}")
        out = json.loads(p.stdout)
    return statistics.median(walls), statistics.median(cpus), out


def plan(mission, batch_of_one, repeat):
    """``(median wall s, median CPU s, last JSON summary)`` of ``repeat`` plan processes."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    head = [sys.executable, "-c", BATCH_OF_ONE] if batch_of_one else [sys.executable, "-m",
                                                                        "hopmission"]
    cmd = [*head, "plan", str(mission), "--no-record", "--json", "-q", "--workers", "1"]
    return timed_cpu(cmd, ROOT, env, repeat)


def measure(repeat=1):
    """``[(example, scalar (wall, CPU) s, batch-of-one (wall, CPU) s, same choices)]``, the
    two measured alternately."""
    rows = []
    for path in examples():
        *scalar, a = plan(path, False, repeat)
        *one, b = plan(path, True, repeat)
        rows.append((path.stem, scalar, one, same_choices(a, b, tol=1e-6)))
    return rows


def flights_cpu():
    """``[(example, scalar s, batch-of-one s, navigated)]``: CPU time in each plan's flights
    alone, both ways, in this process (:func:`time.process_time` around every call of the
    plan's flight)."""
    import hopmission.planner.execute.run as run
    from hopmission.planner.mission import load_mission
    from hopmission.planner.world.hops import fly_one, fly_rows

    spent = [0.0]

    def timed(f):
        def flight(*args):
            t0 = time.process_time()
            try:
                return f(*args)
            finally:
                spent[0] += time.process_time() - t0
        return flight

    def batch_of_one(law, launches, world, vehicle):
        return fly_rows(law, launches, world, vehicle, record=True, reference=True)

    rows = []
    try:
        for path in examples():
            m = load_mission(path)
            got = []
            for f in (fly_one, batch_of_one):
                run.fly_one, spent[0] = timed(f), 0.0
                run.run_mission(m)
                got.append(spent[0])
            rows.append((path.stem, *got, m.navigation is not None))
    finally:
        run.fly_one = fly_one
    return rows


def sections(quick=False, repeat=None):
    repeat = repeat if repeat is not None else (1 if quick else 3)
    rows = measure(repeat)
    out = [f"Every example, `hopmission plan M --no-record --json -q --workers 1`, whole process, "
           f"median of {repeat}: the plan's flights by the scalar integrator (as shipped) and "
           "by the batched one on a batch of one run; wall time and the process's CPU time.", "",
           "| example | scalar s | batch of one s | ratio | scalar CPU s | batch of one CPU s | "
           "CPU ratio | same choices |", "|---|---:|---:|---:|---:|---:|---:|---|"]
    for name, (s, sc), (b, bc), same in rows:
        out.append(f"| {name} | {s:.2f} | {b:.2f} | {b / s:.2f} | {sc:.2f} | {bc:.2f} | "
                   f"{bc / sc:.2f} | {'yes' if same else 'no'} |")
    tot = [sum(r[k][q] for r in rows) for k in (1, 2) for q in (0, 1)]
    out.append(f"| **total** | **{tot[0]:.2f}** | **{tot[2]:.2f}** | **{tot[2] / tot[0]:.2f}** | "
               f"**{tot[1]:.2f}** | **{tot[3]:.2f}** | **{tot[3] / tot[1]:.2f}** | |")
    out += ["", f"Whole processes: the batch of one costs {100 * (tot[2] / tot[0] - 1):+.0f} % of "
            f"wall time and {100 * (tot[3] / tot[1] - 1):+.0f} % of CPU time in total; the robust "
            "examples' plan times alone move by seconds between processes on a shared machine "
            "(their choices are the same), so the flights are timed alone below."]
    fl = flights_cpu()
    out += ["", "CPU time in the plan's flights alone (each hop's flight and nominal twin, "
            "`process_time` around every call, one plan of each example in one process):", "",
            "| example | scalar CPU s | batch of one CPU s | ratio |", "|---|---:|---:|---:|"]
    out += [f"| {name}{' (navigated)' if nav else ''} | {a:.2f} | {b:.2f} | {b / a:.1f} |"
            for name, a, b, nav in fl]
    free = [r for r in fl if not r[3]]
    ta, tb = sum(r[1] for r in free), sum(r[2] for r in free)
    out += [f"| **total, un-navigated** | **{ta:.2f}** | **{tb:.2f}** | **{tb / ta:.0f}** |", "",
            f"On the un-navigated examples the batched driver on one row costs {tb / ta:.0f} "
            f"times the scalar one's CPU in the plans' flights ({tb - ta:.1f} s more over "
            f"{len(free)} plans); the navigated example flies its one-row loop either way."]
    extra = sum(r[2] - r[1] for r in fl) / tot[1]
    verdict = "within" if extra <= LIMIT else "beyond"
    out += ["", f"Added to the {tot[1]:.1f} s of CPU the scalar plans take, the batch of one's "
            f"flights cost {100 * extra:+.0f} %: {verdict} the {100 * LIMIT:.0f} % the batched "
            "pipeline would be allowed for the plan."]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print("\n".join(sections(repeat=args.repeat)))


if __name__ == "__main__":
    main()
