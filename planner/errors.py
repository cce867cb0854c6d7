"""Exceptions raised by the planner package.

A small family on :class:`ValueError`, so callers that only know built-ins still catch them:

* :class:`MissionError` -- bad mission or terrain input; the message starts with the field,
  e.g. ``"terrain.points: collinear ..."`` or ``"terrain.stations[3]: ..."``.
* :class:`InfeasibleHop` -- a hop that cannot be flown (re-exported from
  :mod:`hopmission.guidance.errors`).
* :class:`TerrainExit` -- a bounce chain or arc that leaves the terrain's covered area.
"""

from __future__ import annotations

from hopmission.guidance.errors import InfeasibleHop

__all__ = ["MissionError", "InfeasibleHop", "TerrainExit"]


class MissionError(ValueError):
    """Bad mission or terrain input; the message starts with the name of the field."""


class TerrainExit(InfeasibleHop):
    """A bounce chain or ballistic arc that leaves the terrain's horizontal extent.

    The message names the hop and the bounce, and where the arc crosses the terrain's edge,
    e.g. ``"hop 2: bounce 3 leaves the terrain at x=512.300, y=80.000"``.
    """
