"""Re-deciding a hop from where the robot rests, for every run of a campaign at once.

A campaign's runs do not start a hop where the nominal plan did: the previous hop's errors left
each at rest somewhere in its settle region. ``planner.replan: true`` re-decides each run's hop
from there -- from where the robot *believes* it rests (its navigation estimate with
``navigation:``, else the truth). A full choice
(:func:`hopmission.planner.decide.choose.choose_impact_angle`) per run and hop costs hundreds of
flights, so the re-decision is a *policy* around the nominal choice, computed for all runs in
one vectorised pass:

1. The hop keeps its nominal impact angle ``γ_f``, launch speed, hop plane and pre-launch plan
   (the in-plane path, shifted to the run's aim: :class:`hopmission.guidance.laws.base.Moves`):
   the choice of ``γ_f`` is made for the landing patch, which the runs share, and the guidance
   brings a run that starts beside the plane into it. The plane is not turned toward each
   run's start: the nominal choice (robust, or through a via site) weighed the landing
   heading of the nominal plane.
2. The run launches toward its own aim from where it believes it is.
3. With ``planner.aim: compensate`` the aim moves so that the settle point predicted from the
   run's own landing state (its speed from its own start's height) falls where the nominal
   choice's did, ``S``: ``a + D(a) = S`` by fixed-point iteration (as the nominal
   compensation, :mod:`hopmission.planner.decide.choose`), the landing velocity ``√(V₀² − 2gΔz)``
   along ``(γ_f, ψ)`` (:func:`hopmission.planner.world.bounce.impact_velocity`, on arrays), the
   chains of every run at once (:func:`hopmission.planner.world.bounce.settle_many`). ``S`` is the
   waypoint itself for a nominal choice; a robust choice may put it beside the waypoint, where
   the quantile of the dispersed outcomes is least, and that is kept. The best of
   :data:`ITERATIONS` iterates is kept; an aim whose predicted chain fails, or that would move
   farther than :data:`MAX_SHIFT` of the hop's length from the nominal aim, is not taken, and
   a run starting farther than :data:`MAX_OFFSET` of the hop's length from the nominal start
   keeps the nominal aim: there its landing speed and heading leave what the nominal choice
   weighed (a short approach hop from a via site's scatter), and the nominal chain's
   prediction is no guide.

The plan is then flown moved rigidly for each run (shifted to the run's aim): eq. (1) does not
change under such a move, so the moved plan is the minimum-effort plan of the moved hop, and the
guidance absorbs the remaining difference between the run's start and the moved plan's (along
the track, and in height). How close this comes to a full choice from the same start, and what
turning the plane or re-aiming far runs did, is measured in bench/ (``bench_closed_loop``).

A correction hop (``planner.max_corrections``) toward a waypoint is chosen in full
(:func:`correction_choice`), once per cell of a polar grid around the waypoint (rings
:data:`RING_RATIO` apart, :data:`SECTORS` sectors), from the cell's centre; every run whose
believed rest falls in the cell then flies that choice re-decided from its own start (above). A
run's correction depends on its own state alone (its cell), so a campaign's result does not
depend on how its runs are chunked, and ``plan --seed`` replays a corrected run exactly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hopmission.guidance.laws.base import Moves

from ..world.bounce import settle_many

__all__ = ["ITERATIONS", "MAX_OFFSET", "MAX_SHIFT", "RING_RATIO", "SECTORS", "Redecision",
           "redecide",
           "correction_cell", "cell_centre", "correction_choice"]

ITERATIONS = 3
"""Fixed-point iterations of the re-aim (each one chain per run)."""
MAX_OFFSET = 0.05
"""The aim is re-decided only for a run starting within this fraction of the hop's length of
the nominal start."""
MAX_SHIFT = 0.25
"""A re-aim moves the aim at most this fraction of the hop's horizontal length."""
RING_RATIO = 1.25
"""Ratio of the radii of successive rings of the correction grid."""
SECTORS = 24
"""Sectors of the correction grid (15° each)."""
_R0 = 0.01
"""Inner radius of the first ring of the correction grid (m)."""


@dataclass(frozen=True, eq=False)
class Redecision:
    """The re-decided hop of each run.

    Attributes
    ----------
    moves : Moves
        Each run's move of the nominal hop (a shift to its aim; no turn).
    aim : ndarray, shape (n, 3)
        Each run's aim (m).
    heading : ndarray, shape (n,)
        Each run's launch heading (rad): from its believed start toward its aim.
    predicted_error : ndarray, shape (n,)
        Predicted horizontal distance of each run's settle point to the target (m), nan where
        the prediction failed.
    """

    moves: Moves
    aim: np.ndarray
    heading: np.ndarray
    predicted_error: np.ndarray


def _bearing(a, b):
    return np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0])


