"""Robust pinpointing: the final error's quantile under the mission's dispersions.

A campaign (:mod:`hopmission.planner.execute.campaign`) flies every hop from where the previous one
settled, with launch-speed and restitution errors drawn per hop. The guidance takes out the
launch errors in flight (landing misses below a millimetre, impact-angle errors of thousandths of
a degree, measured in the campaigns), so what reaches the settle point is what the guidance cannot
correct:

* the landing **speed**, which energy conservation fixes from the launch speed and the height of
  the actual start (the thrust is lateral): ``V_j² = (V₀ + σ_V z_j)² - 2 g (z_aim - z_start,j)``,
  with the start heights ``z_start,j`` those of the previous hop's predicted settle points (or of
  the first start dispersed by ``dispersions.start_position``);
* the **restitution** of the patches the chain meets, shifted by ``σ_μ z'_j`` (clipped to
  [0, 1]), as the campaign does;
* the **attitude at touchdown** (``dispersions.touchdown_tilt_deg``, MuJoCo's box): each
  outcome's body meets the ground turned from face-first by ``σ_t (z_a e_along + z_c
  e_across)`` about the hop's along- and cross-track axes, the campaign's tilt
  (:func:`hopmission.planner.world.hops.touchdown_tilts`), its draws from a stream of their own
  (:data:`~hopmission.planner.world.hops.TILT_STREAM`) so that every other draw is as without
  them; flown on the estimate, turned further by the outcome's attitude knowledge error at
  contact, as a campaign run is;
* the **elevation map's error** ``ε_j = σ_h z''_j`` (``dispersions.terrain_height``): the true
  ground around the landing is the map raised by ``ε_j``, so the robot meets it earlier or later
  on its arc, at ``a + u s_j`` with ``s_j = n_z ε_j / (n · u)`` (``u`` the landing direction,
  ``n`` the aim patch's normal: the arc taken straight over its last ``|s_j|`` and the patch
  plane extended), and the chain runs on the raised ground (the next hop's starts are ``ε_j``
  higher).

The landing point is the aim (moved by ``s_j`` with a map error) and the landing direction the
planned ``(γ_f, ψ)``. For a candidate pair the ``S`` landing states go through the vectorised settle
chain (:func:`hopmission.planner.world.bounce.settle_many`) and the objective is the
``risk_quantile`` of the horizontal final errors (failed chains count as infinitely far). The
standard normal draws are common to every candidate of a hop (common random numbers) and come from a
fixed planning seed, so plans are reproducible and candidates are compared on the same outcomes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..world.hops import (
    TILT_STREAM,
    BounceShifts,
    LaunchErrors,
    Launches,
    fly_rows,
    launch_speeds,
    launch_velocities,
    settle_landed,
    touchdown_tilts,
)

__all__ = ["SEARCH_SAMPLES", "REPORT_SAMPLES", "RobustModel", "FlownOutcomes", "FlownPair",
           "OutcomeKnowledge", "quantile", "map_raise", "fly_outcomes"]

SEARCH_SAMPLES = 64
"""Dispersed outcomes per candidate pair during the search."""
REPORT_SAMPLES = 400
"""Dispersed outcomes of the chosen pair: its reported quantile and the next hop's starts."""


def map_raise(start, aim, eps_before, eps):
    """The raise of the true ground over the map along one hop, per run (a map error).

    ``eps_before`` under the start, ``eps`` from halfway to the aim on, linear in between
    along start → aim: the ground the robot launches from is the one it settled on, and the
    ground around the landing is the map raised by the hop's own error.

    Parameters
    ----------
    start : ndarray, shape (N, 3)
        The runs' starts (m).
    aim : array_like, shape (3,) or (N, 3)
        The hop's aim, or each run's (m).
    eps_before, eps : ndarray, shape (N,)
        The raise under each run's start and around its landing (m).

    Returns
    -------
    callable
        ``offset(runs, x, y) -> dz`` (m), the ``ground_offset`` of
        :func:`hopmission.guidance.batch.fly_batch`.
    """
    sx, sy = start[:, 0], start[:, 1]
    aim = np.asarray(aim, dtype=float)
    ux, uy = aim[..., 0] - sx, aim[..., 1] - sy
    n2 = np.maximum(ux * ux + uy * uy, 1e-12)

    def offset(runs, x, y):
        lam = np.clip(2.0 * ((x - sx[runs]) * ux[runs] + (y - sy[runs]) * uy[runs]) / n2[runs],
                      0.0, 1.0)
        return eps_before[runs] + lam * (eps[runs] - eps_before[runs])
    return offset


