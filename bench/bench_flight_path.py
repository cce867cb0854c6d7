"""The plan's flight: the batched integrator on a batch of one run against the scalar one.

    .venv/bin/python -m bench.bench_flight_path              # markdown on stdout
    .venv/bin/python -m bench.bench_flight_path --repeat 3

Every example (``missions/*.yaml``, ``missions/examples/*.yaml``) is planned as a fresh
process, ``hopmission plan MISSION --no-record --json -q --workers 1``, twice:

``batch of one``
    As shipped: each hop's flight (and its nominal twin) through the hop pipeline,
    :func:`hopmission.planner.world.hops.fly_rows` on one row with ``record=True``
    (:func:`hopmission.guidance.batch.fly_batch`, the batched Dormand-Prince driver).
``scalar``
    The same process with that call replaced, for the un-navigated one-row flights, by
    :func:`hopmission.guidance.flight.fly`, the scalar driver, with the same bounds; i.e. what
    the plan would save by keeping a scalar flight of its own.

Each figure is the median wall time of ``--repeat`` processes; ``same choices`` compares the
two plans' aims and commanded impact angles (the two integrators step alike but not to the last
bit). The total decides whether the plan may fly through the batched pipeline: it is accepted
when the batch of one costs at most 10 % more in total.
"""

from __future__ import annotations

import argparse
import os
import sys

from bench.bench_plan import ROOT, examples, same_choices, timed_json

LIMIT = 0.10
"""The batch of one may cost at most this share more than the scalar flight, in total."""

SCALAR = """\
import sys
import numpy as np
import hopmission.planner.execute.run as run
from hopmission.guidance.batch import LANDED, TIMEOUT
from hopmission.guidance.flight import MAX_FLIGHT_STEPS, Solver, Surface, Thruster, fly

_pipeline = run.fly_rows


class _One:
    def __init__(self, f):
        self.flights = (f,)
        self.status = np.array([LANDED if f.landed else TIMEOUT])
        self.landing_position = f.landing_position[None]
        self.landing_velocity = f.landing_velocity[None]


def _fly_scalar(law, launches, world, vehicle, *, record=False, reference=False):
    if vehicle.navigation is not None or len(launches.start) != 1 or not record:
        return _pipeline(law, launches, world, vehicle, record=record, reference=reference)
    t_max, max_step = launches.bounds
    return _One(fly(law, launches.start[0], launches.velocity[0],
                    Surface(world.g, world.terrain.ground()),
                    thruster=Thruster(vehicle.max_lateral_accel, vehicle.thruster_elevation),
                    solver=Solver(t_max=t_max, max_step=max_step, max_steps=MAX_FLIGHT_STEPS)))


run.fly_rows = _fly_scalar
import hopmission.planner.io.cli as cli
sys.argv[0] = "hopmission"
raise SystemExit(cli.main())
"""


def plan(mission, batch_of_one, repeat):
    """Median wall time (s) of ``repeat`` plan processes and the last JSON summary."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    head = [sys.executable, "-m", "hopmission"] if batch_of_one else [sys.executable, "-c",
                                                                        SCALAR]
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
           f"median of {repeat}: the plan's flights by the batched integrator on a batch of one "
           "run (as shipped) and by the scalar one.", "",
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
