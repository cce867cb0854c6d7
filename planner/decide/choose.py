"""Choice of the impact angle ``γ_f`` of a hop from the predicted bounce drift.

For a hop from ``start`` toward ``aim`` the landing state is known before launch: the speed from
energy conservation (the thrust is lateral, ``V² = V₀² - 2gΔz``), the direction from the commanded
``γ_f`` and the hop heading. The after-landing bounce chain
(:func:`hopmission.planner.world.bounce.settle`) from that state on the actual terrain predicts
where the robot settles, hence the drift.

``auto`` scans ``γ_f`` over the mission's ``impact_angle_range_deg``: every whole degree in the
range, its two ends and the unguided arc's own impact angle (zero thrust effort). It then refines
locally, in three nested levels: the 0.25° lattice points within ±0.75° of the three least-drift
angles so far, then the 0.05° points within ±0.2° of the (new) three best, then the 0.01° points
within ±0.04° of the three best -- around each best angle the drift is then known at 0.01° spacing,
with 50-120 chain predictions in all (an exhaustive 0.25° grid with 0.01° sweeps of the three best
brackets took 200-400). It takes the angle with the least predicted horizontal drift; drifts within
1 mm of the least count as equal and are broken by the lower predicted control effort. Since every
whole degree is scanned, the chosen angle never drifts more than a fixed whole-degree ``γ_f`` in the
range, except inside that 1 mm tie band (and then at lower effort). Candidates that graze the ground
at the aim, whose chain leaves the terrain, or whose planned arc cannot be flown are dropped. The
effort of ``K = planner.candidates`` evenly spaced angles is computed with the pre-launch planner,
all the angles at once (:func:`hopmission.guidance.plan.plan_hops`: one batch of Newton iterations,
each angle warm-started from a solved plan within 2° in ``γ_f`` or else from the unguided arc, any
angle it cannot settle planned again alone by :func:`hopmission.guidance.plan_hop`), and kept, with
the drift scan, as the candidate curve for the recording; it is planned once, at the final aim (and
before, only to centre a tie on when there is no unguided arc). With a fixed ``γ_f`` the drift scan
kept for the recording is the whole-degree one. Predicted drifts are memoised per aim and angle, and
computed without building the chain's record.

``aim: compensate`` then moves the aim so that the predicted settle point falls on the
waypoint: it solves ``a + D(a) = W`` for the horizontal aim ``a`` (``D`` the predicted drift
vector from ``a``, ``W`` the waypoint) by fixed-point iteration, which converges while the drift
changes slowly with the landing point, falling back to the best iterate otherwise; ``γ_f`` is
chosen again (the full scan) at each compensated aim, until it stays put. The ``γ_f`` the
first compensation starts from, at the waypoint itself, is only a seed (the aim then moves):
it comes from a scan of every second whole degree (with the ends and the unguided angle) alone,
without the local refinement (27 % fewer chain predictions on the lunar settings, the same
final errors). An aim already within 1 mm of settling on the waypoint is kept (with its
memoised scan).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hopmission.guidance import HopPlan, InfeasibleHop, launch_speed_for, plan_hop
from hopmission.guidance.flight import (
    MIN_SURFACE_ANGLE,
    PLAN_ACCEL_MARGIN,
    check_clearance,
    launch_blocked,
    surface_angle,
)
from hopmission.guidance.launch import hop_geometry
from hopmission.guidance.plan import (
    HopToPlan,
    PlanSettings,
    evaluation_budget,
    evaluation_budget_left,
    plan_hops,
)

from ..errors import MissionError
from ..mission import Dispersions
from ..resolution import ERROR_RESOLUTION, effort_key, error_key, snap_gamma
from ..world.bounce import Bounces, LandingState, impact_velocity, settle, settle_ends, settle_many
from ..world.hops import HopToFly, Vehicle, World
from ..world.terrain import Terrain
from . import workers
from .pinpoint import SEEDS as pinpoint_seeds
from .pinpoint import Angles, Candidate, PinpointSearch, Refinement, rank, search
from .robust import (
    REPORT_SAMPLES,
    SEARCH_SAMPLES,
    FlownPair,
    OutcomeKnowledge,
    RobustModel,
    fly_outcomes,
    quantile,
)
from .steady import steadiness

__all__ = ["ImpactChoice", "CandidateCurves", "ChoiceContext", "HopToChoose", "Spread",
           "predict_chain", "choose_impact_angle", "TIE_DRIFT"]

TIE_DRIFT = 1e-3
"""Predicted drifts closer than this (m) are equal; the lower effort wins."""
_LEVELS = ((25, 3), (5, 4), (1, 4))
"""Refinement levels of the drift scan: (lattice step in 0.01°, half-width in steps)."""
ROBUST_NOMINAL = 0.25
"""Robust mode only considers pairs whose nominal predicted final error is at most this (m)."""
ROBUST_NOMINAL_SEEDS = 24
"""Seeds the nominal search refines in robust mode: it maps the pairs within
:data:`ROBUST_NOMINAL` that seed the robust search, and a quantile over dispersed outcomes has
many more local minima than the nominal error, so they are mapped from more seeds than
:data:`~hopmission.planner.decide.pinpoint.SEEDS`."""
ROBUST_SEEDS = 8
"""Seeds the robust search refines, the best distinct ones of the pairs it starts from (the
nominal search's within :data:`ROBUST_NOMINAL`, the whole degrees at the waypoint, the
fixed-point steps and the polar lattice)."""
ROBUST_RESOLUTION = 10.0
"""The robust refinement stops at 1 cm and 0.05° steps: the quantile of 64 outcomes is not
resolved more finely than that."""
ROBUST_INSIDE = 200
"""At most this many (evenly strided) of the nominal search's pairs within
:data:`ROBUST_NOMINAL` seed the robust search."""
_SCALAR_BELOW = 24
"""Batches of fewer landing states than this take the scalar chain (less overhead)."""
_MAX_PLANS = 200
"""The pinpoint choice plans at most this many pairs looking for a flyable one."""
PLAN_BUDGET = 10000
"""Evaluations of the plans' SLSQP fallback one choice may spend in all
(:func:`hopmission.guidance.plan.evaluation_budget`): about 5-15 s where every candidate plan
needs it, nothing where Newton answers (the common case). Past it the remaining candidates'
plans fail, and the choice is made among those planned."""
_WARM_REACH = math.radians(2.0)
"""A batch of candidate plans starts from a solved plan this close in ``γ_f`` (else cold)."""
STEADY_CANDIDATES = 32
"""The nominal choice re-ranks this many of its best candidates (pairs, or angles aimed at
the waypoint) by their worst final error under the guidance's landing accuracy
(:mod:`hopmission.planner.decide.steady`)."""
STEADY_BAND = 0.5
"""Only candidates whose nominal predicted error is within this (m) of the best are
re-ranked: a steadier pair may cost that much nominal error, no more."""


@dataclass(frozen=True, eq=False)
class ImpactChoice:
    """The impact angle and aim point chosen for one hop, with the evidence.

    Attributes
    ----------
    gamma_f : float
        Chosen impact angle (rad).
    aim : ndarray, shape (3,)
        Aim point on the terrain (m).
    mode : str
        ``"auto"`` or ``"fixed"``.
    evidence : CandidateCurves
        The drift scan and the candidate curve below, computed when first read.
    scan_gamma, scan_drift : ndarray, shape (M,)
        Drift scan: ``γ_f`` (rad) and predicted horizontal drift (m, ``inf`` where the
        candidate is infeasible), at the final aim.
    curve_gamma, curve_effort, curve_drift : ndarray, shape (K,)
        Candidate curve: ``γ_f`` (rad), predicted control effort (m²/s³, ``nan`` where no
        plan exists) and drift (m).
    predicted : Bounces
        Predicted chain at the chosen angle and aim.
    predicted_effort : float
        Planned effort at the chosen angle (m²/s³).
    launch_speed : float
        Launch speed for the chosen aim (m/s).
    compensation_residual : float
        Horizontal distance between the predicted settle point and the waypoint with
        ``aim: compensate`` (m); ``nan`` with ``aim: waypoint``.
    compensation_iterations : int
        (aim, γ_f) pairs evaluated by the pinpoint search (0 with ``aim: waypoint``).
    predicted_final_error : float
        Predicted horizontal distance between the settle point and the waypoint (m).
    search : PinpointSearch or None
        The pinpoint search with ``aim: compensate`` (its candidate map; in robust mode the
        robust re-ranking, whose errors are quantiles), else None.
    objective : {"nominal", "robust"}
        What the search minimised.
    predicted_final_error_q : float
        Robust mode: the predicted ``planner.risk_quantile`` of the final error (m) over
        :data:`~hopmission.planner.decide.robust.REPORT_SAMPLES` dispersed outcomes (``inf`` where
        more than ``1 - risk_quantile`` of them find no valid landing); nan otherwise.
    settle_samples : ndarray, shape (REPORT_SAMPLES, 3) or None
        Robust mode: the predicted settle points of those outcomes (m), where the next hop's
        dispersed runs start.
    risk_quantile : float
        Robust mode: the quantile level of ``predicted_final_error_q``; nan otherwise.
    knowledge_samples : tuple of ndarray or None
        Robust mode with navigation: each outcome's knowledge at rest
        (:attr:`hopmission.planner.decide.robust.FlownOutcomes.knowledge`), which the next hop's
        outcomes start with.
    predicted_final_error_spread : float
        The largest distance (m) between the predicted rest point and the rest points
        predicted from the landing perturbed within the guidance's accuracy
        (:data:`hopmission.planner.decide.steady.PERTURBATIONS`): how much the flight can move the
        prediction; ``inf`` when a perturbed landing is not valid, nan when none was made.
    plan : HopPlan or None
        The pre-launch minimum-effort plan at the chosen angle and aim (what the ``planned``
        law then follows).
    """

    gamma_f: float
    aim: np.ndarray
    mode: str
    evidence: CandidateCurves
    predicted: Bounces
    predicted_effort: float
    launch_speed: float
    compensation_residual: float = math.nan
    compensation_iterations: int = 0
    plan: HopPlan | None = None
    predicted_final_error: float = math.nan
    search: PinpointSearch | None = None
    objective: str = "nominal"
    predicted_final_error_q: float = math.nan
    settle_samples: np.ndarray | None = None
    risk_quantile: float = math.nan
    knowledge_samples: tuple | None = None
    predicted_final_error_spread: float = math.nan

    @property
    def predicted_drift(self):
        """Predicted horizontal drift at the chosen angle (m)."""
        return self.predicted.drift_horizontal

    scan_gamma = property(lambda self: self.evidence.values()[0],
                          doc="Drift scan's ``γ_f`` (rad).")
    scan_drift = property(lambda self: self.evidence.values()[1],
                          doc="Drift scan's predicted horizontal drift (m, ``inf`` where "
                              "infeasible).")
    curve_gamma = property(lambda self: self.evidence.values()[2],
                           doc="Candidate curve's ``γ_f`` (rad).")
    curve_effort = property(lambda self: self.evidence.values()[3],
                            doc="Candidate curve's planned effort (m²/s³, ``nan`` where no "
                                "plan exists).")
    curve_drift = property(lambda self: self.evidence.values()[4],
                           doc="Candidate curve's predicted drift (m).")


class CandidateCurves:
    """The drift scan and the candidate curve of one choice (:class:`ImpactChoice`), which only
    the recording's charts draw: computed on first read, from the choice's own hop (the same
    memoised drifts and warm-started plans, inside what was left of its planning budget), so
    the numbers are those computed at once. Most choices of a plan never need them: the via
    sites an approach does not take, every choice of a plan without a recording. Pickled, it
    is computed first, except in a plan's worker process about a mission the workers
    inherited (:func:`~hopmission.planner.decide.workers.inherited`): such a choice reaches the
    main process still to be computed, its hop rebuilt there on the main process's copy of the
    mission, so the via sites tried on workers and not taken cost nothing here either.

    Parameters
    ----------
    hop : _Hop
        The choice's hop, aimed at the chosen aim.
    how : tuple
        ``(lo, hi, extra, scans, pl, fixed, label, budget)``: the drift scan's range and extra
        angles (rad), the scan when the choice already made it (else None), the planner
        settings, the fixed angle, the label, the planning budget left.
    """

    __slots__ = ("_hop", "_how", "_values")

    def __init__(self, hop, how):
        self._hop = _kept(hop)
        self._how = how
        self._values = None

    def values(self):
        """``(scan_gamma, scan_drift, curve_gamma, curve_effort, curve_drift)``."""
        if self._values is None:
            hop = self._hop
            lo, hi, extra, scans, pl, fixed, label, budget = self._how
            with evaluation_budget(budget) if budget is not None else contextlib.nullcontext():
                gam, drift = _scan(hop, lo, hi, extra, label) if scans is None else scans
                curve_g, curve_e, curve_d = _curve(hop, pl, fixed, label)
            self._values = (gam, drift, curve_g, curve_e, curve_d)
            self._hop = self._how = None
        return self._values

    def __getstate__(self):
        if self._values is None:
            ref = workers.inherited(self._hop.m)
            if ref is not None:  # to the process that started the workers: still to compute
                return {"mission": int(ref), "how": self._how,
                        "hop": {k: v for k, v in self._hop.__dict__.items()
                                if k not in _MISSION_FIELDS}}
        return self.values()

    def __setstate__(self, state):
        self._hop = self._how = None
        self._values = None
        if isinstance(state, dict):  # from a worker: the hop on this process's mission
            m = workers.inheritance(state["mission"])
            hop = _Hop.__new__(_Hop)
            hop.__dict__.update(state["hop"])
            hop.on_mission(m)
            self._hop, self._how = hop, state["how"]
        else:
            self._values = state


_MISSION_FIELDS = ("m", "terrain", "ground", "g", "settings")
"""What :meth:`_Hop.on_mission` sets: a worker's uncomputed :class:`CandidateCurves` carries the
rest of its hop, and the main process sets these from its own copy of the mission."""


def _kept(hop):
    """A copy of ``hop`` holding only what :class:`CandidateCurves` reads: its geometry at the
    current aim, and that aim's drifts and plans (the warm starts of the curve's plans, which
    come from this aim's plans whenever there is one; all of them otherwise)."""
    k = hop.state.key
    keep = hop.__class__.__new__(hop.__class__)
    keep.__dict__.update(hop.__dict__)
    here = {key: p for key, p in hop._solved.items() if key[:-1] == k}
    keep._solved = here if here else dict(hop._solved)
    keep._plans = {key: p for key, p in hop._plans.items() if key[:-1] == k}
    keep._drifts = {k: hop._drifts.get(k, {})}
    return keep


