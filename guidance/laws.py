"""In-flight guidance commands: the lateral acceleration ``(u_v, u_h)`` at a state.

A law is a callable ``law(t, r, v) -> Command`` with attributes ``aim`` (m), ``gamma_f`` (rad) and
``heading`` (rad). The components ``u_v``, ``u_h`` are along the normals of
:func:`hopmission.guidance.frames.hop_frame` (the paper's ``n̂_v``, ``n̂_h`` for a velocity in the
hop's vertical plane, and still defined when the velocity is vertical). Every law here is closed
form and costs O(1) per call (the paper's requirement 3); whatever needs an optimisation is done
before launch.

:class:`PlannedLaw` (the default of :func:`hopmission.guidance.flight.fly_hop`)
    follows a :class:`hopmission.guidance.plan.HopPlan`, the minimum-effort hop computed before
    launch. At each call the current position is projected on the planned path (the point where the
    along-path error vanishes, found by Newton's method from the previous call's point), the time to
    go is the planned time remaining from that point, and the command is

    .. math:: u_v = V^2\\kappa_p + g\\cos\\gamma
              - \\frac{K_1 e + (K_1 + K_2)\\dot e\\,T}{T^2},
              \\qquad
              u_h = -\\frac{K_1 \\eta + (K_1 + K_2)\\dot\\eta\\,T}{T^2}

    where ``κ_p = γ̇_p / V_p`` is the planned path curvature (the feed-forward: at the planned
    state it reproduces the planned ``a`` exactly), ``e`` and ``η`` are the in-plane and
    out-of-plane distances from the planned path and ``ė``, ``η̇`` their rates. The feedback
    terms are the GENEX command (section 3.1) of order ``n`` for a double integrator whose
    zero-effort miss is ``-(e + ė T)`` and zero-effort velocity error ``-ė``: the optimal
    correction that brings the deviation and its rate to zero at the planned arrival.
:class:`GenexLaw`
    the paper's GENEX toward the aim point with the desired final velocity along ``(γ_f, ψ)`` of the
    magnitude energy conservation gives at the aim, gravity absorbed in the zero-effort errors
    (:func:`hopmission.guidance.genex.genex_command`), projected on the velocity normal
    (:func:`hopmission.guidance.frames.lateral_components`), with the time to go from
    :func:`hopmission.guidance.time_to_go.range_over_speed` or
    :func:`hopmission.guidance.time_to_go.min_effort_time_to_go`.

Terminal rule (both laws): the time to go in the gains is ``max(T, T_floor)``, so the
``1/T²`` and ``1/T`` factors stay bounded as ``T → 0`` and after the planned arrival time
(``T < 0`` is never used). ``T_floor`` defaults to 2 % of the planned flight time, at least
0.02 s: by then the deviation has been driven to millimetres and the command is dominated by
its feed-forward, which is finite.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .frames import direction, hop_frame_scalar
from .genex import gains
from .plan import HopPlan
from .time_to_go import effort_quartic, min_effort_root, min_effort_time_to_go

__all__ = ["Command", "PlannedLaw", "GenexLaw", "default_time_floor"]

_cos, _sin, _sqrt = math.cos, math.sin, math.sqrt
_NEWTON = range(12)
"""Newton iterations of the path projection per attempt."""


class Command(NamedTuple):
    """Lateral acceleration command at one state."""

    u_v: float
    """Along ``n̂_v``, normal to the velocity in the vertical plane (m/s²)."""
    u_h: float
    """Along ``n̂_h``, normal to the velocity in the horizontal plane (m/s²)."""
    t_go: float
    """Time to go the law used, before the terminal floor (s)."""


def default_time_floor(t_f):
    """Terminal floor on the time to go in the gains: ``max(0.02 s, 0.02 t_f)`` (s)."""
    return max(0.02, 0.02 * float(t_f))


class PlannedLaw:
    """Follow a minimum-effort :class:`~hopmission.guidance.plan.HopPlan` with GENEX feedback.

    Parameters
    ----------
    plan : HopPlan
        The hop planned before launch.
    n : int, optional
        GENEX order of the feedback.
    t_floor : float, optional
        Terminal floor on the time to go (s). Default :func:`default_time_floor`.
    fallback : bool, optional
        When the state cannot follow the plan -- its energy is too low to clear the planned
        apex with half the planned speed there, or it is farther from the planned path than
        a fifth of the hop -- fly :class:`GenexLaw` with the minimum-effort time to go
        instead (default ``True``). Both tests are functions of the state alone.
    """

    def __init__(self, plan: HopPlan, n=0, t_floor=None, fallback=True):
        self.plan = plan
        self.n = int(n)
        k = gains(n)
        self._k1, self._k12 = k.k1, k.k1 + k.k2
        self.aim = plan.aim
        self.gamma_f = plan.gamma_f
        self.heading = plan.heading
        self.t_floor = default_time_floor(plan.t_f) if t_floor is None else float(t_floor)
        self._g = plan.g
        self._tf = plan.t_f
        self._ox, self._oy, self._oz = plan.start.tolist()
        self._ch, self._sh = math.cos(plan.heading), math.sin(plan.heading)
        self.fallback = (
            GenexLaw(plan.aim, plan.gamma_f, plan.heading, plan.g, n, "min_effort")
            if fallback
            else None
        )
        # energy V² + 2 g z of the plan and the slowest planned speed from each node onward
        self._energy = plan.speed**2
        vmin = np.minimum.accumulate(plan.speed_profile[::-1])[::-1]
        self._vmin_ahead = (vmin**2).tolist()
        self._max_offset = max(2.0, 0.2 * float(np.hypot(plan.x[-1], plan.z[-1])))
        # Cubic Hermite tables against tau: x, z, V, γ, γ̇ with their tau-derivatives.
        g, tf = plan.g, plan.t_f
        gam, gdot, gddot = plan.angle_at(plan.tau)
        V = plan.speed_profile
        vals = np.stack([plan.x, plan.z, V, gam, gdot])
        ders = tf * np.stack([V * np.cos(gam), V * np.sin(gam), -g * np.sin(gam), gdot, gddot])
        self._nodes = plan.tau.size
        self._h = float(plan.tau[1] - plan.tau[0])
        # just past the arrival the last cubic segment is extrapolated (the command stays
        # smooth through tau = 1, where the ground contact is); beyond two node spacings the
        # path goes on straight along γ_f
        self._tau_ext = 1.0 + 2.0 * self._h
        self._vals = vals.T  # (nodes, 5): node values, and their h-scaled tau-derivatives
        self._ders = self._h * ders.T
        # per segment, the cubic in u = tau / h - i of each of the five columns, power basis (c0,
        # c1, c2, c3) for Horner's rule, as hopmission.guidance.batch evaluates it; one flat list
        # per segment, unpacked in one go in the flight's hot loop
        a, da = self._vals, self._ders
        b, db = a[1:], da[1:]
        a, da = a[:-1], da[:-1]
        coef = np.stack([a, da, -3 * a + 3 * b - 2 * da - db, 2 * a - 2 * b + da + db], axis=2)
        self._segs = coef.reshape(len(coef), 20).tolist()
        self._inv_h = 1.0 / self._h
        self._end = (
            plan.x[-1],
            plan.z[-1],
            V[-1],
            math.cos(gam[-1]),
            math.sin(gam[-1]),
            float(gam[-1]),
        )
        # the constants of evaluate(), unpacked in one go per call
        self._consts = (
            self._ch,
            self._sh,
            self._ox,
            self._oy,
            self._oz,
            self._tf,
            self._inv_h,
            self._segs,
            self._nodes - 2,
            self._tau_ext,
            self._g,
            self._k1,
            self._k12,
            self._energy,
            [0.75 * v for v in self._vmin_ahead],  # the energy deficit that hands over
            self._max_offset,
            -self._max_offset,
        )
        self.reset()

    def reset(self):
        """Forget the warm start of the path projection (called at the start of a flight)."""
        self._tau = 0.0
        self._t = None
        if self.fallback is not None:
            self.fallback.reset()

    # -- planned state -------------------------------------------------------------------
    def planned(self, tau):
        """Planned ``x, z`` (m), ``V`` (m/s), ``γ`` (rad), ``γ̇`` (rad/s) at normalised time.

        Cubic Hermite interpolation of the plan's nodes. Just past ``tau = 1`` (up to two
        node spacings) the last segment's cubic is extrapolated, so the command has no jump at
        the arrival, where the ground contact is; beyond that the plan is extended straight
        along ``γ_f`` at the arrival speed.
        """
        if tau >= self._tau_ext:
            x1, z1, V1, c1, s1, g1 = self._end
            s = (tau - 1.0) * self._tf * V1
            return x1 + s * c1, z1 + s * s1, V1, g1, 0.0
        q = tau * self._inv_h
        i = int(q)
        if i > self._nodes - 2:
            i = self._nodes - 2
        u = q - i
        (x0, x1, x2, x3, z0, z1, z2, z3, v0, v1, v2, v3,
         g0, g1, g2, g3, d0, d1, d2, d3) = self._segs[i]  # fmt: skip
        return (
            x0 + u * (x1 + u * (x2 + u * x3)),
            z0 + u * (z1 + u * (z2 + u * z3)),
            v0 + u * (v1 + u * (v2 + u * v3)),
            g0 + u * (g1 + u * (g2 + u * g3)),
            d0 + u * (d1 + u * (d2 + u * d3)),
        )

    def locate(self, xi, zeta, tau=None):
        """Planned point whose path normal passes through ``(xi, zeta)``.

        Newton's method on the along-path error ``(ξ - x_p) cos γ_p + (ζ - z_p) sin γ_p``
        from ``tau`` (default: the last located point, a cache that does not change the root);
        falls back to the nearest node when Newton stalls.

        Returns
        -------
        tau : float
            Normalised planned time of the point.
        state : tuple
            :meth:`planned` at ``tau``.
        """
        if tau is None:
            tau = self._tau
        tau, st, converged = self._newton(xi, zeta, tau)
        if not converged:  # restart from the nearest node
            tau, st = self._restart(xi, zeta)
        self._tau = tau
        return tau, st

    def _newton(self, xi, zeta, tau):
        """Newton on the along-path error from ``tau``: ``(tau, planned(tau), converged)``.

        Stops when the step is below 1e-9 (the along-path error is then < 1e-9 t_f V_p; the
        pre-step point is returned), when the derivative no longer points to a root, or after
        12 iterations.
        """
        for _ in _NEWTON:
            st = self.planned(tau)
            x, z, vp, gam, gdot = st
            c, s = math.cos(gam), math.sin(gam)
            dx, dz = xi - x, zeta - z
            f = dx * c + dz * s
            df = self._tf * (-vp + (dz * c - dx * s) * gdot)
            if df >= -1e-9:
                break
            step = f / df
            if abs(step) < 1e-9:
                return tau, st, True
            tau = tau - step
            if tau < 0.0:
                tau = 0.0
        return tau, None, False

    def _restart(self, xi, zeta):
        """:meth:`locate`'s second attempt, from the nearest node: ``(tau, planned(tau))``."""
        p = self.plan
        tau = float(p.tau[np.argmin((p.x - xi) ** 2 + (p.z - zeta) ** 2)])
        tau, st, converged = self._newton(xi, zeta, tau)
        return (tau, st) if converged else (tau, self.planned(tau))

    def __call__(self, t, r, v):
        x, y, z = r
        vx, vy, vz = v
        return Command(*self.evaluate(t, x, y, z, vx, vy, vz))

    def evaluate(self, t, x, y, z, vx, vy, vz):
        """:meth:`__call__` on plain floats: ``(u_v, u_h, t_go)``.

        The same arithmetic as :meth:`locate` (on :meth:`planned`) and the command, inlined:
        the flight's hot loop (:func:`hopmission.guidance.flight.fly` calls this).
        """
        (ch, sh, ox, oy, oz, tf, inv_h, segs, i_max, tau_ext, g, k1, k12,
         energy, deficit_max, m, m_neg) = self._consts  # fmt: skip
        dx, dy = x - ox, y - oy
        xi = dx * ch + dy * sh  # along the hop plane
        eta = -dx * sh + dy * ch  # out of the plane (left positive)
        zeta = z - oz
        tau = self._tau
        t_last = self._t
        if t_last is not None:  # predict the point from the time since the last call
            tau = tau + (t - t_last) / tf
            if tau < 0.0:
                tau = 0.0
            if tau > 1.5:
                tau = 1.5
        self._t = t
        # locate(xi, zeta, tau): Newton on the along-path error, planned() inlined
        for _ in _NEWTON:
            if tau >= tau_ext:
                x1, z1, V1, c1, s1, g1 = self._end
                sp = (tau - 1.0) * tf * V1
                xp, zp, vp, gam_p, gdot_p = x1 + sp * c1, z1 + sp * s1, V1, g1, 0.0
            else:
                q = tau * inv_h
                i = int(q)
                if i > i_max:
                    i = i_max
                u = q - i
                (x0, x1, x2, x3, z0, z1, z2, z3, v0, v1, v2, v3,
                 g0, g1, g2, g3, d0, d1, d2, d3) = segs[i]  # fmt: skip
                xp = x0 + u * (x1 + u * (x2 + u * x3))
                zp = z0 + u * (z1 + u * (z2 + u * z3))
                vp = v0 + u * (v1 + u * (v2 + u * v3))
                gam_p = g0 + u * (g1 + u * (g2 + u * g3))
                gdot_p = d0 + u * (d1 + u * (d2 + u * d3))
            c, s = _cos(gam_p), _sin(gam_p)
            ex, ez = xi - xp, zeta - zp
            e = ez * c - ex * s  # the normal distance, = -(xi - xp) s + (zeta - zp) c
            df = tf * (-vp + e * gdot_p)
            if df >= -1e-9:  # Newton stalls: restart from the nearest node
                tau, (xp, zp, vp, gam_p, gdot_p) = self._restart(xi, zeta)
                c, s = _cos(gam_p), _sin(gam_p)
                e = -(xi - xp) * s + (zeta - zp) * c
                break
            step = (ex * c + ez * s) / df
            if -1e-9 < step < 1e-9:  # converged: the along-path error is < 1e-9 t_f V_p
                break
            tau = tau - step
            if tau < 0.0:
                tau = 0.0
        else:  # not converged in 12 iterations: restart from the nearest node
            tau, (xp, zp, vp, gam_p, gdot_p) = self._restart(xi, zeta)
            c, s = _cos(gam_p), _sin(gam_p)
            e = -(xi - xp) * s + (zeta - zp) * c
        self._tau = tau
        v_xi = vx * ch + vy * sh
        e_dot = -v_xi * s + vz * c
        eta_dot = -vx * sh + vy * ch
        T = tf * (1.0 - tau)
        V2 = vx * vx + vy * vy + vz * vz
        fallback = self.fallback
        if fallback is not None:
            n = i_max + 1  # the last node
            i = int(tau * n)
            if i > n:
                i = n
            deficit = energy - (V2 + 2.0 * g * zeta)
            if deficit > deficit_max[i] or e > m or e < m_neg or eta > m or eta < m_neg:
                cmd = fallback(t, (x, y, z), (vx, vy, vz))
                return cmd.u_v, cmd.u_h, cmd.t_go
        Te = self.t_floor
        if T > Te:
            Te = T
        # gravity's share along n̂_v of the hop frame (cos γ for a velocity in the plane)
        cos_g = v_xi / _sqrt(v_xi * v_xi + vz * vz)
        feed = V2 * gdot_p / vp + g * cos_g
        TT = Te * Te
        u_v = feed - (k1 * e + k12 * e_dot * Te) / TT
        u_h = -(k1 * eta + k12 * eta_dot * Te) / TT
        return u_v, u_h, (0.0 if T < 0.0 else T)


