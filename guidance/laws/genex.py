"""The GENEX laws: the paper's command toward the aim with a time-to-go estimator.

:class:`GenexLaw` flies the GENEX command of section 3.1 toward the aim point with the desired
final velocity along ``(γ_f, ψ)`` of the magnitude energy conservation gives at the aim, gravity
absorbed in the zero-effort errors (:func:`hopmission.guidance.genex.genex_components`), projected
on the velocity normals of :func:`hopmission.guidance.frames.hop_frame`, with the time to go from
:func:`hopmission.guidance.time_to_go.range_over_speed` (``guidance.time_to_go: range``) or
:func:`hopmission.guidance.time_to_go.min_effort_time_to_go` (``min_effort``, tracked by
Newton's method from the last call's root). It is also the planned law's fallback.

Terminal rules (``T_floor``, default 0.05 s):

* the time to go in the gains ``K₁/T²``, ``K₂/T`` is ``max(T, T_floor)``, while the zero-effort
  errors are still predicted over ``T`` itself (predicting them over the floor asks the robot to
  arrive ``T_floor - T`` later than it will: at tens of m/s a metre past the aim, which the
  lateral thrust can only answer by turning the robot round);
* once the aim is within ``|V| T_floor`` of the robot (less than ``T_floor`` away in a straight
  line at its speed) the law coasts (commands zero). By then the command has converged to
  millimetres of zero-effort miss, and what is left is the impact-angle error, which the gains
  ``K₂/T`` would turn into a turn of thousands of m/s² in the last milliseconds; and the
  minimum-effort root can vanish there (it merges with a maximum of the predicted effort as
  the robot passes the aim), leaving only a far root of seconds that would send the robot
  round again.

The scalar form (:meth:`GenexLaw.evaluate`) and the batched form (:class:`BatchedGenexLaw`, one
element per run) are the same arithmetic, side by side.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..frames import direction, hop_frame_scalar
from ..genex import gains, genex_components
from ..time_to_go import (
    effort_quartic,
    min_effort_root,
    min_effort_root_batch,
    min_effort_time_to_go,
)
from .base import BatchedLaw, Law, LawSettings, moved_heading

__all__ = ["GenexLaw", "BatchedGenexLaw", "prepare_min_effort", "prepare_range"]

_T_MIN = 1e-9
"""Smallest time to go in the zero-effort errors (s): the range estimate is 0 at the aim."""
_GENEX = LawSettings(time_to_go="min_effort")
"""The default settings of :class:`GenexLaw`."""


def _prepare(time_to_go):
    def prepare(hop, g, *, speed=None, settings=None, thruster=None, plan=None):
        start, aim = hop.start, hop.aim
        psi = math.atan2(aim[1] - start[1], aim[0] - start[0])
        settings = LawSettings() if settings is None else settings
        return GenexLaw(aim, hop.gamma_f, psi, g,
                        dataclasses.replace(settings, time_to_go=time_to_go))

    prepare.__doc__ = (f"GENEX toward the aim, heading start → aim, {time_to_go} time to go "
                       "(no pre-launch plan: ``speed``, ``thruster`` and ``plan`` are not "
                       "used).")
    return prepare


prepare_min_effort = _prepare("min_effort")
prepare_range = _prepare("range")


class GenexLaw(Law):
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
    settings : LawSettings, optional
        ``time_to_go``, the estimator of the time to go, ``"min_effort"`` (default) or
        ``"range"``; ``order``, the GENEX order ``n``; ``gravity_compensation``, absorb gravity
        in the zero-effort errors (default; ``False`` is the paper's gravity-free form);
        ``t_floor``, the terminal floor on the time to go (s; default 0.05 s).
    """

    def __init__(self, aim, gamma_f, heading, g, settings=None):
        settings = _GENEX if settings is None else settings
        time_to_go, n = settings.time_to_go, settings.order
        t_floor = 0.05 if settings.t_floor is None else settings.t_floor
        gravity_compensation = settings.gravity_compensation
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
        self._gc = self.g if self.gravity_compensation else 0.0
        self._lx, self._ly = -math.sin(self.heading), math.cos(self.heading)
        self.reset()

    def reset(self):
        """Forget the warm start of the time to go (called at the start of a flight)."""
        self._T = None

    def batched(self, n, moves=None):
        """This law over ``n`` runs (:class:`BatchedGenexLaw`), each moved by ``moves``."""
        return BatchedGenexLaw(self, n, moves)

    def moved(self, rotation, shift):
        """This law turned by ``rotation`` (rad) about the vertical through its aim, then
        shifted by ``shift`` (m): aim and heading moved (:class:`~.base.Moves`)."""
        return GenexLaw(self.aim + np.asarray(shift, float), self.gamma_f,
                        moved_heading(self.heading, rotation), self.g, self.settings)

    @property
    def settings(self):
        """The law's :class:`~hopmission.guidance.laws.base.LawSettings`."""
        return LawSettings(self.time_to_go, self.n, self.t_floor, self.gravity_compensation)

    def final_velocity(self, r, v):
        """Desired final velocity: along ``(γ_f, ψ)``, speed from energy at the aim (m/s)."""
        r, v = np.asarray(r, float), np.asarray(v, float)
        V2 = np.einsum("...i,...i->...", v, v) - 2.0 * self.g * (self.aim[2] - r[..., 2])
        return np.sqrt(np.maximum(V2, 0.0))[..., None] * self._dir_f

    def time_to_go_at(self, r, v):
        """The estimator's time to go at one state (s); scalar, warm-started."""
        (x, y, z), (vx, vy, vz) = r, v
        return self._time_to_go(x, y, z, vx, vy, vz)

    def _time_to_go(self, x, y, z, vx, vy, vz):
        ax, ay, az = self._aim
        dx, dy, dz = ax - x, ay - y, az - z
        V2 = vx * vx + vy * vy + vz * vz
        if self.time_to_go == "range":
            return math.sqrt((dx * dx + dy * dy + dz * dz) / V2)
        Vf = math.sqrt(max(V2 - 2.0 * self.g * dz, 0.0))
        fx, fy, fz = self._dir
        g = self._gc
        p = effort_quartic(
            (dx, dy, dz), (vx, vy, vz), (Vf * fx - vx, Vf * fy - vy, Vf * fz - vz), g, self.n
        )
        T = None if self._T is None else min_effort_root(p, self._T)
        if T is None:  # first call, or lost the root: solve the quartic outright
            T = float(min_effort_time_to_go((x, y, z), (vx, vy, vz), self._aim,
                                            (Vf * fx, Vf * fy, Vf * fz), g, self.n))
        self._T = T
        return T

    def evaluate(self, t, state):
        """The command at time ``t`` (s) and state ``(x, y, z, vx, vy, vz)`` (m, m/s) on plain
        floats: ``(u_v, u_h, t_go)`` (m/s², m/s², s)."""
        x, y, z, vx, vy, vz = state
        ax, ay, az = self._aim
        T = self._time_to_go(x, y, z, vx, vy, vz)
        k1, k2 = self._k1, self._k2
        if T < self.t_floor:  # the gains at the floor, the zero-effort errors at T itself
            Tp = T if T > _T_MIN else _T_MIN
            k1, k2 = k1 * (Tp / self.t_floor) ** 2, k2 * (Tp / self.t_floor)
        else:
            Tp = T
        V2 = vx * vx + vy * vy + vz * vz
        Vf = math.sqrt(max(V2 - 2.0 * self.g * (az - z), 0.0))
        fx, fy, fz = self._dir
        ux, uy, uz = genex_components((ax - x, ay - y, az - z), (vx, vy, vz),
                                      (Vf * fx - vx, Vf * fy - vy, Vf * fz - vz), Tp, (k1, k2),
                                      self._gc)
        dx, dy, dz = ax - x, ay - y, az - z
        reach = V2 * self.t_floor * self.t_floor
        if dx * dx + dy * dy + dz * dz < reach:  # the aim within T_floor at this speed: coast
            return 0.0, 0.0, T
        nvx, nvy, nvz, nhx, nhy, nhz = hop_frame_scalar((vx, vy, vz), (self._lx, self._ly))
        return ux * nvx + uy * nvy + uz * nvz, ux * nhx + uy * nhy + uz * nhz, T


