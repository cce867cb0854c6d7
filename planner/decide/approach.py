"""Approach hops: a short last hop onto a waypoint whose direct hop would settle widely.

Under the mission's ``dispersions:`` the settle points of a hop spread mostly through its
bounces: a rebound carries the robot about ``(μ v)² / g`` with ``v`` the landing speed, and a
restitution error ``σ_μ`` stretches every rebound by ``2 σ_μ / μ`` of itself. The planar
guidance chooses the impact angle but not the heading, which is the bearing from the start to
the aim. Where the landing patch falls away along or across that bearing, no impact angle makes
the first rebound vertical, every rebound leans downhill, and the robust choice of (aim,
``γ_f``) cannot take the spread out: it stays metres wide whatever the pair.

Two things take it out: a shorter last hop (for a ballistic launch ``v² ∝`` the hop's length,
so the rebounds shrink with it) that arrives *climbing* the patch, from the side it falls
toward, where an impact angle near ``-(90° - 2β)`` on a slope ``β`` sends the first rebound
straight up. With ``planner.approach: auto`` (robust mode), a waypoint whose direct hop's
predicted quantile exceeds :data:`APPROACH_ABOVE` is tried through via sites at
:data:`APPROACH_SHARES` of the direct hop's length from it, each at the bearings
:data:`APPROACH_BEARINGS` around the downhill direction of its patch, in that order. Each
candidate is planned as the two hops it would be: the via hop with its own robust choice, whose
dispersed settle points (flown, with every launch error) start the last hop's, and the last
hop's outcomes *flown* from them with its law -- the via hop's spread makes some of those
starts metres off, and the last hop is launched at its planned speed, so a start too far for it
leaves the robot held up by its thrust instead of landing. A candidate is acceptable when at
most :data:`APPROACH_FAIL` of those outcomes fail to land, neither hop's outcomes put their
quantile on a cliff (:data:`APPROACH_CLIFF`), and its last hop predicts at most
:data:`APPROACH_GAIN` of the direct hop's quantile; the first one predicting at most
:data:`APPROACH_GOOD` of it is taken at once, else the best acceptable one. Quantiles are
compared with these thresholds and with each other at the planner's resolution
(:func:`~hopmission.planner.resolution.error_key`), and the sites lie on its lattice.

Without dispersions (the nominal objective) there is no spread to take out, but a waypoint can
still be out of reach of every direct pair -- a patch so steep along the hop that every chain
slides off it. There a waypoint whose direct hop's predicted final error exceeds the mission's
tolerance (:func:`hopmission.planner.reach.tolerance`) is tried through the same sites, each
planned as its two hops on their nominal predictions (the last hop from the via hop's
predicted settle point, which the flight holds), and the same shares of the direct hop's
error decide.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hopmission.guidance import InfeasibleHop

from ..reach import tolerance
from ..resolution import error_key, snap
from .choose import (
    ChoiceContext,
    HopToChoose,
    ImpactChoice,
    Spread,
    choose_impact_angle,
    objective,
)
from .robust import quantile

__all__ = [
    "Approach",
    "plan_approach",
    "start_ahead",
    "APPROACH_ABOVE",
    "APPROACH_GAIN",
    "APPROACH_GOOD",
    "APPROACH_SHARES",
    "APPROACH_FAIL",
    "APPROACH_CLIFF",
    "APPROACH_MIN",
    "APPROACH_BEARINGS",
]

APPROACH_ABOVE = 0.5
"""A waypoint is tried through a via site when its direct hop's predicted quantile of the
final error exceeds this (m)."""
APPROACH_GAIN = 0.5
"""The via site is kept when the last hop's predicted quantile is at most this share of the
direct hop's."""
APPROACH_GOOD = 0.25
"""A candidate predicting at most this share of the direct hop's quantile is taken without
trying the others."""
APPROACH_SHARES = (0.25, 0.4)
"""Distances of the via sites from the waypoint, as shares of the direct hop's length."""
APPROACH_CLIFF = 2.0
"""A candidate is refused when the settle points of its via hop or its last hop put the
quantile on a cliff: their ``planner.risk_quantile ± 0.02`` quantiles of the distance to the
hop's target differ by more than this factor (a far mode of a few per cent just past it), so the
predicted quantile would not be a stable prediction."""
APPROACH_FAIL = 0.0
"""A candidate is refused when more than this share of its last hop's flown outcomes do not
land: none of its 400 may fail."""
APPROACH_MIN = 2.0
"""The via sites are at least this far (m) from the waypoint."""
APPROACH_BEARINGS = (0.0, -30.0, 30.0)
"""Bearings of the via sites from the waypoint (degrees), about the direction its patch falls
toward (the last hop then climbs the patch); about the bearing back to the start on a level
patch."""