def quantile(errors, q):
    """The ``q`` quantile of ``errors`` along the last axis; ``inf`` counts as the largest.

    Parameters
    ----------
    errors : array_like, shape (..., S)
        Final errors (m), ``inf`` for a failed outcome.
    q : float
        Quantile in (0, 1).

    Returns
    -------
    ndarray, shape (...)
        Linear interpolation between order statistics (numpy's default); ``inf`` when the
        quantile falls among the failures.
    """
    e = np.sort(np.asarray(errors, dtype=float), axis=-1)
    n = e.shape[-1]
    pos = q * (n - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, n - 1)
    w = pos - lo
    a, b = e[..., lo], e[..., hi]
    with np.errstate(invalid="ignore"):
        out = np.where(np.isinf(b), np.inf, a + w * (b - a))
    return out


@dataclass(frozen=True, eq=False)
class RobustModel:
    """The dispersed outcomes of one hop's candidate pairs.

    Attributes
    ----------
    q : float
        The quantile minimised, ``planner.risk_quantile``.
    speed_sigma : float
        σ of the launch speed (m/s), ``dispersions.launch_speed``.
    z : ndarray, shape (REPORT_SAMPLES, 2)
        Standard normal draws (launch speed, restitution) of the hop; the search uses the
        first :data:`SEARCH_SAMPLES`.
    mu_shift : ndarray, shape (REPORT_SAMPLES,)
        Restitution shift of each outcome (``dispersions.restitution`` × draw).
    friction_shift : ndarray, shape (REPORT_SAMPLES,)
        Friction shift of each outcome (``dispersions.friction`` × draw; the ``impulse``
        model).
    start_z : ndarray, shape (REPORT_SAMPLES,)
        Height of each outcome's start (m).
    height_shift : ndarray, shape (REPORT_SAMPLES,)
        The map's error under each outcome's landing (m; ``dispersions.terrain_height`` ×
        draw).
    starts : ndarray, shape (REPORT_SAMPLES, 3) or None
        Where each outcome starts the hop (m), when known.
    nav_offsets : ndarray, shape (SEARCH_SAMPLES, 5) or None
        With navigation: what flying on the estimated state adds to each of the first
        :data:`SEARCH_SAMPLES` outcomes' landing, measured on a pilot flight
        (:meth:`with_navigation`): along- and cross-track landing offset (m), impact-angle and
        heading change (rad), landing-speed change (m/s).
    launch_errors : ndarray, shape (REPORT_SAMPLES, 3) or None
        Each outcome's launch elevation and heading errors (rad, ``dispersions.launch_angle``
        and ``launch_heading`` × draw) and thrust scale (``1 + dispersions.thrust_scale`` ×
        draw, kept >= 0.05), as a campaign draws them: the guidance takes them out of the
        landing point, not quite out of the landing state, so the flown outcomes
        (:func:`fly_outcomes`) have them.
    tilt_sigma : float
        σ of the attitude at touchdown about each horizontal axis of the hop (rad),
        ``dispersions.touchdown_tilt_deg``.
    tilt_z : ndarray, shape (REPORT_SAMPLES, 2) or None
        Standard normal draws of each outcome's tilt at touchdown (about the along- and the
        cross-track axis; :meth:`tilts`), from
        :data:`~hopmission.planner.world.hops.TILT_STREAM`; zeros where the chain sees the
        attitude without the dispersion (``mujoco``'s box); None otherwise.
    nav_tilt : ndarray, shape (SEARCH_SAMPLES, 3) or None
        With navigation and :attr:`tilt_z`: the attitude knowledge error at contact (rad,
        world axes) of each of the first :data:`SEARCH_SAMPLES` outcomes, measured on the
        pilot flight (:meth:`with_navigation`), that turns its body further.
    """

    q: float
    speed_sigma: float
    z: np.ndarray
    mu_shift: np.ndarray
    start_z: np.ndarray
    height_shift: np.ndarray
    starts: np.ndarray | None = None
    nav_offsets: np.ndarray | None = None
    launch_errors: np.ndarray | None = None
    friction_shift: np.ndarray | None = None
    tilt_sigma: float = 0.0
    tilt_z: np.ndarray | None = None
    nav_tilt: np.ndarray | None = None

    @classmethod
    def for_hop(cls, dispersions, q, seed, hop_index, start_z, starts=None):
        """The model of hop ``hop_index`` with draws from ``(seed, hop_index)``.

        Parameters
        ----------
        dispersions : hopmission.planner.mission.Dispersions
            The mission's standard deviations.
        q : float
            ``planner.risk_quantile``.
        seed : int
            Planning seed (the mission's ``seed``, else 0).
        hop_index : int
            Index of the hop in its run.
        start_z : array_like, shape (REPORT_SAMPLES,)
            Start height of each outcome (m).
        starts : array_like, shape (REPORT_SAMPLES, 3), optional
            Start point of each outcome (m).
        """
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, int(hop_index)]))
        z = rng.standard_normal((REPORT_SAMPLES, 2))
        zt = rng.standard_normal(REPORT_SAMPLES)  # after the others: they do not depend on it
        zl = rng.standard_normal((REPORT_SAMPLES, 3))  # likewise
        zf = rng.standard_normal(REPORT_SAMPLES)  # likewise
        le = LaunchErrors.drawn(dispersions, zl[:, 0], zl[:, 1], 0.0, zl[:, 2])
        launch = np.column_stack([le.angle, le.heading, le.thrust])
        tilt = float(dispersions.touchdown_tilt)
        za = None
        if tilt > 0.0:  # a stream of its own: the draws above are as without it
            za = np.random.default_rng(np.random.SeedSequence(
                [int(seed), 7919, int(hop_index), TILT_STREAM])).standard_normal(
                    (REPORT_SAMPLES, 2))
        start_z = np.broadcast_to(np.asarray(start_z, dtype=float), (REPORT_SAMPLES,)).copy()
        return cls(q=float(q), speed_sigma=float(dispersions.launch_speed), z=z,
                   mu_shift=float(dispersions.restitution) * z[:, 1], start_z=start_z,
                   height_shift=float(dispersions.terrain_height) * zt,
                   starts=None if starts is None else np.asarray(starts, dtype=float),
                   launch_errors=launch, friction_shift=float(dispersions.friction) * zf,
                   tilt_sigma=tilt, tilt_z=za)

    def tilts(self, heading, n, *, navigated=True):
        """The first ``n`` outcomes' tilts of the attitude at touchdown (rotation vectors, rad,
        world axes; :attr:`~hopmission.planner.world.chain.LandingState.tilt`), or None
        without a tilt dispersion.

        Parameters
        ----------
        heading : float or array_like, shape (P,)
            The hop's heading ψ (rad), or each of ``P`` pairs'.
        n : int
            Number of outcomes.
        navigated : bool, optional
            Add :attr:`nav_tilt` (the pilot's attitude knowledge errors), when there is one.

        Returns
        -------
        ndarray, shape (n, 3) or (P, n, 3), or None
            :func:`~hopmission.planner.world.hops.touchdown_tilts` of :attr:`tilt_z` about
            each pair's along- and cross-track axes.
        """
        if self.tilt_z is None:
            return None
        t = touchdown_tilts(self.tilt_sigma, np.asarray(heading, dtype=float)[..., None],
                            self.tilt_z[:n])
        if navigated and self.nav_tilt is not None:
            t = t + self.nav_tilt[:n]
        return t

    def landing_speeds(self, speed, z_aim, g, n):
        """Landing speeds (m/s) of the first ``n`` outcomes for the launch speed ``speed``
        (m/s) toward an aim at height ``z_aim`` (m, or one per outcome; both broadcast against
        the outcomes, e.g. ``(P, 1)`` and ``(P, n)`` for ``P`` pairs): energy conservation from
        each start; nan where the robot cannot climb to the aim."""
        v0 = launch_speeds(speed, self.speed_sigma * self.z[:n, 0])
        v2 = v0 * v0 - 2.0 * g * (z_aim - self.start_z[:n])
        with np.errstate(invalid="ignore"):
            return np.where(v2 > 0.0, np.sqrt(np.maximum(v2, 0.0)), np.nan)

    def landings(self, world, aim, u, speed, v_nominal, n):
        """The nominal and the first ``n`` dispersed landing states of ``P`` pairs.

        Parameters
        ----------
        world : hopmission.planner.world.hops.World
            The map and gravity (m/s²).
        aim : array_like, shape (P, 3) or (3,)
            The aims, on the map (m).
        u : array_like, shape (P, 3) or (3,)
            Unit landing directions of the planned ``(γ_f, ψ)``.
        speed : array_like, shape (P,) or scalar
            Planned launch speeds (m/s).
        v_nominal : array_like, shape (P,) or scalar
            Nominal landing speeds (m/s).
        n : int
            Number of dispersed outcomes.

        Returns
        -------
        r : ndarray, shape (P, n + 1, 3) or (n + 1, 3)
            Landing points on the map (m); row 0 of each pair the nominal one. The chains run
            from these on the map; the true points are :attr:`height_shift` higher.
        v : ndarray, shape (P, n + 1, 3) or (n + 1, 3)
            Landing velocities (m/s); nan where the robot does not get there.
        """
        terrain, g = world.terrain, world.g
        one = np.ndim(aim) == 1
        aim = np.atleast_2d(np.asarray(aim, dtype=float))
        u = np.atleast_2d(np.asarray(u, dtype=float))
        P = aim.shape[0]
        speed = np.broadcast_to(np.asarray(speed, dtype=float), (P,))
        v_nominal = np.broadcast_to(np.asarray(v_nominal, dtype=float), (P,))
        eps = self.height_shift[:n]
        nav = None if self.nav_offsets is None else self.nav_offsets[:n]
        r = np.repeat(aim[:, None, :], n + 1, axis=1)
        z_true = np.repeat(aim[:, 2:3], n, axis=1)
        moved = False
        if np.any(eps != 0.0):
            nrm = terrain.normal_at(aim[:, 0], aim[:, 1])
            s = nrm[:, 2:3] * eps / np.einsum("ij,ij->i", nrm, u)[:, None]
            r[:, 1:, :2] += s[:, :, None] * u[:, None, :2]
            moved = True
        if nav is not None:
            psi = np.arctan2(u[:, 1], u[:, 0])[:, None]
            c, sn = np.cos(psi), np.sin(psi)
            r[:, 1:, 0] += c * nav[:, 0] - sn * nav[:, 1]
            r[:, 1:, 1] += sn * nav[:, 0] + c * nav[:, 1]
            moved = True
        if moved:
            r[:, 1:, 2] = terrain.height(r[:, 1:, 0], r[:, 1:, 1])
            z_true = r[:, 1:, 2] + eps
        speeds = self.landing_speeds(speed[:, None], z_true, g, n)
        v = np.concatenate([v_nominal[:, None], speeds], axis=1)[:, :, None] * u[:, None, :]
        if nav is not None:
            gam = np.arcsin(np.clip(u[:, 2:3], -1.0, 1.0)) + nav[:, 2]
            hd = np.arctan2(u[:, 1], u[:, 0])[:, None] + nav[:, 3]
            sp = np.maximum(speeds + nav[:, 4], 0.0)
            v[:, 1:] = sp[:, :, None] * np.stack([np.cos(gam) * np.cos(hd),
                                                  np.cos(gam) * np.sin(hd), np.sin(gam)],
                                                 axis=-1)
        return (r[0], v[0]) if one else (r, v)

    def with_navigation(self, flown, aim, gamma_f, heading, speed, g):
        """This model with :attr:`nav_offsets` measured on a pilot flight of one pair.

        Parameters
        ----------
        flown : FlownOutcomes
            The first :data:`SEARCH_SAMPLES` outcomes of the pair flown on their estimated
            states (:func:`fly_outcomes` with ``navigation``).
        aim : ndarray, shape (3,)
            The pair's aim (m).
        gamma_f, heading : float
            Its impact angle and the hop's heading (rad).
        speed : float
            Planned launch speed (m/s).
        g : float
            Gravity (m/s²).

        Returns
        -------
        RobustModel
            The offsets of an outcome whose pilot did not land are zero; with a tilt
            dispersion, :attr:`nav_tilt` the pilot's attitude knowledge errors at contact
            (zero likewise).
        """
        n = SEARCH_SAMPLES
        r, v = flown.landing[:n], flown.landing_velocity[:n]
        d = r[:, :2] - np.asarray(aim, dtype=float)[:2]
        c, s = math.cos(heading), math.sin(heading)
        vh = np.hypot(v[:, 0], v[:, 1])
        with np.errstate(invalid="ignore"):
            off = np.column_stack([
                c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1],
                np.arctan2(v[:, 2], vh) - gamma_f,
                (np.arctan2(v[:, 1], v[:, 0]) - heading + math.pi) % (2 * math.pi) - math.pi,
                np.linalg.norm(v, axis=1) - self.landing_speeds(speed, r[:, 2], g, n),
            ])
        off[~np.isfinite(off).all(axis=1)] = 0.0
        nav_tilt = None
        if self.tilt_z is not None and flown.attitude_error is not None:
            nav_tilt = flown.attitude_error[:n].copy()
            nav_tilt[~np.isfinite(nav_tilt).all(axis=1)] = 0.0
        return dataclasses.replace(self, nav_offsets=off, nav_tilt=nav_tilt)


