"""A hop flown on its estimated state: sensors, estimator and thruster in the loop.

:func:`hopmission.guidance.fly` flies the law on the true state and applies the command exactly
normal to the velocity. :func:`fly_navigated` closes the loop through the robot's navigation
instead: at every IMU sample the law (and its time to go) is evaluated on the *estimate* of the
extended Kalman filter (:mod:`~hopmission.guidance.navigation.ekf`), the command is realised by
the thruster through the believed attitude
(:func:`~hopmission.guidance.navigation.thrust.realise_thrust`), the truth moves under the
applied thrust, the IMU senses it (:mod:`~hopmission.guidance.navigation.sensors`), and the
filter propagates with the IMU and updates with the fixes that are due (its covariance in
steps of a few samples, with their exact transition:
:class:`~hopmission.guidance.navigation.ekf.CovarianceWindow`).

Why a fixed step at the IMU rate: the flight software runs at that rate -- the command is
computed once per IMU sample and the thruster holds it until the next -- so the sample is the
natural step of the simulation. The thrust is constant in the inertial frame over a sample, so
the truth between samples is the exact solution of ``r̈ = g + u``
(:func:`~hopmission.guidance.navigation.geometry.hold_step`, no integration error), and the
ground contact is located inside the last sample on that exact arc (the Illinois method, every
landing run at once, to 1e-13 s). With a perfect robot (``NavSettings()``) the estimate equals
the truth and the flight equals the same sampled loop flown on the truth (``settings=None``),
which converges to :func:`~hopmission.guidance.fly` as the rate grows (first order in the
sample length).

One loop flies ``M`` runs at once, every sample a few dozen numpy operations over arrays with
one row per run (the filter's ``(M, 15, 15)`` covariances among them, every few samples), so
the interpreter's cost of a sample is shared by the batch. :func:`fly_navigated_runs` keeps
what a campaign needs (:class:`NavBatch`: landing, figures, knowledge at contact, NEES at
launch, apex and contact); :func:`fly_navigated_batch` the full histories (:class:`NavFlight`);
:func:`fly_navigated` is a batch of one. The reference of :attr:`NavFlight.nav_miss` (the same
launch flown on the true state) is flown as extra rows of the same loop. Every run draws from
its own generator (:class:`~hopmission.guidance.navigation.sensors.NoiseStreams`), so a run
does not depend on the batch it is flown in.

The knowledge of the robot carries from hop to hop in a :class:`NavKnowledge`:
:func:`initial_knowledge` before the first hop, :func:`settle_knowledge` after each settle (the
landing's position error carried to the settle point, the velocity known to be zero at rest,
optional beacon fixes at rest); their ``_batch`` forms do the same for many runs.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..batch import LANDED, LEFT_TERRAIN, TIMEOUT
from ..flight import Flight, FlightEnd
from ..frames import hop_frame_scalar, lateral_components
from ..thruster import Thruster
from .ekf import (
    ATTITUDE,
    N_STATE,
    POS,
    VEL,
    CovarianceWindow,
    Fix,
    ImuStep,
    covariance_period,
    nees,
    predict,
    process_noise,
    propagate_mean,
    update,
)
from .geometry import dot, hold_step, rotation_matrix
from .sensors import (
    NoiseStreams,
    SensorErrors,
    altimeter,
    beacon,
    beacon_noise,
    imu_sample,
    scale_errors,
    walk_errors,
)
from .settings import NavSettings
from .thrust import realise_thrust, thrust_tilt

NEES_BATCH = 32
"""Rows whose NEES is computed together (bounds the memory of the pending covariances)."""

__all__ = ["NavKnowledge", "Innovation", "NavFlight", "NavBatch", "Launches",
           "NavOptions", "generators", "fly_navigated", "fly_navigated_batch",
           "fly_navigated_runs", "initial_knowledge",
           "initial_knowledge_batch", "settle_knowledge", "settle_knowledge_batch"]


@dataclass(frozen=True, eq=False)
class NavKnowledge:
    """What the robot knows of itself between hops, and the true errors it does not know.

    Attributes
    ----------
    estimate : ndarray, shape (15,)
        Filter state (position, velocity, accelerometer bias, attitude error, gyro bias).
    covariance : ndarray, shape (15, 15)
        Its covariance.
    errors : ndarray, shape (9,)
        The true accelerometer bias (m/s²), attitude knowledge error (rad) and gyro bias
        (rad/s): the truth the simulation carries on.
    """

    estimate: np.ndarray
    covariance: np.ndarray
    errors: np.ndarray

    @property
    def position(self):
        """Estimated position (m)."""
        return self.estimate[POS].copy()

    @property
    def position_sigma(self):
        """1σ of the estimated position per axis (m)."""
        return np.sqrt(np.diag(self.covariance)[POS])


@dataclass(frozen=True)
class Innovation:
    """One fix taken by the filter.

    Attributes
    ----------
    t : float
        Time (s).
    kind : str
        ``"beacon"`` or ``"altimeter"``.
    nu : ndarray, shape (m,)
        Innovation ``z - h(x̂)`` (m, rad).
    S : ndarray, shape (m, m)
        Its covariance.
    """

    t: float
    kind: str
    nu: np.ndarray
    S: np.ndarray

    @property
    def nis(self):
        """Normalised innovation squared ``νᵀ S⁻¹ ν`` (χ² with ``m`` dof when consistent)."""
        return float(self.nu @ np.linalg.solve(self.S, self.nu))


@dataclass(frozen=True, eq=False)
class NavFlight:
    """A navigated hop: truth, estimate, covariance, consistency, realised thrust.

    Histories have length ``N`` (launch, every IMU sample, ground contact).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s).
    x, x_est : ndarray, shape (N, 15)
        True and estimated state (:mod:`~hopmission.guidance.navigation.ekf` layout).
    sigma : ndarray, shape (N, 15)
        Square roots of the covariance's diagonal.
    nees : ndarray, shape (N,)
        Normalised estimation error squared (nan without a covariance).
    nees_dof : ndarray of int, shape (N,)
        Its degrees of freedom (the rank of the covariance).
    u_cmd : ndarray, shape (N, 3)
        The law's command on the estimate, inertial (m/s²), held from each sample to the next.
    u : ndarray, shape (N, 3)
        The thrust applied (m/s²).
    alpha : ndarray, shape (N,)
        Tilt of the applied thrust out of the true velocity's normal plane (rad), positive
        forward: zero for an exactly lateral thrust.
    u_t : ndarray, shape (N,)
        Along-track part of the applied thrust (m/s²).
    t_go : ndarray, shape (N,)
        The law's time to go on the estimate (s).
    innovations : tuple of Innovation
    covariance : ndarray, shape (15, 15)
        Covariance at ground contact.
    flight : hopmission.guidance.Flight
        The true flight (histories, landing, effort), as :func:`hopmission.guidance.fly`
        reports it.
    knowledge : NavKnowledge
        Estimate, covariance and true sensor errors at ground contact.
    reference : hopmission.guidance.Flight or None
        The same hop flown on the true state with the same thruster (:func:`fly_navigated`
        with ``reference=True``).
    """

    t: np.ndarray
    x: np.ndarray
    x_est: np.ndarray
    sigma: np.ndarray
    nees: np.ndarray
    nees_dof: np.ndarray
    u_cmd: np.ndarray
    u: np.ndarray
    alpha: np.ndarray
    u_t: np.ndarray
    t_go: np.ndarray
    innovations: tuple
    covariance: np.ndarray
    flight: Flight
    knowledge: NavKnowledge = field(repr=False)
    reference: Flight | None = field(default=None, repr=False)

    @property
    def r(self):
        """True position history (m)."""
        return self.x[:, POS]

    @property
    def r_est(self):
        """Estimated position history (m)."""
        return self.x_est[:, POS]

    @property
    def nav_error(self):
        """``|r̂ - r|`` history (m)."""
        return np.linalg.norm(self.x_est[:, POS] - self.x[:, POS], axis=1)

    @property
    def nav_error_at_landing(self):
        """``|r̂ - r|`` at ground contact (m)."""
        return float(self.nav_error[-1])

    @property
    def believed_miss(self):
        """``|r̂ - aim|`` at ground contact: the miss the robot believes it made (m)."""
        return float(np.linalg.norm(self.x_est[-1, POS] - self.flight.aim))

    @property
    def nav_miss(self):
        """The landing displacement navigation causes (m): ``|landing - reference landing|``.

        The reference is the same hop from the same launch state, with the same sample rate and
        thruster, flown on the true state (``truth=True``): the difference is what the
        knowledge errors alone do. nan when the flight was flown without one
        (``reference=False``).
        """
        if self.reference is None:
            return math.nan
        return float(np.linalg.norm(self.flight.landing_position
                                    - self.reference.landing_position))

    @property
    def apex_index(self):
        """Row of the apex: the first sample where the true vertical velocity is <= 0."""
        down = np.flatnonzero(self.x[:, 5] <= 0.0)
        return int(down[0]) if down.size else len(self.t) - 1


@dataclass(frozen=True, eq=False)
class NavBatch:
    """``M`` navigated flights of one hop, without their histories (a campaign's view).

    The landing fields have the names and meaning of
    :class:`hopmission.guidance.batch.BatchFlight`'s (the true state at contact, the effort
    and Δv of the applied thrust), so a campaign reads both alike.

    Attributes
    ----------
    landing_time, landing_position, landing_velocity, control_effort, delta_v : ndarray
        As :class:`~hopmission.guidance.batch.BatchFlight` (s, m, m/s, m²/s³, m/s).
    max_lateral_accel : ndarray, shape (M,)
        Largest part of the applied thrust normal to the true velocity at a sample (m/s²).
    status : ndarray of int, shape (M,)
        :data:`~hopmission.guidance.batch.LANDED`, ``TIMEOUT`` or ``LEFT_TERRAIN``.
    estimate : ndarray, shape (M, 15)
        Filter state at contact.
    covariance : ndarray, shape (M, 15, 15)
        Its covariance.
    errors : ndarray, shape (M, 9)
        True sensor errors at contact (accelerometer bias, attitude error, gyro bias).
    truth : ndarray, shape (M, 15)
        True state at contact (:mod:`~hopmission.guidance.navigation.ekf` layout).
    nees, nees_dof : ndarray, shape (M, 3)
        NEES and its degrees of freedom at launch, apex and contact (nan without a
        covariance); the apex is the first sample where the true vertical velocity is <= 0.
    nfev : int
        Law evaluations.
    reference_landing : ndarray, shape (M, 3) or None
        Landing of the same launch flown on the true state (nan where it did not land), with
        ``reference=True``.
    flights : tuple of NavFlight or None
        With ``record=True``, every run's :class:`NavFlight` (histories).
    """

    landing_time: np.ndarray
    landing_position: np.ndarray
    landing_velocity: np.ndarray
    control_effort: np.ndarray
    delta_v: np.ndarray
    max_lateral_accel: np.ndarray
    status: np.ndarray
    estimate: np.ndarray
    covariance: np.ndarray
    errors: np.ndarray
    truth: np.ndarray
    nees: np.ndarray
    nees_dof: np.ndarray
    nfev: int
    reference_landing: np.ndarray | None = None
    flights: tuple | None = None

    def message(self, i):
        """One line on how run ``i`` ended."""
        return {LANDED: "landed", LEFT_TERRAIN: "left the terrain"}.get(
            int(self.status[i]), "t_max passed in flight")

    @cached_property
    def nav_miss(self):
        """``|landing - reference landing|`` per run (m); nan without a reference."""
        if self.reference_landing is None:
            return np.full(len(self.status), np.nan)
        return np.linalg.norm(self.landing_position - self.reference_landing, axis=1)

    @property
    def landed(self):
        """Runs that met the ground (bool array)."""
        return self.status == LANDED

    @cached_property
    def nav_error_at_landing(self):
        """``|r̂ - r|`` at contact per run (m)."""
        return np.linalg.norm(self.estimate[:, POS] - self.truth[:, POS], axis=1)

    def knowledge(self, i):
        """Run ``i``'s :class:`NavKnowledge` at contact."""
        return NavKnowledge(self.estimate[i].copy(), self.covariance[i].copy(),
                            self.errors[i].copy())


