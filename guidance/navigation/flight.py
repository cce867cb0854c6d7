"""A hop flown on its estimated state: sensors, estimator and thruster in the loop.

:func:`hopmission.guidance.fly` flies the law on the true state and applies the command exactly
normal to the velocity. :func:`fly_navigated` closes the loop through the robot's navigation
instead: at every IMU sample the law (and its time to go) is evaluated on the *estimate* of the
extended Kalman filter (:mod:`~hopmission.guidance.navigation.ekf`), the command is realised by
the thruster through the believed attitude
(:func:`~hopmission.guidance.navigation.thrust.realise_thrust`), the truth moves under the
applied thrust, the IMU senses it (:mod:`~hopmission.guidance.navigation.sensors`), and the
filter propagates with the IMU and updates with the fixes that are due.

Why a fixed step at the IMU rate: the flight software runs at that rate -- the command is
computed once per IMU sample and the thruster holds it until the next -- so the sample is the
natural step of the simulation. The thrust is constant in the inertial frame over a sample, so
the truth between samples is the exact solution of ``r̈ = g + u``
(:func:`~hopmission.guidance.navigation.thrust.hold_step`, no integration error), and the ground
contact is located inside the last sample by Brent's method on that exact arc. With a perfect
robot (``NavSettings()``) the estimate equals the truth and the flight equals the same
sampled loop flown on the truth (``settings=None``), which converges to
:func:`~hopmission.guidance.fly` as the rate grows (first order in the sample length).

:func:`fly_navigated_batch` flies ``M`` runs at once (the filter's algebra vectorised over
them); :func:`fly_navigated` is a batch of one. The knowledge of the robot carries from hop to
hop in a :class:`NavKnowledge`: :func:`initial_knowledge` before the first hop,
:func:`settle_knowledge` after each settle (the landing's position error carried to the
settle point, the velocity known to be zero at rest, optional beacon fixes at rest).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..flight import Flight
from ..frames import hop_frame, hop_frame_scalar, lateral_components
from .ekf import ATTITUDE, N_STATE, POS, VEL, nees, predict, process_noise, update
from .geometry import hold_step, rotation_matrix
from .sensors import (
    SensorErrors,
    altimeter,
    beacon,
    beacon_noise,
    draw_errors,
    imu_sample,
    walk_errors,
)
from .settings import NavSettings
from .thrust import realise_thrust, thrust_tilt

NEES_BATCH = 32
"""Rows whose NEES is computed together (bounds the memory of the pending covariances)."""

__all__ = ["NavKnowledge", "Innovation", "NavFlight", "fly_navigated", "fly_navigated_batch",
           "initial_knowledge", "settle_knowledge"]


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
        the settings' standard deviations, the true errors drawn from them.
    """
    r0 = np.asarray(r0, dtype=float)
    err = draw_errors(settings, 1, rng).values[0]
    sp = settings.position_sigma
    x = np.zeros(N_STATE)
    x[POS] = r0 + sp * rng.standard_normal(3)
    imu, th = settings.imu, settings.thruster
    var = np.repeat([sp**2, 0.0, imu.accel_bias**2, th.attitude_error**2, imu.gyro_bias**2], 3)
    return NavKnowledge(x, np.diag(var), err)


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
    x = k.estimate.copy()[None]
    P = k.covariance.copy()[None]
    truth = np.asarray(settle, dtype=float)
    x[0, POS] = truth + (nav.x_est[-1, POS] - nav.x[-1, POS])
    x[0, VEL] = 0.0
    P[0, VEL, :] = 0.0
    P[0, :, VEL] = 0.0
    b = settings.beacon
    if b is not None and b.rest_fixes:
        Rm = beacon_noise(b)
        z_true, _, ok = beacon(truth[None], b.position)
        for _ in range(b.rest_fixes):
            z = z_true + rng.standard_normal((1, 3)) @ np.sqrt(Rm)
            z_pred, H, valid = beacon(x[:, POS], b.position)
            update(x, P, z, z_pred, H, Rm, valid & ok, angles=(1, 2))
    return NavKnowledge(x[0], P[0], k.errors.copy())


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
            def command(t, x, y, z, vx, vy, vz, law=law):
                c = law(t, (x, y, z), (vx, vy, vz))
                return c.u_v, c.u_h, c.t_go
            out.append(command)
    return out