@dataclass(frozen=True, eq=False)
class FlownOutcomes:
    """Outcomes of one pair flown (:func:`fly_outcomes`); nan rows did not land or settle.

    Attributes
    ----------
    landing : ndarray, shape (n, 3)
        True landing points (m).
    landing_velocity : ndarray, shape (n, 3)
        Landing velocities (m/s).
    settle : ndarray, shape (n, 3)
        Settle points (m).
    knowledge : tuple of ndarray or None
        Flown on the estimated state: the knowledge at rest of each settled outcome, ``(X
        (n, 15), P (n, 15, 15), E (n, 9))`` (nan rows elsewhere), the position part of ``X``
        the estimate's *error* (estimate − true settle point, m), so that it carries to the
        next hop's outcomes wherever they start.
    attitude_error : ndarray, shape (n, 3) or None
        Flown on the estimated state with a tilt dispersion: each landed outcome's attitude
        knowledge error at contact (rad, world axes; nan rows elsewhere), which turned its
        body at touchdown; None otherwise.
    """

    landing: np.ndarray
    landing_velocity: np.ndarray
    settle: np.ndarray
    knowledge: tuple | None = None
    attitude_error: np.ndarray | None = None


def _outcome_knowledge(knowledge, starts, settings, rng, carried=None):
    """Per outcome, what the robot knows at the start, as arrays ``(X, P, E)``
    (:func:`hopmission.guidance.navigation.fly_navigated_runs`): the knowledge the outcome
    carries from the previous hop (``carried``, :attr:`FlownOutcomes.knowledge` rows, where
    finite); else the estimate ``truth + δ`` with ``δ`` drawn from the robot's own knowledge
    covariance (position, biases and attitude error; the robot is at rest), the true sensor
    errors the estimated ones minus ``δ``; without knowledge,
    :func:`~hopmission.guidance.navigation.initial_knowledge_batch`."""
    from hopmission.guidance.navigation import generators, initial_knowledge_batch

    M = len(starts)
    if knowledge is None:
        X, P, E = initial_knowledge_batch(starts, settings, generators(rng, M))
    else:
        X, P, E = _drawn_knowledge(knowledge, starts, rng)
    if carried is not None:
        cX, cP, cE = carried
        ok = np.isfinite(cX).all(axis=1)
        X[ok], P[ok], E[ok] = cX[ok], cP[ok], cE[ok]
        X[ok, :3] += starts[ok]
    return X, P, E