@dataclass(frozen=True, eq=False)
class _AimState:
    """What the hop's geometry is at one aim (:meth:`_Hop.set_aim`): a value, so that a search
    returning to an aim takes its state back (:meth:`_Hop.use`) instead of recomputing it."""

    aim: np.ndarray  # (3,) m
    heading: float  # rad, start → aim
    slope_at_aim: float  # rad
    surface: float  # rad, the ground's angle along the hop at the aim
    launch_blocked: str | None  # why the launch does not clear the ground, or None
    speed: float  # launch speed (m/s)
    v_land: float | None  # landing speed from energy (m/s); None: cannot climb to the aim
    key: tuple  # (aim tuple, speed): the memo key of plans and drifts
    xyz: tuple  # the aim as a tuple of floats
    drifts: dict  # γ_f -> drift (m) at this aim, memoised


_STATE_FIELDS = ("aim", "heading", "slope_at_aim", "surface", "launch_blocked", "speed")


@dataclass(frozen=True, eq=False)
class _Found:
    """The pinpoint search's choice (:func:`_pinpoint`), the hop's aim set to it."""

    gamma_f: float  # rad
    effort: float  # planned effort (m²/s³)
    evaluations: int  # pairs evaluated
    search: PinpointSearch
    quantile: float  # robust mode: the reported quantile of the final error (m); else nan
    samples: np.ndarray | None  # robust mode: the outcomes' settle points
    knowledge: tuple | None  # robust mode with navigation: the outcomes' knowledge at rest