def fly_navigated(law, r0, v0, g, ground, nav_settings, rng=None, *, knowledge=None,
                  reference=False, **options):
    """Fly one hop on its estimated state.

    Parameters
    ----------
    law : callable
        ``law(t, r, v) -> Command`` with ``aim``, ``gamma_f`` and ``heading`` attributes
        (:mod:`hopmission.guidance.laws`); evaluated on the estimate.
    r0, v0 : array_like, shape (3,)
        True launch point (m) and launch velocity (m/s).
    g : float
        Gravity (m/s²), along -z.
    ground : callable
        ``ground(x, y) -> float``, terrain height (m).
    nav_settings : NavSettings or None
        Sensors, thruster and prior. None: the same sampled loop flown on the true state.
    rng : numpy.random.Generator, optional
        Source of every random draw (required with ``nav_settings``).
    knowledge : NavKnowledge, optional
        Knowledge at launch (the previous hop's :func:`settle_knowledge`); default
        :func:`initial_knowledge` at ``r0``.
    reference : bool, optional
        Also fly the hop on the true state with the same sample rate and thruster (same launch
        state and options), for :attr:`NavFlight.nav_miss`.
    **options
        ``t0``, ``t_max``, ``max_lateral_accel``, ``thruster_elevation``
        (see :func:`fly_navigated_batch`).

    Returns
    -------
    NavFlight
    """
    know = None if knowledge is None else [knowledge]
    nav = fly_navigated_batch(law, np.asarray(r0, float)[None], np.asarray(v0, float)[None], g,
                              ground, nav_settings, rng, knowledge=know, **options)[0]
    if not reference:
        return nav
    ref = fly_navigated_batch(law, np.asarray(r0, float)[None], np.asarray(v0, float)[None], g,
                              ground, nav_settings, truth=True, **options)[0]
    return dataclasses.replace(nav, reference=ref.flight)


