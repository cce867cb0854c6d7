"""Waypoints a plan does not reach, and why.

A waypoint is reached when the robot comes to rest within the mission's tolerance of it
(``planner.tolerance``, else ``expect: max_final_error``, else :data:`TOLERANCE` for a mission
that asks for pinpoint landing with ``aim: compensate``; a mission that aims at its waypoints
and states no tolerance asks for no rest point and is not judged). When a plan's
hop onto a waypoint rests farther than that, ``hopmission plan`` says so on stderr, one line per
waypoint, and the JSON summary lists the same lines under ``warnings``: the waypoint, its line in
the mission file, the predicted and flown final errors, and the first reason that applies:

* the mission does not compensate the drift (``aim: waypoint``): the bounces carry the robot
  off the waypoint by their drift;
* the flight came to rest farther than its prediction (the chain forks under the guidance's
  landing accuracy: :mod:`hopmission.planner.decide.steady`), or the hop flew on its estimated
  state;
* the pinpoint search found no pair within the tolerance: the least predicted error of every
  (aim, γ_f) it tried, and the slope of the waypoint's patch and the direction it falls;
* with a fixed γ_f, that the angle is fixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TOLERANCE", "Unreached", "tolerance", "unreached"]

TOLERANCE = 0.3
"""The tolerance (m) of a mission that states none."""
_COMPASS = ("east", "north-east", "north", "north-west", "west", "south-west", "south",
            "south-east")


def tolerance(mission) -> float | None:
    """The distance (m) within which ``mission``'s robot must rest on a waypoint: the stated
    one, else :data:`TOLERANCE` where the mission asks for pinpoint landing
    (``aim: compensate``); None for a mission that aims at its waypoints and states none (it
    asks for no rest point)."""
    t = mission.planner.tolerance
    if t is None and mission.expect is not None:
        t = mission.expect.max_final_error
    if t is None:
        return TOLERANCE if mission.planner.aim == "compensate" else None
    return float(t)


@dataclass(frozen=True)
class Unreached:
    """A waypoint a plan's hop rests farther from than the tolerance.

    Attributes
    ----------
    waypoint : int
        Index of the waypoint in the mission file.
    where : str
        ``file:line: waypoints[k]`` of it.
    label, variant : str or None
        The waypoint's label and the run's.
    hop : int
        The hop onto it.
    predicted, flown, tol : float
        Predicted and flown final errors and the tolerance (m).
    reason : str
        Why, in a phrase.
    """

    waypoint: int
    where: str
    label: str | None
    variant: str | None
    hop: int
    predicted: float
    flown: float
    tol: float
    reason: str

    def text(self) -> str:
        """The warning line."""
        name = f"W{self.waypoint}" + (f" ({self.label})" if self.label else "")
        run = "" if self.variant is None else f"[{self.variant}] "
        return (f"{self.where}: {run}{name} not reached: hop {self.hop} rests "
                f"{self.flown:.2f} m from it (predicted {self.predicted:.2f} m, tolerance "
                f"{self.tol:.2f} m): {self.reason}")


def _falls_toward(terrain, x, y, h=0.5):
    """``(slope °, compass direction downhill)`` of the terrain at ``(x, y)``."""
    zx = (float(terrain.height(x + h, y)) - float(terrain.height(x - h, y))) / (2 * h)
    zy = (float(terrain.height(x, y + h)) - float(terrain.height(x, y - h))) / (2 * h)
    if not (math.isfinite(zx) and math.isfinite(zy)) or math.hypot(zx, zy) < 1e-9:
        return 0.0, None
    a = math.degrees(math.atan2(-zy, -zx)) % 360.0
    return math.degrees(math.atan(math.hypot(zx, zy))), _COMPASS[int((a + 22.5) // 45) % 8]


def _reason(mission, h):
    """Why hop ``h`` rests off its waypoint (see the module docstring)."""
    c = h.choice
    pred, flown = c.predicted_final_error, h.final_error
    if mission.planner.aim == "waypoint":
        return (f"planner.aim: waypoint lands on the waypoint and the bounces carry the robot "
                f"{c.predicted_drift:.2f} m (aim: compensate moves the aim to cancel the "
                "drift)")
    if h.navigation is not None and flown > pred + max(0.05, 0.1 * pred):
        return "the hop flew on its estimated state, which the prediction does not hold"
    if flown > pred + max(0.05, 0.1 * pred):
        spread = c.predicted_final_error_spread
        return ("the flight came to rest farther than predicted: the bounce chain forks "
                "under the guidance's landing accuracy"
                + (f" (spread {spread:.2f} m)" if math.isfinite(spread) else ""))
    parts = []
    if c.search is not None:
        errs = [e.error for e in c.search.evaluated if math.isfinite(e.error)]
        if errs:
            what = "quantile" if c.objective == "robust" else "predicted error"
            parts.append(f"every (aim, γ_f) pair the search tried settles ≥ {min(errs):.2f} m "
                         f"away (least {what})")
    slope, toward = _falls_toward(mission.terrain, float(h.target[0]), float(h.target[1]))
    if toward is not None:
        parts.append(f"the waypoint's patch slopes {slope:.0f}° toward the {toward}")
    if c.mode == "fixed":
        parts.append(f"γ_f is fixed at {math.degrees(c.gamma_f):.1f}°")
    return "; ".join(parts) or "no pair within the tolerance"


def unreached(result) -> list[Unreached]:
    """Every waypoint a run of ``result`` rests farther from than its tolerance, in run and
    hop order (the last hop onto each waypoint, a correction included, judges it)."""
    out = []
    for run in result.runs:
        m = run.mission
        tol = tolerance(m)
        if tol is None:
            continue
        last = {}
        for h in run.hops:
            if h.kind in ("waypoint", "correction"):
                last[h.waypoint] = h
        for k, h in sorted(last.items()):
            if not (h.final_error > tol):
                continue
            w = m.waypoints[k]
            out.append(Unreached(
                waypoint=k, where=m.where(f"waypoints[{k}]"), label=w.label, variant=run.label,
                hop=h.index, predicted=float(h.choice.predicted_final_error),
                flown=float(h.final_error), tol=tol, reason=_reason(m, h)))
    return out

