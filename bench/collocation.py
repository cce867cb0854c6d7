"""Independent numerical minimum-effort reference: Hermite–Simpson direct collocation.

    .venv/bin/python -m bench.collocation               # markdown tables on stdout

The hop's optimal-control problem (eq. (1) in the vertical plane of the hop, lateral thrust only,
gravity) is transcribed directly, in Cartesian form and independently of both
:mod:`hopmission.guidance.plan` (sine-series shape of γ, trapezoid quadrature, speed floor) and
:mod:`hopmission.guidance.reference` (indirect, Pontryagin + ``solve_bvp``, first guesses from the
planner):

.. math::

    \\dot x = v_x,\\ \\dot z = v_z,\\ \\dot{\\mathbf v} = u\\,\\hat n - g\\,\\hat z,\\qquad
    \\hat n = (-v_z, v_x)/|\\mathbf v| \\ (\\text{velocity rotated } +90°),

    \\min J = \\tfrac12\\int_0^{t_f} u^2\\,dt,\\quad
    (x, z, v_x, v_z)(0) = (0, 0, V_0\\cos\\gamma_i, V_0\\sin\\gamma_i),\\quad
    (x, z)(t_f) = (d, \\Delta z),\\quad v_z\\cos\\gamma_f - v_x\\sin\\gamma_f = 0

with ``t_f`` free (a decision variable; time normalised to ``τ = t/t_f ∈ [0, 1]``) and the
impact direction's sense fixed by the inequality ``v_x cos γ_f + v_z sin γ_f >= 0`` (so the
smooth equality also covers ``γ_f = -90°``: ``v_x = 0``, ``v_z < 0``). Compressed
Hermite–Simpson collocation on ``N`` equal segments: states and control at the nodes, control at
the segment midpoints, the midpoint state from the Hermite interpolant, Simpson defects and
Simpson quadrature of the cost. Cost and constraint Jacobians are analytic. Units of the hop
(length ``ℓ = |(d, Δz)|``, time ``sqrt(ℓ/g)``) as in the other solvers, so one tolerance serves
every hop.

Solution: SLSQP from the *unguided ballistic arc through the aim* (exact with the ballistic
launch: it meets every condition but ``γ_f``) on ``N = 10``, polished by Newton's method on
the KKT conditions (Hessian of the Lagrangian by coloured finite differences of its analytic
gradient, sparse LU); then mesh continuation: each solution is interpolated to twice the
segments (cubic Hermite states, quadratic controls) and Newton is run on the finer mesh from
there (SLSQP + Newton again if it does not converge), to a KKT residual near round-off. The
effort converges at fourth order in ``1/N`` (the ratio of successive differences settles at 16;
table below). On the three hops of the refinement table ``J`` at ``N = 80`` is within 2e-8
(relative) of ``N = 320``, and on all 24 grid hops it agrees with the indirect solution to
2e-7, that solver's own accuracy (``solve_bvp`` tolerance 1e-7).

The tables: mesh refinement on three hard hops with the indirect solution beside it; and the effort
of the flown hops of every time-to-go mode against this optimum on the acceptance grid (section 5
geometry: start (30, 20, 0), aim (50, 50, 0) or (50, 50, 3), g = 4.9 m/s², ballistic launch, γ_i
30/50/70°, γ_f −90/−70/−50/−30°). Hops whose optimum is below 1e-3 m²/s³ (γ_f equal to the unguided
arc's own impact angle) are left out of the ratios, as in the acceptance grid.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import minimize
from scipy.sparse import bmat, csr_matrix
from scipy.sparse.linalg import splu

from hopmission.guidance import (
    Hop,
    LawSettings,
    Solver,
    Surface,
    ballistic_launch_speed,
    fly_hop,
    hop_geometry,
)
from hopmission.guidance.plan import HopToPlan
from hopmission.guidance.reference import min_effort_reference

__all__ = [
    "CollocationHop",
    "collocation_reference",
    "collocation_sequence",
    "grid_references",
    "effort_table",
    "refinement_table",
    "sections",
    "main",
]

G = 4.9
START = np.array([30.0, 20.0, 0.0])
GRID = [(gi, gf, dz) for gi in (30, 50, 70) for gf in (-90, -70, -50, -30) for dz in (0.0, 3.0)]
MODES = ("planned", "min_effort", "range")
MESHES = (10, 20, 40, 80)
"""Mesh continuation of the reference: ``N = 10`` from the ballistic arc, then doubling."""
HARD_HOPS = ((70, -30, 0.0), (30, -90, 3.0), (50, -70, 0.0))
"""Hops of the mesh-refinement table (the largest efforts and the vertical impact)."""
REFINEMENT_MESHES = (10, 20, 40, 80, 160, 320)
J_MIN = 1e-3
"""Hops with a smaller optimum (m²/s³) are left out of the effort ratios."""
ACCURATE = Solver(method="DOP853", rtol=1e-11, atol=1e-12)
"""Flight integrator settings for re-checking a flown effort below the optimum."""


@dataclass(frozen=True, eq=False)
class CollocationHop:
    """Minimum-effort hop by Hermite–Simpson collocation.

    Attributes
    ----------
    effort : float
        ``½ ∫ u² dt`` by Simpson quadrature (m²/s³).
    t_f : float
        Flight time (s).
    segments : int
        Number ``N`` of collocation segments.
    success : bool
        Whether the KKT conditions hold to the tolerance (constraints and stationarity).
    message : str
        How the last level was solved.
    iterations : int
        SLSQP iterations plus Newton steps of the last level.
    defect : float
        Largest constraint residual (units of the hop, nondimensional).
    kkt : float
        Largest stationarity residual ``|∇J + Cᵀλ|`` (nondimensional).
    t, x, z, vx, vz, u : ndarray, shape (2N + 1,)
        Nodes and segment midpoints, interleaved: time (s), along-track and height from the
        start (m), velocity (m/s), lateral acceleration (m/s², positive turning up).
    """

    effort: float
    t_f: float
    segments: int
    success: bool
    message: str
    iterations: int
    defect: float
    kkt: float
    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    u: np.ndarray

    @property
    def gamma(self):
        """Flight-path angle ``atan2(v_z, v_x)`` (rad)."""
        return np.arctan2(self.vz, self.vx)


def _dynamics(Y, u):
    """``f(y, u)`` of the nondimensional planar dynamics and its Jacobians.

    Parameters
    ----------
    Y : ndarray, shape (M, 4)
        States ``(x, z, v_x, v_z)``.
    u : ndarray, shape (M,)
        Lateral acceleration (units of g).

    Returns
    -------
    F : ndarray, shape (M, 4)
    A : ndarray, shape (M, 4, 4)
        ``∂f/∂y``.
    B : ndarray, shape (M, 4)
        ``∂f/∂u``.
    """
    vx, vz = Y[:, 2], Y[:, 3]
    V2 = vx * vx + vz * vz
    V = np.sqrt(V2)
    V3 = V2 * V
    M = Y.shape[0]
    F = np.empty((M, 4))
    F[:, 0] = vx
    F[:, 1] = vz
    F[:, 2] = -u * vz / V
    F[:, 3] = u * vx / V - 1.0
    A = np.zeros((M, 4, 4))
    A[:, 0, 2] = 1.0
    A[:, 1, 3] = 1.0
    A[:, 2, 2] = u * vx * vz / V3
    A[:, 2, 3] = -u * vx * vx / V3
    A[:, 3, 2] = u * vz * vz / V3
    A[:, 3, 3] = -u * vx * vz / V3
    B = np.zeros((M, 4))
    B[:, 2] = -vz / V
    B[:, 3] = vx / V
    return F, A, B


class _Problem:
    """Compressed Hermite–Simpson transcription on ``N`` segments (nondimensional).

    Full variable vector ``w = (Y (N+1, 4) row-major, u at the N+1 nodes, u at the N
    midpoints, T)``; the launch state ``Y[0]`` is fixed, so the optimiser sees ``w[4:]``.
    Constraints: ``4 N`` Simpson defects, then ``x_N - D``, ``z_N - DZ`` and the impact-angle
    equality; one inequality for the sense of the impact direction.
    """

    def __init__(self, N, y0, D, DZ, gamma_f, ceiling=math.inf, active=()):
        self.N = N
        self.ceiling = float(ceiling)
        self.active = np.array(sorted(set(int(k) for k in active)), dtype=int)
        self.h = 1.0 / N
        self.y0 = np.asarray(y0, dtype=float)
        self.D, self.DZ = D, DZ
        self.cf, self.sf = math.cos(gamma_f), math.sin(gamma_f)
        self.nY = 4 * (N + 1)
        self.iu = self.nY  # node controls
        self.ium = self.nY + N + 1  # midpoint controls
        self.iT = self.nY + 2 * N + 1
        self.n = self.iT + 1
        self.m = 4 * N + 3 + self.active.size
        self._pattern()

    # --- packing -------------------------------------------------------------------------
    def full(self, w):
        return np.concatenate([self.y0, w])

    def split(self, wf):
        N = self.N
        Y = wf[: self.nY].reshape(N + 1, 4)
        return Y, wf[self.iu : self.ium], wf[self.ium : self.iT], wf[self.iT]

    def pack(self, Y, un, um, T):
        return np.concatenate([np.asarray(Y, float).ravel()[4:], un, um, [T]])

    # --- evaluation ----------------------------------------------------------------------
    def midpoints(self, Y, un, um, T):
        F, A, B = _dynamics(Y, un)
        hT = self.h * T
        Ym = 0.5 * (Y[:-1] + Y[1:]) + 0.125 * hT * (F[:-1] - F[1:])
        Fm, Am, Bm = _dynamics(Ym, um)
        return F, A, B, Ym, Fm, Am, Bm

    def cost(self, wf):
        _, un, um, T = self.split(wf)
        s = np.sum(un[:-1] ** 2 + un[1:] ** 2) + 4.0 * np.sum(um * um)
        J = T * self.h / 12.0 * s
        g = np.zeros(self.n)
        c = np.full(un.size, 2.0)
        c[0] = c[-1] = 1.0
        g[self.iu : self.ium] = T * self.h / 6.0 * c * un
        g[self.ium : self.iT] = T * self.h / 12.0 * 8.0 * um
        g[self.iT] = J / T
        return J, g

    def constraints(self, wf, jac=True):
        """Equality residuals (and their Jacobian, dense rows over the full vector)."""
        h = self.h
        Y, un, um, T = self.split(wf)
        F, A, B, Ym, Fm, Am, Bm = self.midpoints(Y, un, um, T)
        hT = h * T
        Def = Y[1:] - Y[:-1] - hT / 6.0 * (F[:-1] + 4.0 * Fm + F[1:])
        yN = Y[-1]
        c = np.concatenate(
            [
                Def.ravel(),
                [yN[0] - self.D, yN[1] - self.DZ, yN[3] * self.cf - yN[2] * self.sf],
                Y[self.active, 1] - self.ceiling,
            ]
        )
        if not jac:
            return c
        eye = np.eye(4)
        dYm_dYk = 0.5 * eye + 0.125 * hT * A[:-1]
        dYm_dYk1 = 0.5 * eye - 0.125 * hT * A[1:]
        dYm_duk = 0.125 * hT * B[:-1]
        dYm_duk1 = -0.125 * hT * B[1:]
        dYm_dT = 0.125 * h * (F[:-1] - F[1:])
        k6 = hT / 6.0
        dYk = -eye - k6 * (A[:-1] + 4.0 * Am @ dYm_dYk)
        dYk1 = eye - k6 * (4.0 * Am @ dYm_dYk1 + A[1:])
        duk = -k6 * (B[:-1] + 4.0 * np.einsum("nij,nj->ni", Am, dYm_duk))
        duk1 = -k6 * (4.0 * np.einsum("nij,nj->ni", Am, dYm_duk1) + B[1:])
        dum = -k6 * 4.0 * Bm
        dT = -h / 6.0 * (F[:-1] + 4.0 * Fm + F[1:]) - k6 * 4.0 * np.einsum("nij,nj->ni", Am, dYm_dT)
        vals = np.concatenate(
            [
                dYk.ravel(),
                dYk1.ravel(),
                duk.ravel(),
                duk1.ravel(),
                dum.ravel(),
                dT.ravel(),
                [1.0, 1.0, -self.sf, self.cf],
                np.ones(self.active.size),
            ]
        )
        return c, vals

    def _pattern(self):
        """Row and column indices of the constraint Jacobian's nonzeros (order of ``vals``)."""
        N = self.N
        k = np.arange(N)
        r = 4 * k[:, None] + np.arange(4)[None, :]  # (N, 4) defect rows
        rows_blk = np.repeat(r[:, :, None], 4, axis=2)  # (N, 4, 4)
        cols_k = np.broadcast_to(4 * k[:, None, None] + np.arange(4)[None, None, :], (N, 4, 4))
        cols_k1 = cols_k + 4
        rows, cols = [rows_blk.ravel(), rows_blk.ravel()], [cols_k.ravel(), cols_k1.ravel()]
        for off in (self.iu + k, self.iu + k + 1, self.ium + k, np.full(N, self.iT)):
            rows.append(r.ravel())
            cols.append(np.repeat(off, 4))
        m0 = 4 * N
        iN = 4 * N
        rows.append(np.array([m0, m0 + 1, m0 + 2, m0 + 2]))
        cols.append(np.array([iN, iN + 1, iN + 2, iN + 3]))
        rows.append(m0 + 3 + np.arange(self.active.size))  # z_k = ceiling at the active nodes
        cols.append(4 * self.active + 1)
        self.rows = np.concatenate(rows)
        self.cols = np.concatenate(cols)
        # the free columns (launch state fixed), and a fixed CSR layout filled from ``vals``
        keep = self.cols >= 4
        self.keep = np.flatnonzero(keep)
        self.frows, self.fcols = self.rows[keep], self.cols[keep] - 4
        order = csr_matrix(
            (np.arange(1, self.keep.size + 1, dtype=float), (self.frows, self.fcols)),
            shape=(self.m, self.n - 4),
        )
        self._csr = (order.indices.copy(), order.indptr.copy())
        self._perm = order.data.astype(int) - 1

    def jacobian(self, vals):
        """Constraint Jacobian over the free variables (CSR)."""
        indices, indptr = self._csr
        data = vals[self.keep][self._perm]
        return csr_matrix((data, indices, indptr), shape=(self.m, self.n - 4))

    def jacobian_t_dot(self, vals, lam):
        """``Cᵀ λ`` over the free variables."""
        return np.bincount(
            self.fcols, weights=vals[self.keep] * lam[self.frows], minlength=self.n - 4
        )

    def ineq(self, wf):
        yN = self.split(wf)[0][-1]
        return yN[2] * self.cf + yN[3] * self.sf

    def headroom(self, wf):
        """``ceiling - z`` at the nodes (the speed floor: ``V² = V₀² - 2 z`` in hop units)."""
        return self.ceiling - self.split(wf)[0][:, 1]

    # --- Newton on the KKT conditions -------------------------------------------------------
    def lagrangian_gradient(self, w, lam):
        wf = self.full(w)
        _, gJ = self.cost(wf)
        _, vals = self.constraints(wf)
        return gJ[4:] + self.jacobian_t_dot(vals, lam)

    def hessian_groups(self):
        """Column groups for finite-difference Hessians (no two share a row of the pattern)."""
        if hasattr(self, "_groups"):
            return self._groups
        n = self.n - 4
        S = csr_matrix((np.ones(self.frows.size), (self.frows, self.fcols)), shape=(self.m, n))
        S.data[:] = 1.0
        P = (S.T @ S).tocsr()  # Hessian pattern (the cost's is contained in it)
        P.data[:] = 1.0
        Q = (P @ P).tocsr()  # columns sharing a row of P
        colour = np.full(n, -1)
        for j in range(n):
            used = set(colour[Q.indices[Q.indptr[j] : Q.indptr[j + 1]]].tolist())
            c = 0
            while c in used:
                c += 1
            colour[j] = c
        self._groups = [np.flatnonzero(colour == c) for c in range(colour.max() + 1)]
        self._owner = colour
        self._pat = P.tocoo()
        return self._groups

    def hessian(self, w, lam, eps=1e-6):
        """Hessian of the Lagrangian by coloured forward differences of its gradient."""
        groups = self.hessian_groups()
        P = self._pat
        g0 = self.lagrangian_gradient(w, lam)
        step = eps * np.maximum(1.0, np.abs(w))
        D = np.empty((len(groups), w.size))
        for gi, grp in enumerate(groups):
            dw = np.zeros(w.size)
            dw[grp] = step[grp]
            D[gi] = self.lagrangian_gradient(w + dw, lam) - g0
        H = D[self._owner[P.col], P.row] / step[P.col]
        Hm = csr_matrix((H, (P.row, P.col)), shape=(w.size, w.size))
        return 0.5 * (Hm + Hm.T)