def _drawn_knowledge(knowledge, starts, rng):
    """``(X, P, E)`` of :func:`_outcome_knowledge` drawn from one robot's knowledge."""
    M = len(starts)
    P = 0.5 * (knowledge.covariance + knowledge.covariance.T)
    w, V = np.linalg.eigh(P)
    delta = rng.standard_normal((M, P.shape[0])) @ (V * np.sqrt(np.clip(w, 0.0, None))).T
    delta[:, 3:6] = 0.0
    X = np.tile(knowledge.estimate, (M, 1))
    X[:, :3] = starts + delta[:, :3]
    X[:, 3:6] = 0.0
    return X, np.tile(knowledge.covariance, (M, 1, 1)), X[:, 6:15] - delta[:, 6:15]


@dataclass(frozen=True, eq=False)
class FlownPair:
    """The candidate pair whose outcomes are flown (:func:`fly_outcomes`).

    Attributes
    ----------
    law : Law
        The hop's guidance law (:meth:`hopmission.planner.world.hops.HopToFly.law`).
    speed : float
        Planned launch speed (m/s).
    aim : ndarray, shape (3,)
        The aim (m).
    label : str
        Names the hop in messages.
    """

    law: object
    speed: float
    aim: np.ndarray
    label: str = "hop"


@dataclass(frozen=True, eq=False)
class OutcomeKnowledge:
    """What the outcomes know, flown on their estimated states (:func:`fly_outcomes`).

    Attributes
    ----------
    knowledge : hopmission.guidance.navigation.NavKnowledge or None
        The robot's knowledge at the hop's start (:func:`_outcome_knowledge`).
    carried : tuple of ndarray or None
        Each outcome's own knowledge from the previous hop (:attr:`FlownOutcomes.knowledge`,
        aligned with :attr:`RobustModel.starts`).
    rng : numpy.random.Generator or None
        The navigation draws (required with navigation).
    """

    knowledge: object = None
    carried: tuple | None = None
    rng: object = None


