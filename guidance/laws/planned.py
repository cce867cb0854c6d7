"""The planned law: follow the minimum-effort hop planned before launch, GENEX feedback.

:class:`PlannedLaw` (the default, ``guidance.time_to_go: planned``) follows a
:class:`hopmission.guidance.plan.HopPlan`, the minimum-effort hop computed before launch. At each
call the current position is projected on the planned path (the point where the along-path error
vanishes, found by Newton's method from the previous call's point), the time to go is the planned
time remaining from that point, and the command is

.. math:: u_v = V^2\\kappa_p + g\\cos\\gamma
          - \\frac{K_1 e + (K_1 + K_2)\\dot e\\,T}{T^2},
          \\qquad
          u_h = -\\frac{K_1 \\eta + (K_1 + K_2)\\dot\\eta\\,T}{T^2}

where ``κ_p = γ̇_p / V_p`` is the planned path curvature (the feed-forward: at the planned state it
reproduces the planned ``a`` exactly), ``e`` and ``η`` are the in-plane and out-of-plane distances
from the planned path and ``ė``, ``η̇`` their rates. The feedback terms are the GENEX command
(section 3.1) of order ``n`` for a double integrator whose zero-effort miss is ``-(e + ė T)`` and
zero-effort velocity error ``-ė``: the optimal correction that brings the deviation and its rate
to zero at the planned arrival.

Terminal rule: the time to go in the gains is ``max(T, T_floor)``, so the ``1/T²`` and ``1/T``
factors stay bounded as ``T → 0`` and after the planned arrival time (``T < 0`` is never used).
``T_floor`` defaults to 2 % of the planned flight time, at least 0.02 s
(:func:`~hopmission.guidance.laws.base.default_time_floor`): by then the deviation has been driven
to millimetres and the command is dominated by its feed-forward, which is finite.

Where the state cannot follow the plan, the law hands over to its GENEX fallback
(:class:`hopmission.guidance.laws.genex.GenexLaw`, minimum-effort time to go).

The scalar form (:meth:`PlannedLaw.evaluate`, the flight's hot loop: the path evaluation and
Newton's method inlined on floats) and the batched form (:class:`BatchedPlannedLaw`, one element
per run) are the same arithmetic, side by side.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..genex import gains
from ..plan import HopPlan, HopToPlan, PlanSettings, plan_hop
from .base import BatchedLaw, Law, LawSettings, default_time_floor, moved_heading
from .genex import GenexLaw

__all__ = ["PlannedLaw", "BatchedPlannedLaw", "prepare", "PLAN_ACCEL_MARGIN"]

_cos, _sin, _sqrt = math.cos, math.sin, math.sqrt
_NEWTON = 12
"""Newton iterations of the path projection per attempt."""
_count = np.count_nonzero  # .any() / .all() tests of a bool array, at a fraction of their cost
_NEWTON_TOL, _NEWTON_SLOPE, _ZERO = np.asarray(1e-9), np.asarray(-1e-9), np.asarray(0.0)
"""The batched projection's step tolerance and least derivative, and zero (0-d arrays:
:class:`BatchedPlannedLaw`)."""
PLAN_ACCEL_MARGIN = 0.95
"""Fraction of ``max_lateral_accel`` the planned hop may use."""


def prepare(hop, g, *, speed, settings=None, thruster=None, plan=None):
    """Plan the minimum-effort hop (:func:`hopmission.guidance.plan.plan_hop`) and follow it.

    The plan uses at most :data:`PLAN_ACCEL_MARGIN` of the thruster limit
    (``thruster.max_lateral_accel``), leaving the feedback room to correct; ``plan`` (a
    :class:`HopPlan` of this hop, made while choosing ``γ_f``) is followed as it is. Of the
    ``settings``, ``order`` and ``t_floor`` are the law's; ``gravity_compensation`` is the
    fallback's (always on).
    """
    settings = LawSettings() if settings is None else settings
    if plan is None:
        max_lateral_accel = None if thruster is None else thruster.max_lateral_accel
        a_plan = None if max_lateral_accel is None else PLAN_ACCEL_MARGIN * max_lateral_accel
        plan = plan_hop(HopToPlan(hop.start, hop.aim, hop.gamma_i, speed, g), hop.gamma_f,
                        PlanSettings(max_lateral_accel=a_plan))
    return PlannedLaw(plan, settings.order, settings.t_floor)


class PlannedLaw(Law):
    """Follow a minimum-effort :class:`~hopmission.guidance.plan.HopPlan` with GENEX feedback.

    Parameters
    ----------
    plan : HopPlan
        The hop planned before launch.
    n : int, optional
        GENEX order of the feedback.
    t_floor : float, optional
        Terminal floor on the time to go (s). Default
        :func:`~hopmission.guidance.laws.base.default_time_floor`.
    fallback : bool, optional
        When the state cannot follow the plan -- its energy is too low to clear the planned
        apex with half the planned speed there, or it is farther from the planned path than
        a fifth of the hop -- fly :class:`~hopmission.guidance.laws.genex.GenexLaw` with the
        minimum-effort time to go instead (default ``True``). Both tests are functions of the
        state alone.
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
            GenexLaw(plan.aim, plan.gamma_f, plan.heading, plan.g,
                     LawSettings(time_to_go="min_effort", order=n))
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
        # per segment, the cubic in u = tau / h - i of each of the five columns from the node
        # values and their h-scaled tau-derivatives, power basis (c0, c1, c2, c3) for Horner's
        # rule: shape (segments, 5 columns, 4 powers)
        a, da = vals.T, self._h * ders.T
        b, db = a[1:], da[1:]
        a, da = a[:-1], da[:-1]
        self._coef = np.stack([a, da, -3 * a + 3 * b - 2 * da - db, 2 * a - 2 * b + da + db],
                              axis=2)
        # the scalar form's copy: one flat list per segment, unpacked in one go in the hot loop
        self._segs = self._coef.reshape(len(self._coef), 20).tolist()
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

    def batched(self, n, moves=None):
        """This law over ``n`` runs (:class:`BatchedPlannedLaw`), each moved by ``moves``."""
        return BatchedPlannedLaw(self, n, moves)

    def moved(self, rotation, shift):
        """This law turned by ``rotation`` (rad) about the vertical through its aim, then
        shifted by ``shift`` (m): the plan's start, aim and heading moved, its in-plane path
        the same (:class:`~.base.Moves`)."""
        p = self.plan
        c, s = math.cos(rotation), math.sin(rotation)
        d = p.start - p.aim
        start = p.aim + np.asarray(shift, float) + np.array(
            [c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])
        plan = dataclasses.replace(p, start=start, aim=p.aim + np.asarray(shift, float),
                                   heading=moved_heading(p.heading, rotation))
        return PlannedLaw(plan, self.n, self.t_floor, self.fallback is not None)

    # -- planned state -------------------------------------------------------------------
    def planned(self, tau):
        """Planned ``x, z`` (m), ``V`` (m/s), ``γ`` (rad), ``γ̇`` (rad/s) at normalised time.

        Cubic Hermite interpolation of the plan's nodes. Just past ``tau = 1`` (up to two
        node spacings) the last segment's cubic is extrapolated, so the command has no jump at
        the arrival, where the ground contact is; beyond that the plan is extended straight
        along ``γ_f`` at the arrival speed. (:meth:`BatchedPlannedLaw.planned` on one point.)
        """
        st = BatchedPlannedLaw(self, 1).planned(np.array([float(tau)]))
        return tuple(float(v) for v in st[:, 0])

    def locate(self, xi, zeta, tau=None):
        """Planned point whose path normal passes through ``(xi, zeta)``.

        Newton's method on the along-path error ``(ξ - x_p) cos γ_p + (ζ - z_p) sin γ_p``
        from ``tau`` (default: the last located point, a cache that does not change the root)
        stops when the step is below 1e-9 (the along-path error is then < 1e-9 t_f V_p; the
        pre-step point is kept); when the derivative no longer points to a root or after 12
        iterations it restarts once from the nearest node, and if that fails too the last
        iterate is kept. (:meth:`BatchedPlannedLaw.locate` on one point; :meth:`evaluate` the
        same inlined on floats.)

        Returns
        -------
        tau : float
            Normalised planned time of the point.
        state : tuple
            :meth:`planned` at ``tau``.
        """
        tau = self._tau if tau is None else tau
        ta, st = BatchedPlannedLaw(self, 1).locate(
            np.array([float(xi)]), np.array([float(zeta)]), np.array([float(tau)]))
        self._tau = float(ta[0])
        return self._tau, tuple(float(v) for v in st[:5, 0])

    def _nearest_node(self, xi, zeta):
        """Normalised time of the plan's node nearest to ``(xi, zeta)``."""
        p = self.plan
        return float(p.tau[np.argmin((p.x - xi) ** 2 + (p.z - zeta) ** 2)])

    def evaluate(self, t, state):
        """The command at time ``t`` (s) and state ``(x, y, z, vx, vy, vz)`` (m, m/s), floats:
        ``(u_v, u_h, t_go)`` (m/s², m/s², s). The flight's hot loop: :meth:`locate` inlined on
        floats (its rules, from the point predicted by the time since the last call), then the
        module docstring's command."""
        x, y, z, vx, vy, vz = state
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
        restarted, it = False, 0
        while True:  # Newton on the along-path error, the path evaluation inlined
            if tau >= tau_ext:
                xp, zp, vp, gam_p, gdot_p = self._straight_on(tau)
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
            e = ez * c - ex * s  # the normal distance
            if it < _NEWTON:
                df = tf * (-vp + e * gdot_p)
                if not df >= -1e-9:  # the derivative points to a root
                    step = (ex * c + ez * s) / df
                    if -1e-9 < step < 1e-9:  # converged
                        break
                    tau = tau - step
                    if tau < 0.0:
                        tau = 0.0
                    it += 1
                    continue
            if restarted:  # Newton stalls or did not converge: restart once, nearest node
                break
            restarted, it, tau = True, 0, self._nearest_node(xi, zeta)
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
                return fallback.evaluate(t, state)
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

    def _straight_on(self, tau):
        """The planned ``x, z, V, γ, γ̇`` beyond two node spacings past the arrival: straight
        on along ``γ_f`` at the arrival speed (:meth:`planned`)."""
        x1, z1, V1, c1, s1, g1 = self._end
        sp = (tau - 1.0) * self._tf * V1
        return x1 + sp * c1, z1 + sp * s1, V1, g1, 0.0


