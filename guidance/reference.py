"""Numerical minimum-effort reference for one hop (for verification and benchmarks).

An independent solution of the hop's optimal-control problem by the *indirect* method:
Pontryagin's necessary conditions for

.. math::

    \\min \\tfrac12\\int_0^{t_f} a^2\\,dt, \\qquad
    \\dot x = V\\cos\\gamma,\\ \\dot z = V\\sin\\gamma,\\
    \\dot\\gamma = \\frac{a - g\\cos\\gamma}{V},\\ V = \\sqrt{V_0^2 - 2 g z}

with free final time, solved as a two-point boundary-value problem by
:func:`scipy.integrate.solve_bvp` (collocation with mesh refinement to a tight tolerance).
With ``H = ½a² + p_x V cos γ + p_z V sin γ + p_γ (a - g cos γ)/V``:

.. math::

    a = -p_\\gamma / V, \\quad \\dot p_x = 0, \\quad
    \\dot p_z = \\frac{g}{V}(p_x\\cos\\gamma + p_z\\sin\\gamma)
               - \\frac{g\\,p_\\gamma (a - g\\cos\\gamma)}{V^3}, \\quad
    \\dot p_\\gamma = p_x V\\sin\\gamma - p_z V\\cos\\gamma - \\frac{g\\,p_\\gamma\\sin\\gamma}{V},

boundary conditions ``x, z, γ`` at both ends and ``H = 0`` (free ``t_f``). Unlike the planner
(:mod:`hopmission.guidance.plan`), this solves the continuous problem without a speed floor and
without a finite shape basis, so the ratio of a flown hop's effort to this one measures how far from
the true minimum the whole chain (plan + tracking) is. It is slower (tens to hundreds of ms) and
needs a good first guess, which the planner provides; the answer does not depend on the guess once
the conditions are met.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_bvp

from .launch import hop_geometry
from .plan import PlanSettings, plan_hop

__all__ = ["ReferenceHop", "min_effort_reference"]


@dataclass(frozen=True, eq=False)
class ReferenceHop:
    """Indirect-method minimum-effort hop.

    Attributes
    ----------
    effort : float
        ``½ ∫ a² dt`` (m²/s³).
    t_f : float
        Flight time (s).
    t, x, z, gamma, lateral_accel : ndarray
        Solution on the final mesh (s, m, m, rad, m/s²).
    success : bool
        Whether ``solve_bvp`` converged to the tolerance.
    message : str
        Solver message.
    """

    effort: float
    t_f: float
    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    gamma: np.ndarray
    lateral_accel: np.ndarray
    success: bool
    message: str


def min_effort_reference(hop, gamma_f, *, tol=1e-7, max_nodes=20000):
    """Minimum-effort hop by Pontryagin's principle and collocation.

    Parameters
    ----------
    hop : hopmission.guidance.plan.HopToPlan
        The launch (point, flight-path angle, speed), the aim and the gravity.
    gamma_f : float
        Impact flight-path angle (rad).
    tol : float, optional
        ``solve_bvp`` residual tolerance (nondimensional).
    max_nodes : int, optional
        Mesh size limit.

    Returns
    -------
    ReferenceHop
    """
    bvp = _Pontryagin(hop, gamma_f)
    best = None
    # first guesses from direct solutions (the answer does not depend on them once the
    # conditions are met, but a poor guess can converge to a worse stationary point)
    for terms, floor in ((10, 0.1), (16, 0.02), (24, 0.02)):
        try:
            guess = plan_hop(hop, gamma_f, PlanSettings(terms=terms, min_speed_fraction=floor))
        except Exception:  # noqa: BLE001 - try the next guess
            continue
        ref = bvp.solve_from(guess, tol, max_nodes)
        if ref is not None and (best is None or ref.effort < best.effort):
            best = ref
    if best is None:
        return ReferenceHop(
            effort=float("nan"),
            t_f=float("nan"),
            t=np.empty(0),
            x=np.empty(0),
            z=np.empty(0),
            gamma=np.empty(0),
            lateral_accel=np.empty(0),
            success=False,
            message="solve_bvp did not converge from any guess",
        )
    return best


class _Pontryagin:
    """The boundary-value problem of the module docstring for one hop, in the units of the hop
    (length ``ℓ = |(d, Δz)|``, time ``sqrt(ℓ/g)``)."""

    def __init__(self, hop, gamma_f):
        d, dz, _ = hop_geometry(hop.start, hop.aim)
        self.g, self.gamma_i, self.gamma_f = hop.g, hop.gamma_i, gamma_f
        self.ell = ell = float(np.hypot(d, dz))
        self.T0 = T0 = np.sqrt(ell / hop.g)
        self.U = U = ell / T0
        self.V0 = hop.speed / U
        self.D, self.DZ = d / ell, dz / ell
        self.end = gamma_f  # γ at the arrival: γ_f, plus the whole turns of a guess that loops

    def speed_of(self, z):
        """Speed (hop units) at height ``z`` (hop units), eq. (1)."""
        V0 = self.V0
        return np.sqrt(np.maximum(V0 * V0 - 2.0 * z, 1e-10))

    def fun(self, tau, y, p):
        """The state and costate equations, in ``τ = t / t_f``."""
        tf = p[0]
        _, z, gm, px, pz, pg = y
        V = self.speed_of(z)
        a = -pg / V
        cg, sg = np.cos(gm), np.sin(gm)
        dx = V * cg
        dzz = V * sg
        dg = (a - cg) / V
        dpx = np.zeros_like(z)
        dpz = (px * cg + pz * sg) / V - pg * (a - cg) / V**3
        dpg = px * V * sg - pz * V * cg - pg * sg / V
        return tf * np.vstack([dx, dzz, dg, dpx, dpz, dpg])

    def bc(self, ya, yb, p):
        """``x, z, γ`` at both ends and ``H = 0`` at the launch (free ``t_f``)."""
        V0 = self.V0
        _, _, gm, px, pz, pg = ya
        a = -pg / V0
        H = 0.5 * a * a + px * V0 * np.cos(gm) + pz * V0 * np.sin(gm) + pg * (a - np.cos(gm)) / V0
        return np.array([ya[0], ya[1], ya[2] - self.gamma_i, yb[0] - self.D, yb[1] - self.DZ,
                         yb[2] - self.end, H])

    def solve_from(self, guess, tol, max_nodes):
        """The :class:`ReferenceHop` ``solve_bvp`` converges to from the plan ``guess``
        (:class:`~hopmission.guidance.plan.HopPlan`), or None."""
        ell, T0, U, g = self.ell, self.T0, self.U, self.g
        self.end = self.gamma_f + 2.0 * np.pi * guess.turns
        tau = guess.tau
        Vg = guess.speed_profile / U
        p_gamma = -(guess.lateral_accel / g) * Vg
        y0 = np.vstack([guess.x / ell, guess.z / ell, guess.gamma, 0 * tau, 0 * tau, p_gamma])
        sol = solve_bvp(self.fun, self.bc, tau, y0, p=[guess.t_f / T0], tol=tol,
                        max_nodes=max_nodes)
        if not sol.success:
            return None
        tf = float(sol.p[0])
        tt = np.linspace(0.0, 1.0, 4001)
        yy = sol.sol(tt)
        a = -yy[5] / self.speed_of(yy[1])
        J = float(0.5 * tf * np.trapezoid(a * a, tt)) * g * g * T0
        return ReferenceHop(
            effort=J,
            t_f=tf * T0,
            t=tt * tf * T0,
            x=yy[0] * ell,
            z=yy[1] * ell,
            gamma=yy[2],
            lateral_accel=a * g,
            success=True,
            message=str(sol.message),
        )