def fly_navigated_batch(law, r0, v0, g, ground, nav_settings, rng=None, *, knowledge=None,
                        truth=False, t0=0.0, t_max=None, max_lateral_accel=None,
                        thruster_elevation=None):
    """Fly ``M`` runs of one hop on their estimated states, the filter vectorised over runs.

    Parameters
    ----------
    law : callable or sequence of callables
        The law, or one law per run. One law is flown over the runs in its batched form
        (``law.batched(M)``, one warm start per run) when it has one, else as a copy per run.
    r0, v0 : array_like, shape (M, 3)
        True launch points (m) and velocities (m/s).
    g : float
        Gravity (m/s²).
    ground : callable
        ``ground(x, y) -> float`` (m).
    nav_settings : NavSettings or None
        See :func:`fly_navigated`.
    rng : numpy.random.Generator, optional
        Required with ``nav_settings``; the runs' draws are taken together, in a fixed order.
    knowledge : sequence of NavKnowledge, optional
        Per run; default :func:`initial_knowledge` at each ``r0``.
    truth : bool, optional
        Fly on the true state with the settings' sample rate and thruster limits (no sensors,
        no attitude error, no random draws): the reference of :attr:`NavFlight.nav_miss`.
        ``nav_settings=None`` is the same with ``NavSettings()``.
    t0 : float, optional
        Launch time (s).
    t_max : float, optional
        Give up after this flight time (s). Default: 60 s or 20× the plan's flight time.
    max_lateral_accel : float, optional
        Saturation of the law's lateral command (m/s²), as in :func:`hopmission.guidance.fly`.
    thruster_elevation : tuple of float, optional
        ``(θ_min, θ_max)`` for the flight's attitude correction history (rad).

    Returns
    -------
    list of NavFlight
    """
    r0 = np.atleast_2d(np.asarray(r0, dtype=float))
    v0 = np.atleast_2d(np.asarray(v0, dtype=float))
    if r0.shape != v0.shape or r0.shape[1] != 3:
        raise ValueError(f"r0 and v0 must both have shape (M, 3), got {r0.shape} and {v0.shape}")
    if not (np.isfinite(r0).all() and np.isfinite(v0).all()):
        raise ValueError("initial position r0 and velocity v0 must be finite")
    if not (np.linalg.norm(v0, axis=1) > 0.0).all():
        raise ValueError("initial velocity v0 must be nonzero")
    if nav_settings is not None and not isinstance(nav_settings, NavSettings):
        raise TypeError(f"nav_settings must be a NavSettings or None, got "
                        f"{type(nav_settings).__name__}")
    if nav_settings is not None and not truth and not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator when nav_settings is given")
    M = len(r0)
    batched = None  # one law over the runs: its batched form when it has one
    if not isinstance(law, list | tuple) and M > 1:
        try:
            batched = law.batched(M)
        except (AttributeError, NotImplementedError):
            batched = None
    if isinstance(law, list | tuple):
        laws = list(law)
    else:
        laws = [law] * M if batched is not None else [law] + [_own(law) for _ in range(M - 1)]
    if len(laws) != M:
        raise ValueError(f"{len(laws)} laws for {M} runs")
    for lw in laws[:1] if batched is not None else laws:
        if hasattr(lw, "reset"):
            lw.reset()
    if t_max is None:
        plan = getattr(laws[0], "plan", None)
        t_max = max(60.0, 20.0 * plan.t_f) if plan is not None else 60.0
    navigated = nav_settings is not None and not truth
    s = NavSettings() if nav_settings is None else nav_settings
    dt = 1.0 / s.imu.rate
    lx = [-math.sin(float(lw.heading)) for lw in laws]
    ly = [math.cos(float(lw.heading)) for lw in laws]
    cmds = _commands(laws)
    a_max = None if max_lateral_accel is None else float(max_lateral_accel)

    # truth, sensor errors, estimate at launch
    r, v = r0.copy(), v0.copy()
    if navigated:
        if knowledge is None:
            knowledge = [initial_knowledge(r0[i], s, rng) for i in range(M)]
        if len(knowledge) != M:
            raise ValueError(f"{len(knowledge)} knowledge records for {M} runs")
        X = np.stack([k.estimate for k in knowledge])
        P = np.stack([k.covariance for k in knowledge])
        errors = SensorErrors(np.stack([k.errors for k in knowledge]))
        sv = s.launch_velocity_sigma
        X[:, VEL] = v0 + sv * rng.standard_normal((M, 3))
        P[:, VEL, :] = 0.0
        P[:, :, VEL] = 0.0
        P[:, VEL, VEL] = sv * sv * np.eye(3)
        Q = process_noise(s.imu, dt)
        fixes = []  # (kind, period, model function, covariance, angle rows)
        if s.beacon is not None:
            pos = s.beacon.position
            fixes.append(("beacon", s.period(s.beacon.rate), lambda rr: beacon(rr, pos),
                          beacon_noise(s.beacon), (1, 2)))
        if s.altimeter is not None:
            fixes.append(("altimeter", s.period(s.altimeter.rate),
                          lambda rr: altimeter(rr, ground),
                          np.array([[s.altimeter.noise**2]]), ()))
    else:
        errors = SensorErrors(np.zeros((M, 9)))
        X = np.zeros((M, N_STATE))
        X[:, POS], X[:, VEL] = r, v
        P = np.zeros((M, N_STATE, N_STATE))

    active = np.ones(M, dtype=bool)
    end_row = np.zeros(M, dtype=np.int64)
    t_land = np.full(M, np.nan)
    innov = [[] for _ in range(M)]
    phi = [r[i, 2] - ground(r[i, 0], r[i, 1]) for i in range(M)]
    for i in range(M):
        if phi[i] < -1e-9:
            raise ValueError(f"run {i} starts {-phi[i]:.3g} m below the ground")
    H_t, H_x, H_xe, H_sd, H_ne, H_c, H_u, H_tgo = ([] for _ in range(8))
    axis = None
    c = np.zeros((M, 3))
    u_app = np.zeros((M, 3))
    t_go = np.zeros(M)
    nfev = 0
    pend_e, pend_P = [], []

    def flush():
        if not pend_e:
            return
        n = len(pend_e)
        vals, dof = nees(np.concatenate(pend_e), np.concatenate(pend_P))
        H_ne.extend(zip(vals.reshape(n, M), dof.reshape(n, M), strict=True))
        pend_e.clear()
        pend_P.clear()

    def record(t):
        xt = np.hstack([r, v, errors.values])
        H_t.append(t)
        H_x.append(xt)
        H_xe.append(X.copy())
        H_sd.append(np.sqrt(np.maximum(np.diagonal(P, axis1=1, axis2=2), 0.0)))
        if navigated:  # the NEES of the pending rows, in batches (one eigh call per batch)
            pend_e.append(xt - X)
            pend_P.append(P.copy())
            if len(pend_e) == NEES_BATCH:
                flush()
        else:
            H_ne.append((np.full(M, np.nan), np.zeros(M, int)))

    record(t0)
    for k in range(int(math.ceil(t_max / dt))):
        t = t0 + k * dt
        run = np.flatnonzero(active).tolist()
        # 1. the law on the estimate; its command in the estimated velocity's hop frame
        if batched is not None:
            idx = np.asarray(run)
            xe = X[idx, 0:6]
            uv, uh, tg = batched(idx, np.full(idx.size, t), *xe.T)
            nfev += len(run)
            if a_max is not None:
                m = np.hypot(uv, uh)
                scale = np.where(m > a_max, a_max / np.where(m > 0.0, m, 1.0), 1.0)
                uv, uh = uv * scale, uh * scale
            _, n_v, n_h = hop_frame(xe[:, 3:6], float(law.heading))
            c[idx] = uv[:, None] * n_v + uh[:, None] * n_h
            t_go[idx] = tg
        est = X[:, 0:6].tolist() if batched is None else ()
        for i in run if batched is None else ():
            x, y, z, vx, vy, vz = est[i]
            uv, uh, tg = cmds[i](t, x, y, z, vx, vy, vz)
            nfev += 1
            if a_max is not None and (m := math.hypot(uv, uh)) > a_max:
                uv, uh = uv * a_max / m, uh * a_max / m
            nvx, nvy, nvz, nhx, nhy, nhz = hop_frame_scalar(vx, vy, vz, lx[i], ly[i])
            c[i] = (uv * nvx + uh * nhx, uv * nvy + uh * nhy, uv * nvz + uh * nhz)
            t_go[i] = tg
        # 2. the thruster realises it through the believed attitude
        R_est = rotation_matrix(X[:, ATTITUDE]) if X[:, ATTITUDE].any() else None
        u_b, u, axis = realise_thrust(c, axis, R_est, errors.attitude, dt, s.thruster)
        u_app[run] = u[run]
        H_c.append(c.copy())
        H_u.append(u_app.copy())
        H_tgo.append(t_go.copy())
        # 3. the truth over the sample (exact for the held thrust), the IMU's view of it
        r1, v1 = hold_step(r, v, u, g, dt)
        if navigated:
            f, nu = imu_sample(u_b, errors, s.imu, dt, rng)
        # 4. ground contact inside the sample: Brent's method on the exact arc
        landing = []
        for i in run:
            p1 = r1[i, 2] - ground(r1[i, 0], r1[i, 1])
            if p1 <= 0.0 and phi[i] > 0.0:
                tau = dt if p1 == 0.0 else brentq(
                    _gap, 0.0, dt, args=(r[i:i + 1], v[i:i + 1], u[i:i + 1], g, ground),
                    xtol=1e-13, rtol=4 * np.finfo(float).eps)
                landing.append((i, tau))
            phi[i] = p1
        going = active.copy()
        for i, _ in landing:
            going[i] = False
        # 5. the filter propagates with the IMU (the last sample shortened to the contact)
        if navigated:
            Xn, Pn, _ = predict(X, P, f, g, dt, Q, R_est)
            for i, tau in landing:
                fi = u_b[i:i + 1] + errors.accel_bias[i:i + 1] + nu[i:i + 1] * (
                    s.imu.accel_noise / math.sqrt(tau))
                Xi, Pi, _ = predict(X[i:i + 1], P[i:i + 1], fi, g, tau,
                                    process_noise(s.imu, tau),
                                    None if R_est is None else R_est[i:i + 1])
                Xn[i], Pn[i] = Xi[0], Pi[0]
            X[run], P[run] = Xn[run], Pn[run]
        for i, tau in landing:
            ri, vi = hold_step(r[i:i + 1], v[i:i + 1], u[i:i + 1], g, tau)
            r1[i], v1[i] = ri[0], vi[0]
            t_land[i] = t + tau
        r[run], v[run] = r1[run], v1[run]
        if not navigated:
            X[:, POS], X[:, VEL] = r, v
        # 6. the sensor errors walk (those of a landed run stay as at contact); fixes
        if navigated:
            held = errors.values[[i for i, _ in landing]]
            walk_errors(errors, s.imu, dt, rng)
            errors.values[[i for i, _ in landing]] = held
            for kind, period, model, Rm, angles in fixes:
                if (k + 1) % period:
                    continue
                zt, _, ok = model(r)
                z = zt + rng.standard_normal(zt.shape) * np.sqrt(np.diag(Rm))
                zp, Hm, valid = model(X[:, POS])
                mask = going & ok & valid
                nus, Ss = update(X, P, z, zp, Hm, Rm, mask, angles=angles)
                for j, i in enumerate(np.flatnonzero(mask).tolist()):
                    innov[i].append(Innovation(t + dt, kind, nus[j], Ss[j]))
        record(t + dt)
        for i, _ in landing:
            end_row[i] = len(H_t) - 1
        active = going
        if not active.any():
            break
    for i in np.flatnonzero(active).tolist():  # t_max passed in flight
        end_row[i] = len(H_t) - 1
    flush()
    T = np.array(H_t)
    for h in (H_c, H_u, H_tgo):  # the contact row repeats the last sample's command
        h.append(h[-1])
    NEh = np.stack([a for a, _ in H_ne], axis=1)
    DOF = np.stack([d for _, d in H_ne], axis=1)
    Xh, XEh, Sh, UC, UA, TG = (np.stack(a, axis=1) for a in (H_x, H_xe, H_sd, H_c, H_u, H_tgo))
    out = []
    for i in range(M):
        n = int(end_row[i]) + 1
        ti = T[:n].copy()
        landed = bool(np.isfinite(t_land[i]))
        if landed:
            ti[-1] = t_land[i]
        out.append(_result(laws[i], ti, Xh[i, :n], XEh[i, :n], Sh[i, :n], NEh[i, :n], DOF[i, :n],
                           UC[i, :n], UA[i, :n], TG[i, :n], tuple(innov[i]), P[i], landed,
                           nfev, thruster_elevation))
    return out