def _multipliers(prob, w):
    """Least-squares multipliers of the equality constraints at ``w``."""
    wf = prob.full(w)
    _, gJ = prob.cost(wf)
    _, vals = prob.constraints(wf)
    C = prob.jacobian(vals)
    # normal equations of min |∇J + Cᵀλ| (C has full row rank at a regular point)
    lam = splu((C @ C.T).tocsc()).solve(-(C @ gJ[4:]))
    return lam


def _kkt_residuals(prob, w, lam):
    wf = prob.full(w)
    c = prob.constraints(wf, jac=False)
    gL = prob.lagrangian_gradient(w, lam)
    return float(np.max(np.abs(c))), float(np.max(np.abs(gL)))


def _newton(prob, w, lam, tol=1e-11, maxit=12):
    """Newton steps on ``∇J + Cᵀλ = 0, c = 0`` from ``(w, λ)``; returns the last good point."""
    best = (w, lam, *_kkt_residuals(prob, w, lam))
    steps = 0
    for _ in range(maxit):
        wf = prob.full(w)
        _, gJ = prob.cost(wf)
        c, vals = prob.constraints(wf)
        C = prob.jacobian(vals)
        H = prob.hessian(w, lam)
        K = bmat([[H, C.T], [C, None]], format="csc")
        rhs = -np.concatenate([gJ[4:] + C.T @ lam, c])
        try:
            sol = splu(K).solve(rhs)
        except RuntimeError:
            break
        dw, dlam = sol[: w.size], sol[w.size :]
        w, lam = w + dw, lam + dlam
        steps += 1
        feas, stat = _kkt_residuals(prob, w, lam)
        if not (np.isfinite(feas) and np.isfinite(stat)):
            break
        if max(feas, stat) < max(best[2], best[3]):
            best = (w, lam, feas, stat)
        if max(feas, stat) < tol:
            break
    return (*best, steps)


