"""hopmission: mission planning for thruster-assisted planetary hopping robots.

The public Python interface. Everything a script needs is here; the layers underneath are
:mod:`hopmission.guidance` (one hop in the air: pure numerics in SI units and radians) and
:mod:`hopmission.planner` (terrain, bounce, missions, choice of the landing, campaigns,
recordings).

Examples
--------
>>> import hopmission
>>> mission = hopmission.load_mission("missions/paper-case-1.yaml")      # doctest: +SKIP
>>> result = hopmission.run_mission(mission)                             # doctest: +SKIP
>>> [round(h.final_error, 3) for h in result.runs[0].hops]               # doctest: +SKIP
[0.002]
>>> hopmission.write_recording(result, "case-1.rrd")                     # doctest: +SKIP
>>> hopmission.read_summary("case-1.rrd")["hops"][0]["final_error"]      # doctest: +SKIP
>>> hopmission.copy_examples("my-missions")  # the bundled missions   # doctest: +SKIP

The functions are imported on first use, so ``import hopmission`` stays cheap (no scipy,
no rerun until a function that needs them is called).
"""

from __future__ import annotations

from hopmission.guidance.lazy import lazy_names

__version__ = "0.2.0"

#: public name -> the module it is imported from, on first use.
_API = {
    "load_mission": "hopmission.planner.mission",
    "run_mission": "hopmission.planner.run",
    "write_recording": "hopmission.planner.record",
    "read_summary": "hopmission.planner.inspect",
    "run_campaign": "hopmission.planner.campaign",
    "list_examples": "hopmission.bundled",
    "copy_examples": "hopmission.bundled",
    "MissionError": "hopmission.planner.errors",
    "InfeasibleHop": "hopmission.guidance.errors",
}

__all__ = ["__version__", *_API]


__getattr__, __dir__ = lazy_names(__name__, _API, globals())
