"""The ``expect:`` thresholds of a mission: each key, the per-hop figure it bounds, its unit.

:data:`THRESHOLDS` is the one list of them: the mission schema reads its keys
(:mod:`hopmission.planner.mission`), a campaign counts the runs meeting them
(:mod:`hopmission.planner.execute.campaign`) and the pytest plugin checks the hops of a planned
mission against them (:mod:`hopmission.planner.io.pytest_plugin`). Adding a threshold is one row.

Pure Python (no numpy): the pytest plugin imports it in every pytest run of the environment.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Threshold", "THRESHOLDS", "EXPECT_KEYS"]


@dataclass(frozen=True)
class Threshold:
    """One ``expect:`` key: ``figure <= limit`` on every hop.

    Attributes
    ----------
    key : str
        The ``expect:`` key, e.g. ``"max_final_error"``.
    figure : str
        Name of the figure in failure lines (``hop[2].final_error 0.84 > 0.5``).
    column : str
        The per-hop figure it bounds (:data:`hopmission.planner.execute.results.HOP_FIGURES`).
    unit : str
        Unit of the limit, as written in the mission file.
    absolute : bool
        Bound ``|column|`` (a signed error).
    integer : bool
        The limit and the figure are counts.
    doc : str
        What the limit bounds, with its unit, for the documentation's key table.
    """

    key: str
    figure: str
    column: str
    unit: str
    absolute: bool = False
    integer: bool = False
    doc: str = ""

    def measure(self, figures):
        """The bounded value of a hop, from its per-hop figures (a mapping by column)."""
        v = figures[self.column]
        if self.integer:
            return int(v)
        v = float(v)
        return abs(v) if self.absolute else v


THRESHOLDS = (
    Threshold("max_final_error", "final_error", "final_error", "m",
              doc="m, horizontal settle − target"),
    Threshold("max_miss", "miss", "miss", "m", doc="m, landing − aim"),
    Threshold("max_drift", "drift", "drift", "m", doc="m, horizontal settle − landing"),
    Threshold("max_impact_angle_error", "impact_angle_error", "impact_angle_error_deg",
              "degrees", absolute=True, doc="degrees, |flown − commanded impact angle|"),
    Threshold("max_control_effort", "control_effort", "control_effort", "m²/s³",
              doc="½∫|u|²dt, m²/s³"),
    Threshold("max_bounces", "bounces", "bounces", "count", integer=True,
              doc="bounces after the landing"),
)
"""Every ``expect:`` threshold, in the order of the mission file's documentation."""

EXPECT_KEYS = tuple(t.key for t in THRESHOLDS)
"""The keys allowed under ``expect:``."""