class BatchedGenexLaw(BatchedLaw):
    """:class:`GenexLaw` over ``n`` runs: the same terms on arrays, a warm start per run.

    With ``moves`` (:class:`~.base.Moves`) run ``j`` flies the law moved by its move: its own
    aim, final direction and hop plane, the same arithmetic as :meth:`GenexLaw.moved`'s law.
    """

    def __init__(self, law: GenexLaw, n, moves=None):
        self.law = law
        self.T = np.full(n, np.nan)  # the warm start of the time to go, one per run
        self.moves = moves
        if moves is not None:
            if moves.n != n:
                raise ValueError(f"{moves.n} moves for {n} runs")
            heads = [moved_heading(law.heading, r) for r in moves.rotation.tolist()]
            self.aims = law.aim + moves.shift  # (n, 3)
            self.dirs = np.array([direction(law.gamma_f, h).tolist() for h in heads])
            self.lxy = np.array([[-math.sin(h), math.cos(h)] for h in heads])

    def frame(self, idx):
        """``(aim x, y, z, final direction x, y, z, lateral x, y)`` of runs ``idx``: floats
        without moves, else arrays."""
        law = self.law
        if self.moves is None:
            return (*law._aim, *law._dir, law._lx, law._ly)
        a, d, lxy = self.aims[idx], self.dirs[idx], self.lxy[idx]
        return a[:, 0], a[:, 1], a[:, 2], d[:, 0], d[:, 1], d[:, 2], lxy[:, 0], lxy[:, 1]

    def cache(self, idx):
        return self.T[idx].copy()

    def restore(self, idx, saved):
        self.T[idx] = saved

    def forget(self, idx):
        self.T[idx] = np.nan

    def time_to_go(self, idx, state):
        """:meth:`GenexLaw.time_to_go_at` per run (warm-started from each run's last root), at
        the states ``(x, y, z, vx, vy, vz)`` (six arrays, m, m/s) of runs ``idx``."""
        x, y, z, vx, vy, vz = state
        law = self.law
        ax, ay, az, fx, fy, fz, _, _ = self.frame(idx)
        dx, dy, dz = ax - x, ay - y, az - z
        V2 = vx * vx + vy * vy + vz * vz
        if law.time_to_go == "range":
            return np.sqrt((dx * dx + dy * dy + dz * dz) / V2)
        Vf = np.sqrt(np.maximum(V2 - 2.0 * law.g * dz, 0.0))
        wx, wy, wz = Vf * fx - vx, Vf * fy - vy, Vf * fz - vz
        p = effort_quartic((dx, dy, dz), (vx, vy, vz), (wx, wy, wz), law._gc, law.n)
        res = min_effort_root_batch(p, self.T[idx])
        lost = np.isnan(res).nonzero()[0]
        if lost.size:  # first call, or lost the root: solve the quartic outright
            r = np.stack([x[lost], y[lost], z[lost]], axis=1)
            v = np.stack([vx[lost], vy[lost], vz[lost]], axis=1)
            if self.moves is None:
                aim, vf = np.array(law._aim), Vf[lost, None] * np.array(law._dir)
            else:
                rows = idx[lost]
                aim, vf = self.aims[rows], Vf[lost, None] * self.dirs[rows]
            res[lost] = min_effort_time_to_go(r, v, aim, vf, law._gc, law.n)
        self.T[idx] = res
        return res

    def __call__(self, idx, t, state):
        x, y, z, vx, vy, vz = state
        law = self.law
        ax, ay, az, fx, fy, fz, lx, ly = self.frame(idx)
        T = self.time_to_go(idx, state)
        Tp = np.maximum(T, _T_MIN)
        r = np.where(T < law.t_floor, Tp / law.t_floor, 1.0)  # the gains at the floor
        V2 = vx * vx + vy * vy + vz * vz
        Vf = np.sqrt(np.maximum(V2 - 2.0 * law.g * (az - z), 0.0))
        ux, uy, uz = genex_components((ax - x, ay - y, az - z), (vx, vy, vz),
                                      (Vf * fx - vx, Vf * fy - vy, Vf * fz - vz), Tp,
                                      (law._k1 * r * r, law._k2 * r), law._gc)
        nx, ny, nz, hx, hy, hz = hop_frame_scalar((vx, vy, vz), (lx, ly), np.sqrt)
        dx, dy, dz = ax - x, ay - y, az - z
        on = dx * dx + dy * dy + dz * dz >= V2 * (law.t_floor * law.t_floor)  # else: coast
        return (np.where(on, ux * nx + uy * ny + uz * nz, 0.0),
                np.where(on, ux * hx + uy * hy + uz * hz, 0.0), T)