def _scale(start, aim, speed, g):
    d, dz, _ = hop_geometry(start, aim)
    ell = float(np.hypot(d, dz))
    T0 = math.sqrt(ell / g)
    return d, dz, ell, T0, ell / T0


def _ballistic_guess(prob, V0, gamma_i):
    """The unguided arc from the launch state through ``x = D`` (nondimensional)."""
    vx0, vz0 = V0 * math.cos(gamma_i), V0 * math.sin(gamma_i)
    T = prob.D / vx0
    tau = np.linspace(0.0, 1.0, prob.N + 1)
    t = tau * T
    Y = np.column_stack([vx0 * t, vz0 * t - 0.5 * t * t, np.full_like(t, vx0), vz0 - t])
    return prob.pack(Y, np.zeros(prob.N + 1), np.zeros(prob.N), T)


def _interpolate(prob_old, w_old, prob_new):
    """A solution on ``prob_old``'s mesh carried to ``prob_new``'s (Hermite states)."""
    Y, un, um, T = prob_old.split(prob_old.full(w_old))
    F = _dynamics(Y, un)[0]
    tau = np.linspace(0.0, 1.0, prob_old.N + 1)
    spline = CubicHermiteSpline(tau, Y, T * F, axis=0)
    # control: quadratic through node, midpoint, node on each old segment
    tau_new = np.linspace(0.0, 1.0, 2 * prob_new.N + 1)
    seg = np.minimum((tau_new * prob_old.N).astype(int), prob_old.N - 1)
    s = tau_new * prob_old.N - seg  # in [0, 1] within the old segment
    u0, um_, u1 = un[seg], um[seg], un[seg + 1]
    u_new = u0 * (1 - s) * (1 - 2 * s) + um_ * 4 * s * (1 - s) + u1 * s * (2 * s - 1)
    Yn = spline(tau_new[::2])
    Yn[0] = prob_new.y0
    return prob_new.pack(Yn, u_new[::2], u_new[1::2], T)