class _Hop:
    """One hop's fixed data for the predictions: mission settings and the geometry at the
    current aim (:attr:`state`; its fields read as attributes)."""

    def __init__(self, mission, start, aim):
        self.on_mission(mission)
        self._plans = {}
        self._solved = {}  # every solved plan, flyable or not: the warm starts
        self._drifts = {}
        self.start = np.asarray(start, dtype=float)
        self.set_aim(aim)

    def on_mission(self, mission):
        """Take the mission and what the hop reads of it (:data:`_MISSION_FIELDS`)."""
        self.m = mission
        self.terrain: Terrain = mission.terrain
        self.ground = mission.terrain.ground()
        self.g = mission.gravity
        self.settings = mission.bounce_settings

    def __getattr__(self, name):  # the current aim's geometry (only for names not set here)
        state = self.__dict__.get("state")
        if state is not None and name in _STATE_FIELDS:
            return getattr(state, name)
        raise AttributeError(name)

    def use(self, state):
        """Aim where ``state`` (an :class:`_AimState` of this hop) was taken."""
        self.state = state

    def set_aim(self, aim, slope=None):
        """Aim at ``aim`` (m); ``slope`` (rad), the terrain's there, when already known.
        Returns the new :class:`_AimState`."""
        aim = np.asarray(aim, dtype=float)
        m = self.m
        _, dz, heading = hop_geometry(self.start, aim)
        slope_at_aim = float(self.terrain.slope_at(aim[0], aim[1]) if slope is None
                             else slope)
        surface = surface_angle(self.ground, aim, heading)
        # why the launch does not clear the ground along this heading (check_ground's first
        # test), or None: then no angle can be flown to this aim, and nothing is planned for it
        blocked = launch_blocked(self.ground, self.start, heading, m.robot.launch_angle)
        speed = launch_speed_for(
            m.robot.launch_speed, self.start, aim, m.robot.launch_angle, self.g, slope_at_aim
        )
        # landing speed from energy, as impact_velocity() computes it (None: cannot climb)
        v2 = float(speed) ** 2 - 2.0 * self.g * dz
        key = (tuple(aim.tolist()), speed)
        self.state = _AimState(aim=aim, heading=heading, slope_at_aim=slope_at_aim,
                               surface=surface, launch_blocked=blocked, speed=speed,
                               v_land=math.sqrt(v2) if v2 > 0.0 else None, key=key,
                               xyz=tuple(aim.tolist()), drifts=self._drifts.setdefault(key, {}))
        return self.state

    def chain(self, gamma_f, label):
        """Predicted settle chain for ``gamma_f``, or None when it is not a valid landing."""
        if self.surface - gamma_f < MIN_SURFACE_ANGLE:
            return None
        try:
            v = impact_velocity(
                self.start, self.aim, self.m.robot.launch_angle, gamma_f, self.g, self.speed
            )
            return settle(
                self.terrain,
                LandingState(self.aim, v, heading=self.heading),
                self.g,
                self.settings,
                label=label,
            )
        except MissionError:
            raise
        except ValueError:  # InfeasibleHop, or a landing that grazes or leaves the surface
            return None

    def drift(self, gamma_f, label):
        """Predicted horizontal drift (m) for ``gamma_f`` at the current aim, ``inf`` when the
        landing is not valid: ``chain(...).drift_horizontal`` without building the chain's
        record (the same arithmetic, so the same number). Memoised per aim and angle."""
        gamma_f = float(gamma_f)
        memo = self.state.drifts
        d = memo.get(gamma_f)
        if d is not None:
            return d
        ends = self.ends(gamma_f, label)
        d = math.inf if ends is None else float(math.hypot(ends[1][0] - ends[0][0],
                                                           ends[1][1] - ends[0][1]))
        memo[gamma_f] = d
        return d

    def ends(self, gamma_f, label):
        """``(landing point, settle point)`` of the predicted chain, or None when it is not a
        valid landing: ``chain()``'s ``impacts[0]`` and ``settle`` without the record."""
        if self.surface - gamma_f < MIN_SURFACE_ANGLE or self.state.v_land is None:
            return None
        v = self.state.v_land
        c = math.cos(gamma_f)
        psi = self.heading
        try:
            return settle_ends(self.terrain, LandingState(
                self.state.xyz, (v * (c * math.cos(psi)), v * (c * math.sin(psi)),
                                 v * math.sin(gamma_f)), heading=self.heading), float(self.g),
                self.settings, label=label)
        except MissionError:
            raise
        except ValueError:  # InfeasibleHop, or a landing that grazes or leaves the surface
            return None

    def plan(self, gamma_f):
        """The pre-launch plan for ``gamma_f`` at the current aim, or None when it cannot be
        flown (no plan, or its arc meets the ground). Memoised per aim and angle; each new plan
        is warm-started from the solved plans of this hop nearest in ``γ_f``, flyable or not
        (the same optimum, in a few Newton iterations)."""
        gamma_f = float(gamma_f)
        key = (*self.state.key, gamma_f)
        if key not in self._plans and self.launch_blocked:
            self._plans[key] = None
        if key not in self._plans:
            m = self.m
            a = m.robot.max_lateral_accel
            warm = self._warm(gamma_f)
            try:
                a_plan = None if a is None else PLAN_ACCEL_MARGIN * a
                plan = plan_hop(HopToPlan(self.start, self.aim, m.robot.launch_angle,
                                          self.speed, self.g), gamma_f,
                                PlanSettings(max_lateral_accel=a_plan), warm=warm)
                self._solved[key] = plan
                check_clearance(plan, self.ground, self.terrain.height)
            except InfeasibleHop:
                plan = None
            self._plans[key] = plan
        return self._plans[key]

    def plan_many(self, gammas):
        """:meth:`plan` for several angles, the ones not yet planned at this aim solved
        together (:func:`hopmission.guidance.plan.plan_hops`); each is warm-started from the solved
        plans nearest in ``γ_f`` when one is within ``_WARM_REACH``, else from the unguided arc."""
        todo = [g for g in dict.fromkeys(float(x) for x in gammas)
                if (*self.state.key, g) not in self._plans]
        if len(todo) < 2 or self.launch_blocked:
            for g in todo:
                self.plan(g)
            return
        m = self.m
        a = m.robot.max_lateral_accel
        a_plan = None if a is None else PLAN_ACCEL_MARGIN * a

        def warm(gamma_f):
            w = self._warm(gamma_f)
            return w if w and abs(w[0].gamma_f - gamma_f) <= _WARM_REACH else None

        plans = plan_hops(HopToPlan(self.start, self.aim, m.robot.launch_angle, self.speed,
                                    self.g), todo, PlanSettings(max_lateral_accel=a_plan),
                          warm=warm)
        for g, plan in zip(todo, plans, strict=True):
            key = (*self.state.key, g)
            if isinstance(plan, InfeasibleHop):
                plan = None
            else:
                self._solved[key] = plan
                try:
                    check_clearance(plan, self.ground, self.terrain.height)
                except InfeasibleHop:
                    plan = None
            self._plans[key] = plan

    def _warm(self, gamma_f):
        """The (up to) four solved plans nearest to ``gamma_f`` (at this aim if any), for a
        warm start from their extrapolation; None when nothing is solved yet."""
        ranked = sorted(
            ((tuple(aim_key) != self.state.key, abs(g - gamma_f)), i, plan)
            for i, ((*aim_key, g), plan) in enumerate(self._solved.items())
        )
        if not ranked:
            return None
        return [plan for rank, _, plan in ranked[:4] if rank[0] == ranked[0][0][0]]

    def plan_effort(self, gamma_f):
        """Planned effort, or nan when no plan exists or its arc meets the ground."""
        plan = self.plan(gamma_f)
        return math.nan if plan is None else plan.effort

    def ballistic_angle(self):
        """Impact angle of the unguided arc from the launch through the aim, or None."""
        d, dz, _ = hop_geometry(self.start, self.aim)
        gi = self.m.robot.launch_angle
        vx, vz = self.speed * math.cos(gi), self.speed * math.sin(gi)
        disc = vz * vz - 2.0 * self.g * dz
        if disc < 0.0:
            return None
        t = (vz + math.sqrt(disc)) / self.g
        if abs(vx * t - d) > 1e-6 * max(d, 1.0):  # the unguided arc misses the aim
            return None
        return math.atan2(-math.sqrt(disc), vx)


