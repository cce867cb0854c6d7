"""Pinpoint landing: the aim and ``γ_f`` for which the robot comes to rest on its waypoint.

After touchdown a hopper bounces and slides on; where it comes to rest is the settle point of
the bounce chain (:func:`hopmission.planner.world.bounce.settle`) from the landing state, and the
landing state is known before launch (the guidance lands on the aim with the commanded impact
angle, the speed from energy conservation). So the settle point is a function of the pair
(aim ``a``, impact angle ``γ_f``), and pinpointing is the search

.. math::

    \\min_{a,\\ γ_f}\\ e(a, γ_f) = \\lVert s_{xy}(a, γ_f) - W_{xy} \\rVert

of the predicted horizontal final error, over aims in a neighbourhood of the waypoint ``W``
sized by the drift predicted there and ``γ_f`` over the mission's range, subject to the landing
constraints (aim patch no steeper than ``planner.max_landing_slope_deg``, launch speed within
``robot.max_launch_speed``, a landing that does not graze the ground, a chain that settles on
the terrain). ``e`` jumps wherever a bounce crosses a patch edge or a ridge, so the search is
global rather than one fixed-point path:

1. **Baseline**: aim at ``W``, every whole-degree ``γ_f`` in the range (its ends and the
   unguided arc's angle too). The best of these is the reference the choice never does worse
   than.
2. **Seeds**: for every baseline angle the compensated aim ``W - D`` (``D`` the drift there)
   and one more fixed-point step from it, plus a polar lattice of aims over the disc of radius
   ``R`` (1.25 × the largest baseline drift + 0.25 m; 5 m when the waypoint itself is no
   landing site) at every 10th degree.
3. **Refinement** of the best few seeds (distinct angles or aims) by a compass search on
   ``(a_x, a_y, γ_f)`` whose first poll is the fixed-point step ``a - (s - W)``; steps halve
   until the error is below 1 mm or the steps below 1 mm / 0.005°.

Candidates whose error is within :data:`TIE_FINAL` of the least (and no worse than the
baseline) are ties, broken by the lower planned effort (the caller plans them). The error
function is pluggable: ``objective(aim_xy, gamma_f)`` may return the nominal error or a
quantile over dispersed outcomes (robust mode).

Every aim the search evaluates lies on the lattice of :mod:`hopmission.planner.resolution` (a
10 µm grid anchored at the waypoint; the unguided arc's angle is put on the 1e-6° lattice of
angles), and errors are compared by :func:`~hopmission.planner.resolution.error_key` (1 µm
steps), ties going to the lower angle, then the lower aim: the search takes the same path on
every CPU, whatever the last bits of its figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..resolution import error_key, snap, snap_aim, snap_gamma

__all__ = ["TIE_FINAL", "Candidate", "PinpointSearch", "search", "refine"]

TIE_FINAL = 0.01
"""Predicted final errors within this (m) of the least are ties; the lower effort wins."""
_HIT = 1e-3
"""The refinement of a seed stops once its predicted final error is below this (m)."""
_MIN_STEP_AIM = 1e-3
_MIN_STEP_GAMMA = math.radians(0.005)
SEEDS = 6
_MAX_ROUNDS_PER_SEED = 60
_NO_DRIFT_RADIUS = 5.0
"""Radius searched (m) when no landing at the waypoint itself predicts a drift."""
_RINGS = 4
_LATTICE_STEP_DEG = 10


@dataclass(frozen=True)
class Candidate:
    """One evaluated pair.

    Attributes
    ----------
    aim : tuple of float
        Horizontal aim ``(x, y)`` (m).
    gamma_f : float
        Impact angle (rad).
    error : float
        Objective value (m): the predicted final error, or its quantile; ``inf`` when the
        pair is not a valid landing.
    """

    aim: tuple
    gamma_f: float
    error: float


@dataclass(frozen=True, eq=False)
class PinpointSearch:
    """The result of :func:`search`.

    Attributes
    ----------
    ranked : list of Candidate
        The refined candidates and the baseline's best, least error first; the caller plans
        the ties (:data:`TIE_FINAL`) and takes the flyable one of lowest effort.
    baseline : Candidate
        Aimed at the waypoint, the best whole-degree ``γ_f`` (or the fixed one).
    radius : float
        Radius of the aim neighbourhood searched (m).
    evaluated : list of Candidate
        Every pair evaluated (the candidate map of the recording).
    """

    ranked: list
    baseline: Candidate
    radius: float
    evaluated: list

    def ties(self):
        """The candidates tied with the best: within :data:`TIE_FINAL` of it and no worse
        than the baseline."""
        finite = [c for c in self.ranked if math.isfinite(c.error)]
        if not finite:
            return []
        best = error_key(finite[0].error)
        bound = min(best + error_key(TIE_FINAL), max(error_key(self.baseline.error), best))
        return [c for c in finite if error_key(c.error) <= bound]


def rank(c):
    """The order of candidates: least error (at the planner's resolution) first, then the lower
    angle, then the lower aim."""
    return (error_key(c.error), c.gamma_f, c.aim)


class _Evaluator:
    """Memoised objective of pairs: ``many(pairs)`` evaluates the new ones in one batch.

    ``pair(aim, gamma_f)`` puts a pair on the lattice anchored at the waypoint ``W``; ``many``
    evaluates the lattice pairs of what it is given, in that order."""

    def __init__(self, objective_many, W):
        self.objective_many = objective_many
        self.W = W
        self.memo = {}
        self.settles = {}
        self.evaluated = []

    def pair(self, aim, g):
        """``(aim, g)`` with the aim on the lattice: ``((x, y), γ_f)``. The angles need no
        snapping here: the search makes them from lattice angles by exact arithmetic (halved
        steps of a degree), and the one computed angle, the unguided arc's, is snapped where
        it enters."""
        return snap_aim(aim, self.W), float(g)

    def many(self, pairs):
        memo = self.memo
        pairs = [self.pair(a, g) for a, g in pairs]
        new = list(dict.fromkeys(p for p in pairs if (p[0][0], p[0][1], p[1]) not in memo))
        if new:
            for (aim, g), (e, s) in zip(new, self.objective_many(new), strict=True):
                e = float(e)
                e = e if math.isfinite(e) else math.inf
                memo[(aim[0], aim[1], g)] = e
                self.settles[(aim[0], aim[1], g)] = s
                self.evaluated.append(Candidate(aim, g, e))
        return [memo[(a[0], a[1], g)] for a, g in pairs]

    def settle_xy(self, aim, g):
        self.many([(aim, g)])
        return self.settles[(aim[0], aim[1], g)]


def refine(objective_many, waypoint, starts, radius, lo, hi, *, fixed=False, rounds=None,
           seeds=SEEDS):
    """Re-rank ``starts`` under another objective and refine the best of them.

    Every pair of ``starts`` is evaluated (in one batch), then the :data:`SEEDS` best distinct
    ones are refined by the same compass search as :func:`search`. This is how a robust
    objective (a quantile of the final error) is searched from the nominal search's pairs.

    Parameters
    ----------
    objective_many : callable
        As in :func:`search`.
    waypoint : array_like
        The waypoint (m).
    starts : sequence of Candidate
        The pairs to start from (their ``error`` is ignored).
    radius : float
        The aim neighbourhood's radius (m): the refinement's first aim step is radius / 8.
    lo, hi : float
        Range of ``γ_f`` (rad).
    fixed : bool, optional
        Only the aim varies.
    rounds : int, optional
        Compass rounds per refined pair (default as :func:`search`).
    seeds : int, optional
        How many of the best distinct pairs are refined.

    Returns
    -------
    PinpointSearch
        ``baseline`` is the best of ``starts`` under the new objective.
    """
    W = (float(waypoint[0]), float(waypoint[1]))
    ev = _Evaluator(objective_many, W)
    radius = snap(float(radius))
    pairs = [ev.pair(c.aim, c.gamma_f) for c in starts]
    scored = [Candidate(a, g, e) for (a, g), e in zip(pairs, ev.many(pairs), strict=True)]
    refined = _refine(ev, W, _distinct(scored, radius, seeds), radius, lo, hi, fixed, rounds)
    ranked = sorted({(c.aim, c.gamma_f): c for c in [*refined, *scored]}.values(), key=rank)
    best_start = min(scored, key=rank)
    return PinpointSearch(ranked=ranked, baseline=best_start, radius=radius,
                          evaluated=ev.evaluated)


def _distinct(cands, radius, n=None):
    """The ``n`` (default :data:`SEEDS`) best finite candidates, pairwise apart in angle
    (2.5°) or aim (radius / 4)."""
    n = SEEDS if n is None else n
    seeds = []
    for c in sorted((c for c in cands if math.isfinite(c.error)), key=rank):
        if all(abs(c.gamma_f - s.gamma_f) > math.radians(2.5)
               or math.hypot(c.aim[0] - s.aim[0], c.aim[1] - s.aim[1]) > radius / 4
               for s in seeds):
            seeds.append(c)
        if len(seeds) == n:
            break
    return seeds


def _whole_degrees(lo, hi, extra=()):
    d0 = math.ceil(math.degrees(lo) - 1e-9)
    d1 = math.floor(math.degrees(hi) + 1e-9)
    grid = [math.radians(d) for d in range(d0, d1 + 1)]
    return sorted(set([lo, hi, *grid, *(e for e in extra if lo <= e <= hi)]))


def search(
    objective_many: Callable[[list], list],
    waypoint,
    lo: float,
    hi: float,
    *,
    fixed: float | None = None,
    extra_gammas=(),
    max_radius: float = math.inf,
    radius: float | None = None,
    extra_pairs=(),
    seeds: int = SEEDS,
    resolution: float = 1.0,
) -> PinpointSearch:
    """Search the pair (aim, ``γ_f``) of least predicted final error.

    Parameters
    ----------
    objective_many : callable
        ``objective_many([((ax, ay), gamma_f), ...]) -> [(error, settle_xy), ...]``: for each
        pair the error to minimise (m; ``inf`` for an invalid pair) and the nominal predicted
        settle point ``(sx, sy)`` (None for an invalid pair), which the fixed-point seeds and
        polls step from. Called with batches of pairs, once per distinct pair (memoised here).
    waypoint : array_like
        The waypoint; its first two components are used (m).
    lo, hi : float
        Range of ``γ_f`` (rad), ``lo < hi < 0``.
    fixed : float, optional
        A fixed impact angle (rad): only the aim is searched.
    extra_gammas : sequence of float, optional
        More baseline angles (rad), e.g. the unguided arc's impact angle.
    max_radius : float, optional
        Upper bound on the aim neighbourhood's radius (m).
    radius : float, optional
        The neighbourhood's radius (m), instead of sizing it by the drift at the waypoint.
    extra_pairs : sequence of (aim, gamma_f), optional
        More seeds, e.g. the best pairs of a nominal search when this one is robust.
    seeds : int, optional
        How many of the best distinct seeds are refined (default :data:`SEEDS`; a quantile
        objective, rougher than the nominal error, is searched from more).
    resolution : float, optional
        Scales the smallest refinement steps (1 mm and 0.005° at 1): a quantile estimated
        from a few dozen outcomes is not worth refining to a millimetre.

    Returns
    -------
    PinpointSearch
    """
    W = (float(waypoint[0]), float(waypoint[1]))
    ev = _Evaluator(objective_many, W)
    f_many, settle_xy, evaluated = ev.many, ev.settle_xy, ev.evaluated

    if fixed is not None:
        gammas = [float(fixed)]
        lo = hi = float(fixed)
    else:
        gammas = _whole_degrees(lo, hi, [snap_gamma(g) for g in extra_gammas])
    base = [Candidate(W, g, e) for g, e in zip(gammas, f_many([(W, g) for g in gammas]),
                                               strict=True)]
    baseline = min(base, key=rank)
    drifts = []
    for g in gammas:
        s = settle_xy(W, g)
        if s is not None:
            drifts.append((g, s[0] - W[0], s[1] - W[1]))
    if radius is not None:
        pass
    elif drifts:
        radius = min(1.25 * max(math.hypot(dx, dy) for _, dx, dy in drifts) + 0.25, max_radius)
    else:  # the waypoint itself is no landing site (too steep, say): look around it
        radius = min(_NO_DRIFT_RADIUS, max_radius)
    radius = snap(radius)
    f_many(list(extra_pairs))

    # seeds: the fixed-point path's first two steps for every angle, and a polar lattice
    first = [ev.pair((W[0] - dx, W[1] - dy), g) for g, dx, dy in drifts]
    second = []
    for (a1, g), e in zip(first, f_many(first), strict=True):
        s = settle_xy(a1, g) if e < math.inf else None
        if s is not None:
            second.append(ev.pair((a1[0] - (s[0] - W[0]), a1[1] - (s[1] - W[1])), g))
    f_many(second)
    lattice_g = gammas if fixed is not None else sorted(
        {g for g in gammas if round(math.degrees(g)) % _LATTICE_STEP_DEG == 0} | {baseline.gamma_f})
    lattice = []
    for k in range(1, _RINGS + 1):
        r = radius * k / _RINGS
        for j in range(8 * k):
            t = 2.0 * math.pi * (j + 0.5 * (k % 2)) / (8 * k)
            aim = snap_aim((W[0] + r * math.cos(t), W[1] + r * math.sin(t)), W)
            lattice += [(aim, g) for g in lattice_g]
    f_many(lattice)

    # refinement of the best few distinct seeds
    starts = _distinct(evaluated, radius, seeds)
    refined = _refine(ev, W, starts, radius, lo, hi, fixed is not None,
                      resolution=resolution)
    ranked = sorted({(c.aim, c.gamma_f): c for c in [*refined, baseline]}.values(), key=rank)
    return PinpointSearch(ranked=ranked, baseline=baseline, radius=radius, evaluated=evaluated)


def _refine(ev, W, seeds, radius, lo, hi, fixed_gamma, rounds=None, resolution=1.0):
    """Compass searches from every seed on (a_x, a_y, γ_f), in lockstep: every round polls,
    for each unfinished seed, the fixed-point step ``a - (s - W)`` and the compass points --
    all the seeds' polls in one batch -- and moves each to its best improvement, or halves
    its steps."""
    min_aim, min_gamma = _MIN_STEP_AIM * resolution, _MIN_STEP_GAMMA * resolution
    state = [[c, max(radius / 8.0, 4 * min_aim), 0.0 if fixed_gamma else
              math.radians(1.0)] for c in seeds]
    for _ in range(_MAX_ROUNDS_PER_SEED if rounds is None else rounds):
        active = [st for st in state if not (
            st[0].error < _HIT
            or (st[1] < min_aim and (fixed_gamma or st[2] < min_gamma)))]
        if not active:
            break
        polls, spans = [], []
        for best, ha, hg in active:
            (ax, ay), g = best.aim, best.gamma_f
            first = len(polls)
            s = ev.settles.get((ax, ay, g))
            if s is not None:
                polls.append(((ax - (s[0] - W[0]), ay - (s[1] - W[1])), g))
            polls += [((ax + ha, ay), g), ((ax - ha, ay), g), ((ax, ay + ha), g),
                      ((ax, ay - ha), g)]
            if not fixed_gamma:
                polls += [((ax, ay), min(hi, g + hg)), ((ax, ay), max(lo, g - hg))]
            spans.append((first, len(polls)))
        polls = [ev.pair(a, g) for a, g in polls]
        errors = ev.many(polls)
        for st, (i0, i1) in zip(active, spans, strict=True):
            e, i = min((error_key(errors[i]), i) for i in range(i0, i1))
            e = errors[i]
            if error_key(e) < error_key(st[0].error):
                st[0] = Candidate(polls[i][0], polls[i][1], e)
            else:
                st[1] *= 0.5
                st[2] *= 0.5
    return [st[0] for st in state]
