"""Many flights of one planned hop at once, vectorized over the runs.

A dispersion campaign flies the same planned hop (:class:`hopmission.guidance.laws.PlannedLaw`) from
hundreds of slightly different launch states. :func:`fly_batch` integrates them together:
the law, the right-hand side of eq. (1) and the Dormand–Prince 5(4) steps are numpy
operations over arrays with one element per run, so the interpreter's cost per step is shared
by the whole batch.

Every run keeps its *own* step size, step acceptance, law cache and event location; nothing in one
run's arithmetic depends on another run, so a run's result does not depend on the batch it is flown
in (a campaign gives the same numbers for any number of workers, and one run replayed alone equals
its row). The method is the one of :func:`hopmission.guidance.integrate.dopri45` (same tableau,
error norm, step-size controller, terminal event located by the secant method on exact
Dormand–Prince sub-steps), and the law is :class:`~hopmission.guidance.laws.PlannedLaw` term for
term, so a batched flight agrees with :func:`hopmission.guidance.flight.fly` to the integration
tolerance (tests: < 1e-6 m).

Where a run's state leaves the plan, :class:`~hopmission.guidance.laws.PlannedLaw` hands over to its
GENEX fallback (:class:`~hopmission.guidance.laws.GenexLaw`, minimum-effort time to go); the batch
does the same, evaluation by evaluation, with a vectorized GenexLaw (warm-started Newton on the
time-to-go quartic per run, the companion-matrix roots where it is lost). ``GenexLaw`` itself (both
time-to-go modes) is batched the same way. Any other law is flown run by run with
:func:`hopmission.guidance.flight.fly`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .flight import STALL_SPEED, Flight, fly
from .integrate import _A, _B, _BETA, _C, _E, _EXPO
from .laws import GenexLaw, PlannedLaw
from .thruster import attitude_correction, thruster_direction
from .time_to_go import effort_quartic, min_effort_time_to_go

__all__ = ["BatchFlight", "fly_batch", "LANDED", "TIMEOUT", "LEFT_TERRAIN", "BELOW_GROUND"]

LANDED, TIMEOUT, LEFT_TERRAIN, BELOW_GROUND = 0, 1, 2, 3
_STATUS_TEXT = {
    LANDED: "a termination event occurred",
    TIMEOUT: "no ground contact before t_max",
    LEFT_TERRAIN: "the flight left the terrain",
    BELOW_GROUND: "the hop starts below the ground",
}


@dataclass(frozen=True, eq=False)
class BatchFlight:
    """``N`` flights of one hop.

    Attributes
    ----------
    landing_time : ndarray, shape (N,)
        Time of ground contact (s); the last time reached for runs that did not land.
    landing_position, landing_velocity : ndarray, shape (N, 3)
        State at contact (m, m/s).
    control_effort, delta_v : ndarray, shape (N,)
        ``½∫|u|²dt`` (m²/s³) and ``∫|u|dt`` (m/s) of the delivered acceleration.
    max_lateral_accel : ndarray, shape (N,)
        Largest ``|u|`` at the accepted steps (m/s²).
    status : ndarray of int, shape (N,)
        :data:`LANDED`, :data:`TIMEOUT`, :data:`LEFT_TERRAIN` or :data:`BELOW_GROUND`.
    scalar : ndarray of bool, shape (N,)
        Runs flown one by one by :func:`hopmission.guidance.flight.fly` (a law that is neither
        ``PlannedLaw`` nor ``GenexLaw``).
    nfev : ndarray of int, shape (N,)
        Right-hand-side evaluations per run.
    flights : tuple of Flight or None
        With ``record=True``, every run's full :class:`~hopmission.guidance.flight.Flight`.
    """

    landing_time: np.ndarray
    landing_position: np.ndarray
    landing_velocity: np.ndarray
    control_effort: np.ndarray
    delta_v: np.ndarray
    max_lateral_accel: np.ndarray
    status: np.ndarray
    scalar: np.ndarray
    nfev: np.ndarray
    flights: tuple | None = None

    @property
    def landed(self):
        """Runs that met the ground (bool array)."""
        return self.status == LANDED

    def message(self, i):
        """One line on how run ``i`` ended."""
        return _STATUS_TEXT[int(self.status[i])]


class _Law:
    """:class:`PlannedLaw` over arrays of states (the same terms, vectorized)."""

    def __init__(self, law: PlannedLaw, n):
        p = law.plan
        a = np.array(law._vals)  # node values and h-scaled slopes: cubic Hermite
        da = np.array(law._ders)
        b, db = a[1:], da[1:]
        a, da = a[:-1], da[:-1]
        self.coef = np.stack([a, da, -3 * a + 3 * b - 2 * da - db, 2 * a - 2 * b + da + db],
                             axis=1)
        self.inv_h = 1.0 / law._h
        self.tau_ext = law._tau_ext
        self.nodes = law._nodes
        self.tf = law._tf
        self.end = law._end
        self.ox, self.oy, self.oz = law._ox, law._oy, law._oz
        self.ch, self.sh = law._ch, law._sh
        self.g = law._g
        self.k1, self.k12 = law._k1, law._k12
        self.t_floor = law.t_floor
        self.energy = law._energy
        self.vmin_ahead = np.array(law._vmin_ahead)
        self.max_offset = law._max_offset
        self.check = law.fallback is not None
        self.px, self.pz, self.ptau = p.x, p.z, p.tau
        # the scalar law's warm-start cache, one per run
        self.tau_last = np.zeros(n)
        self.t_last = np.full(n, np.nan)

    def planned(self, tau):
        """Planned x, z, V, γ, γ̇ at normalised times ``tau`` (arrays), shape (5, n)."""
        i = np.minimum((np.minimum(tau, 1.0) * self.inv_h).astype(np.int64), self.nodes - 2)
        u = (tau * self.inv_h - i)[:, None]
        P = self.coef[i]  # (n, 4, 5): cubic in u per column
        out = P[:, 0] + u * (P[:, 1] + u * (P[:, 2] + u * P[:, 3]))
        ext = tau >= self.tau_ext  # straight on; before it, the last cubic extrapolated
        if ext.any():
            x1, z1, V1, c1, s1, g1 = self.end
            s = (tau[ext] - 1.0) * self.tf * V1
            out[ext] = np.stack(
                [x1 + s * c1, z1 + s * s1, np.full(s.size, V1), np.full(s.size, g1),
                 np.zeros(s.size)], axis=1)
        return out.T

    def locate(self, xi, zeta, tau):
        """Newton on the along-path error, as :meth:`PlannedLaw.locate`, per element.

        The working set shrinks as elements converge; every element follows its own
        iterates (the same as alone).
        """
        tau = tau.copy()
        n = tau.size
        done = np.zeros(n, dtype=bool)
        state = np.empty((5, n))
        tf = self.tf
        for attempt in range(2):
            ids = np.flatnonzero(~done)
            if ids.size == n:
                ta, xa, za = tau, xi, zeta
            else:
                ta, xa, za = tau[ids], xi[ids], zeta[ids]
            for _ in range(12):
                if ids.size == 0:
                    break
                st = self.planned(ta)
                x, z, vp, gam, gdot = st
                c, s = np.cos(gam), np.sin(gam)
                dx, dz = xa - x, za - z
                f = dx * c + dz * s
                df = tf * (-vp + (dz * c - dx * s) * gdot)
                ok = df < -1e-9
                if ok.all():
                    step = f / df
                else:
                    step = np.where(ok, f / np.where(ok, df, -1.0), 0.0)
                small = np.abs(step) < 1e-9
                conv = ok & small
                if conv.any():
                    k = ids[conv]
                    done[k] = True
                    tau[k] = ta[conv]
                    state[:, k] = st[:, conv]
                upd = ok & ~small
                tn = np.maximum(ta - step, 0.0)
                if upd.all():
                    ta = tn
                else:
                    stop = ~ok  # Newton stalls here: keep the iterate for the restart
                    tau[ids[stop]] = ta[stop]
                    ta, xa, za, ids = tn[upd], xa[upd], za[upd], ids[upd]
            if ids.size:
                tau[ids] = ta  # not converged in 12 iterations
            if attempt == 0:
                rest = np.flatnonzero(~done)
                if rest.size:
                    d2 = (self.px[None, :] - xi[rest, None]) ** 2 + (
                        self.pz[None, :] - zeta[rest, None]) ** 2
                    tau[rest] = self.ptau[np.argmin(d2, axis=1)]
        rest = np.flatnonzero(~done)
        if rest.size:
            state[:, rest] = self.planned(tau[rest])
        return tau, state

    def __call__(self, idx, t, x, y, z, vx, vy, vz):
        """``(u_v, u_h, t_go, off_plan)`` for runs ``idx`` at their states."""
        ch, sh = self.ch, self.sh
        dx, dy = x - self.ox, y - self.oy
        xi = dx * ch + dy * sh
        eta = -dx * sh + dy * ch
        zeta = z - self.oz
        tl, ta = self.t_last[idx], self.tau_last[idx]
        first = np.isnan(tl)
        guess = np.where(first, ta, np.clip(ta + (t - np.where(first, 0.0, tl)) / self.tf,
                                            0.0, 1.5))
        self.t_last[idx] = t
        tau, (xp, zp, vp, gam_p, gdot_p) = self.locate(xi, zeta, guess)
        self.tau_last[idx] = tau
        c, s = np.cos(gam_p), np.sin(gam_p)
        e = -(xi - xp) * s + (zeta - zp) * c
        v_xi = vx * ch + vy * sh
        e_dot = -v_xi * s + vz * c
        eta_dot = -vx * sh + vy * ch
        T = self.tf * (1.0 - tau)
        V2 = vx * vx + vy * vy + vz * vz
        if self.check:
            i = np.minimum((tau * (self.nodes - 1)).astype(np.int64), self.nodes - 1)
            deficit = self.energy - (V2 + 2.0 * self.g * zeta)
            off = (deficit > 0.75 * self.vmin_ahead[i]) | (np.abs(e) > self.max_offset) | (
                np.abs(eta) > self.max_offset)
        else:
            off = np.zeros(t.size, dtype=bool)
        Te = np.where(T > self.t_floor, T, self.t_floor)
        cos_g = v_xi / np.sqrt(v_xi * v_xi + vz * vz)
        feed = V2 * gdot_p / vp + self.g * cos_g
        k1, k12 = self.k1, self.k12
        u_v = feed - (k1 * e + k12 * e_dot * Te) / (Te * Te)
        u_h = -(k1 * eta + k12 * eta_dot * Te) / (Te * Te)
        return u_v, u_h, np.maximum(T, 0.0), off


class _Genex:
    """:class:`GenexLaw` over arrays of states (the same terms, vectorized, per-run cache)."""

    def __init__(self, law: GenexLaw, n):
        self.mode = law.time_to_go
        self.aim = tuple(float(a) for a in law.aim)
        self.dir = tuple(float(a) for a in law._dir_f)
        self.g = law.g
        self.gc = law.g if law.gravity_compensation else 0.0
        self.n = law.n
        self.k1, self.k2 = law._k1, law._k2
        self.t_floor = law.t_floor
        self.lx, self.ly = law._lx, law._ly
        self.T = np.full(n, np.nan)  # the warm start of the time to go, one per run

    def time_to_go(self, idx, x, y, z, vx, vy, vz):
        ax, ay, az = self.aim
        dx, dy, dz = ax - x, ay - y, az - z
        V2 = vx * vx + vy * vy + vz * vz
        if self.mode == "range":
            return np.sqrt((dx * dx + dy * dy + dz * dz) / V2)
        Vf = np.sqrt(np.maximum(V2 - 2.0 * self.g * dz, 0.0))
        fx, fy, fz = self.dir
        wx, wy, wz = Vf * fx - vx, Vf * fy - vy, Vf * fz - vz
        p0, p1, p2, _, p4 = effort_quartic((dx, dy, dz), (vx, vy, vz), (wx, wy, wz), self.gc,
                                           self.n)
        # Newton from the last time to go, per run (as guidance.time_to_go.min_effort_root)
        T = self.T[idx].copy()
        ok = np.isfinite(T)
        act = np.flatnonzero(ok)
        res = np.full(T.size, np.nan)
        for _ in range(8):
            if act.size == 0:
                break
            Ta = T[act]
            a0, a1, a2, a4 = p0[act], p1[act], p2[act], p4[act]
            q = ((a4 * Ta * Ta - a2) * Ta - 2 * a1) * Ta - 3 * a0
            dq = (4 * a4 * Ta * Ta - 2 * a2) * Ta - 2 * a1
            good = dq > 0.0
            step = np.where(good, q / np.where(good, dq, 1.0), 0.0)
            Tn = Ta - step
            good &= Tn > 0.0
            T[act] = Tn
            conv = good & (np.abs(step) <= 1e-12 * Tn)
            res[act[conv]] = Tn[conv]
            act = act[good & ~conv]
        lost = np.flatnonzero(np.isnan(res))
        if lost.size:  # first call, or lost the root: solve the quartic outright
            r = np.stack([x[lost], y[lost], z[lost]], axis=1)
            v = np.stack([vx[lost], vy[lost], vz[lost]], axis=1)
            vf = Vf[lost, None] * np.array(self.dir)
            res[lost] = min_effort_time_to_go(r, v, np.array(self.aim), vf, self.gc, self.n)
        self.T[idx] = res
        return res

    def __call__(self, idx, t, x, y, z, vx, vy, vz):
        """``(u_v, u_h, t_go)`` for runs ``idx`` at their states."""
        ax, ay, az = self.aim
        T = self.time_to_go(idx, x, y, z, vx, vy, vz)
        Te = np.where(T > self.t_floor, T, self.t_floor)
        V2 = vx * vx + vy * vy + vz * vz
        Vf = np.sqrt(np.maximum(V2 - 2.0 * self.g * (az - z), 0.0))
        fx, fy, fz = self.dir
        gc = self.gc
        c1, c2 = self.k1 / (Te * Te), self.k2 / Te
        ux = c1 * (ax - x - vx * Te) + c2 * (Vf * fx - vx)
        uy = c1 * (ay - y - vy * Te) + c2 * (Vf * fy - vy)
        uz = c1 * (az - z - vz * Te + 0.5 * gc * Te * Te) + c2 * (Vf * fz - vz + gc * Te)
        nx, ny, nz, hx, hy, hz = _frame(vx, vy, vz, self.lx, self.ly)
        return ux * nx + uy * ny + uz * nz, ux * hx + uy * hy + uz * hz, T


def _frame(vx, vy, vz, lx, ly):
    """:func:`hopmission.guidance.frames.hop_frame_scalar` on arrays: ``n̂_v`` and ``n̂_h``."""
    nx, ny, nz = -vz * ly, vz * lx, vx * ly - vy * lx
    m = np.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / m, ny / m, nz / m
    V = np.sqrt(vx * vx + vy * vy + vz * vz)
    tx, ty, tz = vx / V, vy / V, vz / V
    return nx, ny, nz, ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx


class _Rhs:
    """Eq. (1) with the batched law, saturation, stall fade and thrust scale."""

    def __init__(self, law, g, heading, a_max, scale, fallback=None):
        self.law = law
        self.fallback = fallback  # _Genex flown where a _Law leaves the plan
        self.g = float(g)
        self.lx, self.ly = -math.sin(heading), math.cos(heading)
        self.a_max = a_max
        self.scale = scale

    def applied(self, idx, t, Y):
        x, y, z, vx, vy, vz = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3], Y[:, 4], Y[:, 5]
        if isinstance(self.law, _Genex):
            u_v, u_h, t_go = self.law(idx, t, x, y, z, vx, vy, vz)
        else:
            # off the plan (only tested when the law has its fallback), the fallback commands,
            # evaluation by evaluation as the scalar law does
            u_v, u_h, t_go, off = self.law(idx, t, x, y, z, vx, vy, vz)
            if off.any():
                k = np.flatnonzero(off)
                fv, fh, ft = self.fallback(idx[k], t[k], x[k], y[k], z[k], vx[k], vy[k], vz[k])
                u_v, u_h, t_go = u_v.copy(), u_h.copy(), t_go.copy()
                u_v[k], u_h[k], t_go[k] = fv, fh, ft
        V = np.sqrt(vx * vx + vy * vy + vz * vz)
        fade = np.where(V < STALL_SPEED, V / STALL_SPEED, 1.0)
        u_v, u_h = u_v * fade, u_h * fade
        if self.a_max is not None:
            m = np.hypot(u_v, u_h)
            k = np.where(m > self.a_max, self.a_max / np.where(m > 0.0, m, 1.0), 1.0)
            u_v, u_h = u_v * k, u_h * k
        sc = self.scale[idx]
        return u_v * sc, u_h * sc, t_go

    def __call__(self, idx, t, Y):
        u_v, u_h, _ = self.applied(idx, t, Y)
        vx, vy, vz = Y[:, 3], Y[:, 4], Y[:, 5]
        nx, ny, nz, hx, hy, hz = _frame(vx, vy, vz, self.lx, self.ly)
        uu = u_v * u_v + u_h * u_h
        return np.stack([vx, vy, vz, u_v * nx + u_h * hx, u_v * ny + u_h * hy,
                         u_v * nz + u_h * hz - self.g, 0.5 * uu, np.sqrt(uu)], axis=1)


def _dp_step(fun, idx, t, Y, F, h):
    """One Dormand–Prince step per row, with its own ``h``: (Y_new, F_new, err)."""
    hc = h[:, None]
    k1 = F
    k2 = fun(idx, t + _C[1] * h, Y + hc * (_A[1][0] * k1))
    a = _A[2]
    k3 = fun(idx, t + _C[2] * h, Y + hc * (a[0] * k1 + a[1] * k2))
    a = _A[3]
    k4 = fun(idx, t + _C[3] * h, Y + hc * (a[0] * k1 + a[1] * k2 + a[2] * k3))
    a = _A[4]
    k5 = fun(idx, t + _C[4] * h, Y + hc * (a[0] * k1 + a[1] * k2 + a[2] * k3 + a[3] * k4))
    a = _A[5]
    k6 = fun(idx, t + h, Y + hc * (a[0] * k1 + a[1] * k2 + a[2] * k3 + a[3] * k4 + a[4] * k5))
    b = _B
    Yn = Y + hc * (b[0] * k1 + b[2] * k3 + b[3] * k4 + b[4] * k5 + b[5] * k6)
    k7 = fun(idx, t + h, Yn)
    e = _E
    err = hc * (e[0] * k1 + e[2] * k3 + e[3] * k4 + e[4] * k5 + e[5] * k6 + e[6] * k7)
    return Yn, k7, err


def _hermite(t0, y0, f0, t1, y1, f1, t):
    h = (t1 - t0)[:, None]
    s = ((t - t0) / (t1 - t0))[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * f0
            + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * h * f1)


def _locate(fun, height, idx, t0, y0, f0, t1, y1, f1, g0, g1):
    """Contact time in each bracketing step, per row (as :func:`integrate._locate`)."""
    def event(Y):
        return Y[:, 2] - height(Y[:, 0], Y[:, 1])

    # 1. regula falsi (Illinois) on the cubic Hermite interpolant for a first estimate; every
    # row stops on its own test, so a row's result does not depend on the others
    a, b, ga, gb = t0.copy(), t1.copy(), g0.copy(), g1.copy()
    tr = a + (b - a) * ga / (ga - gb)
    act = np.flatnonzero(g1 != 0.0)
    for _ in range(40):
        if act.size == 0:
            break
        t_a = tr[act]
        gr = event(_hermite(t0[act], y0[act], f0[act], t1[act], y1[act], f1[act], t_a))
        gr = np.where(np.isfinite(gr), gr, 0.0)
        left = gr > 0.0
        aa, bb, gaa, gbb = a[act], b[act], ga[act], gb[act]
        aa, gaa, gbb = np.where(left, t_a, aa), np.where(left, gr, gaa), np.where(
            left, 0.5 * gbb, gbb)
        bb, gbb, gaa = np.where(left, bb, t_a), np.where(left, gbb, gr), np.where(
            left, gaa, 0.5 * gaa)
        a[act], b[act], ga[act], gb[act] = aa, bb, gaa, gbb
        stop = (bb - aa <= 1e-14 * np.maximum(1.0, np.abs(bb))) | (gr == 0.0)
        tn = aa + (bb - aa) * gaa / (gaa - gbb)
        tr[act] = np.where(stop, t_a, np.where((aa < tn) & (tn < bb), tn, 0.5 * (aa + bb)))
        act = act[~stop]
    tr = np.where(g1 == 0.0, t1, tr)
    # 2. secant on exact Dormand–Prince sub-steps from the step start, bracketed by [a, b]
    a, ga, b, gb = t0.copy(), g0.copy(), t1.copy(), g1.copy()
    ye, fe = y1.copy(), f1.copy()
    ge = np.zeros(t0.size)
    todo = np.flatnonzero(g1 != 0.0)
    nfev = np.zeros(t0.size, dtype=np.int64)
    for it in range(31):
        if todo.size == 0:
            break
        if it > 0:
            gt = ge[todo]
            pos = gt > 0.0
            a[todo] = np.where(pos, tr[todo], a[todo])
            ga[todo] = np.where(pos, gt, ga[todo])
            b[todo] = np.where(pos, b[todo], tr[todo])
            gb[todo] = np.where(pos, gb[todo], gt)
            aa, bb, gaa, gbb = a[todo], b[todo], ga[todo], gb[todo]
            tn = aa + (bb - aa) * gaa / (gaa - gbb)
            tr[todo] = np.where((aa < tn) & (tn < bb), tn, 0.5 * (aa + bb))
        hh = tr[todo] - t0[todo]
        yy, ff, _ = _dp_step(fun, idx[todo], t0[todo], y0[todo], f0[todo], hh)
        ye[todo], fe[todo] = yy, ff
        nfev[todo] += 6
        ge[todo] = event(yy)
        scale = 1.0 + np.max(np.abs(yy[:, :3]), axis=1)
        fin = (np.abs(ge[todo]) <= 1e-12 * scale) | (
            b[todo] - a[todo] <= 1e-15 * np.maximum(1.0, np.abs(b[todo])))
        todo = todo[~fin]
    return tr, ye, fe, nfev


def fly_batch(
    law,
    r0,
    v0,
    g,
    height,
    *,
    ground=None,
    thrust_scale=None,
    t0=0.0,
    t_max=None,
    max_lateral_accel=None,
    thruster_elevation=None,
    rtol=1e-6,
    atol=1e-6,
    max_step=0.2,
    record=False,
):
    """Fly ``N`` launches of one hop to ground contact, vectorized over the runs.

    Parameters
    ----------
    law : PlannedLaw or GenexLaw
        The hop's law (the same object for every run; its caches are not used). Another
        law is flown run by run by :func:`hopmission.guidance.flight.fly`.
    r0, v0 : array_like, shape (N, 3)
        Launch positions (m) and velocities (m/s).
    g : float
        Gravity (m/s²).
    height : callable
        ``height(x, y)`` on arrays (m), ``nan`` outside the terrain
        (:meth:`hopmission.planner.terrain.Terrain.height`).
    ground : callable, optional
        The scalar ``ground(x, y)`` for runs flown by :func:`hopmission.guidance.flight.fly`;
        default ``height`` on one point.
    thrust_scale : array_like, shape (N,), optional
        Delivered / commanded acceleration per run, ``> 0`` (default 1).
    t0, t_max, max_lateral_accel, thruster_elevation, rtol, atol, max_step
        As :func:`hopmission.guidance.flight.fly`.
    record : bool, optional
        Also return every run's :class:`~hopmission.guidance.flight.Flight` (histories).

    Returns
    -------
    BatchFlight
    """
    r0 = np.atleast_2d(np.asarray(r0, dtype=float))
    v0 = np.atleast_2d(np.asarray(v0, dtype=float))
    N = r0.shape[0]
    if r0.shape != (N, 3) or v0.shape != (N, 3):
        raise ValueError(f"r0 and v0 must have shape (N, 3), got {r0.shape} and {v0.shape}")
    if not (np.all(np.isfinite(r0)) and np.all(np.isfinite(v0))):
        raise ValueError("launch positions r0 and velocities v0 must be finite")
    if np.any(np.linalg.norm(v0, axis=1) <= 0.0):
        raise ValueError("launch velocities v0 must be nonzero")
    scale = np.ones(N) if thrust_scale is None else np.broadcast_to(
        np.asarray(thrust_scale, dtype=float), (N,)).copy()
    if not np.all(np.isfinite(scale) & (scale > 0.0)):
        raise ValueError("thrust_scale must be finite and > 0")
    if ground is None:
        def ground(x, y):
            return float(height(np.array([x]), np.array([y]))[0])
    a_max = None if max_lateral_accel is None else float(max_lateral_accel)
    plan = getattr(law, "plan", None)
    if t_max is None:
        t_max = max(60.0, 20.0 * plan.t_f) if plan is not None else 60.0
    t_end = float(t0) + float(t_max)

    status = np.full(N, TIMEOUT, dtype=np.int64)
    scalar = np.zeros(N, dtype=bool)
    out_t = np.full(N, float(t0))
    out_y = np.zeros((N, 8))
    out_y[:, :3], out_y[:, 3:6] = r0, v0
    umax = np.zeros(N)
    nfev = np.zeros(N, dtype=np.int64)
    hist = [] if record else None

    if isinstance(law, (PlannedLaw, GenexLaw)):
        if isinstance(law, PlannedLaw):
            blaw = _Law(law, N)
            fb = None if law.fallback is None else _Genex(law.fallback, N)
        else:
            blaw, fb = _Genex(law, N), None
        fun = _Rhs(blaw, g, float(law.heading), a_max, scale, fb)
        idx = np.arange(N)
        t = np.full(N, float(t0))
        Y = out_y.copy()
        g_prev = Y[:, 2] - height(Y[:, 0], Y[:, 1])
        below = ~(g_prev >= -1e-9)
        status[below] = BELOW_GROUND
        live = ~below
        F = np.zeros((N, 8))
        if live.any():
            F[live] = fun(idx[live], t[live], Y[live])
        nfev[live] += 1
        # Hairer's estimate of the initial step, per run
        n = 8
        sc = atol + rtol * np.abs(Y)
        d0 = np.sqrt(np.sum((Y / sc) ** 2, axis=1) / n)
        d1 = np.sqrt(np.sum((F / sc) ** 2, axis=1) / n)
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.where(d1 > 0, d1, 1.0))
        F1 = np.zeros((N, 8))
        if live.any():
            F1[live] = fun(idx[live], t[live] + h0[live], Y[live] + h0[live, None] * F[live])
        nfev[live] += 1
        d2 = np.sqrt(np.sum(((F1 - F) / sc) ** 2, axis=1) / n) / h0
        dm = np.maximum(d1, d2)
        h1 = np.where(dm <= 1e-15, np.maximum(1e-6, h0 * 1e-3),
                      (0.01 / np.where(dm > 0, dm, 1.0)) ** 0.2)
        h = np.minimum(np.minimum(100 * h0, h1), max_step)
        h = np.minimum(h, t_end - t)
        if record:
            hist.append((idx[live], t[live].copy(), Y[live].copy()))
            _, u0v, u0h = _record_commands(fun, idx[live], t[live], Y[live])
            umax[live] = np.hypot(u0v, u0h)
        act = idx[live]
        stopped = np.zeros(N, dtype=bool)
        err_old = np.full(N, 1e-4)  # PI step-size control, as hopmission.guidance.integrate
        rejected = np.zeros(N, dtype=bool)
        brackets = []
        while act.size:
            ha = np.minimum(h[act], t_end - t[act])
            Yn, Fn, err = _dp_step(fun, act, t[act], Y[act], F[act], ha)
            nfev[act] += 6
            en = np.sqrt(np.sum((err / (atol + rtol * np.maximum(np.abs(Y[act]), np.abs(Yn))))
                                ** 2, axis=1) / n)
            acc = en <= 1.0
            # rejected steps: shrink
            rj = ~acc
            if rj.any():
                hr = ha[rj] * np.maximum(0.2, 0.9 * en[rj] ** -_EXPO)
                h[act[rj]] = hr
                rejected[act[rj]] = True
                tiny = hr < 1e-14 * np.maximum(1.0, np.abs(t[act[rj]]))
                stopped[act[rj][tiny]] = True  # status stays TIMEOUT
                out_t[act[rj][tiny]], out_y[act[rj][tiny]] = t[act[rj][tiny]], Y[act[rj][tiny]]
            ok = acc
            ia = act[ok]
            if ia.size:
                tn = t[ia] + ha[ok]
                Ya, Fa = Yn[ok], Fn[ok]
                gn = Ya[:, 2] - height(Ya[:, 0], Ya[:, 1])
                cross = (g_prev[ia] > 0.0) & (gn <= 0.0)
                gone = np.isnan(gn)
                if cross.any():
                    c = np.flatnonzero(cross)
                    brackets.append((ia[c], t[ia[c]], Y[ia[c]], F[ia[c]], tn[c], Ya[c], Fa[c],
                                     g_prev[ia[c]], gn[c]))
                    status[ia[c]] = LANDED
                if gone.any():
                    k = np.flatnonzero(gone)
                    status[ia[k]] = LEFT_TERRAIN
                    out_t[ia[k]], out_y[ia[k]] = tn[k], Ya[k]
                adv = ~cross & ~gone
                ib = ia[adv]
                t[ib], Y[ib], F[ib], g_prev[ib] = tn[adv], Ya[adv], Fa[adv], gn[adv]
                e_ok = en[ok][adv]
                fac = np.where(e_ok == 0.0, 5.0, np.minimum(5.0, np.maximum(
                    0.2, 0.9 * np.where(e_ok > 0, e_ok, 1.0) ** -_EXPO * err_old[ib] ** _BETA)))
                fac = np.where(rejected[ib], np.minimum(fac, 1.0), fac)
                err_old[ib] = np.maximum(e_ok, 1e-4)
                rejected[ib] = False
                h[ib] = np.minimum(ha[ok][adv] * fac, max_step)
                if record and ib.size:
                    hist.append((ib, tn[adv].copy(), Ya[adv].copy()))
                    _, uv, uh = _record_commands(fun, ib, tn[adv], Ya[adv])
                    umax[ib] = np.maximum(umax[ib], np.hypot(uv, uh))
                done = t[ib] >= t_end
                if done.any():
                    status[ib[done]] = TIMEOUT
                    out_t[ib[done]], out_y[ib[done]] = t[ib[done]], Y[ib[done]]
                still = ib[~done]
            else:
                still = ia[:0]
            keep = act[~acc & ~stopped[act]]
            act = np.sort(np.concatenate([keep, still]))
        # locate the contact of every landed run
        if brackets:
            cat = [np.concatenate([b[k] for b in brackets]) for k in range(9)]
            bi = cat[0]
            te, ye, fe, k = _locate(fun, height, *cat)
            out_t[bi], out_y[bi] = te, ye
            nfev[bi] += k
            if record:
                hist.append((bi, te, ye))
                _, uv, uh = _record_commands(fun, bi, te, ye)
                umax[bi] = np.maximum(umax[bi], np.hypot(uv, uh))
    else:
        scalar[:] = True

    flights = [None] * N if record else None
    for i in np.flatnonzero(scalar).tolist():
        f = fly(law, r0[i], v0[i], g, ground, t0=t0, t_max=t_max, max_lateral_accel=a_max,
                thruster_elevation=thruster_elevation, rtol=rtol, atol=atol, max_step=max_step,
                thrust_scale=float(scale[i]))
        out_t[i] = f.landing_time
        out_y[i, :3], out_y[i, 3:6] = f.landing_position, f.landing_velocity
        out_y[i, 6], out_y[i, 7] = f.control_effort, f.delta_v
        status[i] = LANDED if f.landed else (
            LEFT_TERRAIN if not np.isfinite(ground(*f.r[-1, :2])) else TIMEOUT)
        umax[i] = f.max_lateral_accel
        nfev[i] = f.nfev
        if record:
            flights[i] = f
    if record:
        for i in range(N):
            if flights[i] is None:
                flights[i] = _flight_of(i, hist, fun, law, status[i], nfev[i],
                                        thruster_elevation)
                umax[i] = flights[i].max_lateral_accel  # the same samples, one number
    return BatchFlight(
        landing_time=out_t,
        landing_position=out_y[:, :3].copy(),
        landing_velocity=out_y[:, 3:6].copy(),
        control_effort=np.maximum(out_y[:, 6], 0.0),
        delta_v=out_y[:, 7].copy(),
        max_lateral_accel=umax,
        status=status,
        scalar=scalar,
        nfev=nfev,
        flights=None if flights is None else tuple(flights),
    )


def _record_commands(fun, idx, t, Y):
    """Delivered ``(t_go, u_v, u_h)`` at recorded states (the law's cache is kept)."""
    saved = _caches(fun, idx)
    u_v, u_h, t_go = fun.applied(idx, t, Y)
    _restore(fun, idx, saved)
    return t_go, u_v, u_h


def _laws(fun):
    return [x for x in (fun.law, fun.fallback) if x is not None]


def _caches(fun, idx):
    out = []
    for lw in _laws(fun):
        out += [lw.T[idx].copy()] if isinstance(lw, _Genex) else [
            lw.t_last[idx].copy(), lw.tau_last[idx].copy()]
    return out


def _restore(fun, idx, saved):
    k = 0
    for lw in _laws(fun):
        if isinstance(lw, _Genex):
            lw.T[idx] = saved[k]
            k += 1
        else:
            lw.t_last[idx], lw.tau_last[idx] = saved[k], saved[k + 1]
            k += 2


def _reset(fun, i):
    for lw in _laws(fun):
        if isinstance(lw, _Genex):
            lw.T[i] = np.nan
        else:
            lw.t_last[i], lw.tau_last[i] = np.nan, 0.0


def _flight_of(i, hist, fun, law, status, nfev, thruster_elevation):
    """The :class:`Flight` of batched run ``i`` from the recorded steps."""
    ts, ys = [], []
    for idx, t, Y in hist:
        k = np.flatnonzero(idx == i)
        if k.size:
            ts.append(t[k])
            ys.append(Y[k])
    t = np.concatenate(ts)
    Y = np.concatenate(ys)
    order = np.argsort(t, kind="stable")
    t, Y = t[order], Y[order]
    ii = np.array([i])
    saved = _caches(fun, ii)
    # re-evaluated from fresh caches: the scalar flight records the command of each state's
    # FSAL evaluation, with the warm start of the integration (the same root, to Newton's
    # 1e-9 tolerance)
    _reset(fun, i)
    cmds = [fun.applied(ii, t[j:j + 1], Y[j:j + 1]) for j in range(t.size)]
    _restore(fun, ii, saved)
    u_v = np.array([c[0][0] for c in cmds])
    u_h = np.array([c[1][0] for c in cmds])
    t_go = np.array([c[2][0] for c in cmds])
    r, v = Y[:, :3].copy(), Y[:, 3:6].copy()
    vh = np.hypot(v[:, 0], v[:, 1])
    gamma = np.arctan2(v[:, 2], vh)
    heading = float(law.heading)
    psi = np.where(vh > 1e-9 * np.abs(v[:, 2]), np.arctan2(v[:, 1], v[:, 0]), heading)
    theta_d = thruster_direction(gamma, u_v)
    lo, hi = thruster_elevation if thruster_elevation is not None else (None, None)
    return Flight(
        t=t, r=r, v=v, gamma=gamma, psi=psi, u_v=u_v, u_h=u_h, theta_d=theta_d,
        alpha=attitude_correction(theta_d, lo, hi), t_go=t_go,
        aim=np.asarray(law.aim, dtype=float), gamma_f_cmd=float(law.gamma_f),
        landing_time=float(t[-1]), landing_position=Y[-1, :3].copy(),
        landing_velocity=Y[-1, 3:6].copy(), control_effort=max(float(Y[-1, 6]), 0.0),
        delta_v=float(Y[-1, 7]), landed=bool(status == LANDED),
        message=_STATUS_TEXT[int(status)], nfev=int(nfev),
    )