def fly_outcomes(model, pair, world, vehicle, *, n=REPORT_SAMPLES, knowing=None):
    """The first ``n`` outcomes of one pair, flown and settled.

    With a map error the landing state is not the aim's: the robot meets the raised ground
    early or late on its guided arc, whose last metres the terminal guidance bends; flying on
    an estimated state it lands where it believes the aim is. So the outcomes are flown as a
    campaign flies its runs, through the same pipeline (:mod:`hopmission.planner.world.hops`: launch
    speed, elevation, heading and thrust scale dispersed, each outcome launched toward the aim
    from where it believes it starts and flown from its start in :attr:`RobustModel.starts`,
    over the map raised by :func:`map_raise`, on the estimated state with the vehicle's
    navigation), and settled on the raised ground with their restitution and friction shifts
    and their tilts at touchdown (:meth:`RobustModel.tilts`, plus on the estimate each one's
    attitude knowledge error at contact, as a campaign run's).

    Parameters
    ----------
    model : RobustModel
        The hop's outcomes (with ``starts``).
    pair : FlownPair
        The pair: its law, planned launch speed and aim.
    world : hopmission.planner.world.hops.World
        The map, gravity and bounce settings.
    vehicle : hopmission.planner.world.hops.Vehicle
        Launch elevation, thruster limits, and the navigation the outcomes fly on (None: the
        true state).
    n : int, optional
        Number of outcomes.
    knowing : OutcomeKnowledge, optional
        With navigation: what the outcomes know at the start, and the navigation draws.

    Returns
    -------
    FlownOutcomes
    """
    knowing = OutcomeKnowledge() if knowing is None else knowing
    out = FlownOutcomes(np.full((n, 3), np.nan), np.full((n, 3), np.nan),
                        np.full((n, 3), np.nan))
    starts = model.starts[:n]
    ok = np.isfinite(starts).all(axis=1)
    rows = np.flatnonzero(ok)
    if rows.size == 0:
        return out
    launch = _launches(model, pair, world, vehicle, rows, knowing)
    if launch is None:
        return out
    rows, r0, errors, know = launch
    lift = _map_raise_of(model, pair, world, rows, r0)
    bf = fly_rows(pair.law, Launches(r0, _launch_velocity(pair, vehicle, r0, errors, know),
                                     thrust=errors.thrust, lift=lift, rngs=knowing.rng,
                                     knowledge=know), world, vehicle)
    heading = float(pair.law.heading)
    got = settle_landed(world, bf, heading=heading, label=pair.label, lift=lift,
                        shifts=BounceShifts(model.mu_shift[rows],
                                            None if model.friction_shift is None
                                            else model.friction_shift[rows],
                                            _outcome_tilts(model, heading, n, rows, bf,
                                                           vehicle.navigation)))
    landed = got.rows
    if landed.size == 0:
        return out
    rl, vl = bf.landing_position[landed], bf.landing_velocity[landed]
    out.landing[rows[landed]], out.landing_velocity[rows[landed]] = rl, vl
    if vehicle.navigation is not None and model.tilt_z is not None:
        att = np.full((n, 3), np.nan)
        att[rows[landed]] = bf.errors[landed, 3:6]
        out = dataclasses.replace(out, attitude_error=att)
    good = got.chains.ok
    done = rows[landed[good]]
    out.settle[done] = got.settle[good]
    if vehicle.navigation is None:
        return out
    return _with_knowledge(out, bf, landed[good], done, vehicle.navigation, knowing.rng)