class BatchedPlannedLaw(BatchedLaw):
    """:class:`PlannedLaw` over ``n`` runs: the same terms on arrays, a warm start per run.

    Where a run's state leaves the plan, the batched GENEX fallback commands it, evaluation by
    evaluation, as the scalar law does. With ``moves`` (:class:`~.base.Moves`) run ``j``
    follows the plan moved by its move (the start and heading of :meth:`PlannedLaw.moved`'s
    law).

    The constants that meet arrays are held as 0-d arrays: numpy's operations between an array
    and a 0-d array skip the conversion of a Python float (about 0.2 µs of each such call),
    with the same numbers.
    """

    def __init__(self, law: PlannedLaw, n, moves=None):
        p = law.plan
        c = np.asarray  # a 0-d array of a float (see the class docstring)
        # (4 powers, 5 columns, segments): a gather of segments gives each power's columns
        # as contiguous rows, and Horner's rule runs along the runs
        self.coef = np.ascontiguousarray(law._coef.transpose(2, 1, 0))
        self.inv_h = c(law._inv_h)
        # the segment index min(int(min(q, 1/h)), nodes - 2) as int(min(q, i_cap)): the same
        # for every q (nan and inf too), with one call fewer
        self.i_cap = c(min(law._inv_h, float(law._nodes - 2)))
        self.tau_ext = c(law._tau_ext)
        self.nodes = law._nodes
        self.last_f, self.last_i = c(float(law._nodes - 1)), c(law._nodes - 1, dtype=np.int64)
        self.tf = c(law._tf)
        self.end = law._end
        self.ox, self.oy, self.oz = c(law._ox), c(law._oy), c(law._oz)
        self.ch, self.sh = c(law._ch), c(law._sh)
        self.g = c(law._g)
        self.k1, self.k12 = c(law._k1), c(law._k12)
        self.t_floor = c(law.t_floor)
        self.energy = c(law._energy)
        self.two_g = c(2.0 * law._g)
        self.deficit_max = 0.75 * np.array(law._vmin_ahead)  # the deficit that hands over
        self.max_offset = c(law._max_offset)
        self.fallback = None if law.fallback is None else law.fallback.batched(n, moves)
        self.px, self.pz, self.ptau = p.x, p.z, p.tau
        self.moves = moves
        if moves is not None:
            if moves.n != n:
                raise ValueError(f"{moves.n} moves for {n} runs")
            o = moves.point(p.start, p.aim)
            heads = np.array([moved_heading(p.heading, r) for r in moves.rotation.tolist()])
            self.origins = o
            self.cs = np.stack([np.cos(heads), np.sin(heads)], axis=1)
        # the scalar law's warm start, one per run
        self.tau_last = np.zeros(n)
        self.t_last = np.full(n, np.nan)

    def cache(self, idx):
        fb = () if self.fallback is None else self.fallback.cache(idx)
        return self.t_last[idx].copy(), self.tau_last[idx].copy(), fb

    def restore(self, idx, saved):
        self.t_last[idx], self.tau_last[idx], fb = saved
        if self.fallback is not None:
            self.fallback.restore(idx, fb)

    def forget(self, idx):
        self.t_last[idx], self.tau_last[idx] = np.nan, 0.0
        if self.fallback is not None:
            self.fallback.forget(idx)

    def planned(self, tau, out=None):
        """Planned x, z, V, γ, γ̇ at normalised times ``tau`` (arrays), shape (5, n) (written
        into ``out``, shape (5, n), if given)."""
        q = tau * self.inv_h
        # the segment of min(tau, 1): min(tau * 1/h, 1/h) is min(tau, 1) * 1/h, rounding
        # being monotonic
        i = np.minimum(q, self.i_cap).astype(np.int64)
        u = q - i
        P = self.coef.take(i, axis=2)  # (4, 5, n): the cubic in u of each column
        # P[0] + u * (P[1] + u * (P[2] + u * P[3])), in one buffer
        acc = u * P[3]
        acc += P[2]
        acc *= u
        acc += P[1]
        acc *= u
        out = np.add(acc, P[0], out=out)
        ext = tau >= self.tau_ext  # straight on; before it, the last cubic extrapolated
        if _count(ext):
            x1, z1, V1, c1, s1, g1 = self.end
            s = (tau[ext] - 1.0) * self.tf * V1
            out[:, ext] = np.stack([x1 + s * c1, z1 + s * s1, np.full(s.size, V1),
                                    np.full(s.size, g1), np.zeros(s.size)])
        return out

    def locate(self, xi, zeta, tau):
        """Newton on the along-path error, as :meth:`PlannedLaw.evaluate`, per element.

        The working set shrinks as elements converge; every element follows its own
        iterates (the same as alone). Returns ``tau`` and the planned state there with the
        cosine and sine of its ``γ``, shape (7, n): :meth:`planned`'s five rows, ``cos γ``,
        ``sin γ``.
        """
        tau = tau.copy()
        n = tau.size
        done = np.zeros(n, dtype=bool)
        n_done = 0
        state = np.empty((7, n))
        tf = self.tf
        tol, slope, zero = _NEWTON_TOL, _NEWTON_SLOPE, _ZERO
        for attempt in range(2):
            ids = np.arange(n) if attempt == 0 else (~done).nonzero()[0]
            if ids.size == n:
                ta, xa, za = tau, xi, zeta
            else:
                ta, xa, za = tau[ids], xi[ids], zeta[ids]
            for _ in range(_NEWTON):
                if ids.size == 0:
                    break
                st = np.empty((7, ids.size))
                self.planned(ta, st[:5])
                x, z, vp, gam, gdot, c, s = st
                np.cos(gam, out=c)
                np.sin(gam, out=s)
                dx, dz = xa - x, za - z
                f = dx * c + dz * s
                df = tf * ((dz * c - dx * s) * gdot - vp)  # tf (-v_p + e γ̇_p)
                ok = df < slope
                if _count(ok) == ok.size:
                    step = f / df
                    conv = np.abs(step) < tol
                    if not _count(conv):  # every element steps on (the common case)
                        ta = np.maximum(ta - step, zero)
                        continue
                    upd = ~conv
                else:
                    step = np.where(ok, f / np.where(ok, df, -1.0), 0.0)
                    small = np.abs(step) < tol
                    conv = ok & small
                    upd = ok & ~small
                    stop = ~ok  # Newton stalls here: keep the iterate for the restart
                    tau[ids[stop]] = ta[stop]
                # gathers by index (take), several times faster than by mask
                if _count(conv):
                    ci = conv.nonzero()[0]
                    if ci.size == n:  # every element at once: the iterate is the result
                        return ta, st
                    k = ids.take(ci)
                    done[k] = True
                    n_done += k.size
                    tau[k] = ta.take(ci)
                    state[:, k] = st.take(ci, axis=1)
                ui = upd.nonzero()[0]
                ta, xa, za, ids = (np.maximum(ta.take(ui) - step.take(ui), zero), xa.take(ui),
                                   za.take(ui), ids.take(ui))
            if ids.size:
                tau[ids] = ta  # not converged in 12 iterations
            if n_done == n:
                break
            if attempt == 0:
                rest = (~done).nonzero()[0]
                d2 = (self.px[None, :] - xi[rest, None]) ** 2 + (
                    self.pz[None, :] - zeta[rest, None]) ** 2
                tau[rest] = self.ptau[np.argmin(d2, axis=1)]
        if n_done < n:
            rest = (~done).nonzero()[0]
            st = np.empty((7, rest.size))
            gam = self.planned(tau[rest], st[:5])[3]
            np.cos(gam, out=st[5])
            np.sin(gam, out=st[6])
            state[:, rest] = st
        return tau, state

    def __call__(self, idx, t, state):
        x, y, z, vx, vy, vz = state
        if self.moves is None:
            ch, sh, ox, oy, oz = self.ch, self.sh, self.ox, self.oy, self.oz
        else:
            o, cs = self.origins[idx], self.cs[idx]
            ch, sh, ox, oy, oz = cs[:, 0], cs[:, 1], o[:, 0], o[:, 1], o[:, 2]
        # a - b for -b + a, the same number (IEEE subtraction is the sum with -b): one call
        # fewer per difference, here and below
        dx, dy = x - ox, y - oy
        xi = dx * ch + dy * sh
        eta = dy * ch - dx * sh
        zeta = z - oz
        tl, ta = self.t_last[idx], self.tau_last[idx]
        first = np.isnan(tl)
        if _count(first):
            guess = np.where(first, ta, (ta + (t - np.where(first, 0.0, tl)) / self.tf).clip(
                0.0, 1.5))
        else:  # every run has a warm start (every call after a flight's first)
            guess = (ta + (t - tl) / self.tf).clip(0.0, 1.5)
        self.t_last[idx] = t
        tau, (xp, zp, vp, gam_p, gdot_p, c, s) = self.locate(xi, zeta, guess)
        self.tau_last[idx] = tau
        e = (zeta - zp) * c - (xi - xp) * s
        v_xi = vx * ch + vy * sh
        e_dot = vz * c - v_xi * s
        eta_dot = vy * ch - vx * sh
        T = self.tf * (1.0 - tau)
        V2 = vx * vx + vy * vy + vz * vz
        Te = np.where(T > self.t_floor, T, self.t_floor)
        cos_g = v_xi / np.sqrt(v_xi * v_xi + vz * vz)
        feed = V2 * gdot_p / vp + self.g * cos_g
        k1, k12 = self.k1, self.k12
        TT = Te * Te
        u_v = feed - (k1 * e + k12 * e_dot * Te) / TT
        u_h = -(k1 * eta + k12 * eta_dot * Te) / TT
        t_go = np.maximum(T, 0.0)
        if self.fallback is not None:  # off the plan: the fallback commands
            i = np.minimum((tau * self.last_f).astype(np.int64), self.last_i)
            deficit = self.energy - (V2 + self.two_g * zeta)
            # |e| > m or |η| > m as max(|e|, |η|) > m, fmax skipping a nan as `or` does
            off = (deficit > self.deficit_max[i]) | (
                np.fmax(np.abs(e), np.abs(eta)) > self.max_offset)
            if _count(off):
                k = off.nonzero()[0]
                fv, fh, ft = self.fallback(idx[k], t[k], (x[k], y[k], z[k], vx[k], vy[k], vz[k]))
                u_v, u_h, t_go = u_v.copy(), u_h.copy(), t_go.copy()
                u_v[k], u_h[k], t_go[k] = fv, fh, ft
        return u_v, u_h, t_go