def redecide(believed, *, start, aim, target, gamma_f, speed, g, terrain, bounce,
             compensate=True, offset=None, max_offset=None, label="hop") -> Redecision:
    """Re-decide one hop for ``n`` runs resting at ``believed`` (see the module).

    Parameters
    ----------
    believed : ndarray, shape (n, 3)
        Where each run believes it rests (m).
    start, aim : ndarray, shape (3,)
        The nominal hop's start and aim (m).
    target : ndarray, shape (3,)
        Where the re-decided hop's predicted settle point must fall: the nominal choice's
        predicted settle point (m).
    gamma_f : float
        The hop's impact flight-path angle (rad).
    speed : float
        The hop's launch speed (m/s).
    g : float
        Gravity (m/s²).
    terrain : hopmission.planner.world.terrain.Terrain
        The map the chains are predicted on.
    bounce : hopmission.planner.world.bounce.BounceSettings
        The bounce rule of the chains.
    compensate : bool, optional
        Move the aim to put the predicted settle point on the target (``aim: compensate``);
        else the aim stays the nominal one.
    offset : ndarray, shape (n,), optional
        The known error of the map under each run (m): the true ground is the map raised by
        it around the run's landing (a correction lands on the ground the run rests on,
        ``believed z − map height`` there). Default 0.
    max_offset : float, optional
        The aim is re-decided only for runs starting within this fraction of the hop's length
        of ``start`` (default :data:`MAX_OFFSET`).
    label : str, optional
        Names the hop in the chains' messages.

    Returns
    -------
    Redecision
    """
    b = np.atleast_2d(np.asarray(believed, dtype=float))
    n = b.shape[0]
    aim = np.asarray(aim, float)
    start = np.asarray(start, float)
    target = np.asarray(target, float)
    psi0 = math.atan2(aim[1] - start[1], aim[0] - start[0])
    length = math.hypot(aim[0] - start[0], aim[1] - start[1])
    height = terrain.height
    raise_ = np.zeros(n) if offset is None else np.asarray(offset, float)
    lift = np.stack([np.zeros(n), np.zeros(n), raise_], axis=1)
    psi = np.full(n, psi0)  # the nominal plane (see the module)
    c, s_f = math.cos(gamma_f), math.sin(gamma_f)

    def predict(a):
        """Predicted settle points (n, 3) of landings at ``a`` (on the true ground) from
        ``b``, nan where failed: the speed from energy (thrust is lateral), the direction
        ``(γ_f, ψ)`` (:func:`~hopmission.planner.world.bounce.impact_velocity`, on arrays)."""
        v2 = speed * speed - 2.0 * g * (a[:, 2] - b[:, 2])
        ok = v2 > 0.0
        v = np.sqrt(np.where(ok, v2, 0.0))
        vl = np.stack([v * c * np.cos(psi), v * c * np.sin(psi), v * s_f], axis=1)
        vl[~ok] = (0.0, 0.0, -1.0)
        sb = settle_many(terrain, a - lift, vl, g, bounce, label=label, heading=psi)
        return np.where((sb.ok & ok)[:, None], sb.settle, np.nan)

    def error(settled):
        e = np.hypot(settled[:, 0] - target[0], settled[:, 1] - target[1])
        return np.where(np.isfinite(e), e, np.inf)

    best = np.tile(aim, (n, 1)) + lift  # the nominal aim, on the ground the run lands on
    s = predict(best)
    best_err = error(s)
    # the re-aim's prediction holds near the nominal start: farther, the landing speed and
    # heading leave what the nominal choice weighed, and the aim stays
    near = np.hypot(b[:, 0] - start[0], b[:, 1] - start[1]) <= (
        MAX_OFFSET if max_offset is None else max_offset) * length
    if compensate and n:
        a = best.copy()
        for _ in range(ITERATIONS):
            a = a.copy()
            a[:, :2] += np.where(np.isfinite(s[:, :2]), target[:2] - s[:, :2], 0.0)
            a[:, 2] = height(a[:, 0], a[:, 1]) + raise_
            keep = (np.hypot(a[:, 0] - aim[0], a[:, 1] - aim[1]) > MAX_SHIFT * length) \
                | ~near | ~np.isfinite(a[:, 2])
            a[keep] = best[keep]
            s = predict(a)
            err = error(s)
            better = err < best_err
            best[better], best_err[better] = a[better], err[better]
    return Redecision(moves=Moves(np.zeros(n), best - aim), aim=best,
                      heading=_bearing(b, best),
                      predicted_error=np.where(np.isfinite(best_err), best_err, np.nan))


def correction_cell(believed, waypoint):
    """The cell ``(ring, sector)`` of the correction grid around ``waypoint`` (3,) that each
    believed rest (n, 3) falls in: integer arrays (n,), (n,)."""
    b = np.atleast_2d(np.asarray(believed, float))
    d = b[:, :2] - np.asarray(waypoint, float)[:2]
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), _R0)
    ring = np.floor(np.log(r / _R0) / math.log(RING_RATIO)).astype(np.int64)
    th = np.remainder(np.arctan2(d[:, 1], d[:, 0]), 2.0 * math.pi)
    sector = np.minimum((th / (2.0 * math.pi / SECTORS)).astype(np.int64), SECTORS - 1)
    return ring, sector


def cell_centre(ring, sector, waypoint, terrain):
    """The centre of cell ``(ring, sector)`` around ``waypoint``, on the terrain (3,) (m)."""
    r = _R0 * RING_RATIO ** (int(ring) + 0.5)
    th = (int(sector) + 0.5) * 2.0 * math.pi / SECTORS
    w = np.asarray(waypoint, float)
    x, y = w[0] + r * math.cos(th), w[1] + r * math.sin(th)
    z = float(terrain.height(np.array([x]), np.array([y]))[0])
    return np.array([x, y, z])


def correction_choice(mission, start, waypoint, label):
    """The full choice of a correction hop from ``start`` to ``waypoint`` (3,): the pinpoint
    search (``aim: compensate``, whatever the mission's ``planner.aim``: a correction is flown
    to rest within the tolerance, and aimed at the waypoint it would drift off again by the
    same bounces) with the nominal objective (a correction is a short hop onto the waypoint's
    own patch).

    Raises
    ------
    InfeasibleHop
        The hop cannot be planned.
    """
    from .choose import choose_impact_angle

    m = dataclasses.replace(mission, planner=dataclasses.replace(
        mission.planner, objective="nominal", approach="direct", aim="compensate"))
    return choose_impact_angle(m, start, waypoint, label=label)