def predict_chain(mission, start, aim, gamma_f, label="hop"):
    """Predicted bounce chain of a hop landing at ``aim`` with impact angle ``gamma_f``.

    Parameters
    ----------
    mission : hopmission.planner.mission.Mission
        Gravity, terrain, robot launch rule and bounce settings.
    start, aim : array_like, shape (3,)
        Launch and landing points (m).
    gamma_f : float
        Impact angle (rad).
    label : str, optional
        Names the hop in error messages.

    Returns
    -------
    Bounces or None
        None when the angle grazes the ground at the aim or the chain cannot be predicted.
    """
    return _Hop(mission, start, aim).chain(gamma_f, label)


def _scan(hop, lo, hi, extra, label):
    """Drift at every whole degree in [lo, hi], at lo and hi, and at the extra angles."""
    d0 = math.ceil(math.degrees(lo) - 1e-9)
    d1 = math.floor(math.degrees(hi) + 1e-9)
    grid = [math.radians(d) for d in range(d0, d1 + 1)]
    gam = sorted({snap_gamma(e) for e in [lo, hi, *grid, *(e for e in extra if lo <= e <= hi)]})
    drift = np.array([hop.drift(x, label) for x in gam])
    return np.array(gam), drift


def _refine(hop, gam, drift, lo, hi, label):
    """Local refinement of the scan: at each level of ``_LEVELS`` (a lattice step and a
    half-width), the lattice points within the half-width of the three least-drift angles so
    far. The levels nest (each half-width reaches the previous level's neighbours), so around
    a best angle the drift is known on a 0.25°, then 0.05°, then 0.01° lattice."""
    known = dict(zip(gam.tolist(), drift.tolist(), strict=True))
    for step, half in _LEVELS:
        finite = [(error_key(d), g) for g, d in known.items() if math.isfinite(d)]
        if not finite:
            break
        new = set()
        for _, g in sorted(finite)[:3]:
            c = round(math.degrees(g) * 100.0 / step)
            for j in range(c - half, c + half + 1):
                x = math.radians(j * step / 100.0)
                if lo <= x <= hi and x not in known:
                    new.add(x)
        for x in sorted(new):
            known[x] = hop.drift(x, label)
    g_all = np.array(sorted(known))
    return g_all, np.array([known[x] for x in g_all.tolist()])


def _pick(hop, gam, drift, curve, ballistic):
    """Least drift, ties by effort; returns (gamma_f, plan effort), skipping unflyable plans.

    The planned effort is unimodal in ``γ_f``, least at the unguided arc's impact angle (zero)
    or, when the launch is not ballistic, near the least point of the candidate curve. So among
    tied angles the cheapest is the one nearest that angle from above or from below; both are
    planned and the cheaper is taken. ``curve()`` gives the candidate curve ``(γ_f, effort)``;
    it is only planned when there is a tie to break and no unguided arc to centre on.
    """
    keys = np.array([error_key(d) for d in drift.tolist()], dtype=np.int64)
    centre = None if ballistic is None else snap_gamma(ballistic)
    while (keys < error_key(math.inf)).any():
        kmin = int(keys.min())
        ties = np.flatnonzero(keys <= kmin + error_key(TIE_DRIFT))
        if centre is None and ties.size > 1:
            curve_g, curve_e = curve()
            ok = np.isfinite(curve_e)
            if ok.any():
                cheapest = min(zip(curve_g[ok].tolist(), curve_e[ok].tolist(), strict=True),
                               key=lambda t: (effort_key(t[1]), t[0]))
                centre = snap_gamma(cheapest[0])
            else:
                centre = 0.5 * (gam[0] + gam[-1])
        if centre is None:  # a single least-drift angle: nothing to break
            below, above = ties, ties[:0]
        else:
            below = ties[gam[ties] <= centre]
            above = ties[gam[ties] > centre]
        picks = []
        if below.size:
            picks.append(int(below[np.argmax(gam[below])]))
        if above.size:
            picks.append(int(above[np.argmin(gam[above])]))
        efforts = [(hop.plan_effort(float(gam[i])), i) for i in picks]
        good = [(effort_key(e), i, e) for e, i in efforts if math.isfinite(e)]
        if good:
            _, i, e = min(good)
            return float(gam[i]), e
        keys[picks] = error_key(math.inf)
    if hop.launch_blocked:
        raise InfeasibleHop(hop.launch_blocked)
    raise InfeasibleHop(
        "no impact angle in planner.impact_angle_range_deg can be flown to a valid landing "
        "(the ground is too close to the arc, the angle grazes the ground at the aim, or the "
        "bounces leave the terrain)"
    )


@dataclass(frozen=True, eq=False)
class ChoiceContext:
    """What every impact-angle choice of one mission run is made with, built once per run
    (:func:`hopmission.planner.execute.run.run_mission`) and taken by each step of a hop's decision:
    the routing (:func:`~hopmission.planner.decide.route.plan_route`), the approach
    (:func:`~hopmission.planner.decide.approach.plan_approach`) and the choice
    (:func:`choose_impact_angle`).

    Attributes
    ----------
    mission : hopmission.planner.mission.Mission
        The terrain, gravity, robot, guidance, bounce and planner settings, the dispersions.
    navigation : hopmission.guidance.navigation.NavSettings or None
        Robust mode: the navigation the dispersed outcomes fly with; None: the mission's
        ``navigation``. A campaign's nominal plan is flown on the truth and weighs here the
        navigation its runs fly with.
    workers : hopmission.planner.decide.workers.Workers or None
        The processes an approach's via sites are planned on; None: one after another, in
        this process. The plan is the same for any number.
    """

    mission: object
    navigation: object = None
    workers: object = None

    @property
    def outcome_navigation(self):
        """The navigation the robust outcomes fly with (None: on the true state)."""
        return self.mission.navigation if self.navigation is None else self.navigation