def _slsqp(prob, w0, maxiter=300):
    """SLSQP on the transcription from ``w0`` (dense analytic Jacobians)."""
    memo = {}

    def ev(w):
        key = w.tobytes()
        if key not in memo:
            memo.clear()
            wf = prob.full(w)
            J, gJ = prob.cost(wf)
            c, vals = prob.constraints(wf)
            memo[key] = (J, gJ[4:], c, prob.jacobian(vals).toarray())
        return memo[key]

    T0 = w0[-1]
    bounds = [(None, None)] * (w0.size - 1) + [(0.05 * T0, 20.0 * T0)]
    e_last = np.zeros((1, w0.size))
    e_last[0, 4 * prob.N - 2] = prob.cf  # v_x at the last node
    e_last[0, 4 * prob.N - 1] = prob.sf  # v_z at the last node
    cons = [
        {"type": "eq", "fun": lambda w: ev(w)[2], "jac": lambda w: ev(w)[3]},
        {
            "type": "ineq",
            "fun": lambda w: np.atleast_1d(prob.ineq(prob.full(w))),
            "jac": lambda w: e_last,
        },
    ]
    return minimize(
        lambda w: ev(w)[0],
        w0,
        jac=lambda w: ev(w)[1],
        method="SLSQP",
        bounds=bounds,
        constraints=cons,
        options={"maxiter": maxiter, "ftol": 1e-12},
    )


