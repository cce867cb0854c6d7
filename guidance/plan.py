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
``(c, t_f)`` are subject to the two end-point constraints, a floor on the speed (the
unconstrained optimum of some hops nearly stalls at the apex) and, optionally, the thruster limit
``|a| <= a_max``. They are found by Newton's method on the optimality conditions of the
end-point-constrained problem, with the exact gradients and the exact Hessian of the Lagrangian
(a handful of iterations, 2-3 from a warm start), and the answer is kept when the speed floor and
thruster limit are then inactive; otherwise (they bind) SLSQP solves the full problem. The
problem is solved in units of the hop (length ``ℓ = |(d, Δz)|``, time ``sqrt(ℓ/g)``) so that one
set of tolerances serves every planet and hop size.

The speed floor and the thruster limit hold at every node. The effort can have two local minima
in ``t_f`` (a fast low arc and a slow high one over a floor-bound apex), so every solve is also
started at other flight times and the better optimum kept. Near a stall the shape sharpens and
ten sine terms fall short (by 0.7 % on a hop slowing to a fifth of its launch speed): the basis
doubles, up to ``max_terms``, while that saves more than ``effort_rtol`` of the effort (predicted
by one Newton step on the larger basis where the inequalities are inactive, so the common case
keeps ten terms).

The family fixes how far the velocity turns: ``γ`` runs from ``γ_i`` to ``γ_f`` and no further,
so a hop that turns its velocity back over the top is outside it. That is the optimum of some
steep launches to shallow arrivals (γ_i 75°, γ_f −28°: up, backward through ``γ = π`` at the
speed floor, down, and forward to ``γ_f``; bending the fall forward instead costs 13 % more,
and more sine terms do not recover it): the same family with one whole turn more, ``γ_f + 2π`` at
``τ = 1`` (:attr:`HopPlan.turns` = 1), holds it (its floor-bound apex grows the basis as any
other). The loop is solved, and kept where it costs less, whenever the speed floor binds on
the direct turn's optimum (its apex would stall, as on those hops); Newton's answers, the
common case, are not re-examined, so their plans and their cost are those of the direct turn
alone. (On some hops whose direct optimum is far from the floor a loop costs less too; it is
not sought there, so that the common case keeps its plans and its cost.)

:func:`plan_hops` solves one hop at several ``γ_f`` together (the candidate curve of
:mod:`hopmission.planner.decide.choose`): the same Newton iterations on a batch axis, so one pass of
numpy calls per iteration serves every angle, and an angle that leaves the easy case is solved
alone.