@dataclass(frozen=True, eq=False)
class Approach:
    """The via site chosen for a waypoint, with the evidence.

    Attributes
    ----------
    site : ndarray, shape (3,)
        The via site (m), on the terrain.
    via : ImpactChoice
        The via hop's choice (from the start to :attr:`site`).
    last : ImpactChoice
        The last hop's choice, planned from the via hop's predicted settle point with its
        dispersed settle points as the starts.
    direct_q : float
        The direct hop's predicted quantile of the final error (m), or with the nominal
        objective its predicted final error.
    candidates : tuple of (ndarray, float)
        The via sites tried, in order, with their last hop's predicted quantile (m; ``inf``
        where a hop of it cannot be flown or the candidate is refused).
    robust : bool
        Whether the hops were chosen on the robust objective (the figures are quantiles) or
        the nominal one (predicted final errors).
    """

    site: np.ndarray
    via: ImpactChoice
    last: ImpactChoice
    direct_q: float
    candidates: tuple
    robust: bool = True

    @property
    def q(self) -> float:
        """The last hop's predicted quantile of the final error (m), or with the nominal
        objective its predicted final error."""
        return float(self.last.predicted_final_error_q if self.robust
                     else self.last.predicted_final_error)


def _sites(m, start, target):
    """The candidate via sites in the order tried: ``(K, 3)``, on the terrain, acceptable for
    landing."""
    terrain = m.terrain
    W = np.asarray(target, float)
    d = math.hypot(W[0] - start[0], W[1] - start[1])
    r = np.maximum(np.asarray(APPROACH_SHARES) * d, APPROACH_MIN)
    r = r[r < 0.8 * d]  # a hop already this short has nothing to shorten
    n = np.asarray(terrain.normal_at(W[0], W[1]), float)
    if math.hypot(n[0], n[1]) > 1e-9:
        b0 = math.atan2(n[1], n[0])
    else:
        b0 = math.atan2(start[1] - W[1], start[0] - W[0])
    b = b0 + np.radians(APPROACH_BEARINGS)
    r, b = np.repeat(r, b.size), np.tile(b, r.size)
    # on the planner's lattice, so that every CPU tries the same sites
    x = np.array([snap(v, W[0]) for v in (W[0] + r * np.cos(b)).tolist()])
    y = np.array([snap(v, W[1]) for v in (W[1] + r * np.sin(b)).tolist()])
    z = np.asarray(terrain.height(x, y), float)
    ok = np.isfinite(z)
    ok[ok] = terrain.slope_at(x[ok], y[ok]) <= m.planner.max_landing_slope
    return np.column_stack([x, y, z])[ok]


def _cliff(choice, target):
    """Whether a hop's predicted quantile sits on a cliff of its outcomes (see
    :data:`APPROACH_CLIFF`): ``choice`` its robust choice, ``target`` where it should settle.
    A choice without dispersed outcomes (the search found no pair it could fly, and the hop
    fell back to aiming at the site) counts as one: its quantile is no prediction at all."""
    s = choice.settle_samples
    if s is None:  # no robust choice was made (no searched pair could be flown): no outcomes
        return True
    e = np.hypot(s[:, 0] - target[0], s[:, 1] - target[1])
    e = np.where(np.isfinite(e), e, np.inf)
    q = float(choice.risk_quantile)
    lo, hi = (float(quantile(e, p)) for p in (max(q - 0.02, 0.0), min(q + 0.02, 1.0)))
    return not (math.isfinite(hi) and error_key(hi) <= error_key(APPROACH_CLIFF * lo))


def start_ahead(context, hop):
    """Start the first via sites of ``hop``'s waypoint on the context's workers before its
    direct hop is chosen (:meth:`~hopmission.planner.decide.workers.Workers.ahead`), as
    :func:`plan_approach` would plan them in robust mode; None when nothing is started (one
    process, or the mission's objective is not robust). The direct hop's choice decides
    whether they are wanted: give the result to :func:`plan_approach`, which takes them or
    cancels them, and cancel it yourself when you do not call it."""
    m = context.mission
    pool = context.workers
    if pool is None or pool.n <= 1 or m.planner.aim != "compensate" or objective(m) != "robust":
        return None
    return pool.ahead(_try_site, m, _site_items(context, hop, robust=True))


def _site_items(context, hop, robust):
    """The via sites of ``hop``'s waypoint as the items :func:`_try_site` plans."""
    start = np.asarray(hop.start, float)
    site_hop = _SiteHop(dataclasses.replace(hop, start=start,
                                            target=np.asarray(hop.target, float)),
                        navigation=context.navigation, robust=robust)
    return [(site_hop, site) for site in _sites(context.mission, start, hop.target)]