@dataclass(frozen=True, eq=False)
class Spread:
    """Where a hop's dispersed outcomes start, and what each knows there (robust mode): the
    previous hop's :attr:`ImpactChoice.settle_samples` and
    :attr:`ImpactChoice.knowledge_samples`.

    Attributes
    ----------
    points : ndarray, shape (REPORT_SAMPLES, 3)
        The outcomes' start points (m).
    knowledge : tuple of ndarray or None
        With navigation: each outcome's knowledge at rest
        (:attr:`hopmission.planner.decide.robust.FlownOutcomes.knowledge`), aligned with ``points``.
    """

    points: np.ndarray
    knowledge: tuple | None = None

    @classmethod
    def of(cls, points, knowledge=None):
        """The spread of ``points`` (None when there are none: no robust choice made)."""
        return None if points is None else cls(points, knowledge)


@dataclass(frozen=True, eq=False)
class HopToChoose:
    """One hop whose impact angle and aim are to be chosen.

    Attributes
    ----------
    start : ndarray, shape (3,)
        Launch point on the terrain (m); with navigation, where the robot believes it is.
    target : ndarray, shape (3,)
        The waypoint, or the site the hop is for (m).
    fixed : float or None
        A fixed impact angle (rad) from the mission or the waypoint; None: the mission's
        ``planner.impact_angle`` (``"auto"`` or a number).
    label : str
        Names the hop in messages.
    index : int
        Index of the hop in its run (robust mode: selects the hop's draws).
    knowledge : hopmission.guidance.navigation.NavKnowledge or None
        With navigation: what the robot knows at the start (robust mode: each outcome's
        knowledge is drawn from it).
    spread : Spread or None
        Robust mode: where the dispersed runs start this hop; None: the start dispersed by
        ``dispersions.start_position``.
    flown : bool
        Robust mode: fly the chosen pair's reported outcomes from their starts with the hop's
        law (as a map error or navigation does anyway), so that ``settle_samples`` has a nan
        row for every outcome that does not land -- e.g. one that starts too far for the
        planned launch speed. Default: the landings from energy, through the chain only.
    """

    start: np.ndarray
    target: np.ndarray
    fixed: float | None = None
    label: str = "hop"
    index: int = 0
    knowledge: object = None
    spread: Spread | None = None
    flown: bool = False


def choose_impact_angle(context, hop):
    """Choose ``γ_f`` (and the aim) for a hop toward its waypoint.

    Parameters
    ----------
    context : ChoiceContext
        The mission run the hop belongs to.
    hop : HopToChoose
        The hop: its start and waypoint (m), fixed angle, label, index, what the robot knows,
        where the dispersed runs start.

    Returns
    -------
    ImpactChoice

    Raises
    ------
    InfeasibleHop
        If no angle in the range gives a valid landing.
    """
    with evaluation_budget(PLAN_BUDGET):
        return _choose(context, hop)


def _choose(context, ask):
    """:func:`choose_impact_angle` inside its planning budget."""
    mission = context.mission
    pl = mission.planner
    fixed, lo, hi = _angle_range(pl, ask.fixed)
    target = np.asarray(ask.target, dtype=float)
    label = ask.label
    hop = _Hop(mission, ask.start, target)
    found = None
    robust = None
    if pl.aim == "compensate" and objective(mission) == "robust":
        robust = _robust_model(mission, ask.start, ask.spread, ask.index)
    if pl.aim == "compensate":
        found = _pinpoint(hop, ask, fixed, (lo, hi), robust, context.outcome_navigation)
    if found is None:
        hop.set_aim(target)
        gamma_f, effort, scans = _choose_here(hop, fixed, lo, hi, pl, label)
        chain = hop.chain(gamma_f, label)
        iterations = 0
    else:
        gamma_f, effort, iterations = found.gamma_f, found.effort, found.evaluations
        chain = hop.chain(gamma_f, label)
        scans = None  # the record's alone: CandidateCurves makes it when read
    spread = math.nan if chain is None else _spread(hop, gamma_f, target if pl.aim ==
                                                    "compensate" else hop.aim, label)
    residual = math.nan
    if chain is not None and pl.aim == "compensate":
        residual = math.hypot(*(chain.settle[:2] - target[:2]))
    mode = "auto" if fixed is None else "fixed"
    if chain is None:
        raise InfeasibleHop(
            f"impact angle {math.degrees(gamma_f):.2f}° gives no valid landing at the aim "
            f"(the ground there slopes at {math.degrees(hop.surface):.2f}° along the hop, or the "
            "bounces leave the terrain)"
        )
    return ImpactChoice(
        gamma_f=gamma_f,
        aim=hop.aim.copy(),
        mode=mode,
        evidence=_evidence(hop, (lo, hi), scans, pl, fixed, label),
        predicted=chain,
        predicted_effort=effort,
        launch_speed=hop.speed,
        plan=hop.plan(gamma_f),
        compensation_residual=residual,
        compensation_iterations=iterations,
        predicted_final_error=(math.nan if chain is None
                               else float(math.hypot(*(chain.settle[:2] - target[:2])))),
        search=None if found is None else found.search,
        objective="nominal" if robust is None or found is None else "robust",
        predicted_final_error_q=math.nan if found is None else found.quantile,
        settle_samples=None if found is None else found.samples,
        knowledge_samples=None if found is None else found.knowledge,
        risk_quantile=math.nan if robust is None or found is None else robust.q,
        predicted_final_error_spread=spread,
    )


def _evidence(hop, span, scans, pl, fixed, label):
    """The :class:`CandidateCurves` of the choice the hop is aimed at: its drift scan
    (``scans`` when the choice made it, else at every whole degree of ``span`` and the unguided
    arc's angle) and candidate curve, computed when first read."""
    ballistic = hop.ballistic_angle()
    return CandidateCurves(hop, (span[0], span[1], [] if ballistic is None else [ballistic],
                                 scans, pl, fixed, label, evaluation_budget_left()))


def _angle_range(pl, fixed):
    """``(fixed, lo, hi)``: the fixed angle in force (the hop's, else a numeric
    ``planner.impact_angle``, else None) and the range of ``γ_f`` searched (rad), widened to
    hold it."""
    if fixed is None and pl.impact_angle != "auto":
        fixed = float(pl.impact_angle)
    lo, hi = pl.impact_angle_range
    if fixed is not None:
        lo, hi = min(lo, fixed), max(hi, fixed)
    return fixed, lo, hi


def _choose_here(hop, fixed, lo, hi, pl, label):
    """γ_f and its planned effort at the hop's current aim, with the drift scan the choice
    made (None with a fixed angle: the record's alone, made when read)."""
    if fixed is not None:
        return float(fixed), hop.plan_effort(float(fixed)), None
    ballistic = hop.ballistic_angle()
    gam, drift = _scan(hop, lo, hi, [] if ballistic is None else [ballistic], label)
    gam, drift = _refine(hop, gam, drift, lo, hi, label)

    def curve():
        curve_g, curve_e, _ = _curve(hop, pl, None, label, with_drift=False)
        return curve_g, curve_e

    gamma_f, effort = _pick(hop, gam, _steady_drift(hop, gam, drift, label), curve, ballistic)
    return gamma_f, effort, (gam, drift)