The result, :class:`HopPlan`, is the *shape* the in-flight command follows
(:class:`hopmission.guidance.laws.PlannedLaw`): the remaining planned time is its time to go, and
the planned lateral acceleration its feed-forward.
"""

from __future__ import annotations

import contextvars
import math
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InfeasibleHop
from .launch import hop_geometry

__all__ = ["HopToPlan", "PlanSettings", "HopPlan", "plan_hop", "plan_hops", "evaluation_budget",
           "evaluation_budget_left"]

_N_NODES = 129
_MAX_EVALS = 500
"""The SLSQP fallback gives up after this many evaluations of the transcription (a converging
solve takes tens to a few hundred, on 40 sine terms; a line search that cannot descend took
thousands, half a second a plan)."""


@dataclass(frozen=True, eq=False)
class HopToPlan:
    """A hop to plan: its launch, its aim and the gravity; the impact angle ``γ_f`` is the
    argument of :func:`plan_hop` (and the swept one of :func:`plan_hops`).

    Attributes
    ----------
    start, aim : ndarray, shape (3,)
        Launch point and aim point (m).
    gamma_i : float
        Launch flight-path angle (rad), heading toward the aim.
    speed : float
        Launch speed ``V₀`` (m/s).
    g : float
        Gravity (m/s²).
    """

    start: np.ndarray
    aim: np.ndarray
    gamma_i: float
    speed: float
    g: float

    def __post_init__(self):
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float))
        object.__setattr__(self, "aim", np.asarray(self.aim, dtype=float))

    def climbs(self, dz, min_speed_fraction):
        """Whether the launch speed reaches the aim ``dz`` (m) higher with more than
        ``min_speed_fraction`` of itself to spare."""
        v_aim2 = self.speed * self.speed - 2.0 * self.g * dz
        return not v_aim2 <= (min_speed_fraction * self.speed) ** 2


@dataclass(frozen=True)
class PlanSettings:
    """The transcription's and the optimiser's settings of :func:`plan_hop`.

    Attributes
    ----------
    terms : int
        Number ``K`` of sine terms of the shape.
    min_speed_fraction : float
        Floor on the planned speed, as a fraction of ``V₀``.
    max_lateral_accel : float or None
        Thruster limit ``a_max`` (m/s²) imposed on the plan; None: none.
    n_nodes : int
        Quadrature nodes (of ``terms`` sine terms; a larger basis has as many per term).
    maxiter : int
        SLSQP iteration limit.
    method : {"auto", "slsqp"}
        ``"auto"``: Newton's method on the optimality conditions of the equality-constrained
        problem (exact Hessian, a handful of iterations), accepted when the speed floor and the
        thruster limit are then inactive, with SLSQP otherwise (or if Newton does not
        converge). ``"slsqp"``: SLSQP only.
    max_terms : int
        Largest sine basis: the basis doubles from ``terms`` (up to this) while that saves
        more than ``effort_rtol`` of the effort (where the inequalities are inactive, as one
        Newton step on the larger basis predicts; where the speed floor or thruster limit
        binds, as solved). With 20 terms the flown effort of the benchmark's random hops is
        within 0.2 % of the collocation optimum (under the same floor); more terms make
        sharper, slower apexes, which a launch error of a few degrees can then no longer
        follow.
    effort_rtol : float
        Relative saving of the effort that grows the basis.

    Raises
    ------
    ValueError
        If ``method`` is neither ``"auto"`` nor ``"slsqp"``.
    """

    terms: int = 10
    min_speed_fraction: float = 0.1
    max_lateral_accel: float | None = None
    n_nodes: int = _N_NODES
    maxiter: int = 200
    method: str = "auto"
    max_terms: int = 20
    effort_rtol: float = 1e-4

    def __post_init__(self):
        if self.method not in ("auto", "slsqp"):
            raise ValueError(f"method: expected 'auto' or 'slsqp', got {self.method!r}")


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
        Flight-path angle (rad), continuous along the hop: it ends at ``γ_f + 2π`` (and passes
        π) on a hop that loops back over the top (:attr:`turns`).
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
    def turns(self):
        """Whole turns of the velocity on top of the direct turn from ``γ_i`` to ``γ_f``: 0,
        or 1 for a hop that loops back over the top (``γ`` passes π and ends at ``γ_f + 2π``)."""
        return int(round((float(self.gamma[-1]) - self.gamma_f) / (2.0 * math.pi)))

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


def _basis(K, n_nodes):
    """Nodes, trapezoid weights and the sine basis with its derivative (shared, read-only)."""
    key = (K, n_nodes)
    b = _BASES.get(key)
    if b is None:
        tau = np.linspace(0.0, 1.0, n_nodes)
        h = tau[1] - tau[0]
        w = np.full(n_nodes, h)  # trapezoid weights: the last value of cum()
        w[0] = w[-1] = 0.5 * h
        k = np.arange(1, K + 1)[:, None]
        Phi = np.sin(np.pi * k * tau)
        dPhi = np.pi * k * np.cos(np.pi * k * tau)
        both = np.ascontiguousarray(np.hstack([Phi, dPhi]))
        b = tau, h, w, Phi, dPhi, both
        for a in (tau, w, Phi, dPhi, both):
            a.setflags(write=False)
        _BASES[key] = b
    return b


_BASES = {}


class _Record:
    """Named intermediate arrays of one evaluation (attributes set as they are computed)."""


def _fitted_multipliers(gE, gJ):
    """The least-squares multipliers of ``gJ + lam · gE = 0`` (the 2 x 2 normal equations)."""
    a11, a12, a22 = gE[0] @ gE[0], gE[0] @ gE[1], gE[1] @ gE[1]
    b1, b2 = gE[0] @ gJ, gE[1] @ gJ
    det = a11 * a22 - a12 * a12
    if det > 1e-12 * a11 * a22:
        return np.array([(a12 * b2 - a22 * b1) / det, (a12 * b1 - a11 * b2) / det])
    return -np.linalg.lstsq(gE.T, gJ, rcond=None)[0]


class _Transcription:
    """Batched evaluation of cost and constraints on the nondimensional problem."""

    def __init__(self, d, dz, gamma_i, gamma_f, speed, g, K, vmin_frac, a_max, n_nodes,
                 turns=0):
        self.turns = turns  # the velocity's whole turns on top of the direct γ_i -> γ_f
        gamma_f = gamma_f + 2.0 * math.pi * turns
        self.ell = math.hypot(d, dz)
        self.T0 = math.sqrt(self.ell / g)  # time unit
        U = self.ell / self.T0  # speed unit
        self.d, self.dz = d / self.ell, dz / self.ell
        self.V0 = speed / U
        self.K = K
        vx0, vz0, tb = _ballistic_base(gamma_i, speed, dz, g)
        self.vx0, self.vz0, self.tb = vx0 / U, vz0 / U, tb / self.T0
        tau, self.h, self.w, self.Phi, self.dPhi, self.PhiCat = _basis(K, n_nodes)
        self.tau = tau
        self.n = n_nodes
        w = self.vz0 - tau * self.tb
        gb = np.arctan2(w, self.vx0)
        self.ramp = gamma_f - gb[-1]
        self.base = gb + self.ramp * tau
        self.dbase = -self.tb * self.vx0 / (self.vx0**2 + w * w) + self.ramp
        self.vmin = vmin_frac * self.V0
        self.a_max = None if a_max is None else a_max / g
        self.sub = slice(None)  # the speed floor and thruster limit hold at every node

    def cum(self, f):
        """Cumulative trapezoid along the last axis (zero at tau = 0)."""
        out = np.zeros(f.shape)
        np.cumsum((f[..., 1:] + f[..., :-1]) * (0.5 * self.h), axis=-1, out=out[..., 1:])
        return out

    def cum_adjoint(self, u):
        """``q`` with ``u · cum(f) = q · f`` for every ``f`` (the transpose of :meth:`cum`)."""
        r = np.zeros(u.shape)
        r[:-1] = np.cumsum(u[:0:-1])[::-1]  # r_m = sum of u_n over n > m
        q = self.h * (r + 0.5 * u)
        q[0] = 0.5 * self.h * r[0]
        return q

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

    def merit(self, p):
        """Cost and end-point errors only (the line search of :func:`_newton`)."""
        c, T = p[: self.K], p[self.K]
        gam = self.base + c @ self.Phi
        gdot = (self.dbase + c @ self.dPhi) / T
        cg, sg = np.cos(gam), np.sin(gam)
        V = self.V0 - T * self.cum(sg)
        a = V * gdot + cg
        w = self.w
        return (0.5 * T * np.dot(w, a * a), T * np.dot(w, V * cg) - self.d,
                T * np.dot(w, V * sg) - self.dz)

    def evaluate(self, p, lam=None, inequalities=True, fit=False):
        """Cost, constraints and their exact gradients with respect to ``p = (c, T)``.

        Returns ``(J, dJ/dp, E, dE/dp, I, dI/dp)`` with ``E`` the two end-point errors and ``I``
        the inequalities (``>= 0``; None, None without ``inequalities``). With multipliers
        ``lam`` (2,) also the exact Hessian of the Lagrangian ``J + lam · E``, appended as a
        seventh item; with ``fit`` (and no ``lam``) the multipliers are the least-squares fit
        of ``dJ/dp + lam · dE/dp = 0`` here, appended as an eighth item after the Hessian.
        """
        d = self._first_order(p)
        J, gJ, E, gE = d.J, d.gJ, d.E, d.gE
        ineq, gin = self._inequalities(d) if inequalities else (None, None)
        if lam is None and fit:
            lam = _fitted_multipliers(gE, gJ)
        elif lam is None:
            return J, gJ, E, gE, ineq, gin
        H = self._hessian(d, lam)
        if fit:
            return J, gJ, E, gE, ineq, gin, H, lam
        return J, gJ, E, gE, ineq, gin, H

    def _first_order(self, p):
        """The profiles along ``p``, their derivatives in ``c`` and ``T``, and the cost and
        end-point errors with their gradients (:meth:`evaluate`), as attributes of one record."""
        d = _Record()
        K, N = self.K, self.n
        d.T = T = float(p[K])
        Phi, dPhi, w = self.Phi, self.dPhi, self.w
        gg = p[:K] @ self.PhiCat  # (Σ c_k Φ_k, Σ c_k Φ'_k) in one product
        gam = self.base + gg[:N]
        d.gdot = gdot = (self.dbase + gg[N:]) / T
        d.cg, d.sg = cg, sg = np.cos(gam), np.sin(gam)
        # V and its derivatives d/dc_k (rows k) from one cumulative integral
        F = np.empty((K + 1, N))
        F[0] = sg
        np.multiply(Phi, cg, out=F[1:])
        C = self.cum(F)
        d.V_T = V_T = -C[0]  # (V - V0) / T
        d.V = V = self.V0 + T * V_T
        d.V_c = V_c = C[1:]
        V_c *= -T  # (K, N)
        d.VoT = VoT = V / T
        d.a = a = V * gdot + cg
        d.a_c = a_c = V_c * gdot  # (K, N)
        a_c += VoT * dPhi
        a_c -= sg * Phi
        d.a_T = a_T = (V_T - VoT) * gdot
        d.wa = wa = w * a
        d.wc, d.ws = wc, ws = w * cg, w * sg
        d.wV = wV = w * V
        S = np.dot(wa, a)
        d.J = 0.5 * T * S
        d.gJ = gJ = np.empty(K + 1)
        gJ[:K] = T * (a_c @ wa)
        gJ[K] = 0.5 * S + T * np.dot(wa, a_T)
        d.R = R = np.empty((N, 4))
        R[:, 0] = wc
        R[:, 1] = ws
        np.multiply(wV, sg, out=R[:, 2])
        np.multiply(wV, cg, out=R[:, 3])
        d.VR = VR = V_c @ R[:, :2]
        PR = Phi @ R[:, 2:]
        xe = T * R[:, 3].sum()  # T ∫ V cos γ
        ze = T * R[:, 2].sum()  # T ∫ V sin γ
        d.sVTc, d.sVTs = sVTc, sVTs = np.dot(V_T, wc), np.dot(V_T, ws)
        d.gE = gE = np.empty((2, K + 1))
        gE[0, :K] = T * (VR[:, 0] - PR[:, 0])  # d/dc of T ∫ V cos γ
        gE[1, :K] = T * (VR[:, 1] + PR[:, 1])  # d/dc of T ∫ V sin γ
        gE[0, K] = xe / T + T * sVTc
        gE[1, K] = ze / T + T * sVTs
        d.E = np.array([xe - self.d, ze - self.dz])
        return d

    def _inequalities(self, d):
        """The speed floor (and thruster limit) at the nodes and their gradients, from
        :meth:`_first_order`'s record."""
        K = self.K
        sub = self.sub
        Vs, VTs = d.V[sub], d.V_T[sub]
        n_sub = Vs.size
        if self.a_max is None:
            ineq = Vs - self.vmin
            gin = np.empty((n_sub, K + 1))
            gin[:, :K] = d.V_c[:, sub].T
            gin[:, K] = VTs
        else:
            asub = d.a[sub]
            ineq = np.concatenate([Vs - self.vmin, self.a_max**2 - asub**2])
            gin = np.empty((2 * n_sub, K + 1))
            gin[:n_sub, :K] = d.V_c[:, sub].T
            gin[:n_sub, K] = VTs
            gin[n_sub:, :K] = (-2.0 * asub)[:, None] * d.a_c[:, sub].T
            gin[n_sub:, K] = -2.0 * asub * d.a_T[sub]
        return ineq, gin

    def _hessian(self, d, lam):
        """Exact Hessian of ``J + l1 x_end + l2 z_end`` from :meth:`_first_order`'s record.

        With ``g = dγ/dc_k = Φ_k``: ``V_kl`` is the cumulative integral of ``T sin γ Φ_k Φ_l``,
        so its weighted sums go through the adjoint of ``cum()``; ``a_kl = V_kl γ̇ + V_k Φ'_l/T
        + V_l Φ'_k/T - cos γ Φ_k Φ_l``, and the end points' integrands ``V cos γ``, ``V sin γ``
        likewise. The ``T`` derivatives follow from ``V_T = (V - V0)/T``, ``V_kT = V_k/T`` and
        ``γ̇ ∝ 1/T``.
        """
        K, N = self.K, self.n
        Phi, dPhi, w = self.Phi, self.dPhi, self.w
        T, gdot, cg, sg, V_T, VoT = d.T, d.gdot, d.cg, d.sg, d.V_T, d.VoT
        a, a_c, a_T, wa, wc, ws, wV = d.a, d.a_c, d.a_T, d.wa, d.wc, d.ws, d.wV
        V_c, VR, gE = d.V_c, d.VR, d.gE
        l1, l2 = float(lam[0]), float(lam[1])
        H = np.empty((K + 1, K + 1))
        u = T * (wa * gdot + l1 * wc + l2 * ws)  # weight of V_kl in the Lagrangian
        q = T * (self.cum_adjoint(u) * sg - (wa + l1 * wV) * cg - l2 * d.R[:, 2])
        B = dPhi * wa
        B += Phi * (T * (l2 * wc - l1 * ws))
        M = V_c @ B.T
        aw = a_c * w
        H[:K, :K] = T * (aw @ a_c.T) + (Phi * q) @ Phi.T + M + M.T
        r = np.empty(2 * N)
        r[:N] = (T * V_T) * (l2 * wc - l1 * ws)
        r[N:] = wa * (V_T - VoT)
        H[:K, K] = H[K, :K] = (
            a_c @ (wa + T * w * a_T)
            + (l1 * VR[:, 0] + l2 * VR[:, 1])
            + self.PhiCat @ r
            + (l1 * gE[0, :K] + l2 * gE[1, :K]) / T
        )
        a_TT = 2.0 * gdot * (VoT - V_T) / T
        H[K, K] = (2.0 * np.dot(wa, a_T) + T * np.dot(w, a_T * a_T + a * a_TT)
                   + 2.0 * (l1 * d.sVTc + l2 * d.sVTs))
        return H

    def values(self, prof, p):
        """Cost, end-point errors and inequalities from :meth:`profiles` (no gradients)."""
        _, _, V, x, z, a = prof
        sub = self.sub
        ineq = V[sub] - self.vmin
        if self.a_max is not None:
            ineq = np.concatenate([ineq, self.a_max**2 - a[sub] ** 2])
        J = 0.5 * p[self.K] * np.dot(self.w, a * a)
        return J, np.array([x[-1] - self.d, z[-1] - self.dz]), ineq


