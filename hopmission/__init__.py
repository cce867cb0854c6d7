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

__version__ = "0.2.0"

#: public name -> (module, attribute); resolved lazily by :func:`__getattr__`.
_API = {
    "load_mission": ("hopmission.planner.mission", "load_mission"),
    "run_mission": ("hopmission.planner.run", "run_mission"),
    "write_recording": ("hopmission.planner.record", "write_recording"),
    "read_summary": ("hopmission.planner.inspect", "read_summary"),
    "run_campaign": ("hopmission.planner.campaign", "run_campaign"),
    "list_examples": ("hopmission.bundled", "list_examples"),
    "copy_examples": ("hopmission.bundled", "copy_examples"),
    "MissionError": ("hopmission.planner.errors", "MissionError"),
    "InfeasibleHop": ("hopmission.guidance.errors", "InfeasibleHop"),
}

__all__ = ["__version__", *_API]


def __getattr__(name):
    try:
        module, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'hopmission' has no attribute {name!r}") from None
    import importlib

    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))