def generators(rng, M):
    """One ``numpy.random.Generator`` per run.

    Parameters
    ----------
    rng : numpy.random.Generator or sequence of Generator
        One generator: used as it is for one run, else split into ``M`` independent child
        streams (:meth:`numpy.random.Generator.spawn`); a sequence: one per run, as given.
    M : int
        Runs.
    """
    if isinstance(rng, np.random.Generator):
        return [rng] if M == 1 else list(rng.spawn(M))
    gens = list(rng) if isinstance(rng, list | tuple) else None
    if gens is None or not all(isinstance(g, np.random.Generator) for g in gens):
        raise TypeError("rng must be a numpy.random.Generator (or one per run) when "
                        "nav_settings is given")
    if len(gens) != M:
        raise ValueError(f"{len(gens)} generators for {M} runs")
    return gens


def initial_knowledge(r0, settings, rng):
    """The robot's knowledge before its first hop, with power-on sensor errors drawn.

    Parameters
    ----------
    r0 : array_like, shape (3,)
        True start (m).
    settings : NavSettings
    rng : numpy.random.Generator

    Returns
    -------
    NavKnowledge
        Position estimate ``r0 + N(0, σ_p² I)``, zero biases and attitude error estimated with
        the settings' standard deviations, the true errors drawn from them (9 normals, then 3
        for the position, from ``rng``).
    """
    X, P, E = initial_knowledge_batch(np.asarray(r0, dtype=float)[None], settings, [rng])
    return NavKnowledge(X[0], P[0], E[0])