class _Batch:
    """:class:`_Transcription` of one hop at several ``γ_f`` at once (a leading batch axis):
    the same sums as :meth:`_Transcription.evaluate` and :meth:`_Transcription.merit`, for the
    rows ``idx`` of the batch, in one pass of numpy calls instead of one per plan."""

    def __init__(self, trs):
        t0 = trs[0]
        self.t0 = t0
        self.K, self.n, self.h, self.w = t0.K, t0.n, t0.h, t0.w
        self.Phi, self.dPhi, self.PhiCat = t0.Phi, t0.dPhi, t0.PhiCat
        self.V0, self.d, self.dz = t0.V0, t0.d, t0.dz
        self.base = np.array([t.base for t in trs])
        self.dbase = np.array([t.dbase for t in trs])

    def cum(self, f):
        out = np.zeros(f.shape)
        np.cumsum((f[..., 1:] + f[..., :-1]) * (0.5 * self.h), axis=-1, out=out[..., 1:])
        return out

    def merit(self, p, idx):
        K = self.K
        T = p[:, K]
        gam = self.base[idx] + p[:, :K] @ self.Phi
        gdot = (self.dbase[idx] + p[:, :K] @ self.dPhi) / T[:, None]
        cg, sg = np.cos(gam), np.sin(gam)
        V = self.V0 - T[:, None] * self.cum(sg)
        a = V * gdot + cg
        w = self.w
        return (0.5 * T * ((a * a) @ w), T * ((V * cg) @ w) - self.d,
                T * ((V * sg) @ w) - self.dz)

    def evaluate(self, p, idx, lam=None):
        """``(J, gJ, E, gE, H, lam)`` of the rows ``idx`` at ``p`` (B, K + 1); without ``lam``
        the multipliers are the least-squares fit (as ``evaluate(fit=True)``)."""
        d = self._first_order(p, idx)
        if lam is None:
            lam = _fitted_multipliers_batch(d.gE, d.gJ)
        return d.J, d.gJ, d.E, d.gE, self._hessian(d, lam), lam

    def _first_order(self, p, idx):
        """:meth:`_Transcription._first_order` of the rows ``idx`` at ``p`` (B, K + 1)."""
        d = _Record()
        K, N = self.K, self.n
        Phi, dPhi, w = self.Phi, self.dPhi, self.w
        nb = p.shape[0]
        d.T = T = p[:, K]
        d.Tc = Tc = T[:, None]
        gg = p[:, :K] @ self.PhiCat
        gam = self.base[idx] + gg[:, :N]
        d.gdot = gdot = (self.dbase[idx] + gg[:, N:]) / Tc
        d.cg, d.sg = cg, sg = np.cos(gam), np.sin(gam)
        F = np.empty((nb, K + 1, N))
        F[:, 0] = sg
        np.multiply(Phi, cg[:, None, :], out=F[:, 1:])
        C = self.cum(F)
        d.V_T = V_T = -C[:, 0]
        V = self.V0 + Tc * V_T
        d.V_c = V_c = C[:, 1:]
        V_c *= -T[:, None, None]
        d.VoT = VoT = V / Tc
        d.a = a = V * gdot + cg
        d.a_c = a_c = V_c * gdot[:, None, :]
        a_c += VoT[:, None, :] * dPhi
        a_c -= sg[:, None, :] * Phi
        d.a_T = a_T = (V_T - VoT) * gdot
        d.wa = wa = w * a
        d.wc, d.ws = wc, ws = w * cg, w * sg
        d.wV = wV = w * V
        S = np.einsum("bn,bn->b", wa, a)
        d.J = 0.5 * T * S
        d.gJ = gJ = np.empty((nb, K + 1))
        gJ[:, :K] = Tc * np.einsum("bkn,bn->bk", a_c, wa)
        d.waT = waT = np.einsum("bn,bn->b", wa, a_T)
        gJ[:, K] = 0.5 * S + T * waT
        d.R = R = np.empty((nb, N, 4))
        R[:, :, 0] = wc
        R[:, :, 1] = ws
        np.multiply(wV, sg, out=R[:, :, 2])
        np.multiply(wV, cg, out=R[:, :, 3])
        d.VR = VR = V_c @ R[:, :, :2]  # (B, K, 2)
        PR = Phi @ R[:, :, 2:]
        xe = T * R[:, :, 3].sum(-1)
        ze = T * R[:, :, 2].sum(-1)
        d.sVTc = sVTc = np.einsum("bn,bn->b", V_T, wc)
        d.sVTs = sVTs = np.einsum("bn,bn->b", V_T, ws)
        d.gE = gE = np.empty((nb, 2, K + 1))
        gE[:, 0, :K] = Tc * (VR[:, :, 0] - PR[:, :, 0])
        gE[:, 1, :K] = Tc * (VR[:, :, 1] + PR[:, :, 1])
        gE[:, 0, K] = xe / T + T * sVTc
        gE[:, 1, K] = ze / T + T * sVTs
        d.E = np.stack([xe - self.d, ze - self.dz], axis=1)
        return d

    def _hessian(self, d, lam):
        """:meth:`_Transcription._hessian` of every row of :meth:`_first_order`'s record."""
        K, N = self.K, self.n
        Phi, dPhi, w = self.Phi, self.dPhi, self.w
        T, Tc, gdot, cg, sg, V_T, VoT = d.T, d.Tc, d.gdot, d.cg, d.sg, d.V_T, d.VoT
        a, a_c, a_T, wa, wc, ws, wV = d.a, d.a_c, d.a_T, d.wa, d.wc, d.ws, d.wV
        V_c, VR, gE, R = d.V_c, d.VR, d.gE, d.R
        nb = T.shape[0]
        l1, l2 = lam[:, 0:1], lam[:, 1:2]
        H = np.empty((nb, K + 1, K + 1))
        u = Tc * (wa * gdot + l1 * wc + l2 * ws)
        r = np.zeros(u.shape)
        r[:, :-1] = np.cumsum(u[:, :0:-1], axis=-1)[:, ::-1]
        qa = self.h * (r + 0.5 * u)
        qa[:, 0] = 0.5 * self.h * r[:, 0]
        q = Tc * (qa * sg - (wa + l1 * wV) * cg - l2 * R[:, :, 2])
        B = dPhi * wa[:, None, :]
        B += Phi * (Tc * (l2 * wc - l1 * ws))[:, None, :]
        M = V_c @ B.transpose(0, 2, 1)
        aw = a_c * w
        H[:, :K, :K] = (T[:, None, None] * (aw @ a_c.transpose(0, 2, 1))
                        + (Phi * q[:, None, :]) @ Phi.T + M + M.transpose(0, 2, 1))
        r2 = np.empty((nb, 2 * N))
        r2[:, :N] = (Tc * V_T) * (l2 * wc - l1 * ws)
        r2[:, N:] = wa * (V_T - VoT)
        col = (np.einsum("bkn,bn->bk", a_c, wa + Tc * w * a_T)
               + (l1 * VR[:, :, 0] + l2 * VR[:, :, 1])
               + r2 @ self.PhiCat.T
               + (l1 * gE[:, 0, :K] + l2 * gE[:, 1, :K]) / Tc)
        H[:, :K, K] = col
        H[:, K, :K] = col
        a_TT = 2.0 * gdot * (VoT - V_T) / Tc
        H[:, K, K] = (2.0 * d.waT + T * np.einsum("n,bn->b", w, a_T * a_T + a * a_TT)
                      + 2.0 * (lam[:, 0] * d.sVTc + lam[:, 1] * d.sVTs))
        return H