def _outcome_tilts(model, heading, n, rows, bf, navigation):
    """The tilts at touchdown (rad, world axes) of the outcomes ``rows`` flown in ``bf``, or
    None without a tilt dispersion: their drawn tilts about the hop's axes
    (:meth:`RobustModel.tilts`), plus, flown on the estimate, each one's own attitude knowledge
    error at contact (the navigated batch's, as a campaign run's)."""
    tilt = model.tilts(heading, n, navigated=False)
    if tilt is None:
        return None
    tilt = tilt[rows]
    if navigation is not None:
        tilt = tilt + bf.errors[:, 3:6]
    return tilt


def _launches(model, pair, world, vehicle, rows, knowing):
    """``(rows, starts, launch errors, knowledge)`` of the outcomes ``rows`` that launch: with
    navigation only those at rest on the terrain, each with what it knows at the start
    (:func:`_outcome_knowledge`); None when none does."""
    r0 = model.starts[rows]
    zero = np.zeros(rows.size)
    le = None if model.launch_errors is None else model.launch_errors[rows]
    errors = LaunchErrors(angle=zero if le is None else le[:, 0],
                          heading=zero if le is None else le[:, 1],
                          speed=model.speed_sigma * model.z[rows, 0],
                          thrust=None if le is None else le[:, 2])
    navigation = vehicle.navigation
    if navigation is None:
        return rows, r0, errors, None
    r0 = r0.copy()
    r0[:, 2] = world.terrain.height(r0[:, 0], r0[:, 1])  # at rest on the ground
    keep = np.flatnonzero(np.isfinite(r0[:, 2]))
    rows, r0, errors = rows[keep], r0[keep], errors.take(keep)
    if rows.size == 0:
        return None
    carried = knowing.carried
    know = _outcome_knowledge(knowing.knowledge, r0, navigation, knowing.rng,
                              None if carried is None else tuple(a[rows] for a in carried))
    return rows, r0, errors, know


