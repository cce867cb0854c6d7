"""Exceptions raised by the planner package.

A small family on :class:`ValueError`, so callers that only know built-ins still catch them:

* :class:`MissionError` -- bad mission or terrain input; the message starts with the field,
  e.g. ``"terrain.points: collinear ..."`` or ``"terrain.stations[3]: ..."``.
* :class:`FieldError` -- a :class:`MissionError` raised by domain code (terrain, bounce, ...)
  that carries the offending field *as data* (``field``, relative to the object being built,
  and ``reason``); the mission layer prefixes the section and adds the file and YAML line.
* :class:`InfeasibleHop` -- a hop that cannot be flown (re-exported from
  :mod:`hopmission.guidance.errors`).
* :class:`TerrainExit` -- a bounce chain or arc that leaves the terrain's covered area.
"""

from __future__ import annotations

from hopmission.guidance.errors import InfeasibleHop

__all__ = ["MissionError", "FieldError", "InfeasibleHop", "TerrainExit"]


class MissionError(ValueError):
    """Bad mission or terrain input; the message starts with the name of the field."""


class FieldError(MissionError):
    """Bad input to a domain object, naming the field as data.

    Parameters
    ----------
    field : str
        The field's path relative to the object being built, e.g. ``"points[3]"`` or
        ``"restitution"`` for a terrain; the mission layer turns it into ``terrain.points[3]``
        and finds its line in the YAML file.
    reason : str
        What is wrong, one line, e.g. ``"must be finite, got nan"``.
    """

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class TerrainExit(InfeasibleHop):
    """A bounce chain or ballistic arc that leaves the terrain's horizontal extent.

    The message names the hop and the bounce, and where the arc crosses the terrain's edge,
    e.g. ``"hop 2: bounce 3 leaves the terrain at x=512.300, y=80.000"``.
    """