def _admissible(prob, w):
    return bool(np.all(np.isfinite(w)) and w[-1] > 0.0 and prob.ineq(prob.full(w)) >= 0.0)


def _solve_level(prob, w0, warm, tol):
    """One mesh: ``(w, feas, stat, message, iterations)``.

    From a warm start (the previous mesh's solution), Newton on the KKT conditions directly;
    otherwise, or if Newton does not converge to an admissible point with a similar effort,
    SLSQP and then Newton from its answer.
    """
    if warm:
        J0 = prob.cost(prob.full(w0))[0]
        w, _, feas, stat, steps = _newton(prob, w0, _multipliers(prob, w0))
        J = prob.cost(prob.full(w))[0]
        if max(feas, stat) < tol and _admissible(prob, w) and abs(J - J0) <= 0.05 * J0 + 1e-6:
            return w, feas, stat, f"Newton from the coarser mesh: {steps} steps", steps
    res = _slsqp(prob, w0)
    w, _, feas, stat, steps = _newton(prob, res.x, _multipliers(prob, res.x))
    if not _admissible(prob, w):  # Newton left the admissible set: keep SLSQP's answer
        w, steps = res.x, 0
        feas, stat = _kkt_residuals(prob, w, _multipliers(prob, w))
    return w, feas, stat, f"SLSQP ({res.message}) + {steps} Newton steps", int(res.nit) + steps


