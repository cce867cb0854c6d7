"""The plan's flight: the scalar integrator against the batched one with a batch of one run.

    .venv/bin/python -m bench.bench_flight_path              # markdown on stdout
    .venv/bin/python -m bench.bench_flight_path --repeat 3

Every example (``missions/*.yaml``, ``missions/examples/*.yaml``) is planned as a fresh
process, ``hopmission plan MISSION --no-record --json -q --workers 1``, twice:

``scalar``
    As shipped: each hop's flight (and its nominal twin) by
    :func:`hopmission.guidance.flight.fly`, the scalar Dormand-Prince driver.
``batch of one``
    The same process with that call replaced by :func:`hopmission.guidance.batch.fly_batch`
    on one run (``Runs`` of shape (1, 3), the mission's terrain heights on arrays,
    ``record=True`` for the flight's history), i.e. what the plan would cost if the scalar
    flight were dropped for the batched pipeline.

Each figure is the median wall time of ``--repeat`` processes; ``same choices`` compares the
two plans' aims and commanded impact angles (the two integrators step alike but not to the last
bit). The total decides whether the scalar flight is worth keeping: the batched pipeline is
accepted for the plan when the batch of one costs at most 10 % more in total.
"""

from __future__ import annotations

import argparse
import os
import sys

from bench.bench_plan import ROOT, examples, same_choices, timed_json

LIMIT = 0.10
"""The batch of one may cost at most this share more than the scalar flight, in total."""

BATCH_OF_ONE = """\
import sys
import hopmission.planner.execute.run as run
from hopmission.guidance.batch import Runs, fly_batch
from hopmission.guidance.flight import Surface

_terrain = []
_original_fly_one_leg = run._fly


def _fly_remembering_the_terrain(m, *args):
    _terrain[:] = [m.terrain]
    return _original_fly_one_leg(m, *args)


def _fly_as_a_batch_of_one(law, r0, v0, surface, *, thruster=None, solver=None):
    batch = fly_batch(law, Runs(r0[None], v0[None]),
                      Surface(surface.g, surface.ground, _terrain[0].height),
                      thruster=thruster, solver=solver, record=True)
    return batch.flights[0]


run._fly = _fly_remembering_the_terrain
run.fly = _fly_as_a_batch_of_one
import hopmission.planner.io.cli as cli
sys.argv[0] = "hopmission"
raise SystemExit(cli.main())
"""


def plan(mission, batch_of_one, repeat):
    """Median wall time (s) of ``repeat`` plan processes and the last JSON summary."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    head = [sys.executable, "-c", BATCH_OF_ONE] if batch_of_one else [sys.executable, "-m",
                                                                        "hopmission"]
    cmd = [*head, "plan", str(mission), "--no-record", "--json", "-q", "--workers", "1"]
    return timed_json(cmd, ROOT, env, repeat)


def measure(repeat=1):
    """``[(example, scalar s, batch-of-one s, same choices)]``, the two measured alternately."""
    rows = []
    for path in examples():
        scalar, a = plan(path, False, repeat)
        one, b = plan(path, True, repeat)
        rows.append((path.stem, scalar, one, same_choices(a, b, tol=1e-6)))
    return rows


def sections(quick=False, repeat=None):
    repeat = repeat if repeat is not None else (1 if quick else 3)
    rows = measure(repeat)
    out = [f"Every example, `hopmission plan M --no-record --json -q --workers 1`, whole process, "
           f"median of {repeat}: the plan's flights by the scalar integrator (as shipped) and "
           "by the batched one on a batch of one run.", "",
           "| example | scalar s | batch of one s | ratio | same choices |",
           "|---|---:|---:|---:|---|"]
    for name, s, b, same in rows:
        out.append(f"| {name} | {s:.2f} | {b:.2f} | {b / s:.2f} | {'yes' if same else 'no'} |")
    total_s, total_b = sum(r[1] for r in rows), sum(r[2] for r in rows)
    out.append(f"| **total** | **{total_s:.2f}** | **{total_b:.2f}** | "
               f"**{total_b / total_s:.2f}** | |")
    verdict = ("within" if total_b <= (1 + LIMIT) * total_s else "beyond")
    out += ["", f"The batch of one costs {100 * (total_b / total_s - 1):+.0f} % in total, "
            f"{verdict} the {100 * LIMIT:.0f} % the batched pipeline is allowed for the plan."]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print("\n".join(sections(repeat=args.repeat)))


if __name__ == "__main__":
    main()