def _fitted_multipliers_batch(gE, gJ):
    """:func:`_fitted_multipliers` of every row, nan where the normal equations are
    degenerate (the caller drops those rows)."""
    a11 = np.einsum("bk,bk->b", gE[:, 0], gE[:, 0])
    a12 = np.einsum("bk,bk->b", gE[:, 0], gE[:, 1])
    a22 = np.einsum("bk,bk->b", gE[:, 1], gE[:, 1])
    b1 = np.einsum("bk,bk->b", gE[:, 0], gJ)
    b2 = np.einsum("bk,bk->b", gE[:, 1], gJ)
    det = a11 * a22 - a12 * a12
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.stack([(a12 * b2 - a22 * b1) / det, (a12 * b1 - a11 * b2) / det], 1)
    lam[~(det > 1e-12 * a11 * a22)] = np.nan  # the caller drops these rows
    return lam


def _newton(tr, x0, bounds, maxiter=30):
    """Equality-constrained Newton-SQP on the transcription, from ``x0``.

    Newton steps on the KKT conditions of ``min J s.t. E = 0`` with the exact Hessian of the
    Lagrangian (shifted to be positive definite on the constraints' tangent space when it is
    not), an L1-merit backtracking line search, and the box ``bounds`` kept by shortening the
    step. The speed floor and thruster limit are *not* imposed: the caller accepts the result
    only when they hold with room to spare (then they are inactive and this is the optimum of
    the full problem), and otherwise falls back to SLSQP. Convergence is quadratic
    (``|step_{k+1}| <= C |step_k|²`` with ``C`` of order 1-20 here); it stops after a full
    step shorter than 1e-6, or when the error such a step leaves, estimated from the last two
    steps, is below 1e-10; it gives up when the box or the line search stalls the step (the
    stalling arcs of a binding speed floor).

    Returns ``(p, iterations)``, or ``(None, iterations)`` when it did not converge.
    """
    K = tr.K
    n = K + 1
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    p = np.array(x0, dtype=float)
    gEt = np.empty((n, 2))
    prev = None  # length of the last full Newton step
    lam = None
    kkt = np.zeros((n + 2, n + 2))
    rhs = np.empty(n + 2)
    eye = np.eye(n)
    for it in range(1, maxiter + 1):
        if lam is None:  # first iteration: multipliers fitted to the gradients at x0
            J, gJ, E, gE, _, _, H, lam = tr.evaluate(p, inequalities=False, fit=True)
        else:
            J, gJ, E, gE, _, _, H = tr.evaluate(p, lam, inequalities=False)
        gEt[:] = gE.T
        kkt[:n, :n] = _tangent_definite(H, gE, gEt, eye)
        kkt[:n, n:] = gEt
        kkt[n:, :n] = gE
        rhs[:n] = -gJ
        rhs[n:] = -E
        try:
            sol = np.linalg.solve(kkt, rhs)
        except np.linalg.LinAlgError:
            return None, it
        dp, lam_new = sol[:n], sol[n:]
        step = float(np.abs(dp).max())
        if not math.isfinite(step) or not math.isfinite(float(lam_new.sum())):
            return None, it
        e_inf = max(abs(float(E[0])), abs(float(E[1])))
        out = p + dp
        s = _box_step(p, dp, out, lo, hi)
        if s is None:  # pressed against the box: not Newton's kind of problem
            return None, it
        # inside the region of quadratic convergence, the error left after a full step is about
        # C step² (C from the last two full steps): take it and stop once that is below 1e-10
        if s == 1.0 and e_inf < 1e-6:
            c_est = max(1.0, step / prev**2) if prev is not None else math.inf
            if step < 1e-6 or (step < 1e-4 and c_est * step * step < 1e-10):
                return out, it
        prev = step if s == 1.0 else None
        found = _line_search(tr, p, dp, s, (J, gJ, E), lam_new)
        if found is None:
            return None, it
        s, p = found
        lam = lam + s * (lam_new - lam)
    return None, maxiter


def _tangent_definite(H, gE, gEt, eye):
    """``H``, or ``H`` shifted to be positive definite on the tangent space of the constraints
    (gradients ``gE``, ``gEt = gE.T``): Newton's step heads for a minimum only there.
    ``H + rho gE'gE`` positive definite proves it."""
    rho = (1.0 + float(np.abs(H).max())) / max(float((gEt * gEt).sum(0).min()), 1e-300)
    try:
        np.linalg.cholesky(H + rho * (gEt @ gE))
    except np.linalg.LinAlgError:
        Z = np.linalg.qr(gE.T, mode="complete")[0][:, 2:]
        ev = np.linalg.eigvalsh(Z.T @ H @ Z)
        floor = 1e-8 * max(1.0, float(ev[-1]))
        if ev[0] < floor:
            H = H + (floor - ev[0]) * eye
    return H


def _box_step(p, dp, out, lo, hi):
    """The largest step (a fraction of ``dp``, 1 when ``out = p + dp`` is inside) that keeps
    ``p`` in the box ``[lo, hi]``; None when that is 1 % or less of it."""
    if ((out >= lo) & (out <= hi)).all():
        return 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(dp > 0, (hi - p) / dp, np.where(dp < 0, (lo - p) / dp, np.inf))
    s = 0.99 * float(np.min(room))
    return s if s > 1e-2 else None