class GenexLaw:
    """GENEX toward the aim with a time-to-go estimator (section 3.1, projected laterally).

    Parameters
    ----------
    aim : array_like, shape (3,)
        Aim point (m).
    gamma_f : float
        Commanded impact flight-path angle (rad).
    heading : float
        Heading of the desired final velocity (rad).
    g : float
        Gravity (m/s²).
    n : int, optional
        GENEX order.
    time_to_go : {"min_effort", "range"}, optional
        Estimator of the time to go.
    gravity_compensation : bool, optional
        Absorb gravity in the zero-effort errors (default). ``False`` is the paper's
        gravity-free form.
    t_floor : float, optional
        Terminal floor on the time to go (s); default 0.05 s.
    """

    def __init__(
        self,
        aim,
        gamma_f,
        heading,
        g,
        n=0,
        time_to_go="min_effort",
        gravity_compensation=True,
        t_floor=0.05,
    ):
        if time_to_go not in ("min_effort", "range"):
            raise ValueError(f"time_to_go must be 'min_effort' or 'range', got {time_to_go!r}")
        self.aim = np.asarray(aim, dtype=float)
        self.gamma_f = float(gamma_f)
        self.heading = float(heading)
        self.g = float(g)
        self.n = int(n)
        self.time_to_go = time_to_go
        self.gravity_compensation = bool(gravity_compensation)
        self.t_floor = float(t_floor)
        self._dir_f = direction(self.gamma_f, self.heading)
        self._dir = tuple(self._dir_f.tolist())
        self._aim = tuple(self.aim.tolist())
        k = gains(n)
        self._k1, self._k2 = k.k1, k.k2
        self._lx, self._ly = -math.sin(self.heading), math.cos(self.heading)
        self.reset()

    def reset(self):
        """Forget the warm start of the time to go (called at the start of a flight)."""
        self._T = None

    def final_velocity(self, r, v):
        """Desired final velocity: along ``(γ_f, ψ)``, speed from energy at the aim (m/s)."""
        r, v = np.asarray(r, float), np.asarray(v, float)
        V2 = np.einsum("...i,...i->...", v, v) - 2.0 * self.g * (self.aim[2] - r[..., 2])
        return np.sqrt(np.maximum(V2, 0.0))[..., None] * self._dir_f

    def time_to_go_at(self, r, v):
        """The estimator's time to go at one state (s); scalar, warm-started."""
        (x, y, z), (vx, vy, vz) = r, v
        ax, ay, az = self._aim
        dx, dy, dz = ax - x, ay - y, az - z
        V2 = vx * vx + vy * vy + vz * vz
        if self.time_to_go == "range":
            return math.sqrt((dx * dx + dy * dy + dz * dz) / V2)
        Vf = math.sqrt(max(V2 - 2.0 * self.g * dz, 0.0))
        fx, fy, fz = self._dir
        g = self.g if self.gravity_compensation else 0.0
        p = effort_quartic(
            (dx, dy, dz), (vx, vy, vz), (Vf * fx - vx, Vf * fy - vy, Vf * fz - vz), g, self.n
        )
        T = None if self._T is None else min_effort_root(p, self._T)
        if T is None:  # first call, or lost the root: solve the quartic outright
            T = float(
                min_effort_time_to_go(r, v, self._aim, (Vf * fx, Vf * fy, Vf * fz), g, self.n)
            )
        self._T = T
        return T

    def __call__(self, t, r, v):
        (x, y, z), (vx, vy, vz) = r, v
        ax, ay, az = self._aim
        T = self.time_to_go_at(r, v)
        Te = T if T > self.t_floor else self.t_floor
        V2 = vx * vx + vy * vy + vz * vz
        Vf = math.sqrt(max(V2 - 2.0 * self.g * (az - z), 0.0))
        fx, fy, fz = self._dir
        g = self.g if self.gravity_compensation else 0.0
        # genex_command with gravity-compensated zero-effort errors, one state, plain floats
        c1, c2 = self._k1 / (Te * Te), self._k2 / Te
        ux = c1 * (ax - x - vx * Te) + c2 * (Vf * fx - vx)
        uy = c1 * (ay - y - vy * Te) + c2 * (Vf * fy - vy)
        uz = c1 * (az - z - vz * Te + 0.5 * g * Te * Te) + c2 * (Vf * fz - vz + g * Te)
        nvx, nvy, nvz, nhx, nhy, nhz = hop_frame_scalar(vx, vy, vz, self._lx, self._ly)
        return Command(ux * nvx + uy * nvy + uz * nvz, ux * nhx + uy * nhy + uz * nhz, T)