def _gap(tau, r, v, u, g, ground):
    """Height above the ground after ``tau`` seconds on the held arc (m)."""
    rr, _ = hold_step(r, v, u, g, tau)
    return rr[0, 2] - ground(rr[0, 0], rr[0, 1])


def _result(law, t, x, x_est, sigma, ne, dof, u_cmd, u, t_go, innov, P, landed, nfev,
            thruster_elevation):
    v = x[:, VEL]
    u_v, u_h = lateral_components(u, v, float(law.heading))
    dts = np.diff(t)
    mag = np.linalg.norm(u[:-1], axis=1)  # held over each sample: the integrals are sums
    effort = np.concatenate([[0.0], np.cumsum(0.5 * mag * mag * dts)])
    dv = np.concatenate([[0.0], np.cumsum(mag * dts)])
    flight = Flight.from_history(
        law, t, np.column_stack([x[:, 0:6], effort, dv]), u_v, u_h, t_go, landed=landed,
        message="landed" if landed else "t_max passed in flight", nfev=nfev,
        thruster_elevation=thruster_elevation)
    alpha, u_t = thrust_tilt(u, v)
    know = NavKnowledge(x_est[-1].copy(), P.copy(), x[-1, 6:15].copy())
    return NavFlight(t=t, x=x, x_est=x_est, sigma=sigma, nees=ne, nees_dof=dof, u_cmd=u_cmd, u=u,
                     alpha=alpha, u_t=u_t, t_go=t_go, innovations=innov, covariance=P.copy(),
                     flight=flight, knowledge=know)