def _line_search(tr, p, dp, s, at_p, lam_new):
    """Armijo backtracking from the step ``s`` of ``dp`` on the L1 merit ``J + mu |E|_1`` (``mu``
    above the multipliers ``lam_new``), with ``at_p = (J, gJ, E)`` at ``p``. Returns ``(s,
    p + s dp)``, or None when 40 halvings do not descend."""
    J, gJ, E = at_p
    mu = 2.0 * max(abs(float(lam_new[0])), abs(float(lam_new[1]))) + 1e-3
    e1 = abs(float(E[0])) + abs(float(E[1]))
    phi0 = J + mu * e1
    slope = min(float(gJ @ dp) - mu * e1, 0.0)
    for _ in range(40):
        pn = p + s * dp
        Jn, e_x, e_z = tr.merit(pn)
        if Jn + mu * (abs(e_x) + abs(e_z)) <= phi0 + 1e-4 * s * slope:
            return s, pn
        s *= 0.5
    return None


def _newton_batch(bt, x0, bounds, maxiter=30):
    """:func:`_newton` on every row of ``x0`` at once (the same steps, line search and stopping
    rule per row). Returns ``(p or None, iterations)`` per row; None where a row leaves the easy
    case (a Hessian shift, the box, a stalled line search, no convergence): the caller solves
    those rows one at a time."""
    nb, n = x0.shape
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    p = np.array(x0, dtype=float)
    lam = np.zeros((nb, 2))
    prev = np.full(nb, np.nan)
    out_p = [None] * nb
    out_it = [maxiter] * nb
    active = np.arange(nb)
    for it in range(1, maxiter + 1):
        if active.size == 0:
            break
        pa = p[active]
        if it == 1:
            J, gJ, E, gE, H, la = bt.evaluate(pa, active)
        else:
            J, gJ, E, gE, H, la = bt.evaluate(pa, active, lam[active])
        lam[active] = la
        keep = np.isfinite(la).all(1) & np.isfinite(H).all((1, 2))
        _keep_tangent_definite(H, gE, keep)
        sol = _kkt_solve_batch(H, gJ, E, gE, keep)
        dp, lam_new = sol[:, :n], sol[:, n:]
        step = np.abs(dp).max(1)
        keep &= np.isfinite(step) & np.isfinite(lam_new.sum(1))
        e_inf = np.abs(E).max(1)
        out = pa + dp
        s = _box_steps(pa, dp, out, (lo, hi), keep)
        pr = prev[active]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            c_est = np.where(np.isfinite(pr), np.maximum(1.0, step / pr**2), np.inf)
            done = (keep & (s == 1.0) & (e_inf < 1e-6)
                    & ((step < 1e-6) | ((step < 1e-4) & (c_est * step * step < 1e-10))))
        for i in np.flatnonzero(done):
            out_p[active[i]] = out[i]
            out_it[active[i]] = it
        prev[active] = np.where(s == 1.0, step, np.nan)
        go = keep & ~done
        for i in np.flatnonzero(~keep):
            out_it[active[i]] = it
        pend = _line_search_batch(bt, (p, pa, dp, s), (J, gJ, E), lam_new, go, active)
        go[pend] = False  # the line search stalled
        for i in pend:
            out_it[active[i]] = it
        moved = np.flatnonzero(go)
        ai = active[moved]
        lam[ai] = lam[ai] + s[moved, None] * (lam_new[moved] - lam[ai])
        active = ai
    return list(zip(out_p, out_it, strict=True))


def _keep_tangent_definite(H, gE, keep):
    """Clear ``keep`` of the rows whose ``H`` is not positive definite on the tangent space of
    their constraints (:func:`_tangent_definite` would shift it: not the easy case)."""
    n = H.shape[-1]
    gEt = gE.transpose(0, 2, 1)
    rho = (1.0 + np.abs(H).max((1, 2))) / np.maximum((gEt * gEt).sum(1).min(1), 1e-300)
    A = H + rho[:, None, None] * (gEt @ gE)
    A[~keep] = np.eye(n)
    try:
        np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        for i in range(A.shape[0]):
            try:
                np.linalg.cholesky(A[i])
            except np.linalg.LinAlgError:
                keep[i] = False