def initial_knowledge_batch(r0, settings, rngs):
    """:func:`initial_knowledge` of ``M`` runs, each from its own generator.

    Parameters
    ----------
    r0 : ndarray, shape (M, 3)
        True starts (m).
    settings : NavSettings
    rngs : sequence of numpy.random.Generator
        One per run.

    Returns
    -------
    X : ndarray, shape (M, 15)
    P : ndarray, shape (M, 15, 15)
    E : ndarray, shape (M, 9)
        Estimates, covariances and true sensor errors.
    """
    r0 = np.asarray(r0, dtype=float)
    M = len(r0)
    Z = np.stack([g.standard_normal(12) for g in rngs]) if M else np.zeros((0, 12))
    E = scale_errors(settings, Z[:, :9]).values
    sp = settings.position_sigma
    X = np.zeros((M, N_STATE))
    X[:, POS] = r0 + sp * Z[:, 9:12]
    imu, th = settings.imu, settings.thruster
    var = np.repeat([sp**2, 0.0, imu.accel_bias**2, th.attitude_error**2, imu.gyro_bias**2], 3)
    return X, np.broadcast_to(np.diag(var), (M, N_STATE, N_STATE)).copy(), E


def settle_knowledge(nav, settle, settings, rng):
    """The robot's knowledge at rest after a hop's bounces.

    The bounce chain is not navigated: the position error of the landing is carried to the
    settle point unchanged, the velocity is known to be zero at rest (its estimate and variance
    are zeroed, with their correlations), the biases and the attitude error are carried. With
    ``beacon.rest_fixes > 0`` that many beacon fixes are then taken at rest.

    Parameters
    ----------
    nav : NavFlight
        The hop flown.
    settle : array_like, shape (3,)
        True settle point (m).
    settings : NavSettings
    rng : numpy.random.Generator
        Noise of the rest fixes.

    Returns
    -------
    NavKnowledge
    """
    k = nav.knowledge
    X, P = settle_knowledge_batch(k.estimate[None], k.covariance[None], nav.x[-1:, POS],
                                  np.asarray(settle, dtype=float)[None], settings, [rng])
    return NavKnowledge(X[0], P[0], k.errors.copy())


def settle_knowledge_batch(X, P, r_contact, settle, settings, rngs):
    """:func:`settle_knowledge` of ``M`` runs, each with its own generator.

    Parameters
    ----------
    X : ndarray, shape (M, 15)
        Estimates at contact.
    P : ndarray, shape (M, 15, 15)
        Their covariances.
    r_contact : ndarray, shape (M, 3)
        True contact points (m).
    settle : ndarray, shape (M, 3)
        True settle points (m).
    settings : NavSettings
    rngs : sequence of numpy.random.Generator
        One per run: ``3 · rest_fixes`` normals each.

    Returns
    -------
    X, P : ndarray
        The knowledge at rest (new arrays).
    """
    X, P = X.copy(), P.copy()
    truth = np.asarray(settle, dtype=float)
    X[:, POS] = truth + (X[:, POS] - r_contact)
    X[:, VEL] = 0.0
    P[:, VEL, :] = 0.0
    P[:, :, VEL] = 0.0
    b = settings.beacon
    if b is not None and b.rest_fixes and len(X):
        Rm = beacon_noise(b)
        z_true, _, ok = beacon(truth, b.position)
        W = np.stack([g.standard_normal((b.rest_fixes, 3)) for g in rngs]) @ np.sqrt(Rm)
        for j in range(b.rest_fixes):
            z_pred, H, valid = beacon(X[:, POS], b.position)
            update(X, P, Fix(z_true + W[:, j], z_pred, H, Rm, angles=(1, 2)), valid & ok)
    return X, P


def _own(law):
    """A copy of ``law`` with its own warm-start state.

    A law keeps what :meth:`reset` clears in its own attributes, and its sub-laws (attributes
    with a ``reset``) likewise; the plan and the tables are shared, read-only.
    """
    if not hasattr(law, "__dict__"):
        return copy.deepcopy(law)
    c = copy.copy(law)
    for k, v in list(vars(c).items()):
        if callable(getattr(v, "reset", None)):
            setattr(c, k, _own(v))
    return c


def _commands(laws):
    out = []
    for law in laws:
        if getattr(law, "evaluate", None) is not None:
            out.append(law.evaluate)
        else:
            def command(t, state, law=law):
                x, y, z, vx, vy, vz = state
                c = law(t, (x, y, z), (vx, vy, vz))
                return c.u_v, c.u_h, c.t_go
            out.append(command)
    return out


@dataclass(frozen=True, eq=False)
class Launches:
    """The ``M`` runs of one navigated hop: where each is launched and what differs between
    them.

    Attributes
    ----------
    r0, v0 : array_like, shape (M, 3)
        True launch points (m) and velocities (m/s).
    rng : numpy.random.Generator or sequence of Generator, optional
        Required with navigation settings: each run draws from its own stream
        (:func:`generators`), so a run's flight does not depend on the others of its batch;
        used in order: the launch velocity's measurement, then the flight's noise in blocks of
        :data:`~hopmission.guidance.navigation.sensors.BLOCK` samples.
    knowledge : tuple of ndarray, optional
        ``(X (M, 15), P (M, 15, 15), E (M, 9))``: estimates, covariances and true sensor
        errors at launch (:func:`initial_knowledge_batch`, or the previous hop's
        :func:`settle_knowledge_batch`); default drawn at ``r0`` (:func:`initial_knowledge`).
    thrust_scale : array_like, shape (M,), optional
        Delivered / commanded thrust per run (default 1): the IMU senses what is delivered.
    moves : hopmission.guidance.laws.base.Moves, optional
        Run ``i`` flies the (one) law moved by its move, as
        :func:`hopmission.guidance.batch.fly_batch` does.
    """

    r0: np.ndarray
    v0: np.ndarray
    rng: object = None
    knowledge: tuple | None = None
    thrust_scale: np.ndarray | None = None
    moves: object = None

    @classmethod
    def one(cls, r0, v0, rng=None, knowledge=None):
        """One run launched from ``r0`` (m) at ``v0`` (m/s), both shape (3,), drawing from
        ``rng``, knowing ``knowledge`` (a :class:`NavKnowledge`, e.g. the previous hop's
        :func:`settle_knowledge`; default :func:`initial_knowledge` at ``r0``)."""
        know = None if knowledge is None else tuple(
            a[None] for a in (knowledge.estimate, knowledge.covariance, knowledge.errors))
        return cls(np.asarray(r0, float)[None], np.asarray(v0, float)[None], rng, know)