def _launch_velocity(pair, vehicle, r0, errors, know):
    """The launch velocities (m/s), toward the aim from where each outcome believes it
    starts."""
    believed = r0 if know is None else know[0][:, 0:3]
    return launch_velocities(believed, np.asarray(pair.aim, dtype=float), vehicle.launch_angle,
                             pair.speed, errors)


def _map_raise_of(model, pair, world, rows, r0):
    """The map's raise along the hop for the outcomes ``rows`` starting at ``r0``
    (:func:`map_raise`): from the ground each rests on to its own error around the landing."""
    before = r0[:, 2] - world.terrain.height(r0[:, 0], r0[:, 1])
    return map_raise(r0, np.asarray(pair.aim, dtype=float),
                     np.where(np.isfinite(before), before, 0.0), model.height_shift[rows])


def _with_knowledge(out, bf, k, done, navigation, rng):
    """``out`` with the knowledge at rest of the settled outcomes ``done`` (rows ``k`` of the
    navigated batch ``bf``), the position part as the estimate's error."""
    from hopmission.guidance.navigation import generators, settle_knowledge_batch

    n = out.settle.shape[0]
    rl = bf.landing_position[k]
    X, P = settle_knowledge_batch(bf.estimate[k], bf.covariance[k], rl, out.settle[done],
                                  navigation, generators(rng, k.size))
    X[:, :3] -= out.settle[done]
    KX, KP, KE = np.full((n, 15), np.nan), np.full((n, 15, 15), np.nan), np.full((n, 9), np.nan)
    KX[done], KP[done], KE[done] = X, P, bf.errors[k]
    return dataclasses.replace(out, knowledge=(KX, KP, KE))