def _kkt_solve_batch(H, gJ, E, gE, keep):
    """The Newton steps and new multipliers ``(dp, lam)`` of the rows, one row per KKT system
    (zero for the rows not kept, and for those whose system is singular, then cleared of
    ``keep``)."""
    m, n = gJ.shape
    kkt = np.zeros((m, n + 2, n + 2))
    kkt[:, :n, :n] = H
    kkt[:, :n, n:] = gE.transpose(0, 2, 1)
    kkt[:, n:, :n] = gE
    kkt[~keep] = np.eye(n + 2)
    rhs = np.empty((m, n + 2))
    rhs[:, :n] = -gJ
    rhs[:, n:] = -E
    rhs[~keep] = 0.0
    try:
        return np.linalg.solve(kkt, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        sol = np.zeros((m, n + 2))
        for i in range(m):
            try:
                sol[i] = np.linalg.solve(kkt[i], rhs[i])
            except np.linalg.LinAlgError:
                keep[i] = False
        return sol


def _box_steps(pa, dp, out, box, keep):
    """:func:`_box_step` of every kept row (1 for the others); a row pressed against the box is
    cleared of ``keep``."""
    lo, hi = box
    s = np.ones(len(pa))
    outside = ~((out >= lo) & (out <= hi)).all(1) & keep
    for i in np.flatnonzero(outside):
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(dp[i] > 0, (hi - pa[i]) / dp[i],
                            np.where(dp[i] < 0, (lo - pa[i]) / dp[i], np.inf))
        s[i] = 0.99 * float(np.min(room))
        if not s[i] > 1e-2:
            keep[i] = False
    return s


def _line_search_batch(bt, steps, at_p, lam_new, go, active):
    """:func:`_line_search` of the rows ``go``, row by row in step, all rows at once in numpy.

    ``steps = (p, pa, dp, s)``: the iterates of every row (the accepted ones written into
    ``p`` at ``active``), those of the active rows, their steps and step lengths (halved in
    place); ``at_p = (J, gJ, E)`` at ``pa``. Returns the rows (of the active ones) whose
    search stalled.
    """
    p, pa, dp, s = steps
    J, gJ, E = at_p
    mu = 2.0 * np.abs(lam_new).max(1) + 1e-3
    e1 = np.abs(E).sum(1)
    phi0 = J + mu * e1
    slope = np.minimum(np.einsum("bk,bk->b", gJ, dp) - mu * e1, 0.0)
    pend = np.flatnonzero(go)
    for _ in range(40):
        if pend.size == 0:
            break
        pn = pa[pend] + s[pend, None] * dp[pend]
        Jn, e_x, e_z = bt.merit(pn, active[pend])
        ok = (Jn + mu[pend] * (np.abs(e_x) + np.abs(e_z))
              <= phi0[pend] + 1e-4 * s[pend] * slope[pend])
        acc = pend[ok]
        p[active[acc]] = pn[ok]
        pend = pend[~ok]
        s[pend] *= 0.5
    return pend


def _shape_of(plan, K):
    """``(c, T)`` of a solved plan in the units of its own hop (length ``ℓ``, time
    ``sqrt(ℓ/g)``), padded or cut to ``K`` terms; None if it has no usable shape."""
    p = np.zeros(K + 1)
    c = np.asarray(plan.coefficients, dtype=float)[:K]
    p[: c.size] = c
    ell = math.hypot(float(plan.x[-1]), float(plan.z[-1]))
    if not (ell > 0.0 and plan.g > 0.0 and math.isfinite(plan.t_f)):
        return None
    p[K] = plan.t_f / math.sqrt(ell / plan.g)
    return p if np.all(np.isfinite(p)) else None


def _initial_guess(tr, K, bounds, warm, gamma_f):
    """Start of the optimiser: the unguided arc, the shape of the ``warm`` plan, or the
    polynomial extrapolation in ``γ_f`` of the shapes of two to four warm plans (of those with
    the transcription's number of turns, :attr:`HopPlan.turns`)."""
    x0 = np.zeros(K + 1)
    x0[K] = tr.tb
    if warm is None:
        return x0
    plans = [warm] if isinstance(warm, HopPlan) else [w for w in warm if w is not None]
    plans = [w for w in plans if w.turns == tr.turns][:4]  # shapes of the same family only
    shapes = [(w.gamma_f, _shape_of(w, K)) for w in plans]
    shapes = [(g, p) for g, p in shapes if p is not None]
    if not shapes:
        return x0
    guess = shapes[0][1]
    # Lagrange polynomial through the shapes (nearest first), while the angles are distinct and
    # the target is not far outside them
    for m in (4, 3, 2):
        if len(shapes) < m:
            continue
        gs = [g for g, _ in shapes[:m]]
        spread = max(gs) - min(gs)
        gaps = [abs(a - b) for i, a in enumerate(gs) for b in gs[i + 1:]]
        if min(gaps) <= 1e-9 or abs(gamma_f - gs[0]) > 2.0 * spread:
            continue
        guess = np.zeros(K + 1)
        for i, (gi, pi) in enumerate(shapes[:m]):
            li = 1.0
            for j, gj in enumerate(gs):
                if j != i:
                    li *= (gamma_f - gj) / (gi - gj)
            guess = guess + li * pi
        break
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    return np.clip(guess, lo, hi)


_J_NIL = 1e-9
"""Effort (units of the hop, ``g² sqrt(ℓ/g)``) below which a change is nil: the unguided arc's."""
_FLOOR_BINDS = 1e-6
"""Slack of the speed floor (units of the hop, ``sqrt(g ℓ)``) up to which it binds: the
feasibility tolerance of :class:`_Solved`."""
_LOOP_SCREEN = 1.05
"""A loop over the top whose optimum on the first sine basis costs more than this times the
direct turn's is not grown: the larger basis saves a loop 1-2 % of its effort."""
T_STARTS = (0.6, 1.5)
"""Flight times (multiples of the unguided arc's) of the extra starts of the optimiser: the
effort can have two local minima in ``t_f`` (a fast low arc and a slow high one), and the
start from the unguided arc alone can settle in the worse."""


@dataclass(frozen=True, eq=False)
class _Solved:
    """One solve of a transcription: the shape ``p`` and how well it meets the problem."""

    tr: _Transcription
    p: np.ndarray
    prof: tuple | None
    J: float
    closure: float
    slack: float
    success: bool
    message: str
    iterations: int

    @property
    def feasible(self):
        """End points met and inequalities held, to the planner's tolerance."""
        return self.closure <= 1e-6 and self.slack >= -1e-6


def _bounds(tr):
    """Box of ``(c, T)``: ``|c_k| <= π`` and ``T`` within 0.05-20 times the unguided arc's."""
    return [(-math.pi, math.pi)] * tr.K + [(0.05 * tr.tb, 20.0 * tr.tb)]


def _nodes_for(K, terms, n_nodes):
    """Quadrature nodes for ``K`` sine terms: ``n_nodes`` for ``terms``, as many per term."""
    return int(round((n_nodes - 1) * K / terms)) + 1


def _accept(tr, p, nit):
    """Newton's shape ``p`` as a :class:`_Solved` when the inequalities are inactive there
    (then it is the optimum of the full problem), else None."""
    if p is None:
        return None
    prof = tr.profiles(p)
    J, E, ineq = tr.values(prof, p)
    closure, slack = float(np.max(np.abs(E))), float(np.min(ineq))
    if closure > 1e-9 or slack <= 0.0:
        return None  # an inequality binds: SLSQP handles the active set
    return _Solved(tr, p, prof, float(J), closure, slack, True,
                   "Newton-SQP converged (inequalities inactive)", nit)


class _OutOfEvaluations(Exception):
    """The SLSQP fallback used up :data:`_MAX_EVALS`, or the budget shared by the plans of an
    :func:`evaluation_budget`."""


_BUDGET = contextvars.ContextVar("hopmission_plan_budget", default=None)
"""The evaluations left to the SLSQP fallbacks of the plans made inside an
:func:`evaluation_budget` (a one-element list), or None."""


@contextmanager
def evaluation_budget(n):
    """Share at most ``n`` evaluations of the SLSQP fallback among the plans made inside.

    Newton's answers (the common case) cost nothing from it. A planner that tries many plans
    for one hop (candidate angles and aims, ties broken by effort) so bounds its work on a hop
    whose plans all need SLSQP, and a hop no plan can reach ends in bounded time: once the
    budget is spent, every further solve that needs SLSQP fails as not converged. The count
    is of evaluations, not time, so a plan does not depend on the machine.
    """
    token = _BUDGET.set([int(n)])
    try:
        yield
    finally:
        _BUDGET.reset(token)


def evaluation_budget_left():
    """The evaluations left to the innermost :func:`evaluation_budget`, or None outside one:
    work deferred past the ``with`` block (a chart's plans) resumes with
    ``evaluation_budget(evaluation_budget_left())`` as if it had run inside."""
    budget = _BUDGET.get()
    return None if budget is None else int(budget[0])


_SCREEN = 24
"""Inequalities SLSQP is given at first: those of least slack at its start (plus every one
within :data:`_SCREEN_SLACK` of binding); the rest are checked at its answer and the violated
ones, with their neighbours, added for another round. SLSQP's subproblem costs grow with the
number of constraints (129-257 nodes, twice with a thruster limit), and an optimum that meets
the floor does so over a few nodes near the apex."""
_SCREEN_SLACK = 0.05
"""Slack (hop units) within which an inequality at SLSQP's start is always given to it."""
_SCREEN_ROUNDS = 6
"""Rounds of SLSQP with a grown constraint set at most (the last one has every inequality)."""


def _screened(ineq, extra=None):
    """Indices of the inequalities to give SLSQP: the :data:`_SCREEN` of least slack, those
    within :data:`_SCREEN_SLACK`, and ``extra``, with their neighbours."""
    n = ineq.size
    k = min(_SCREEN, n)
    keep = np.zeros(n, dtype=bool)
    keep[np.argpartition(ineq, k - 1)[:k]] = True
    keep |= ineq <= _SCREEN_SLACK
    if extra is not None:
        keep[extra] = True
    near = keep.copy()
    near[1:] |= keep[:-1]
    near[:-1] |= keep[1:]
    return np.flatnonzero(near)


def _solve(tr, x0, method, maxiter):
    """Solve the transcription ``tr`` from ``x0``: Newton (``method="auto"``), accepted when
    the inequalities are inactive, else SLSQP with the speed floor and thruster limit, on a
    screened set of them that grows until its answer holds them all (:data:`_SCREEN`)."""
    bounds = _bounds(tr)
    if method == "auto":
        sol = _accept(tr, *_newton(tr, x0, bounds))
        if sol is not None:
            return sol
    memo = {}
    evals = [0]
    budget = _BUDGET.get()

    def both(p):
        key = p.tobytes()
        if key not in memo:
            evals[0] += 1
            if evals[0] > _MAX_EVALS:
                raise _OutOfEvaluations
            if budget is not None:
                budget[0] -= 1
                if budget[0] < 0:
                    raise _OutOfEvaluations
            memo.clear()
            memo[key] = tr.evaluate(p)
        return memo[key]

    from scipy.optimize import minimize

    x = np.clip(x0, [b[0] for b in bounds], [b[1] for b in bounds])
    try:
        sel = _screened(both(x)[4])
        for r in range(_SCREEN_ROUNDS):
            if r == _SCREEN_ROUNDS - 1:
                sel = np.arange(both(x)[4].size)
            idx = sel
            cons = [
                {"type": "eq", "fun": lambda p: both(p)[2], "jac": lambda p: both(p)[3]},
                {"type": "ineq", "fun": lambda p, i=idx: both(p)[4][i],
                 "jac": lambda p, i=idx: both(p)[5][i]},
            ]
            res = minimize(
                lambda p: both(p)[0],
                x,
                jac=lambda p: both(p)[1],
                method="SLSQP",
                bounds=bounds,
                constraints=cons,
                options={"maxiter": maxiter, "ftol": 1e-10},
            )
            x = res.x
            ineq = both(x)[4]
            out = np.setdiff1d(np.flatnonzero(ineq < -1e-9), sel, assume_unique=True)
            if out.size == 0:
                break
            sel = _screened(ineq, np.union1d(sel, out))
    except _OutOfEvaluations:
        why = (f"the optimiser did not converge in {_MAX_EVALS} evaluations"
               if budget is None or budget[0] >= 0 else
               "the planning budget of this hop's optimiser evaluations is spent")
        return _Solved(tr, np.asarray(x0, dtype=float), None, math.inf, math.inf, -math.inf,
                       False, why, 0)
    p = res.x
    J, _, E, _, ineq, _ = tr.evaluate(p)
    return _Solved(tr, p, None, float(J), float(np.max(np.abs(E))), float(np.min(ineq)),
                   bool(res.success), str(res.message), int(res.nit))


def _better(a, b):
    """The better of two solves of one hop: feasible first, then the lower effort."""
    if b is None:
        return a
    if a.feasible != b.feasible:
        return a if a.feasible else b
    if not a.feasible:
        return a if a.closure <= b.closure else b
    return a if a.J <= b.J * (1.0 + 1e-12) else b


def _start_points(tr, cold):
    """The extra starts of :func:`_other_starts`, rows of ``(c, T)``: the unguided arc (unless
    the solve was from it, ``cold``), then the unguided shape at the times :data:`T_STARTS`."""
    scales = ((1.0,) if not cold else ()) + T_STARTS
    x0 = np.zeros((len(scales), tr.K + 1))
    x0[:, tr.K] = np.array(scales) * tr.tb
    return x0


def _other_starts(sol, method, maxiter, cold, newton=None):
    """``sol`` or a better local optimum from the starts of :func:`_start_points`.

    With ``method="auto"`` Newton runs from each (or its answers are given, ``newton``:
    ``(p or None, iterations)`` per start, from a larger batch); the unguided arc's start then
    goes on as :func:`_solve` (SLSQP where Newton's answer does not do), the others only where
    Newton's optimum violates the speed floor or thruster limit with less effort than the best
    so far (a better feasible optimum may then lie near it), from there.
    """
    tr = sol.tr
    x0 = _start_points(tr, cold)
    given = newton is not None
    if not given:  # (a batch of two or three rows costs more than its rows alone)
        bounds = _bounds(tr)
        newton = ([_newton(tr, x, bounds) for x in x0] if method == "auto"
                  else [(None, 0)] * len(x0))
    best = sol
    for i, (start, (p, nit)) in enumerate(zip(x0, newton, strict=True)):
        if p is None and method == "auto" and given:  # the batch left the easy case here
            p, nit = _newton(tr, start, _bounds(tr))
        alt = _accept(tr, p, nit)
        if alt is None and method == "auto":
            if i == 0 and not cold:
                alt = _solve(tr, start, method, maxiter)
            elif p is None or not tr.merit(p)[0] < best.J:
                continue
            else:
                start = p
        if alt is None:
            alt = _solve(tr, start, "slsqp", maxiter)
        best = _better(best, alt)
    return best


def _gain_bound(tr, p):
    """Decrease of the effort one Newton step from ``p`` predicts (nondimensional; ``inf`` when
    the reduced Hessian is not positive definite there, so no step is predicted)."""
    J, gJ, E, gE, _, _, H, _ = tr.evaluate(p, inequalities=False, fit=True)
    n = tr.K + 1
    Z = np.linalg.qr(gE.T, mode="complete")[0][:, 2:]
    if not np.linalg.eigvalsh(Z.T @ H @ Z)[0] > 0.0:
        return math.inf
    kkt = np.zeros((n + 2, n + 2))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = H, gE.T, gE
    dp = np.linalg.solve(kkt, np.concatenate([-gJ, -E]))[:n]
    return max(-(float(gJ @ dp) + 0.5 * float(dp @ H @ dp)), 0.0)


def _finish(sol, make, settings, cold=True, newton=None, starts=True):
    """The best of the starts (:func:`_other_starts`; ``sol`` alone without ``starts``), with
    the sine basis grown until the effort settles.

    From ``K`` terms to ``min(2K, max_terms)`` (the new terms zero at first, the quadrature
    nodes in proportion): where the inequalities are inactive, one Newton step on the larger
    basis (on the same nodes, so that only the basis differs) predicts the effort it saves,
    and a prediction below ``rtol`` of the effort keeps the plan; otherwise (and where the
    speed floor or thruster limit binds, as near a stall, where the shape is sharpest) the
    larger basis is solved from the smaller's shape and kept, and it grows again until that
    saves less than ``rtol`` (``settings.effort_rtol``, up to ``settings.max_terms`` terms).
    """
    method, maxiter = settings.method, settings.maxiter
    max_terms, rtol = settings.max_terms, settings.effort_rtol
    best = cur = _other_starts(sol, method, maxiter, cold, newton) if starts else sol
    K = cur.tr.K
    while cur.feasible and K < max_terms:
        K2 = min(2 * K, max_terms)
        p0 = np.zeros(K2 + 1)
        p0[:K] = cur.p[:K]
        p0[K2] = cur.p[K]
        # the gain of the larger basis alone: on the present quadrature nodes
        if cur.slack > 0.0 and _gain_bound(make(K2, cur.tr.n), p0) <= rtol * cur.J + _J_NIL:
            break
        tr2 = make(K2)
        nxt = _solve(tr2, p0, method, maxiter)
        if not nxt.feasible:
            break
        J0 = float(tr2.merit(p0)[0])  # the smaller basis's shape on the new nodes
        settled = J0 - nxt.J <= rtol * J0 + _J_NIL
        best = _better(replace(nxt, message=f"{nxt.message} ({K2} sine terms)"), best)
        cur, K = nxt, K2
        if settled:
            break
    return best


def _looped(sol, make, settings, warm, gamma_f):
    """``sol``, or the optimum that loops back over the top where that is better.

    The shape family keeps the number of whole turns of the velocity fixed (``γ`` runs from
    ``γ_i`` to ``γ_f + 2π m``), and the direct turn (``m = 0``, the family's own, ``sol``) is
    not always the cheaper: a steep launch to a shallow arrival can turn the velocity back
    over the top instead (``m = 1``: up, backward through ``γ = π`` at the speed floor, down,
    and forward to ``γ_f``), for less effort than it takes to bend the fall forward. Where
    the speed floor binds on ``sol`` (its apex would stall, as on such hops) the loop is
    solved on ``settings.terms`` sine terms, from the unguided shape with the extra turn or from the
    ``warm`` plans that loop; where that costs less than :data:`_LOOP_SCREEN` times ``sol``
    its basis is grown (:func:`_finish`, without the extra flight times: a loop is a slow
    high arc), and the better of the two is kept. Elsewhere (Newton's answers, the common
    case, and those where only the thruster limit binds) ``sol`` is kept as it is.
    """
    if not sol.feasible or sol.message.startswith("Newton"):
        return sol
    V = (sol.tr.profiles(sol.p) if sol.prof is None else sol.prof)[2]
    if float(V.min()) - sol.tr.vmin > _FLOOR_BINDS:
        return sol
    terms = settings.terms
    tr = make(terms, turns=1)
    first = _solve(tr, _initial_guess(tr, terms, _bounds(tr), warm, gamma_f), settings.method,
                   settings.maxiter)
    if not (first.feasible and first.J < _LOOP_SCREEN * sol.J):
        return sol
    loop = _finish(first, lambda k, n=None: make(k, n, turns=1), settings, starts=False)
    if not (loop.feasible and loop.J < sol.J):
        return sol
    return replace(loop, message=f"{loop.message} (looping over the top)")


def plan_hop(hop, gamma_f, settings=PlanSettings(), *, warm=None):
    """Plan the minimum-effort hop from ``hop.start`` to ``hop.aim`` arriving at ``gamma_f``.

    Parameters
    ----------
    hop : HopToPlan
        The launch (point, flight-path angle, speed), the aim and the gravity.
    gamma_f : float
        Commanded impact flight-path angle (rad), in [-π/2, 0).
    settings : PlanSettings, optional
        The transcription (sine terms, nodes, speed floor, thruster limit) and the optimiser.
    warm : HopPlan or sequence of HopPlan, optional
        Solved plans to start the optimiser from (a warm start), typically the same hop at
        nearby ``γ_f``: the shape coefficients and flight time (in the units of each plan's own
        hop) of ``warm``, or their polynomial extrapolation in ``γ_f`` through its first two to
        four plans (the nearest first), are the initial guess instead of the unguided arc. Only the
        starting point changes, so the optimum is the same to the optimiser's tolerance;
        solving a sweep of ``γ_f`` in order, each from its neighbours, takes 2-4 iterations.

    Every solve is also started from the unguided shape at the flight times
    :data:`T_STARTS` (and from the unguided arc when ``warm`` is given): the effort can have
    two local minima in ``t_f``, and the better is kept. Where the speed floor binds on the
    answer, the hop that loops back over the top
    (:attr:`HopPlan.turns` = 1) is solved as well, from the unguided shape with the extra turn
    or from the ``warm`` plans that loop, and kept if it costs less.

    Returns
    -------
    HopPlan

    Raises
    ------
    InfeasibleHop
        If the aim lies above the height the launch speed can reach, or no trajectory meets
        the end conditions within the speed floor and thruster limit.
    """
    d, dz, psi = hop_geometry(hop.start, hop.aim)
    frac = settings.min_speed_fraction
    if d <= 1e-9:
        raise InfeasibleHop(
            "start and aim are on the same vertical: a hop needs horizontal distance"
        )
    if not hop.climbs(dz, frac):
        raise InfeasibleHop(
            f"launch speed {hop.speed:.3f} m/s cannot climb {dz:.3f} m to the aim with speed to "
            f"spare (needs more than {math.sqrt(2 * hop.g * dz / (1 - frac**2)):.3f} m/s)"
        )
    make = _transcriptions(hop, d, dz, gamma_f, settings)
    tr = make(settings.terms)
    x0 = _initial_guess(tr, settings.terms, _bounds(tr), warm, float(gamma_f))
    sol = _finish(_solve(tr, x0, settings.method, settings.maxiter), make, settings,
                  cold=warm is None)
    sol = _looped(sol, make, settings, warm, float(gamma_f))
    if not sol.feasible:
        if settings.max_lateral_accel is not None:
            raise InfeasibleHop(
                f"no hop within the thruster limit {settings.max_lateral_accel:.3f} m/s² reaches "
                f"the aim at γ_f = {math.degrees(gamma_f):.2f}° ({sol.message})"
            )
        raise InfeasibleHop(
            f"no trajectory found that reaches the aim at γ_f = {math.degrees(gamma_f):.2f}° "
            f"(end-point error {sol.closure * tr.ell:.3g} m; {sol.message})"
        )
    return _make_plan(hop, gamma_f, psi, sol)


def _transcriptions(hop, d, dz, gamma_f, settings):
    """``make(k, n=None, turns=0)``: the :class:`_Transcription` of the hop (in-plane distance
    ``d``, rise ``dz``, m) at ``gamma_f`` on ``k`` sine terms, ``n`` nodes (default as many per
    term as ``settings`` gives its ``terms``) and ``turns`` extra whole turns."""
    s = settings

    def make(k, n=None, turns=0):
        return _Transcription(d, dz, hop.gamma_i, gamma_f, hop.speed, hop.g, k,
                              s.min_speed_fraction, s.max_lateral_accel,
                              n or _nodes_for(k, s.terms, s.n_nodes), turns)

    return make


def _make_plan(hop, gamma_f, psi, sol):
    """The :class:`HopPlan` of a solve (:class:`_Solved`) of ``hop`` at ``gamma_f`` (rad),
    heading ``psi`` (rad)."""
    g = hop.g
    tr, p, Jn = sol.tr, sol.p, sol.J
    success, nit = sol.success, sol.iterations
    message = sol.message
    K = tr.K
    gam, _, V, x, z, a = tr.profiles(p) if sol.prof is None else sol.prof
    U = tr.ell / tr.T0
    t_f = float(p[K] * tr.T0)
    return HopPlan(
        start=hop.start,
        aim=hop.aim,
        heading=psi,
        gamma_i=float(hop.gamma_i),
        gamma_f=float(gamma_f),
        speed=float(hop.speed),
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
        success=success,
        message=message,
        iterations=nit,
        _base=(tr.vx0 * U, tr.vz0 * U, tr.tb * tr.T0, tr.ramp, float(g)),
    )


def plan_hops(hop, gammas, settings=PlanSettings(), *, warm=None):
    """:func:`plan_hop` of one hop at several impact angles, solved together.

    Newton's iterations run on all the angles at once (one pass of numpy calls per iteration
    for the whole batch), and so do those of every angle's extra starts (the other local
    optima in ``t_f``); an angle whose solve leaves the easy case (the speed floor or the
    thruster limit binds, the Hessian needs a shift, the box or the line search stalls the
    step) is solved again alone by :func:`plan_hop`, with its SLSQP fallback. The optimum of
    each angle is the one :func:`plan_hop` finds, to the same tolerances. With
    ``settings.method = "slsqp"`` every angle is planned alone.

    Parameters
    ----------
    hop : HopToPlan
        As :func:`plan_hop`.
    gammas : sequence of float
        Commanded impact angles (rad).
    settings : PlanSettings, optional
        As :func:`plan_hop`.
    warm : callable, optional
        ``warm(gamma_f)`` gives the warm start of :func:`plan_hop` for each angle.

    Returns
    -------
    list
        Per angle, the :class:`HopPlan`, or the :class:`InfeasibleHop` that
        :func:`plan_hop` raises for it.
    """
    gammas = [float(x) for x in gammas]

    def alone(gf):
        try:
            return plan_hop(hop, gf, settings, warm=None if warm is None else warm(gf))
        except InfeasibleHop as e:
            return e

    d, dz, psi = hop_geometry(hop.start, hop.aim)
    if (len(gammas) < 2 or d <= 1e-9 or not hop.climbs(dz, settings.min_speed_fraction)
            or settings.method != "auto"):
        return [alone(gf) for gf in gammas]  # (the errors plan_hop raises)
    makes = [_transcriptions(hop, d, dz, gf, settings) for gf in gammas]
    warms = [None if warm is None else warm(gf) for gf in gammas]
    sols, newton = _solve_together([make(settings.terms) for make in makes], warms, gammas)
    out = []
    for i, (gf, sol) in enumerate(zip(gammas, sols, strict=True)):
        if sol is not None:
            sol = _finish(sol, makes[i], settings, warms[i] is None, newton[i])
            sol = _looped(sol, makes[i], settings, warms[i], gf)
        if sol is not None and sol.feasible:
            out.append(_make_plan(hop, gf, psi, sol))
        else:
            out.append(alone(gf))
    return out


def _solve_together(trs, warms, gammas):
    """Newton's solves of the transcriptions ``trs`` (one hop at the angles ``gammas``) from
    their ``warm`` starts, in one batch, and then those of the extra starts
    (:func:`_start_points`) of every angle so solved, in another.

    Returns ``(sols, newton)``: per angle the :class:`_Solved` where Newton's answer holds
    the inequalities, else None; and, per angle so solved, Newton's ``(p or None,
    iterations)`` from each of its extra starts.
    """
    K = trs[0].K
    bounds = _bounds(trs[0])
    x0 = np.array([_initial_guess(tr, K, bounds, w, gf)
                   for tr, w, gf in zip(trs, warms, gammas, strict=True)])
    solved = _newton_batch(_Batch(trs), x0, bounds)
    sols = [_accept(tr, p, nit) for tr, (p, nit) in zip(trs, solved, strict=True)]
    extra = [(i, _start_points(trs[i], warms[i] is None))
             for i, sol in enumerate(sols) if sol is not None]
    rows = []
    if extra:
        rows = _newton_batch(_Batch([trs[i] for i, x in extra for _ in x]),
                             np.concatenate([x for _, x in extra]), bounds)
    newton, at = {}, 0
    for i, x in extra:
        newton[i], at = rows[at:at + len(x)], at + len(x)
    return sols, newton