def plan_approach(context, hop, direct, ahead=None):
    """The via site for the waypoint ``hop.target``, or None when the direct hop is kept.

    Parameters
    ----------
    context : hopmission.planner.decide.choose.ChoiceContext
        The mission run (``planner.approach: auto``); its workers plan the sites.
    hop : hopmission.planner.decide.choose.HopToChoose
        The direct hop: where it starts and the waypoint (m), the waypoint's own impact angle
        (for the last hop), the index the via hop would get (the last hop is the next), what
        the robot knows and where the dispersed runs start (for the via hop).
    direct : ImpactChoice
        The direct hop's choice (robust, or nominal: module docstring).
    ahead : hopmission.planner.decide.workers.Ahead or None, optional
        The sites :func:`start_ahead` started for this hop (taken when the direct hop's choice
        is robust and asks for an approach, else cancelled).

    Returns
    -------
    Approach or None
        None when the direct hop's quantile is within :data:`APPROACH_ABOVE`, not robust, or
        no via site predicts at most :data:`APPROACH_GAIN` of it. Its :attr:`Approach.last` is
        planned from the via hop's predicted settle point; the flown via hop settles there to
        about a millimetre.
    """
    m = context.mission
    robust = direct.objective == "robust"
    if robust:
        q0, above = float(direct.predicted_final_error_q), APPROACH_ABOVE
    else:
        q0, above = float(direct.predicted_final_error), tolerance(m)
    wanted = above is not None and error_key(q0) > error_key(above)
    if ahead is not None and not (wanted and robust):  # (started as robust trials)
        ahead.cancel()
        ahead = None
    if not wanted:
        return None
    sites = _site_items(context, hop, robust)
    pool = context.workers
    trials = (pool.ordered(_try_site, m, sites, ahead) if pool is not None
              else (_try_site(m, item) for item in sites))
    tried = []
    best = None
    try:
        for t in trials:
            q = t.q
            tried.append((t.site, q))
            if t.via is None:
                continue
            if best is None or error_key(q) < error_key(best.q):
                best = t
            if error_key(q) <= error_key(APPROACH_GOOD * q0):
                break
    finally:
        trials.close()
    if best is None or not error_key(best.q) <= error_key(APPROACH_GAIN * q0):
        return None
    return Approach(site=best.site, via=best.via, last=best.last, direct_q=q0,
                    candidates=tuple(tried), robust=robust)


@dataclass(frozen=True, eq=False)
class _SiteHop:
    """What every via site of one waypoint is planned from: the direct hop (its start, the
    waypoint, ...), the navigation of the robust outcomes (the context's), and whether the
    hops are chosen on the robust objective."""

    hop: HopToChoose
    navigation: object = None
    robust: bool = True


@dataclass(frozen=True, eq=False)
class _Trial:
    """One via site planned as two hops: its last hop's quantile (m; ``inf`` when refused)
    and the two choices (None when a hop of it cannot be flown or the via hop is refused)."""

    site: np.ndarray
    q: float
    via: ImpactChoice | None = None
    last: ImpactChoice | None = None


def _try_site(m, item):
    """Plan the via site ``item = (site hop, site)`` as its two hops (a :class:`_Trial`). A
    function of its arguments alone, so that a worker process computes it as the serial loop
    would (:mod:`hopmission.planner.decide.workers`)."""
    sh, site = item
    hop, context = sh.hop, ChoiceContext(m, sh.navigation)
    i = hop.index
    if not sh.robust:
        return _nominal_trial(context, hop, site)
    try:
        via = choose_impact_angle(context, HopToChoose(
            hop.start, site, label=f"hop {i}", index=i, knowledge=hop.knowledge,
            spread=hop.spread, flown=True))
        if _cliff(via, site):  # refused before the last hop is planned
            return _Trial(site, math.inf)
        last = choose_impact_angle(context, HopToChoose(
            via.predicted.settle, hop.target, fixed=hop.fixed, label=f"hop {i + 1}",
            index=i + 1, knowledge=hop.knowledge,
            spread=Spread.of(via.settle_samples, via.knowledge_samples), flown=True))
    except InfeasibleHop:
        return _Trial(site, math.inf)
    q = float(last.predicted_final_error_q)
    ok = not _cliff(last, hop.target) and float(
        np.mean(~np.isfinite(last.settle_samples[:, 0]))) <= APPROACH_FAIL
    return _Trial(site, q if math.isfinite(q) and ok else math.inf, via, last)


def _nominal_trial(context, hop, site):
    """:func:`_try_site` on the nominal predictions: the last hop planned from the via hop's
    predicted settle point; its predicted final error (m; ``inf`` when a hop of it cannot be
    flown)."""
    i = hop.index
    try:
        via = choose_impact_angle(context, HopToChoose(hop.start, site, label=f"hop {i}",
                                                       index=i, knowledge=hop.knowledge))
        last = choose_impact_angle(context, HopToChoose(
            via.predicted.settle, hop.target, fixed=hop.fixed, label=f"hop {i + 1}",
            index=i + 1, knowledge=hop.knowledge))
    except InfeasibleHop:
        return _Trial(site, math.inf)
    q = float(last.predicted_final_error)
    return _Trial(site, q if math.isfinite(q) else math.inf, via, last)
