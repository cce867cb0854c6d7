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

import os as _os
import sys as _sys

#: The subpackages that live in the repository's top-level folders (see pyproject.toml).
_CHECKOUT = {"hopmission.guidance": "guidance", "hopmission.planner": "planner",
             "hopmission.examples": "missions"}


class _CheckoutFinder:
    """Finds ``hopmission.guidance``, ``.planner`` and ``.examples`` in a source checkout.

    An installed ``hopmission`` holds its subpackages; the repository's own ``hopmission/``
    folder does not (they stay in the top-level ``guidance/``, ``planner/`` and ``missions/``).
    Python started in a clone's root finds that folder before any installed copy, so it must
    resolve them too: this finder, added only when this package is such a folder, maps each to
    its folder, as the editable install's finder does.
    """

    def __init__(self, root):
        self.root = root

    def find_spec(self, name, path=None, target=None):
        folder = _CHECKOUT.get(name)
        if folder is None:
            return None
        import importlib.util

        where = _os.path.join(self.root, folder)
        return importlib.util.spec_from_file_location(
            name, _os.path.join(where, "__init__.py"), submodule_search_locations=[where])


def _install_checkout_finder():
    here = _os.path.dirname(_os.path.abspath(__file__))
    root = _os.path.dirname(here)
    if _os.path.isdir(_os.path.join(here, "guidance")):
        return  # an installed copy: its subpackages are inside it
    if not all(_os.path.isfile(_os.path.join(root, f, "__init__.py")) for f in _CHECKOUT.values()):
        return
    if not any(isinstance(f, _CheckoutFinder) for f in _sys.meta_path):
        _sys.meta_path.append(_CheckoutFinder(root))


_install_checkout_finder()

from hopmission.guidance.lazy import lazy_names  # noqa: E402 -- found by the finder above

__version__ = "0.2.0"

#: public name -> the module it is imported from, on first use.
_API = {
    "load_mission": "hopmission.planner.mission",
    "run_mission": "hopmission.planner.execute.run",
    "write_recording": "hopmission.planner.io.record",
    "read_summary": "hopmission.planner.io.inspect",
    "run_campaign": "hopmission.planner.execute.campaign",
    "list_examples": "hopmission.bundled",
    "copy_examples": "hopmission.bundled",
    "MissionError": "hopmission.planner.errors",
    "InfeasibleHop": "hopmission.guidance.errors",
}

__all__ = ["__version__", *_API]


__getattr__, __dir__ = lazy_names(__name__, _API, globals())