def _landing(hop, gamma_f):
    """The landing the plan expects at the hop's current aim, as
    :func:`hopmission.planner.decide.steady.steadiness` takes it, or None when it is not valid."""
    if hop.surface - gamma_f < MIN_SURFACE_ANGLE or hop.state.v_land is None:
        return None
    return (hop.state.xyz, float(gamma_f), hop.heading, hop.state.v_land)


_BEHIND = 1e6
"""Added to the nominal drift (m) of an angle not scored on its perturbed landings."""


def _steady_drift(hop, gam, drift, label):
    """The drifts :func:`_pick` chooses from: every angle tied with the least drift and the
    :data:`STEADY_CANDIDATES` least-drift angles (within :data:`STEADY_BAND` of the least),
    scored by their largest drift under the guidance's landing accuracy; every other angle
    behind them, in its order of nominal drift."""
    finite = np.flatnonzero(np.isfinite(drift))
    if finite.size == 0:
        return drift
    keys = np.array([error_key(d) for d in drift[finite].tolist()], dtype=np.int64)
    order = finite[np.lexsort((gam[finite], keys))]
    best = float(drift[order[0]])
    # every angle tied with the least drift (the effort breaks those ties), and the next best
    tied = [int(i) for i in finite[keys <= keys.min() + error_key(TIE_DRIFT)]]
    top = list(dict.fromkeys(tied + [int(i) for i in order[:STEADY_CANDIDATES]
                                     if drift[i] <= best + STEADY_BAND]))
    landings = [_landing(hop, float(gam[i])) for i in top]
    st = steadiness(World(hop.terrain, hop.g, hop.settings),
                    [x for x in landings if x is not None], hop.aim, label=label,
                    wide=hop.settings.rule.chain != "point")
    # the others (and a candidate with an invalid perturbed landing) stay in line behind,
    # in their order of nominal drift: the pick skips angles whose plan cannot be flown
    out = np.where(np.isfinite(drift), _BEHIND + drift, np.inf)
    worst = iter(st.worst.tolist())
    for i, x in zip(top, landings, strict=True):
        if x is not None:
            w = next(worst)
            if math.isfinite(w):
                out[i] = w
    return out


def _spread(hop, gamma_f, target, label):
    """:attr:`ImpactChoice.predicted_final_error_spread` of ``gamma_f`` at the current aim."""
    x = _landing(hop, gamma_f)
    if x is None:
        return math.nan
    return float(steadiness(World(hop.terrain, hop.g, hop.settings), [x], target,
                            label=label).spread[0])


def _steady_ranking(hop, found, at, W, label):
    """``found`` with its candidates re-ranked by their worst final error under the guidance's
    landing accuracy: the refined candidates and the :data:`STEADY_CANDIDATES` best evaluated
    pairs within :data:`STEADY_BAND` of the best, each scored on its nominal and perturbed
    landings (one batch). The candidate map (``evaluated``) keeps the nominal errors."""
    finite = sorted((c for c in found.evaluated if math.isfinite(c.error)), key=rank)
    if not finite:
        return found
    best = finite[0].error
    pool = list(dict.fromkeys([c for c in found.ranked if math.isfinite(c.error)]
                              + [c for c in finite[:STEADY_CANDIDATES]
                                 if c.error <= best + STEADY_BAND]))
    keep, landings = [], []
    for c in pool:
        if at(c.aim):
            x = _landing(hop, c.gamma_f)
            if x is not None:
                keep.append(c)
                landings.append(x)
    if not keep:
        return found
    st = steadiness(World(hop.terrain, hop.g, hop.settings), landings, W, label=label,
                    wide=hop.settings.rule.chain != "point")
    ranked = sorted((Candidate(c.aim, c.gamma_f, float(w) if math.isfinite(w)
                               else _BEHIND + c.error)
                     for c, w in zip(keep, st.worst.tolist(), strict=True)), key=rank)
    return dataclasses.replace(found, ranked=ranked)


def _curve(hop, pl, fixed, label, with_drift=True):
    """The candidate curve at the hop's current aim: ``K = planner.candidates`` evenly spaced
    ``γ_f`` over the range, their planned effort (``nan`` with a fixed angle) and drift."""
    curve_g = np.linspace(*pl.impact_angle_range, pl.candidates)
    gl = curve_g.tolist()
    curve_d = np.array([hop.drift(x, label) for x in gl]) if with_drift else None
    if fixed is None:
        hop.plan_many(gl)
        curve_e = np.array([hop.plan_effort(x) for x in gl])
    else:
        curve_e = np.full(curve_g.size, np.nan)
    return curve_g, curve_e, curve_d


def objective(mission):
    """The pinpoint objective in force: ``planner.objective``, else ``"robust"`` when the
    mission has non-zero ``dispersions``, else ``"nominal"``."""
    if mission.planner.objective is not None:
        return mission.planner.objective
    d = mission.dispersions
    return "robust" if d is not None and not d.zero else "nominal"


def _flown_outcomes(hop, ask, gamma_f, robust, navigation, n=REPORT_SAMPLES):
    """The robust model's first ``n`` outcomes of ``(aim, gamma_f)`` flown with the hop's law,
    over the raised map or on the estimated state with ``navigation``
    (:func:`hopmission.planner.decide.robust.fly_outcomes`); the navigation draws from a planning
    seed of their own."""
    m = hop.m
    seed = 0 if m.seed is None else m.seed
    vehicle = Vehicle.of(m.robot, navigation)
    law = HopToFly(hop.start, hop.aim, gamma_f, hop.speed, hop.plan(gamma_f)).law(
        vehicle, m.guidance, hop.g)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, int(ask.index), n]))
    knowing = OutcomeKnowledge(knowledge=ask.knowledge, rng=rng,
                               carried=None if ask.spread is None else ask.spread.knowledge)
    return fly_outcomes(robust, FlownPair(law, hop.speed, hop.aim, ask.label),
                        World(hop.terrain, hop.g, hop.settings), vehicle, n=n, knowing=knowing)


def _robust_model(mission, start, spread, hop_index):
    """The dispersed outcomes of this hop (:class:`~hopmission.planner.decide.robust.RobustModel`),
    starting where ``spread`` says (None: the start dispersed by
    ``dispersions.start_position``)."""
    d = mission.dispersions if mission.dispersions is not None else Dispersions()
    seed = mission.seed if mission.seed is not None else 0
    if spread is None:
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, 1 << 20]))
        xy = np.asarray(start, float)[:2] + d.start_position * rng.standard_normal(
            (REPORT_SAMPLES, 2))
        z = np.asarray(mission.terrain.height(xy[:, 0], xy[:, 1]), float)
        starts = np.column_stack([xy, z])
        z = np.where(np.isfinite(z), z, float(start[2]))
    else:
        starts = np.asarray(spread.points, float)
        z = np.where(np.isfinite(starts[:, 2]), starts[:, 2], float(start[2]))
    model = RobustModel.for_hop(d, mission.planner.risk_quantile, seed, hop_index, z,
                                starts=starts)
    if model.tilt_z is None and mission.bounce.model == "mujoco" and mission.robot.shape == "box":
        # the chain sees the attitude: no tilt drawn, but on the estimate the attitude
        # knowledge error still turns the body, as in a campaign run
        model = dataclasses.replace(model, tilt_z=np.zeros((REPORT_SAMPLES, 2)))
    return model