def _under_ceiling(make, w0, warm, tol, rounds=12):
    """One mesh with the height ceiling of the speed floor: an active set of nodes held at the
    ceiling as equalities, grown by the node most above it and shrunk by the nodes whose
    multiplier has the wrong sign, until neither is left. ``make(active)`` builds the
    problem; returns ``(prob, w, feas, stat, message, iterations)``."""
    active, total = set(), 0
    if warm:  # the coarser mesh's contact nodes, carried over
        prob = make(())
        room = prob.headroom(prob.full(w0))
        active = {int(k) for k in np.flatnonzero(room < 1e-6 * max(1.0, prob.ceiling))}
    for _ in range(rounds):
        prob = make(active)
        w, feas, stat, msg, nit = _solve_level(prob, w0, warm, tol)
        total += nit
        room = prob.headroom(prob.full(w))
        lam = _multipliers(prob, w)[4 * prob.N + 3:]
        wrong = {int(k) for k, m in zip(prob.active, lam, strict=True) if m < -1e-9}
        worst = int(np.argmin(room))
        if room[worst] >= -1e-10 and not wrong:
            break
        active = active - wrong
        if room[worst] < -1e-10:
            active.add(worst)
        w0, warm = w, True
    return prob, w, feas, stat, f"{msg}; {prob.active.size} nodes at the speed floor", total


def _from_path(prob, path, ell, T0, U, g):
    """A first guess on ``prob``'s mesh from a flown or planned path (a :class:`HopPlan`:
    ``t``, ``x``, ``z``, ``speed_profile``, ``gamma``, ``lateral_accel``)."""
    t = np.asarray(path.t, dtype=float)
    T = float(t[-1]) / T0
    tn = np.linspace(0.0, t[-1], 2 * prob.N + 1)
    V = np.interp(tn, t, path.speed_profile) / U
    gam = np.interp(tn, t, path.gamma)
    Y = np.column_stack([np.interp(tn, t, path.x) / ell, np.interp(tn, t, path.z) / ell,
                         V * np.cos(gam), V * np.sin(gam)])[::2]
    Y[0] = prob.y0
    u = np.interp(tn, t, path.lateral_accel) / g
    return prob.pack(Y, u[::2], u[1::2], T)


def collocation_sequence(start, aim, gamma_i, speed, gamma_f, g, meshes=MESHES, tol=1e-8,
                         min_speed_fraction=0.0, guess=None):
    """Minimum-effort hop on each mesh of ``meshes`` by continuation.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Launch and aim points (m).
    gamma_i : float
        Launch flight-path angle (rad).
    speed : float
        Launch speed (m/s).
    gamma_f : float
        Impact flight-path angle (rad), in [-π/2, 0).
    g : float
        Gravity (m/s²).
    meshes : sequence of int, optional
        Segment counts, increasing; the first is solved from the ballistic arc, each next one
        from the previous solution.
    tol : float, optional
        KKT residual (nondimensional) for ``success``.
    min_speed_fraction : float, optional
        Floor on the speed at the nodes, as a fraction of the launch speed: by the energy
        relation ``V² = V₀² - 2 g z`` a ceiling on the height, held by an active set of nodes
        (default 0: no floor).
    guess : HopPlan, optional
        First guess of the coarsest mesh instead of the ballistic arc (any path with
        ``t``, ``x``, ``z``, ``speed_profile``, ``gamma`` and ``lateral_accel``).

    Returns
    -------
    list of CollocationHop
    """
    d, dz, ell, T0, U = _scale(start, aim, speed, g)
    V0 = speed / U
    y0 = [0.0, 0.0, V0 * math.cos(gamma_i), V0 * math.sin(gamma_i)]
    out = []
    prob_old = w = None
    ceiling = 0.5 * V0 * V0 * (1.0 - min_speed_fraction**2) if min_speed_fraction else math.inf
    for N in meshes:
        def make(active, N=N):
            return _Problem(N, y0, d / ell, dz / ell, gamma_f, ceiling, active)

        prob = make(())
        if w is not None:
            w0 = _interpolate(prob_old, w, prob)
        elif guess is not None:
            w0 = _from_path(prob, guess, ell, T0, U, g)
        else:
            w0 = _ballistic_guess(prob, V0, gamma_i)
        warm = w is not None or guess is not None
        if math.isfinite(ceiling):
            prob, w, feas, stat, msg, nit = _under_ceiling(make, w0, warm, tol)
        else:
            w, feas, stat, msg, nit = _solve_level(prob, w0, warm=warm, tol=tol)
        wf = prob.full(w)
        J = prob.cost(wf)[0]
        Y, un, um, T = prob.split(wf)
        Ym = prob.midpoints(Y, un, um, T)[3]
        Yall = np.empty((2 * N + 1, 4))
        Yall[::2], Yall[1::2] = Y, Ym
        uall = np.empty(2 * N + 1)
        uall[::2], uall[1::2] = un, um
        out.append(
            CollocationHop(
                effort=float(J) * g * g * T0,
                t_f=float(T) * T0,
                segments=N,
                success=bool(max(feas, stat) < tol and prob.ineq(wf) >= 0.0
                             and float(np.min(prob.headroom(wf))) >= -1e-10),
                message=msg,
                iterations=nit,
                defect=feas,
                kkt=stat,
                t=np.linspace(0.0, 1.0, 2 * N + 1) * T * T0,
                x=Yall[:, 0] * ell,
                z=Yall[:, 1] * ell,
                vx=Yall[:, 2] * U,
                vz=Yall[:, 3] * U,
                u=uall * g,
            )
        )
        prob_old = prob
    return out