@dataclass(frozen=True)
class NavOptions:
    """How a navigated hop is flown, and what is flown besides.

    Attributes
    ----------
    t0 : float
        Launch time (s).
    t_max : float or None
        Give up after this flight time (s). Default: 60 s or 20× the plan's flight time.
    max_lateral_accel : float or None
        Saturation of the law's lateral command (m/s²), as in :func:`hopmission.guidance.fly`.
    thruster_elevation : tuple of float or None
        ``(θ_min, θ_max)`` for the flights' attitude correction histories (rad).
    truth : bool
        Fly on the true state with the settings' sample rate and thruster limits (no sensors,
        no attitude error, no random draws): the reference of :attr:`NavFlight.nav_miss`.
        Navigation settings None are the same with ``NavSettings()``.
    reference : bool
        Also fly every launch on the true state with the same sample rate and thruster (extra
        rows of the same loop), for :attr:`NavFlight.nav_miss`.
    """

    t0: float = 0.0
    t_max: float | None = None
    max_lateral_accel: float | None = None
    thruster_elevation: tuple | None = None
    truth: bool = False
    reference: bool = False


def fly_navigated(law, launch, surface, nav_settings, options=NavOptions()):
    """Fly one hop on its estimated state.

    Parameters
    ----------
    law : callable
        ``law(t, r, v) -> Command`` with ``aim``, ``gamma_f`` and ``heading`` attributes
        (:mod:`hopmission.guidance.laws`); evaluated on the estimate.
    launch : Launches
        The one run (:meth:`Launches.one`): true launch point and velocity, its generator
        (required with ``nav_settings``) and its knowledge at launch.
    surface : hopmission.guidance.flight.Surface
        Gravity and the ground.
    nav_settings : NavSettings or None
        Sensors, thruster and prior. None: the same sampled loop flown on the true state.
    options : NavOptions, optional
        Launch time, time limit, saturation, thruster elevation; with ``reference``, also the
        hop flown on the true state with the same sample rate and thruster (same launch
        state), for :attr:`NavFlight.nav_miss` (without ``nav_settings`` the flight is its own
        reference).

    Returns
    -------
    NavFlight
    """
    reference = options.reference
    nav = fly_navigated_batch(law, launch, surface, nav_settings, dataclasses.replace(
        options, reference=reference and nav_settings is not None))[0]
    if reference and nav.reference is None:  # un-navigated: the flight is its own reference
        nav = dataclasses.replace(nav, reference=nav.flight)
    return nav


def fly_navigated_batch(law, launches, surface, nav_settings, options=NavOptions()):
    """Fly ``M`` runs of one hop on their estimated states, with their full histories.

    Parameters
    ----------
    law : callable or sequence of callables
        The law, or one law per run. One law is flown over the runs in its batched form
        (``law.batched(M)``, one warm start per run) when it has one, else as a copy per run.
    launches : Launches
        The runs: launch states, generators, knowledge at launch, thrust scales, moves.
    surface : hopmission.guidance.flight.Surface
        Gravity and the ground (and the runs' map errors).
    nav_settings : NavSettings or None
        See :func:`fly_navigated`.
    options : NavOptions, optional
        How the runs are flown (and whether their reference is flown too).

    Returns
    -------
    list of NavFlight
    """
    core = _fly(law, launches, surface, nav_settings, options, history=True)
    return _flights(core, options.thruster_elevation)


def _flights(core, thruster_elevation):
    """The :class:`NavFlight` of every run of a loop flown with its histories."""
    h = core.history
    M0 = h["M0"]

    def one(i):
        n = int(h["end_row"][i]) + 1
        ti = h["t"][:n].copy()
        if h["status"][i] == LANDED:
            ti[-1] = h["t_end"][i]
        return _result(h["laws"][i], ti, *(h[k][i, :n] for k in (
            "x", "x_est", "sigma", "nees", "dof", "u_cmd", "u", "t_go")),
            tuple(h["innov"][i]), h["P"][i] if i < len(h["P"]) else np.zeros((N_STATE,) * 2),
            int(h["status"][i]), core.batch.nfev, thruster_elevation)

    out = [one(i) for i in range(M0)]
    if len(h["laws"]) > M0:  # the reference rows
        out = [dataclasses.replace(f, reference=one(M0 + i).flight) for i, f in enumerate(out)]
    return out


def fly_navigated_runs(law, launches, surface, nav_settings, options=NavOptions(), record=False):
    """Fly ``M`` runs of one hop on their estimated states, keeping what a campaign needs.

    The same flight as :func:`fly_navigated_batch` (one loop), without the histories: the
    landing state, the figures of the flight, the knowledge at contact and the NEES at launch,
    apex and contact.

    Parameters
    ----------
    law, launches, surface, nav_settings, options
        As :func:`fly_navigated_batch` (with ``options.reference``, the result's
        ``reference_landing``; ``options.thruster_elevation`` for the recorded flights).
    record : bool, optional
        Also keep the histories: the result's ``flights``, as :func:`fly_navigated_batch`
        returns them (the same loop, the same numbers).

    Returns
    -------
    NavBatch
    """
    core = _fly(law, launches, surface, nav_settings, options, history=record)
    if not record:
        return core.batch
    flights = _flights(core, options.thruster_elevation)
    return dataclasses.replace(core.batch, flights=tuple(flights))


@dataclass(frozen=True, eq=False)
class _Core:
    batch: NavBatch
    history: dict | None