class _Sites:
    """The landing-site test of the aims a search visits, for one hop and its waypoint:
    whether an aim is a landing site (on the terrain, no steeper than
    ``planner.max_landing_slope_deg``, within ``robot.max_launch_speed``), each aim's geometry
    kept as an :class:`_AimState` for revisits, and the hop aimed at the aim last tested when
    it is one."""

    def __init__(self, hop, target, max_slope, max_speed):
        self.hop = hop
        self.W = (float(target[0]), float(target[1]))
        self.wz = float(target[2])
        self.max_slope = max_slope
        self.max_speed = max_speed
        self.seen = {}  # aim -> (landing site?, its _AimState or None)
        self.heights = {}  # aim -> the terrain's (height, slope) there, looked up for many
        self.last = None  # the aim last tested
        self.last_ok = None

    def look_up(self, pairs):
        """The heights and slopes at the aims of ``pairs`` not yet seen, in one call."""
        new = list({a for a, _ in pairs if a not in self.seen and a not in self.heights})
        if new:
            t = self.hop.terrain
            xy = np.array(new)
            z = t.height(xy[:, 0], xy[:, 1]).tolist()
            sl = t.slope_at(xy[:, 0], xy[:, 1]).tolist()
            self.heights.update(zip(new, zip(z, sl, strict=True), strict=True))

    def at(self, aim):
        """Aim the hop at the horizontal point ``aim`` (a tuple); False when it is no landing
        site (then the hop's geometry is not to be used)."""
        if self.last_ok is not None and aim == self.last:
            return self.last_ok
        hop = self.hop
        seen = self.seen.get(aim)
        if seen is not None:
            ok, state = seen
            if state is not None:
                hop.use(state)
        else:
            z, slope = self.heights.pop(aim, (None, None))
            if aim == self.W:
                z = self.wz
            elif z is None:
                z = float(hop.terrain.height(aim[0], aim[1]))
            state = None
            if math.isfinite(z):
                try:
                    state = hop.set_aim(np.array([aim[0], aim[1], z]), slope)
                except InfeasibleHop:
                    pass
            ok = state is not None and state.slope_at_aim <= self.max_slope and (
                self.max_speed is None or state.speed <= self.max_speed)
            self.seen[aim] = (ok, state)
        self.last, self.last_ok = aim, ok
        return ok


class _Objectives:
    """The objectives a pinpoint search evaluates pairs ``(aim, γ_f)`` by, for one hop: the
    nominal final error (:meth:`nominal`), and with a
    :class:`~hopmission.planner.decide.robust.RobustModel` the quantile of the final error over the
    dispersed outcomes (:meth:`quantiles`, :meth:`outcomes`); each a batch of settle chains."""

    def __init__(self, sites, label, robust=None):
        self.sites = sites
        self.label = label
        self.robust = robust

    def nominal(self, pairs):
        """``(final error, settle point)`` of many pairs: one vectorised settle chain
        (:func:`~hopmission.planner.world.bounce.settle_many`) for the valid ones."""
        hop, at, W = self.sites.hop, self.sites.at, self.sites.W
        terrain = hop.terrain
        rows, r, v, heading = [], [], [], []
        self.sites.look_up(pairs)
        for i, (aim, g) in enumerate(pairs):
            if not at(aim):
                continue
            st = hop.state  # the aim's geometry (read once: the hop's attributes are its)
            if st.surface - g < MIN_SURFACE_ANGLE or st.v_land is None:
                continue
            c, vl, psi = math.cos(g), st.v_land, st.heading
            rows.append(i)
            r.append(st.xyz)
            v.append((vl * c * math.cos(psi), vl * c * math.sin(psi), vl * math.sin(g)))
            heading.append(psi)
        out = [(math.inf, None)] * len(pairs)
        # a few pairs: the scalar chain is cheaper (a rigid-body model has no scalar chain)
        if 0 < len(rows) < _SCALAR_BELOW and hop.settings.rule.chain == "point":
            for i, ri, vi, psi in zip(rows, r, v, heading, strict=True):
                try:
                    end = settle_ends(terrain, LandingState(ri, vi, heading=psi), hop.g,
                                      hop.settings, label=self.label)[1]
                except MissionError:
                    raise
                except ValueError:  # InfeasibleHop, or not a landing (settle_many: invalid)
                    continue
                out[i] = (math.hypot(end[0] - W[0], end[1] - W[1]), end[:2])
        elif rows:
            b = settle_many(terrain, LandingState(r, v, heading=heading), hop.g, hop.settings,
                            label=self.label)
            sx, sy = b.settle[:, 0].tolist(), b.settle[:, 1].tolist()
            for k, (i, ok) in enumerate(zip(rows, b.ok.tolist(), strict=True)):
                if ok:
                    out[i] = (math.hypot(sx[k] - W[0], sy[k] - W[1]), (sx[k], sy[k]))
        return out

    def outcomes(self, aim, g, n):
        """``(nominal settle (3,), settle points (n, 3) or None)`` of the first ``n``
        dispersed outcomes of a pair (None: not a valid landing)."""
        hop = self.sites.hop
        terrain = hop.terrain
        c, psi = math.cos(g), hop.heading
        u = np.array([c * math.cos(psi), c * math.sin(psi), math.sin(g)])
        st = hop.state
        r, v = self.robust.landings(World(terrain, hop.g, hop.settings), st.xyz, u, st.speed,
                                     st.v_land, n)
        shift = np.concatenate([[0.0], self.robust.mu_shift[:n]])
        fshift = None if self.robust.friction_shift is None else \
            np.concatenate([[0.0], self.robust.friction_shift[:n]])
        tilt = self.robust.tilts(psi, n)
        if tilt is not None:  # the nominal outcome lands face-first
            tilt = np.concatenate([np.zeros((1, 3)), tilt])
        ok = np.isfinite(v[:, 0])
        b = settle_many(terrain, LandingState(np.where(ok[:, None], r, hop.state.xyz), v,
                                           heading=psi, restitution_shift=shift,
                                           friction_shift=fshift, tilt=tilt),
                        hop.g, hop.settings, label=self.label)
        ok = b.ok & ok
        if not ok[0]:
            return None, None
        up = np.concatenate([[0.0], self.robust.height_shift[:n]])
        return b.settle[0], np.where(ok[1:, None], b.settle[1:] + up[1:, None] * (0, 0, 1),
                                     np.nan)

    def quantiles(self, pairs):
        """``(quantile of the final error, nominal settle point)`` of many pairs: one
        vectorised settle chain over every pair's outcomes."""
        hop, at, W = self.sites.hop, self.sites.at, self.sites.W
        terrain = hop.terrain
        n = SEARCH_SAMPLES
        rows, aims, us, speeds, vl, heading = [], [], [], [], [], []
        self.sites.look_up(pairs)
        for i, (aim, g) in enumerate(pairs):
            if not at(aim):
                continue
            st = hop.state  # the aim's geometry (read once: the hop's attributes are its)
            if st.surface - g < MIN_SURFACE_ANGLE or st.v_land is None:
                continue
            c, psi = math.cos(g), st.heading
            rows.append(i)
            aims.append(st.xyz)
            us.append((c * math.cos(psi), c * math.sin(psi), math.sin(g)))
            speeds.append(st.speed)
            vl.append(st.v_land)
            heading.append(psi)
        out = [(math.inf, None)] * len(pairs)
        if not rows:
            return out
        ra, va = self.robust.landings(World(terrain, hop.g, hop.settings), aims, us, speeds, vl, n)
        ra = np.where(np.isfinite(va[:, :, :1]), ra, np.asarray(aims)[:, None, :])
        heading = np.asarray(heading)
        # the nominal outcomes first: only the pairs within ROBUST_NOMINAL are scored on their
        # dispersed outcomes (about half of the pairs a search visits are not)
        b0 = settle_many(terrain, LandingState(ra[:, 0], va[:, 0], heading=heading,
                                            restitution_shift=0.0),
                         hop.g, hop.settings, label=self.label)
        e0 = np.hypot(b0.settle[:, 0] - W[0], b0.settle[:, 1] - W[1])
        # at the planner's resolution, as error_key compares (inf and nan fail the test)
        keep = np.flatnonzero(b0.ok & np.isfinite(va[:, 0, 0])
                              & (np.round(e0 / ERROR_RESOLUTION) <= error_key(ROBUST_NOMINAL)))
        if keep.size == 0:
            return out
        vv = va[keep, 1:].reshape(-1, 3)
        tilt = self.robust.tilts(heading[keep], n)  # about each pair's own axes
        b = settle_many(terrain, LandingState(
            ra[keep, 1:].reshape(-1, 3), vv, heading=np.repeat(heading[keep], n),
            restitution_shift=np.tile(self.robust.mu_shift[:n], keep.size),
            friction_shift=None if self.robust.friction_shift is None
            else np.tile(self.robust.friction_shift[:n], keep.size),
            tilt=None if tilt is None else tilt.reshape(-1, 3)),
                        hop.g, hop.settings, label=self.label)
        err = np.hypot(b.settle[:, 0] - W[0], b.settle[:, 1] - W[1])
        err = np.where(b.ok & np.isfinite(vv[:, 0]), err, np.inf).reshape(keep.size, n)
        qs = quantile(err, self.robust.q)
        for k, q in zip(keep.tolist(), qs.tolist(), strict=True):
            out[rows[k]] = (float(q), (float(b0.settle[k, 0]), float(b0.settle[k, 1])))
        return out