def collocation_reference(start, aim, gamma_i, speed, gamma_f, g, segments=80, tol=1e-8,
                          min_speed_fraction=0.0, guess=None):
    """Minimum-effort hop by Hermite–Simpson collocation on ``segments`` segments.

    Solved on 10 segments from the ballistic arc, then on doubled meshes up to ``segments``
    (the last mesh is ``segments`` itself). Parameters as :func:`collocation_sequence`.

    Returns
    -------
    CollocationHop
    """
    meshes = []
    N = int(segments)
    while N > 10:
        meshes.append(N)
        N = (N + 1) // 2
    meshes.append(max(N, 2))
    return collocation_sequence(start, aim, gamma_i, speed, gamma_f, g, meshes[::-1], tol,
                                min_speed_fraction, guess)[-1]


# --- benchmark tables ---------------------------------------------------------------------


def ramp(dz):
    """The ground of the acceptance grid: the plane through start and aim, level across."""

    def ground(x, y):
        return dz * ((x - 30.0) * 20.0 + (y - 20.0) * 30.0) / (20.0**2 + 30.0**2)

    return ground


def _hop(gi, gf, dz):
    aim = np.array([50.0, 50.0, dz])
    return (
        aim,
        math.radians(gi),
        ballistic_launch_speed(START, aim, math.radians(gi), G),
        math.radians(gf),
    )


def _indirect(aim, gi, V, gf):
    try:
        r = min_effort_reference(HopToPlan(START, aim, gi, V, G), gf)
    except Exception:  # noqa: BLE001 - reported as missing
        return math.nan
    return r.effort if r.success else math.nan


def grid_references(segments=MESHES[-1]):
    """Collocation optimum of every grid hop: ``{(γ_i, γ_f, rise): CollocationHop}``."""
    out = {}
    for gi, gf, dz in GRID:
        aim, gam_i, V, gam_f = _hop(gi, gf, dz)
        out[(gi, gf, dz)] = collocation_reference(START, aim, gam_i, V, gam_f, G, segments)
    return out


def refinement_table(hops=HARD_HOPS, meshes=REFINEMENT_MESHES):
    """Markdown lines: J on each mesh, successive differences and their ratios."""
    out = [
        "### Collocation reference: convergence under mesh refinement",
        "",
        "Hermite–Simpson, N segments; Δ_N = J_N − J_{N/2}; the ratio Δ_{N/2}/Δ_N → 16 at "
        "fourth order. Indirect: guidance/reference.py (Pontryagin + solve_bvp, tol 1e-7).",
        "",
    ]
    for gi, gf, dz in hops:
        aim, gam_i, V, gam_f = _hop(gi, gf, dz)
        t0 = time.perf_counter()
        seq = collocation_sequence(START, aim, gam_i, V, gam_f, G, meshes)
        dt = time.perf_counter() - t0
        ind = _indirect(aim, gam_i, V, gam_f)
        out += [
            f"**γ_i {gi}°, γ_f {gf}°, rise {dz:g} m** (indirect J = {ind:.9f} m²/s³; "
            f"all meshes {dt:.2f} s)",
            "",
            "| N | J_N m²/s³ | Δ_N | Δ_{N/2}/Δ_N | (J_N − J_ind)/J_ind | t_f s | KKT res. |",
            "|---:|---:|---:|---:|---:|---:|---:|",
        ]
        prev = prev_delta = None
        for r in seq:
            delta = None if prev is None else r.effort - prev.effort
            ratio = (
                ""
                if delta is None or prev_delta is None or delta == 0
                else f"{prev_delta / delta:.1f}"
            )
            out.append(
                f"| {r.segments} | {r.effort:.9f} | "
                f"{'' if delta is None else f'{delta:.2e}'} | {ratio} | "
                f"{(r.effort - ind) / ind:+.2e} | {r.t_f:.6f} | "
                f"{max(r.defect, r.kkt):.1e}{'' if r.success else ' (not converged)'} |"
            )
            prev_delta = delta
            prev = r
        out.append("")
    return out