def _vectorised(ground):
    def height(x, y):
        return np.array([ground(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    return height


def _lateral(u, v):
    """``|u - (u·v̂)v̂|``: the part of ``u`` normal to ``v`` (row-wise)."""
    uu, uv, vv = dot(u, u), dot(u, v), dot(v, v)
    return np.sqrt(np.maximum(uu - uv * uv / np.where(vv > 0.0, vv, 1.0), 0.0))


def _fly(law, launches, surface, nav_settings, options, history):
    """The navigated loop of :func:`fly_navigated_batch` and :func:`fly_navigated_runs`.

    With ``options.reference`` the same launches are also flown on the true state, as extra
    rows of the same loop (rows ``M..2M-1``): they share the law's batched evaluation, the
    thruster and the truth's arithmetic, and take no part in the filter.
    """
    loop = _Loop(law, launches, surface, nav_settings, options)
    loop.fly(history)
    return loop.result()


def _launch_states(launches):
    """The launch points and velocities of ``launches`` as (M, 3) arrays, checked."""
    r0 = np.atleast_2d(np.asarray(launches.r0, dtype=float))
    v0 = np.atleast_2d(np.asarray(launches.v0, dtype=float))
    if r0.shape != v0.shape or r0.shape[1] != 3:
        raise ValueError(f"r0 and v0 must both have shape (M, 3), got {r0.shape} and {v0.shape}")
    if not (np.isfinite(r0).all() and np.isfinite(v0).all()):
        raise ValueError("initial position r0 and velocity v0 must be finite")
    if not (np.linalg.norm(v0, axis=1) > 0.0).all():
        raise ValueError("initial velocity v0 must be nonzero")
    return r0, v0


class _Loop:
    """One fixed-step loop at the IMU rate over the rows of a navigated batch.

    Rows ``0 .. nv-1`` fly on their estimates (``nv = M0`` runs, none when flown on the
    truth); the others on the true state: all the runs when un-navigated, or the reference
    rows ``M0 .. 2 M0 - 1``, which fly runs ``0 .. M0 - 1`` again (:attr:`run`). Each sample
    is one pass of the phases, in order: :meth:`command` (the law on the estimate),
    :meth:`thrust` (realised through the believed attitude), :meth:`move` (the truth over the
    sample and the ground contact inside it), :meth:`propagate` (the filter with the IMU),
    :meth:`account` (the figures of the sample), :meth:`walk_and_fix` (the sensor errors and
    the fixes), :meth:`events` (NEES at the apex and at contact).
    """

    def __init__(self, law, launches, surface, nav_settings, options):
        r0, v0 = _launch_states(launches)
        if nav_settings is not None and not isinstance(nav_settings, NavSettings):
            raise TypeError(f"nav_settings must be a NavSettings or None, got "
                            f"{type(nav_settings).__name__}")
        self.M0 = M0 = len(r0)
        navigated = nav_settings is not None and not options.truth
        gens = generators(launches.rng, M0) if navigated else None
        ts = launches.thrust_scale
        scale = None if ts is None else np.broadcast_to(
            np.asarray(ts, dtype=float), (M0,)).copy()
        if scale is not None and not np.all(np.isfinite(scale) & (scale > 0.0)):
            raise ValueError("thrust_scale must be finite and > 0")
        if isinstance(law, list | tuple) and len(law) != M0:
            raise ValueError(f"{len(law)} laws for {M0} runs")
        self.reference = bool(options.reference) and navigated
        if self.reference:  # the truth rows after the navigated ones
            r0, v0 = np.vstack([r0, r0]), np.vstack([v0, v0])
            scale = None if scale is None else np.concatenate([scale, scale])
            if isinstance(law, list | tuple):
                law = list(law) + [_own(lw) for lw in law]
        self.M = M = len(r0)
        self.nv = M0 if navigated else 0
        self.scale = scale
        self.run = np.arange(M) % M0  # the run each row flies
        self._laws(law, launches.moves)
        t_max = options.t_max
        if t_max is None:
            plan = getattr(self.laws[0], "plan", None)
            t_max = max(60.0, 20.0 * plan.t_f) if plan is not None else 60.0
        self.t0, self.t_max = options.t0, t_max
        self.g = surface.g
        self.height = (_vectorised(surface.point_ground()) if surface.height is None
                       else surface.height)
        self.offset = surface.offset
        self.s = s = NavSettings() if nav_settings is None else nav_settings
        self.dt = 1.0 / s.imu.rate
        self.a_max = (None if options.max_lateral_accel is None
                      else float(options.max_lateral_accel))
        self._launch(r0, v0, gens, launches.knowledge)

    def ground(self, rows, x, y):
        """The true ground (m) at ``(x, y)`` under the rows ``rows``."""
        if self.offset is None:
            return self.height(x, y)
        return self.height(x, y) + self.offset(self.run[rows], x, y)

    def _laws(self, law, moves):
        """Each row's law as flown (:attr:`laws`, with their lateral axes), and the batched
        form of one law over the rows (:attr:`batched`) when it has one."""
        M, M0 = self.M, self.M0
        batched = None  # one law over the runs: its batched form when it has one
        if moves is not None:  # one law moved per run (the reference rows: the same moves)
            if isinstance(law, list | tuple) or moves.n != M0:
                raise ValueError("moves need one law and one move per run")
            moves = moves.tile(M // M0)
        if not isinstance(law, list | tuple) and (M > 1 or moves is not None):
            try:
                batched = law.batched(M) if moves is None else law.batched(M, moves)
            except (AttributeError, NotImplementedError):
                batched = None
        if isinstance(law, list | tuple):
            laws = list(law)
        elif moves is not None:  # each run's law as flown (the histories and the lateral axes)
            laws = [law.moved(*moves.one(i)) for i in range(M)]
        else:
            laws = [law] * M if batched is not None else [law] + [_own(law) for _ in range(M - 1)]
        for lw in laws[:1] if batched is not None else laws:
            if hasattr(lw, "reset"):
                lw.reset()
        self.laws, self.batched, self.moves = laws, batched, moves
        self.lx = [-math.sin(float(lw.heading)) for lw in laws]
        self.ly = [math.cos(float(lw.heading)) for lw in laws]
        self.lxa, self.lya = np.array(self.lx), np.array(self.ly)
        self.cmds = _commands(laws) if batched is None else None

    def _launch(self, r0, v0, gens, knowledge):
        """Truth, sensor errors and estimate at launch, and the figures' accumulators."""
        M, nv = self.M, self.nv
        self.every = np.arange(M)
        self.r, self.v = r0.copy(), v0.copy()
        self.X = np.zeros((M, N_STATE))
        self.X[:, POS], self.X[:, VEL] = self.r, self.v
        E = np.zeros((M, 9))
        self.P = np.zeros((nv, N_STATE, N_STATE))
        self.fixes = []  # (kind, period, model function, covariance, angle rows, noise columns)
        if nv:
            self._start_filter(r0, v0, gens, knowledge, E)
        self.open_ = np.ones(nv, dtype=bool)  # rows whose covariance the window carries
        self.errors = SensorErrors(E)
        self.Xn_, self.En_ = self.X[:nv], self.errors.values[:nv]  # the navigated rows
        r = self.r
        self.phi = r[:, 2] - self.ground(self.every, r[:, 0], r[:, 1])
        for i in np.flatnonzero(self.phi < -1e-9).tolist():
            raise ValueError(f"run {int(self.run[i])} starts {-self.phi[i]:.3g} m below the "
                             f"ground")
        self.active = np.ones(M, dtype=bool)
        self.status = np.full(M, TIMEOUT, dtype=np.int64)
        self.t_end = np.full(M, float(self.t0))
        self.effort, self.dvel, self.umax = np.zeros(M), np.zeros(M), np.zeros(M)
        self.ne, self.ndof = np.full((M, 3), np.nan), np.zeros((M, 3), dtype=np.int64)
        self.apex_seen = np.zeros(M, dtype=bool)
        self.axis = None
        self.c = np.zeros((M, 3))
        self.u = np.zeros((M, 3))
        self.t_go = np.zeros(M)
        self.nfev = 0

    def _start_filter(self, r0, v0, gens, knowledge, E):
        """The navigated rows' knowledge at launch (drawn, or ``knowledge``), their measured
        launch velocity, the covariance window, the fixes and the noise streams."""
        nv, s, X, P = self.nv, self.s, self.X, self.P
        if knowledge is None:
            Xk, Pk, Ek = initial_knowledge_batch(r0[:nv], s, gens)
        else:
            Xk, Pk, Ek = (np.array(a, dtype=float) for a in knowledge)
        if Xk.shape != (nv, N_STATE) or Pk.shape != (nv, N_STATE, N_STATE) or \
                Ek.shape != (nv, 9):
            raise ValueError(f"knowledge of {nv} runs must have shapes ({nv}, 15), "
                             f"({nv}, 15, 15), ({nv}, 9)")
        X[:nv], P[:], E[:nv] = Xk, Pk, Ek
        sv = s.launch_velocity_sigma
        X[:nv, VEL] = v0[:nv] + sv * np.stack([gn.standard_normal(3) for gn in gens])
        P[:, VEL, :] = 0.0
        P[:, :, VEL] = 0.0
        P[:, VEL, VEL] = sv * sv * np.eye(3)
        self.window = CovarianceWindow(nv, self.dt, s.imu)
        width = 12
        if s.beacon is not None:
            pos = s.beacon.position
            self.fixes.append(("beacon", s.period(s.beacon.rate), lambda rr: beacon(rr, pos),
                               beacon_noise(s.beacon), (1, 2), slice(width, width + 3)))
            width += 3
        if s.altimeter is not None:
            below = self.every[:nv]
            self.fixes.append(("altimeter", s.period(s.altimeter.rate),
                               lambda rr: altimeter(rr, lambda x, y: self.ground(below, x, y)),
                               np.array([[s.altimeter.noise**2]]), (), slice(width, width + 1)))
            width += 1
        self.noise = NoiseStreams(gens, width)
        self.steps = {covariance_period(s.imu.rate)} | {fix[1] for fix in self.fixes}

    # -- the covariances -------------------------------------------------------------------

    def current(self, rows=None):
        """The covariances of navigated rows ``rows`` (all: None) at this sample."""
        window, P, open_ = self.window, self.P, self.open_
        if window.n == 0:
            return P if rows is None else P[rows]
        if rows is None:
            if open_.all():
                return window.covariance(P)
            rows = np.arange(self.nv)
        o = open_[rows]
        if o.all():
            return window.covariance(P, rows)
        Pr = P[rows]
        if o.any():
            Pr[o] = window.covariance(P, rows[o])
        return Pr

    def close(self, rows):
        """The navigated rows ``rows`` end their flight: their covariances are final."""
        if rows.size:
            self.P[rows] = self.current(rows)
            self.open_[rows] = False

    def consistency(self, col, rows, xt):
        """The NEES of the navigated rows among ``rows`` into column ``col`` (launch, apex,
        contact), from the true states ``xt``."""
        rows = rows[rows < self.nv]
        if rows.size:
            self.ne[rows, col], self.ndof[rows, col] = nees(xt[rows] - self.X[rows],
                                                            self.current(rows))

    def true_states(self):
        """The true states of every row (ekf layout)."""
        return np.hstack([self.r, self.v, self.errors.values])

    # -- the loop --------------------------------------------------------------------------

    def fly(self, history):
        """Fly every row to contact or ``t_max`` (recording the histories with ``history``)."""
        self.hist = _History(self) if history else None
        xt = self.true_states()
        self.consistency(0, self.every, xt)
        first_down = np.flatnonzero(self.v[:, 2] <= 0.0)
        self.ne[first_down, 1], self.ndof[first_down, 1] = (self.ne[first_down, 0],
                                                            self.ndof[first_down, 0])
        self.apex_seen[first_down] = True
        if self.hist is not None:
            self.hist.record(self.t0, xt)
        for k in range(int(math.ceil(self.t_max / self.dt))):
            t = self.t0 + k * self.dt
            idx = np.flatnonzero(self.active)
            sel = slice(None) if idx.size == self.M else idx  # every run in flight
            if k % self.s.guidance_period == 0:
                self.command(t, idx, sel)
            Rn, u_b = self.thrust(sel)
            r1, v1, land = self.move(sel)
            Z = self.propagate(k, idx, land, Rn, u_b) if self.nv else None
            going = self.account(t, sel, land, r1, v1)
            if self.nv:
                self.walk_and_fix(k, t, going, Z)
            self.events(t, going)
            self.active = going
            if not self.active.any():
                break
        self.xt = self.close_in_flight()

    def command(self, t, idx, sel):
        """1. The law on the estimate; its command in the estimated velocity's hop frame
        (held between the guidance samples)."""
        X, c, t_go, a_max = self.X, self.c, self.t_go, self.a_max
        if self.batched is not None:
            rows = self.every[sel]
            xe = X[sel, 0:6]
            uv, uh, tg = self.batched(rows, np.full(idx.size, t), xe.T)
            self.nfev += idx.size
            if a_max is not None:
                m = np.hypot(uv, uh)
                sc = np.where(m > a_max, a_max / np.where(m > 0.0, m, 1.0), 1.0)
                uv, uh = uv * sc, uh * sc
            if self.moves is None:
                lxs, lys = self.lx[0], self.ly[0]
            else:
                lxs, lys = self.lxa[rows], self.lya[rows]
            nvx, nvy, nvz, nhx, nhy, nhz = hop_frame_scalar(tuple(xe[:, 3:6].T), (lxs, lys),
                                                            np.sqrt)
            c[sel] = np.column_stack([uv * nvx + uh * nhx, uv * nvy + uh * nhy,
                                      uv * nvz + uh * nhz])
            t_go[sel] = tg
            return
        est = X[:, 0:6].tolist()
        for i in idx.tolist():
            x, y, z, vx, vy, vz = est[i]
            uv, uh, tg = self.cmds[i](t, (x, y, z, vx, vy, vz))
            self.nfev += 1
            if a_max is not None and (m := math.hypot(uv, uh)) > a_max:
                uv, uh = uv * a_max / m, uh * a_max / m
            nvx, nvy, nvz, nhx, nhy, nhz = hop_frame_scalar((vx, vy, vz), (self.lx[i], self.ly[i]))
            c[i] = (uv * nvx + uh * nhx, uv * nvy + uh * nhy, uv * nvz + uh * nhz)
            t_go[i] = tg

    def thrust(self, sel):
        """2. The thruster realises the command through the believed attitude (the truth rows
        point with the identity and have no attitude error). Returns ``R(δ̂)`` of the
        navigated rows (None: the identity) and the believed thrust."""
        Xn_, nv = self.Xn_, self.nv
        Rn = rotation_matrix(Xn_[:, ATTITUDE]) if Xn_[:, ATTITUDE].any() else None
        u_b, u_new, self.axis = realise_thrust(self.c, self.axis, Rn, self.errors.attitude[:nv],
                                               self.dt, self.s.thruster)
        if self.scale is not None:
            u_b, u_new = u_b * self.scale[:, None], u_new * self.scale[:, None]
        u, v = self.u, self.v
        u[sel] = u_new[sel]
        self.umax[sel] = np.maximum(self.umax[sel], _lateral(u[sel], v[sel]))
        if self.hist is not None:
            self.hist.commands(self.c, u, self.t_go)
        return Rn, u_b

    def move(self, sel):
        """3-4. The truth over the sample (exact for the held thrust), and the ground contact
        inside it on the exact arc. Returns the truth at the sample's end and the rows that
        meet the ground (their contact times in :attr:`tau`)."""
        r, v, u, g, dt, active, phi = self.r, self.v, self.u, self.g, self.dt, self.active, self.phi
        r1, v1 = hold_step(r, v, u, g, dt)
        p1 = np.full(self.M, np.nan)
        p1[sel] = r1[sel, 2] - self.ground(self.every[sel], r1[sel, 0], r1[sel, 1])
        self.off = active & np.isnan(p1)
        land = active & (p1 <= 0.0) & (phi > 0.0)
        li = np.flatnonzero(land)
        self.tau = np.full(self.M, dt)
        if li.size:
            self.tau[li] = _contact(r[li], v[li], u[li], g,
                                    lambda j, x, y, li=li: self.ground(li[j], x, y),
                                    dt, phi[li], p1[li])
        self.phi = np.where(active, p1, phi)
        return r1, v1, li

    def propagate(self, k, idx, li, Rn, u_b):
        """5. The IMU's view of the sample; the filter propagates with it (the last sample
        shortened to the contact); the covariances step every few samples and before they are
        used (:class:`~hopmission.guidance.navigation.ekf.CovarianceWindow`). Returns the
        sample's noise draws of the navigated rows."""
        nv, s, dt, g, Xn_, En_ = self.nv, self.s, self.dt, self.g, self.Xn_, self.En_
        window, open_ = self.window, self.open_
        an = idx[idx < nv]
        Z = self.noise.take(an)
        ub = u_b[:nv]
        f = imu_sample(ub, En_[:, 0:3], s.imu, dt, Z[:, 0:3])
        Xn, a_est, _ = propagate_mean(Xn_, f, g, dt, Rn)
        ln = li[li < nv]
        if ln.size:
            tl = self.tau[ln]
            fl = imu_sample(ub[ln], En_[ln, 0:3], s.imu, tl, Z[ln, 0:3])
            Xn[ln], self.P[ln], _ = predict(Xn_[ln], self.current(ln),
                                            ImuStep(fl, tl, process_noise(s.imu, tl)), g,
                                            None if Rn is None else Rn[ln])
            open_[ln] = False
        window.add(Rn, a_est)
        if an.size == nv:
            Xn_[:] = Xn
        else:
            Xn_[an] = Xn[an]
        self.close(np.flatnonzero(self.off[:nv]))
        if any((k + 1) % n == 0 for n in self.steps):
            if open_.all():
                self.P = window.covariance(self.P)
            elif open_.any():
                rows_open = np.flatnonzero(open_)
                self.P[rows_open] = window.covariance(self.P, rows_open)
            window.reset()
        return Z

    def account(self, t, sel, li, r1, v1):
        """The landed rows' truth at contact, the effort and Δv of the sample, the ends of
        flight; the truth moves on. Returns the rows still in flight."""
        r, v, u, tau, nv = self.r, self.v, self.u, self.tau, self.nv
        land = np.zeros(self.M, dtype=bool)
        land[li] = True
        going = self.active & ~land & ~self.off
        if li.size:
            r1[li], v1[li] = hold_step(r[li], v[li], u[li], self.g, tau[li, None])
            self.status[li] = LANDED
        step = tau[sel]
        us = u[sel]
        mag2 = dot(us, us)
        self.effort[sel] += 0.5 * mag2 * step
        self.dvel[sel] += np.sqrt(mag2) * step
        self.status[self.off] = LEFT_TERRAIN
        self.t_end[sel] = t + step
        r[sel], v[sel] = r1[sel], v1[sel]
        self.X[nv:, POS], self.X[nv:, VEL] = r[nv:], v[nv:]
        return going

    def walk_and_fix(self, k, t, going, Z):
        """6. The sensor errors walk (those of a landed run stay as at contact); the fixes
        that are due."""
        nv, r, Xn_ = self.nv, self.r, self.Xn_
        gn = going[:nv]
        walk_errors(self.errors, self.s.imu, self.dt, Z[:, 3:12], np.flatnonzero(gn))
        for kind, period, model, Rm, angles, cols in self.fixes:
            if (k + 1) % period or not gn.any():
                continue
            zt, _, ok = model(r[:nv])
            zm = zt + Z[:, cols] * np.sqrt(np.diag(Rm))
            zp, Hm, valid = model(Xn_[:, POS])
            mask = gn & ok & valid
            nus, Ss = update(Xn_, self.P, Fix(zm, zp, Hm, Rm, angles), mask)
            if self.hist is not None:
                for j, i in enumerate(np.flatnonzero(mask).tolist()):
                    self.hist.innov[i].append(Innovation(t + self.dt, kind, nus[j], Ss[j]))

    def events(self, t, going):
        """The NEES at the apex (the first sample descending) and at the end of flight; the
        history's sample."""
        active, v = self.active, self.v
        down = np.flatnonzero(active & ~self.apex_seen & (v[:, 2] <= 0.0))
        ended = np.flatnonzero(active & ~going)
        xt = None
        if self.hist or down.size or ended.size:
            xt = self.true_states()
        self.consistency(1, down, xt)
        self.apex_seen[down] = True
        self.consistency(2, ended, xt)
        self.umax[ended] = np.maximum(self.umax[ended], _lateral(self.u[ended], v[ended]))
        if self.hist is not None:
            self.hist.record(t + self.dt, xt)
            self.hist.end_row[ended] = len(self.hist.H["t"]) - 1

    def close_in_flight(self):
        """The rows still in flight at ``t_max``: their covariances final, their NEES at the
        end; a row that never descended takes its apex NEES from the end. Returns the truth."""
        last = np.flatnonzero(self.active)  # t_max passed in flight
        self.last = last
        if self.nv:
            self.close(last[last < self.nv])
        xt = self.true_states()
        self.consistency(2, last, xt)
        nope = np.flatnonzero(~self.apex_seen)
        self.ne[nope, 1], self.ndof[nope, 1] = self.ne[nope, 2], self.ndof[nope, 2]
        return xt

    def result(self):
        """The :class:`_Core` of the loop flown: the batch's figures, and the histories."""
        M0, M, nv, r, status = self.M0, self.M, self.nv, self.r, self.status
        rows = slice(0, M0)
        ref = slice(M0, M) if self.reference else None
        batch = NavBatch(
            landing_time=self.t_end[rows], landing_position=r[rows].copy(),
            landing_velocity=self.v[rows].copy(), control_effort=self.effort[rows],
            delta_v=self.dvel[rows], max_lateral_accel=self.umax[rows], status=status[rows],
            estimate=self.X[rows].copy(),
            covariance=self.P.copy() if nv else np.zeros((M0, N_STATE, N_STATE)),
            errors=self.errors.values[rows].copy(), truth=self.xt[rows].copy(),
            nees=self.ne[rows], nees_dof=self.ndof[rows], nfev=self.nfev,
            reference_landing=None if ref is None else np.where(
                (status[ref] == LANDED)[:, None], r[ref], np.nan))
        if self.hist is None:
            return _Core(batch, None)
        return _Core(batch, self.hist.arrays(self.last))


class _History:
    """The histories of a :class:`_Loop` flown with them: every sample's truth, estimate,
    σ, NEES, command, thrust and time to go, and every run's innovations.

    The errors and covariances of the samples whose σ and NEES are computed
    :data:`NEES_BATCH` samples at a time; with few runs, the covariances too, from the
    window's sums then (the interpreter's cost of a step is shared by the samples; the same
    numbers as :meth:`_Loop.current`).
    """

    def __init__(self, loop):
        self.loop = loop
        M, nv = loop.M, loop.nv
        self.H = {k: [] for k in ("t", "x", "x_est", "sigma", "nees", "dof", "u_cmd", "u",
                                  "t_go")}
        self.innov = [[] for _ in range(M)]
        self.end_row = np.zeros(M, dtype=np.int64)
        self.pend = []
        self.blank = np.full(M - nv, np.nan), np.zeros(M - nv, dtype=np.int64)
        self.deferred = nv <= NEES_BATCH

    def flush(self):
        """σ and NEES of the pending samples."""
        pend, H, loop = self.pend, self.H, self.loop
        if not pend:
            return
        M, nv = loop.M, loop.nv
        e = np.concatenate([p[0] for p in pend])
        Pc = np.concatenate([p[1] for p in pend])
        if self.deferred:
            n, SR, Sa = (np.concatenate([p[2][i] for p in pend], axis=min(i, 1))
                         for i in range(3))
            Pc = loop.window.steps(Pc, n, SR, Sa)
        vals, dof = nees(e, Pc)
        sd = np.sqrt(np.maximum(np.diagonal(Pc, axis1=1, axis2=2), 0.0))
        for vv, dd, ss in zip(vals.reshape(len(pend), nv), dof.reshape(len(pend), nv),
                              sd.reshape(len(pend), nv, N_STATE), strict=True):
            H["nees"].append(np.concatenate([vv, self.blank[0]]))
            H["dof"].append(np.concatenate([dd, self.blank[1]]))
            H["sigma"].append(np.concatenate([ss, np.zeros((M - nv, N_STATE))]))
        pend.clear()

    def record(self, t, xt):
        """One sample at time ``t`` (s), true states ``xt``."""
        H, loop = self.H, self.loop
        M, nv, X = loop.M, loop.nv, loop.X
        H["t"].append(t)
        H["x"].append(xt)
        H["x_est"].append(X.copy())
        if nv:
            self.pend.append((xt[:nv] - X[:nv], loop.P.copy(), loop.window.state(loop.open_))
                             if self.deferred else (xt[:nv] - X[:nv], loop.current().copy()))
            if len(self.pend) == NEES_BATCH:
                self.flush()
        else:
            H["sigma"].append(np.zeros((M, N_STATE)))
            H["nees"].append(np.full(M, np.nan))
            H["dof"].append(np.zeros(M, int))

    def commands(self, c, u, t_go):
        """The sample's command, thrust and time to go."""
        H = self.H
        H["u_cmd"].append(c.copy())
        H["u"].append(u.copy())
        H["t_go"].append(t_go.copy())

    def arrays(self, last):
        """The histories as arrays (rows ``last`` ended at ``t_max``), for :func:`_flights`."""
        H, loop = self.H, self.loop
        self.end_row[last] = len(H["t"]) - 1
        self.flush()
        for key in ("u_cmd", "u", "t_go"):  # the contact row repeats the last sample's command
            H[key].append(H[key][-1])
        hist = {k: np.stack(H[k], axis=1) for k in ("x", "x_est", "sigma", "nees", "dof",
                                                     "u_cmd", "u", "t_go")}
        hist.update(t=np.array(H["t"]), innov=self.innov, end_row=self.end_row, laws=loop.laws,
                    status=loop.status, t_end=loop.t_end, P=loop.P, M0=loop.M0)
        return hist


def _contact(r, v, u, g, height, dt, f0, f1, xtol=1e-13):
    """The time of ground contact inside a sample on each run's held arc (s).

    The Illinois method on ``gap(τ) = z(τ) - ground(x(τ), y(τ))`` over ``[0, dt]``, where
    ``gap(0) = f0 > 0 >= gap(dt) = f1``, every run at once, to a bracket of ``xtol``;
    ``height(j, x, y)`` is the ground under the runs ``j`` (indices into the arrays given).
    """
    a, fa = np.zeros(len(r)), np.array(f0, dtype=float)
    b, fb = np.full(len(r), dt), np.array(f1, dtype=float)
    live = fb < 0.0  # gap(dt) = 0: the contact is the sample's end
    for _ in range(200):
        if not live.any():
            break
        j = np.flatnonzero(live)
        cj = b[j] - fb[j] * (b[j] - a[j]) / (fb[j] - fa[j])
        lo, hi = np.minimum(a[j], b[j]), np.maximum(a[j], b[j])
        cj = np.clip(cj, lo, hi)
        rr, _ = hold_step(r[j], v[j], u[j], g, cj[:, None])
        fc = rr[:, 2] - height(j, rr[:, 0], rr[:, 1])
        swap = fc * fb[j] < 0.0  # the root lies between c and b: b becomes the other end
        keep = ~swap
        a[j[swap]], fa[j[swap]] = b[j[swap]], fb[j[swap]]
        fa[j[keep]] *= 0.5  # Illinois: halve the stale end's value
        b[j], fb[j] = cj, fc
        live[j] = (fc != 0.0) & (np.abs(b[j] - a[j]) > xtol) & np.isfinite(fc)
    return b


def _result(law, t, x, x_est, sigma, ne, dof, u_cmd, u, t_go, innov, P, status, nfev,
            thruster_elevation):
    v = x[:, VEL]
    u_v, u_h = lateral_components(u, v, float(law.heading))
    dts = np.diff(t)
    mag = np.linalg.norm(u[:-1], axis=1)  # held over each sample: the integrals are sums
    effort = np.concatenate([[0.0], np.cumsum(0.5 * mag * mag * dts)])
    dv = np.concatenate([[0.0], np.cumsum(mag * dts)])
    landed = status == LANDED
    flight = Flight.from_history(
        law, t, np.column_stack([x[:, 0:6], effort, dv]), np.column_stack([u_v, u_h, t_go]),
        FlightEnd(landed, "landed" if landed else ("left the terrain" if status == LEFT_TERRAIN
                                                   else "t_max passed in flight"), nfev),
        Thruster(elevation=thruster_elevation))
    alpha, u_t = thrust_tilt(u, v)
    know = NavKnowledge(x_est[-1].copy(), P.copy(), x[-1, 6:15].copy())
    return NavFlight(t=t, x=x, x_est=x_est, sigma=sigma, nees=ne, nees_dof=dof, u_cmd=u_cmd, u=u,
                     alpha=alpha, u_t=u_t, t_go=t_go, innovations=innov, covariance=P.copy(),
                     flight=flight, knowledge=know)