def _pinpoint(hop, ask, fixed, span, robust, navigation):
    """The (aim, γ_f) of least predicted final error (:func:`~.pinpoint.search`) -- with a
    :class:`~.robust.RobustModel`, of least final-error quantile among the pairs whose nominal
    final error is at most :data:`ROBUST_NOMINAL`, searched again from the nominal search's
    pairs --, ties broken by the lower planned effort among flyable pairs: a :class:`_Found`,
    the hop's aim set to the chosen one, or None when no searched pair can be flown (the
    caller then aims at the waypoint). ``span`` is the range of ``γ_f`` (rad), ``navigation``
    what the robust outcomes fly with."""
    m = hop.m
    target = np.asarray(ask.target, dtype=float)
    W = (float(target[0]), float(target[1]))
    sites = _Sites(hop, target, m.planner.max_landing_slope, m.robot.max_launch_speed)
    obj = _Objectives(sites, ask.label, robust)
    ballistic = hop.ballistic_angle() if fixed is None else None
    angles = Angles(span[0], span[1], fixed, () if ballistic is None else (ballistic,))
    d = math.hypot(W[0] - float(hop.start[0]), W[1] - float(hop.start[1]))
    # robust mode: the nominal search maps the pairs within ROBUST_NOMINAL from more seeds
    found = search(obj.nominal, W, angles, max_radius=0.75 * d, refinement=Refinement(
        seeds=pinpoint_seeds if robust is None else ROBUST_NOMINAL_SEEDS))
    if robust is None:  # robust mode scores dispersed outcomes, far wider than these
        found = _steady_ranking(hop, found, sites.at, W, ask.label)
    else:
        found = _robust_search(hop, ask, obj, angles, found, navigation)
    return _flyable_choice(hop, ask, obj, found, navigation)


def _robust_search(hop, ask, obj, angles, found, navigation):
    """The robust search of :func:`_pinpoint` after its nominal search ``found``: the same
    global search on the quantiles of the dispersed outcomes (``obj.robust``), seeded also by
    every pair the nominal search found within :data:`ROBUST_NOMINAL` (most of the lattice is
    outside it). Flying on the estimate (``navigation``), ``obj.robust`` first takes what
    navigation adds to each outcome's landing, measured on a pilot flight of the nominal
    search's best pair."""
    W = obj.sites.W
    if navigation is not None and found.ranked:
        best = found.ranked[0]
        if obj.sites.at(best.aim):
            pilot = _flown_outcomes(hop, ask, best.gamma_f, obj.robust, navigation,
                                    n=SEARCH_SAMPLES)
            obj.robust = obj.robust.with_navigation(pilot, hop.state.xyz, best.gamma_f,
                                                    hop.heading, hop.speed, hop.g)
    inside = [(c.aim, c.gamma_f) for c in found.evaluated
              if error_key(c.error) <= error_key(ROBUST_NOMINAL)]
    stride = max(1, math.ceil(len(inside) / ROBUST_INSIDE))
    inside = [(c.aim, c.gamma_f) for c in found.ranked] + inside[::stride]
    return search(obj.quantiles, W, angles, radius=found.radius, refinement=Refinement(
        seeds=ROBUST_SEEDS, resolution=ROBUST_RESOLUTION, extra_pairs=tuple(inside)))


def _flyable_choice(hop, ask, obj, found, navigation):
    """The choice among ``found``'s pairs (a :class:`_Found`, or None): the ties, by planned
    effort; else the first flyable pair in order of error (the baseline's whole degrees are
    among them, so the choice is never predicted worse than the best flyable angle aimed at
    the waypoint, unless :data:`_MAX_PLANS` plans all fail). In robust mode with its
    reported outcomes."""
    ties = found.ties()
    rest = sorted((c for c in found.evaluated if math.isfinite(c.error)), key=rank)
    tried = set()
    for group in (ties, rest):
        flyable = _flyable(hop, obj.sites.at, group, tried, first=group is rest)
        if flyable:
            e, _, c = min(flyable, key=lambda t: (effort_key(t[0]), rank(t[2])))
            obj.sites.at(c.aim)
            q, samples, known = _reported(hop, ask, obj, c, navigation)
            return _Found(gamma_f=c.gamma_f, effort=e, evaluations=len(found.evaluated),
                          search=found, quantile=q, samples=samples, knowledge=known)
    return None


def _flyable(hop, at, group, tried, first):
    """``[(planned effort, error, candidate)]`` of the flyable pairs of ``group`` not yet in
    ``tried`` (each planned once, at most :data:`_MAX_PLANS` in all); with ``first``, only
    the first flyable one."""
    flyable = []
    for c in group:
        if (c.aim, c.gamma_f) in tried:
            continue
        if len(tried) >= _MAX_PLANS:
            break
        tried.add((c.aim, c.gamma_f))
        at(c.aim)
        e = hop.plan_effort(c.gamma_f)
        if math.isfinite(e):
            flyable.append((e, c.error, c))
            if first:
                break
    return flyable


def _reported(hop, ask, obj, c, navigation):
    """``(quantile, settle points, knowledge)`` of the chosen pair ``c``'s reported outcomes
    in robust mode (flown with its law where a map error, navigation or ``ask.flown`` asks for
    it, else from its landings through the chain); ``(nan, None, None)`` otherwise."""
    robust = obj.robust
    q, samples, known = math.nan, None, None
    if robust is not None and (ask.flown or np.any(robust.height_shift != 0.0)
                               or navigation is not None):
        flown = _flown_outcomes(hop, ask, c.gamma_f, robust, navigation)
        samples, known = flown.settle, flown.knowledge
    elif robust is not None:
        _, samples = obj.outcomes(c.aim, c.gamma_f, REPORT_SAMPLES)
    if samples is not None:
        W = obj.sites.W
        errs = np.hypot(samples[:, 0] - W[0], samples[:, 1] - W[1])
        q = float(quantile(np.where(np.isfinite(errs), errs, np.inf), robust.q))
    return q, samples, known
