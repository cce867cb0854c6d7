"""The paper's four cases (section 5) from the example missions, under both bounce models.

    .venv/bin/python -m bench.paper_cases      # markdown table on stdout

Each case is flown end to end (guidance, landing, bounce chain) from its mission file in
``missions/``; the second model is the same mission with ``bounce.model`` switched.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from hopmission.planner.execute.run import run_mission
from hopmission.planner.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]

def with_model(m, model):
    def swap(x):
        return dataclasses.replace(x, bounce=dataclasses.replace(x.bounce, model=model))

    v = tuple(dataclasses.replace(var, mission=swap(var.mission)) for var in m.variants)
    return dataclasses.replace(swap(m), variants=v)


def sections():
    """Markdown lines of the table, for ``bench/run.py`` (RESULTS.md)."""
    out = ["| case | curve | model | γ_f flown ° | first bounce ° | bounces | drift m | "
           "direction | effort m²/s³ |",
           "|---|---|---|---:|---:|---:|---:|---|---:|"]
    for k in (1, 2, 3, 4):
        m = load_mission(ROOT / "missions" / f"paper-case-{k}.yaml")
        for model in ("specular", "seed"):
            r = run_mission(with_model(m, model))
            for run in r.runs:
                (h,) = run.hops
                e = h.flight.landing_position - h.start
                heading = e[:2] / np.linalg.norm(e[:2])
                v = h.bounces.v_out[0]
                first = math.degrees(math.atan2(v[2], float(v[:2] @ heading)))
                d = (h.settle - h.flight.landing_position)[:2] @ heading
                direction = "-" if h.drift < 0.01 else ("forward" if d > 0 else "back")
                out.append(f"| {k} | {run.label} | {model} | "
                           f"{math.degrees(h.flight.impact_angle):.2f} | {first:.1f} | "
                           f"{h.bounces.bounces} | {h.drift:.2f} | {direction} | "
                           f"{h.flight.control_effort:.2f} |")
    return out


def main():
    print("\n".join(sections()))


if __name__ == "__main__":
    main()
