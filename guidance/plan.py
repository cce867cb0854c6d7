"""Minimum-effort hop planned before launch.

The GENEX command of section 3.1 is optimal for a double integrator that can push in any
direction. A hopping robot's thruster pushes only *normal* to the velocity, so its speed is
fixed by its height, ``V² = V₀² - 2 g (z - z₀)`` (eq. (1)), and the double-integrator optimum
is not the optimum of the hop: projecting it onto the velocity normal throws part of it away and
the prediction it was built on no longer holds. Measured on the acceptance grid (``bench/``),
GENEX with the range/speed time-to-go spends several times the minimum effort.

This module solves the hop's own optimal-control problem before launch, with the exact
point-mass dynamics of eq. (1) in the vertical plane of the hop:

.. math::

    \\dot V = -g\\sin\\gamma, \\quad \\dot\\gamma = \\frac{a - g\\cos\\gamma}{V}, \\quad
    \\dot x = V\\cos\\gamma, \\quad \\dot z = V\\sin\\gamma,

    \\min J = \\tfrac12\\int_0^{t_f} a^2\\,dt \\quad\\text{s.t.}\\quad
    \\gamma(0)=\\gamma_i,\\ \\gamma(t_f)=\\gamma_f,\\ x(t_f)=d,\\ z(t_f)=\\Delta z,

with the flight time ``t_f`` free. Direct transcription: the flight-path angle is written as

.. math:: \\gamma(\\tau) = \\gamma_b(\\tau t_b) + (\\gamma_f - \\gamma_b(t_b))\\,\\tau
          + \\sum_{k=1}^{K} c_k \\sin(k\\pi\\tau), \\qquad \\tau = t / t_f \\in [0, 1],

where ``γ_b`` is the unguided (ballistic) arc from the launch velocity, so the end conditions on
``γ`` hold by construction and the ballistic arc itself (``c = 0``) is in the family. Given
``γ(τ)``, eq. (1) integrates by quadrature alone: ``V = V₀ - g ∫ sin γ dt``,
``x = ∫ V cos γ dt``, ``z = ∫ V sin γ dt`` and ``a = V γ̇ + g cos γ``. The ``K + 1`` unknowns
``(c, t_f)`` are found by SLSQP with the two end-point constraints, a floor on the speed (the
unconstrained optimum of some hops nearly stalls at the apex) and, optionally, the thruster limit
``|a| <= a_max``. The problem is solved in units of the hop (length ``ℓ = |(d, Δz)|``, time
``sqrt(ℓ/g)``) so that one set of tolerances serves every planet and hop size.

The result, :class:`HopPlan`, is the *shape* the in-flight command follows
(:class:`guidance.laws.PlannedLaw`): the remaining planned time is its time to go, and the
planned lateral acceleration its feed-forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .errors import InfeasibleHop
from .launch import hop_geometry

__all__ = ["HopPlan", "plan_hop"]

_N_NODES = 129


@dataclass(frozen=True, eq=False)
class HopPlan:
    """A minimum-effort hop in the vertical plane from ``start`` toward ``aim``.

    Attributes
    ----------
    start, aim : ndarray, shape (3,)
        Start and aim points (m).
    heading : float
        Heading ``ψ`` of the hop plane (rad).
    gamma_i, gamma_f : float
        Launch and commanded impact flight-path angles (rad).
    speed : float
        Launch speed ``V₀`` (m/s).
    g : float
        Gravity (m/s²).
    t_f : float
        Planned flight time (s).
    coefficients : ndarray, shape (K,)
        Sine-series coefficients ``c_k`` (rad).
    tau : ndarray, shape (N,)
        Normalised time of the nodes, ``t / t_f``.
    x, z : ndarray, shape (N,)
        In-plane horizontal distance from the start and height above it (m).
    speed_profile : ndarray, shape (N,)
        Speed along the plan (m/s).
    gamma : ndarray, shape (N,)
        Flight-path angle (rad).
    lateral_accel : ndarray, shape (N,)
        Planned lateral acceleration ``a = V γ̇ + g cos γ`` (m/s²).
    effort : float
        Planned ``½ ∫ a² dt`` (m²/s³).
    success : bool
        Whether the optimiser met its tolerances.
    message : str
        Optimiser message.
    iterations : int
        Optimiser iterations.
    """

    start: np.ndarray
    aim: np.ndarray
    heading: float
    gamma_i: float
    gamma_f: float
    speed: float
    g: float
    t_f: float
    coefficients: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    z: np.ndarray
    speed_profile: np.ndarray
    gamma: np.ndarray
    lateral_accel: np.ndarray
    effort: float
    success: bool
    message: str
    iterations: int
    _base: tuple = field(repr=False)

    @property
    def t(self):
        """Planned times of the nodes (s)."""
        return self.tau * self.t_f

    @property
    def max_lateral_accel(self):
        """Largest planned ``|a|`` (m/s²)."""
        return float(np.max(np.abs(self.lateral_accel)))

    @property
    def positions(self):
        """Planned positions of the nodes, shape (N, 3) (m)."""
        e_h = np.array([math.cos(self.heading), math.sin(self.heading), 0.0])
        return self.start + self.x[:, None] * e_h + self.z[:, None] * np.array([0.0, 0.0, 1.0])

    def angle_at(self, tau):
        """Flight-path angle and its time derivatives at normalised time ``tau``.

        Evaluates the analytic shape (vectorized over ``tau``).

        Parameters
        ----------
        tau : array_like
            ``t / t_f``, in [0, 1].

        Returns
        -------
        gamma, gamma_dot, gamma_ddot : ndarray
            ``γ`` (rad), ``γ̇`` (rad/s), ``γ̈`` (rad/s²).
        """
        tau = np.asarray(tau, dtype=float)
        vx0, vz0, tb, ramp, g = self._base
        w = vz0 - g * tau * tb
        q = vx0 * vx0 + w * w
        gam = np.arctan2(w, vx0) + ramp * tau
        d1 = -g * tb * vx0 / q + ramp
        d2 = -2.0 * (g * tb) ** 2 * vx0 * w / (q * q)
        k = np.arange(1, self.coefficients.size + 1) * np.pi
        th = np.multiply.outer(tau, k)
        gam = gam + np.sin(th) @ self.coefficients
        d1 = d1 + np.cos(th) @ (self.coefficients * k)
        d2 = d2 - np.sin(th) @ (self.coefficients * k * k)
        return gam, d1 / self.t_f, d2 / self.t_f**2


def _ballistic_base(gamma_i, speed, dz, g):
    """Unguided arc from the launch: horizontal speed, vertical speed, and its flight time."""
    vx0 = speed * math.cos(gamma_i)
    vz0 = speed * math.sin(gamma_i)
    disc = vz0 * vz0 - 2.0 * g * dz
    if disc >= 0.0:
        tb = (vz0 + math.sqrt(disc)) / g
    else:  # the coasting arc never climbs to the aim height: use its apex time
        tb = vz0 / g
    return vx0, vz0, max(tb, 1e-6)


class _Transcription:
    """Batched evaluation of cost and constraints on the nondimensional problem."""

    def __init__(self, d, dz, gamma_i, gamma_f, speed, g, K, vmin_frac, a_max, n_nodes):
        self.ell = math.hypot(d, dz)
        self.T0 = math.sqrt(self.ell / g)  # time unit
        U = self.ell / self.T0  # speed unit
        self.d, self.dz = d / self.ell, dz / self.ell
        self.V0 = speed / U
        self.K = K
        vx0, vz0, tb = _ballistic_base(gamma_i, speed, dz, g)
        self.vx0, self.vz0, self.tb = vx0 / U, vz0 / U, tb / self.T0
        tau = np.linspace(0.0, 1.0, n_nodes)
        self.tau, self.h = tau, tau[1] - tau[0]
        w = self.vz0 - tau * self.tb
        gb = np.arctan2(w, self.vx0)
        self.ramp = gamma_f - gb[-1]
        self.base = gb + self.ramp * tau
        self.dbase = -self.tb * self.vx0 / (self.vx0**2 + w * w) + self.ramp
        k = np.arange(1, K + 1)[:, None]
        self.Phi = np.sin(np.pi * k * tau)
        self.dPhi = np.pi * k * np.cos(np.pi * k * tau)
        self.vmin = vmin_frac * self.V0
        self.a_max = None if a_max is None else a_max / g
        self.sub = slice(None, None, 8)

    def cum(self, f):
        """Cumulative trapezoid along the last axis (zero at tau = 0)."""
        c = np.cumsum(0.5 * (f[..., 1:] + f[..., :-1]) * self.h, axis=-1)
        return np.concatenate([np.zeros(f.shape[:-1] + (1,)), c], axis=-1)

    def profiles(self, p):
        """Angle, speed, position and lateral acceleration along the shape ``p = (c, T)``."""
        c, T = p[: self.K], p[self.K]
        gam = self.base + c @ self.Phi
        gdot = (self.dbase + c @ self.dPhi) / T
        cg, sg = np.cos(gam), np.sin(gam)
        V = self.V0 - T * self.cum(sg)
        x = T * self.cum(V * cg)
        z = T * self.cum(V * sg)
        a = V * gdot + cg
        return gam, gdot, V, x, z, a

    def evaluate(self, p):
        """Cost, constraints and their exact gradients with respect to ``p = (c, T)``."""
        T = p[self.K]
        gam, gdot, V, x, z, a = self.profiles(p)
        cg, sg = np.cos(gam), np.sin(gam)
        Phi, dPhi = self.Phi, self.dPhi
        # d/dc_k (rows k) and d/dT of the profiles
        V_c = -T * self.cum(cg * Phi)  # (K, N)
        V_T = (V - self.V0) / T  # (N,)
        a_c = V_c * gdot + V * dPhi / T - sg * Phi  # (K, N)
        a_T = V_T * gdot - V * gdot / T
        w = np.full(a.size, self.h)
        w[0] = w[-1] = 0.5 * self.h
        J = 0.5 * T * np.dot(w, a * a)
        gJ = np.concatenate(
            [T * (a_c @ (w * a)), [0.5 * np.dot(w, a * a) + T * np.dot(w, a * a_T)]]
        )
        xe_c = T * ((V_c * cg - V * sg * Phi) @ w)
        ze_c = T * ((V_c * sg + V * cg * Phi) @ w)
        xe_T = x[-1] / T + T * np.dot(w, V_T * cg)
        ze_T = z[-1] / T + T * np.dot(w, V_T * sg)
        E = np.array([x[-1] - self.d, z[-1] - self.dz])
        gE = np.array([np.append(xe_c, xe_T), np.append(ze_c, ze_T)])
        sub = self.sub
        ineq = [V[sub] - self.vmin]
        gin = [np.vstack([V_c[:, sub], V_T[sub][None, :]]).T]
        if self.a_max is not None:
            ineq.append(self.a_max**2 - a[sub] ** 2)
            gin.append(-2.0 * a[sub][:, None] * np.vstack([a_c[:, sub], a_T[sub][None, :]]).T)
        return J, gJ, E, gE, np.concatenate(ineq), np.vstack(gin)


def plan_hop(
    start,
    aim,
    gamma_i,
    speed,
    gamma_f,
    g,
    *,
    terms=10,
    min_speed_fraction=0.1,
    max_lateral_accel=None,
    n_nodes=_N_NODES,
    maxiter=200,
):
    """Plan the minimum-effort hop from ``start`` to ``aim`` arriving at ``gamma_f``.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Launch point and aim point (m).
    gamma_i : float
        Launch flight-path angle (rad), heading toward the aim.
    speed : float
        Launch speed (m/s).
    gamma_f : float
        Commanded impact flight-path angle (rad), in [-π/2, 0).
    g : float
        Gravity (m/s²).
    terms : int, optional
        Number ``K`` of sine terms of the shape.
    min_speed_fraction : float, optional
        Floor on the planned speed, as a fraction of ``V₀``.
    max_lateral_accel : float, optional
        Thruster limit ``a_max`` (m/s²) imposed on the plan.
    n_nodes : int, optional
        Quadrature nodes.
    maxiter : int, optional
        SLSQP iteration limit.

    Returns
    -------
    HopPlan

    Raises
    ------
    InfeasibleHop
        If the aim lies above the height the launch speed can reach, or no trajectory meets
        the end conditions within the speed floor and thruster limit.
    """
    start = np.asarray(start, dtype=float)
    aim = np.asarray(aim, dtype=float)
    d, dz, psi = hop_geometry(start, aim)
    if d <= 1e-9:
        raise InfeasibleHop(
            "start and aim are on the same vertical: a hop needs horizontal distance"
        )
    v_aim2 = speed * speed - 2.0 * g * dz
    if v_aim2 <= (min_speed_fraction * speed) ** 2:
        raise InfeasibleHop(
            f"launch speed {speed:.3f} m/s cannot climb {dz:.3f} m to the aim with speed to spare "
            f"(needs more than {math.sqrt(2 * g * dz / (1 - min_speed_fraction**2)):.3f} m/s)"
        )
    tr = _Transcription(
        d, dz, gamma_i, gamma_f, speed, g, terms, min_speed_fraction, max_lateral_accel, n_nodes
    )
    K = terms
    memo = {}

    def both(p):
        key = p.tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = tr.evaluate(p)
        return memo[key]

    x0 = np.concatenate([np.zeros(K), [tr.tb]])
    bounds = [(-math.pi, math.pi)] * K + [(0.05 * tr.tb, 20.0 * tr.tb)]
    cons = [
        {"type": "eq", "fun": lambda p: both(p)[2], "jac": lambda p: both(p)[3]},
        {"type": "ineq", "fun": lambda p: both(p)[4], "jac": lambda p: both(p)[5]},
    ]
    res = minimize(
        lambda p: both(p)[0],
        x0,
        jac=lambda p: both(p)[1],
        method="SLSQP",
        bounds=bounds,
        constraints=cons,
        options={"maxiter": maxiter, "ftol": 1e-10},
    )
    p = res.x
    Jn, _, E, _, In, _ = tr.evaluate(p)
    closure = float(np.max(np.abs(E)))
    if closure > 1e-6 or float(np.min(In)) < -1e-6:
        if max_lateral_accel is not None:
            raise InfeasibleHop(
                f"no hop within the thruster limit {max_lateral_accel:.3f} m/s² reaches the aim "
                f"at γ_f = {math.degrees(gamma_f):.2f}° ({res.message})"
            )
        raise InfeasibleHop(
            f"no trajectory found that reaches the aim at γ_f = {math.degrees(gamma_f):.2f}° "
            f"(end-point error {closure * tr.ell:.3g} m; {res.message})"
        )
    gam, _, V, x, z, a = tr.profiles(p)
    U = tr.ell / tr.T0
    t_f = float(p[K] * tr.T0)
    return HopPlan(
        start=start,
        aim=aim,
        heading=psi,
        gamma_i=float(gamma_i),
        gamma_f=float(gamma_f),
        speed=float(speed),
        g=float(g),
        t_f=t_f,
        coefficients=np.array(p[:K]),
        tau=tr.tau.copy(),
        x=x * tr.ell,
        z=z * tr.ell,
        speed_profile=V * U,
        gamma=gam,
        lateral_accel=a * g,
        effort=float(Jn) * g * g * tr.T0,
        success=bool(res.success),
        message=str(res.message),
        iterations=int(res.nit),
        _base=(tr.vx0 * U, tr.vz0 * U, tr.tb * tr.T0, tr.ramp, float(g)),
    )