def effort_table(refs=None):
    """Markdown lines: flown effort / collocation optimum per hop and mode, and a summary.

    Also the agreement of the collocation optimum with the indirect solution.
    """
    t0 = time.perf_counter()
    if refs is None:
        refs = grid_references()
    t_ref = time.perf_counter() - t0
    rows = []
    ratios = {m: [] for m in MODES}
    worst = {m: (0.0, 0.0) for m in MODES}
    agree = []
    below = []  # (hop, mode, ratio at the default tolerances, ratio integrated accurately)
    for gi, gf, dz in GRID:
        aim, gam_i, V, gam_f = _hop(gi, gf, dz)
        ref = refs[(gi, gf, dz)]
        J = ref.effort
        ind = _indirect(aim, gam_i, V, gam_f)
        rel = (J - ind) / max(ind, J_MIN)
        agree.append(rel)
        row = [f"{gi}", f"{gf}", f"{dz:g}", f"{J:.4f}", f"{rel:+.1e}"]
        for mode in MODES:
            f = fly_hop(Hop(START, aim, gam_i, gam_f), Surface(G, ramp(dz)),
                        settings=LawSettings(time_to_go=mode))
            miss, err = f.miss, abs(math.degrees(f.impact_angle_error))
            worst[mode] = (max(worst[mode][0], miss), max(worst[mode][1], err))
            if J >= J_MIN:
                ratios[mode].append(f.control_effort / J)
                row.append(f"{f.control_effort / J:.3f}")
                if f.control_effort < J:
                    fine = fly_hop(Hop(START, aim, gam_i, gam_f), Surface(G, ramp(dz)),
                                   settings=LawSettings(time_to_go=mode), solver=ACCURATE)
                    below.append(
                        ((gi, gf, dz), mode, f.control_effort / J, fine.control_effort / J)
                    )
            else:
                row.append(f"({f.control_effort:.1e})")
        rows.append(row)
    ok = sum(refs[k].success for k in GRID)
    N = refs[GRID[0]].segments
    out = [
        f"### Effort against the collocation optimum (acceptance grid, N = {N}, "
        "default order n = 0)",
        "",
        'J* is the Hermite–Simpson optimum (bench/collocation.py); "vs indirect" is '
        "(J* − J_ind) / max(J_ind, 1e-3 m²/s³), J_ind from guidance/reference.py.",
        "",
        "| γ_i ° | γ_f ° | rise m | J* m²/s³ | vs indirect | planned | min_effort | range |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    finite = [abs(a) for a in agree if np.isfinite(a)]
    out += [
        "",
        "Ratios are flown effort / J* (flights at the default integrator settings); values in "
        "parentheses are absolute efforts of the hops whose γ_f is the unguided arc's own "
        "(J* ≈ 0).",
    ]
    if below:
        notes = "; ".join(
            f"γ_i {h[0]}° γ_f {h[1]}° rise {h[2]:g} m {m}: {r:.4f} → {rf:.4f}"
            for h, m, r, rf in below
        )
        out += [
            "",
            "Ratios below 1 are the default integrator's error on the effort state "
            "(rtol = atol = 1e-6), visible where J* is small; the same flights integrated "
            f"with DOP853 at rtol 1e-11: {notes}.",
        ]
    out += [
        "",
        f"Collocation: {ok}/{len(GRID)} hops converged (KKT residual < 1e-8), "
        f"{t_ref:.1f} s for the grid; largest |vs indirect| = "
        f"{max(finite):.1e} ({len(finite)}/{len(GRID)} indirect solutions).",
        "",
        "| mode | median ratio | max ratio | max miss m | max γ_f error ° |",
        "|---|---:|---:|---:|---:|",
    ]
    for m in MODES:
        r = ratios[m]
        out.append(
            f"| {m} | {statistics.median(r):.3f} | {max(r):.3f} | {worst[m][0]:.2e} | "
            f"{worst[m][1]:.3f} |"
        )
    return out


def sections():
    """The markdown lines of this benchmark (refinement table, then effort table)."""
    return refinement_table() + [""] + effort_table()


def main():
    print("\n".join(sections()))


if __name__ == "__main__":
    main()
