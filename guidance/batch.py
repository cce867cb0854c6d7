"""Many flights of one hop at once, vectorized over the runs.

A dispersion campaign flies the same prepared hop from hundreds of slightly different launch
states. :func:`fly_batch` integrates them together: the law's batched form
(:meth:`hopmission.guidance.laws.base.Law.batched`), the right-hand side of eq. (1) and the
Dormand–Prince 5(4) steps (:func:`hopmission.guidance.integrate.dopri45_batch`) are numpy
operations over arrays with one element per run, so the interpreter's cost per step is shared
by the whole batch.

Every run keeps its *own* step size, step acceptance, law warm start and event location; nothing
in one run's arithmetic depends on another run, so a run's result does not depend on the batch it
is flown in (a campaign gives the same numbers for any number of workers, and one run replayed
alone equals its row). The integrator is the method of
:func:`hopmission.guidance.integrate.dopri45` and every law's batched form is its scalar form term
for term, so a batched flight agrees with :func:`hopmission.guidance.flight.fly` to the
integration tolerance (tests: < 1e-6 m). A law without a batched form is flown run by run with
:func:`hopmission.guidance.flight.fly`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import integrate
from .flight import MAX_FLIGHT_STEPS, STALL_SPEED, Flight, fly, hover_time
from .frames import hop_frame_scalar

__all__ = ["BatchFlight", "fly_batch", "LANDED", "TIMEOUT", "LEFT_TERRAIN", "BELOW_GROUND",
           "HOVERING"]

LANDED, TIMEOUT, LEFT_TERRAIN, BELOW_GROUND, HOVERING = 0, 1, 2, 3, 4
STALL_WINDOW = 100
"""A run that advances less than :data:`STALL_PROGRESS` of its ``t_max`` over this many tries
of its integrator gives up (``TIMEOUT``) as it would at its step budget: a law that drives the
step down to nanoseconds would otherwise hold the whole batch for the rest of the budget."""
STALL_PROGRESS = 1e-4
"""See :data:`STALL_WINDOW` (a fraction of ``t_max``, itself at least 60 s)."""

_FROM_INTEGRATION = np.empty(5, dtype=np.int64)  # integrate's row status -> a flight's
_FROM_INTEGRATION[[integrate.EVENT, integrate.END, integrate.UNDEFINED, integrate.STALLED,
                   integrate.STOPPED]] = (LANDED, TIMEOUT, LEFT_TERRAIN, TIMEOUT, HOVERING)
_STATUS_TEXT = {
    LANDED: "a termination event occurred",
    TIMEOUT: "no ground contact before t_max",
    LEFT_TERRAIN: "the flight left the terrain",
    BELOW_GROUND: "the hop starts below the ground",
    HOVERING: "the robot hovers at its energy ceiling, held up by the lateral thrust",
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
        :data:`LANDED`, :data:`TIMEOUT`, :data:`LEFT_TERRAIN`, :data:`BELOW_GROUND` or
        :data:`HOVERING` (ended as :func:`hopmission.guidance.flight.fly` ends a hover: below
        its ``STALL_SPEED`` for longer than its hover time).
    scalar : ndarray of bool, shape (N,)
        Runs flown one by one by :func:`hopmission.guidance.flight.fly` (a law without a
        batched form).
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


class _Rhs:
    """Eq. (1) with the batched law, saturation, stall fade and thrust scale."""

    def __init__(self, law, g, heading, a_max, scale):
        self.law = law  # the law's batched form
        self.g = float(g)
        if np.ndim(heading):  # one hop plane per run (moved hops)
            self.lxy = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
            self.lx = self.ly = None
        else:
            self.lx, self.ly = -math.sin(heading), math.cos(heading)
        self.a_max = a_max
        self.scale = scale

    def applied(self, idx, t, Y):
        x, y, z, vx, vy, vz = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3], Y[:, 4], Y[:, 5]
        u_v, u_h, t_go = self.law(idx, t, x, y, z, vx, vy, vz)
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
        lx, ly = (self.lx, self.ly) if self.lx is not None else self.lxy[idx].T
        nx, ny, nz, hx, hy, hz = hop_frame_scalar(vx, vy, vz, lx, ly, np.sqrt)
        uu = u_v * u_v + u_h * u_h
        return np.stack([vx, vy, vz, u_v * nx + u_h * hx, u_v * ny + u_h * hy,
                         u_v * nz + u_h * hz - self.g, 0.5 * uu, np.sqrt(uu)], axis=1)

    def commands(self, idx, t, Y):
        """Delivered ``(u_v, u_h, t_go)`` at recorded states (the law's warm starts are kept)."""
        saved = self.law.cache(idx)
        out = self.applied(idx, t, Y)
        self.law.restore(idx, saved)
        return out


def fly_batch(
    law,
    r0,
    v0,
    g,
    height,
    *,
    ground=None,
    ground_offset=None,
    thrust_scale=None,
    t0=0.0,
    t_max=None,
    max_lateral_accel=None,
    thruster_elevation=None,
    rtol=1e-6,
    atol=1e-6,
    max_step=0.2,
    record=False,
    max_steps=MAX_FLIGHT_STEPS,
    moves=None,
):
    """Fly ``N`` launches of one hop to ground contact, vectorized over the runs.

    Parameters
    ----------
    law : Law
        The hop's law (the same object for every run), flown in its batched form
        (:meth:`~hopmission.guidance.laws.base.Law.batched`; the law's own warm starts are not
        used). A law without one is flown run by run by :func:`hopmission.guidance.flight.fly`.
    r0, v0 : array_like, shape (N, 3)
        Launch positions (m) and velocities (m/s).
    g : float
        Gravity (m/s²).
    height : callable
        ``height(x, y)`` on arrays (m), ``nan`` outside the terrain
        (:meth:`hopmission.planner.world.terrain.Terrain.height`).
    ground : callable, optional
        The scalar ``ground(x, y)`` for runs flown by :func:`hopmission.guidance.flight.fly`;
        default ``height`` on one point.
    ground_offset : callable, optional
        ``ground_offset(runs, x, y) -> dz`` (m): run ``runs[i]`` meets the ground
        ``height(x, y) + dz`` instead (e.g. an error of the elevation map), ``runs`` the run
        indices (``0 … N-1``) and ``x, y`` arrays of one size. Default none.
    thrust_scale : array_like, shape (N,), optional
        Delivered / commanded acceleration per run, ``> 0`` (default 1).
    t0, t_max, max_lateral_accel, thruster_elevation, rtol, atol, max_step
        As :func:`hopmission.guidance.flight.fly`.
    record : bool, optional
        Also return every run's :class:`~hopmission.guidance.flight.Flight` (histories).
    max_steps : int, optional
        A run gives up (``TIMEOUT``, not landed) after trying this many integration steps, as
        a mission's scalar flight does (default
        :data:`~hopmission.guidance.flight.MAX_FLIGHT_STEPS`): a law that drives the step
        down would otherwise take hours of 1e-8 s steps.
    moves : hopmission.guidance.laws.base.Moves, optional
        Run ``i`` flies the law moved by its move (``law.moved(*moves.one(i))``: turned about
        the vertical through the aim and shifted), all in one batch. Default: every run the
        law as it is.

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

    def ground_of(i):  # the scalar ground of run i
        if ground_offset is None:
            return ground

        def lifted(x, y):
            dz = ground_offset(np.array([i]), np.array([x]), np.array([y]))
            return ground(x, y) + float(dz[0])
        return lifted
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

    if moves is not None and moves.n != N:
        raise ValueError(f"{moves.n} moves for {N} runs")
    batched = getattr(law, "batched", None)
    try:
        blaw = None if batched is None else (batched(N) if moves is None
                                              else batched(N, moves))
    except NotImplementedError:
        blaw = None
    if blaw is not None:
        heading = float(law.heading) if moves is None else float(law.heading) + moves.rotation
        fun = _Rhs(blaw, g, heading, a_max, scale)

        def event(runs, Y):
            z = height(Y[:, 0], Y[:, 1])
            if ground_offset is not None:
                z = z + ground_offset(runs, Y[:, 0], Y[:, 1])
            return Y[:, 2] - z

        def keep(idx, t, Y):  # every recorded state: the history, and the largest |u|
            hist.append((idx, t, Y))
            uv, uh, _ = fun.commands(idx, t, Y)
            umax[idx] = np.maximum(umax[idx], np.hypot(uv, uh))

        slow_since = np.full(N, np.nan)  # when each run last fell below STALL_SPEED
        t_hover = hover_time(g)

        def hovering(idx, t, Y):  # the scalar flight's hover check, per run
            V2 = np.einsum("ij,ij->i", Y[:, 3:6], Y[:, 3:6])
            slow = V2 < STALL_SPEED * STALL_SPEED
            since = np.where(slow, np.where(np.isnan(slow_since[idx]), t, slow_since[idx]),
                             np.nan)
            slow_since[idx] = since
            return slow & (t - since > t_hover)

        below = ~(event(np.arange(N), out_y) >= -1e-9)
        status[below] = BELOW_GROUND
        live = np.flatnonzero(~below)
        if live.size:
            res = integrate.dopri45_batch(fun, live, float(t0), out_y[live], t_end, rtol=rtol,
                                          atol=atol, event=event, max_step=max_step,
                                          record=keep if record else None, quadrature=(6,),
                                          event_rows=True, stop=hovering,
                                          max_steps=max_steps,
                                          stall=(STALL_WINDOW, STALL_PROGRESS * t_max))
            out_t[live], out_y[live], nfev[live] = res.t, res.y, res.nfev
            status[live] = _FROM_INTEGRATION[res.status]
    else:
        scalar[:] = True

    flights = [None] * N if record else None
    def law_of(i):  # run i's law, as flown
        return law if moves is None else law.moved(*moves.one(i))

    for i in np.flatnonzero(scalar).tolist():
        f = fly(law_of(i), r0[i], v0[i], g, ground_of(i), t0=t0, t_max=t_max,
                max_lateral_accel=a_max,
                thruster_elevation=thruster_elevation, rtol=rtol, atol=atol, max_step=max_step,
                thrust_scale=float(scale[i]), max_steps=max_steps)
        out_t[i] = f.landing_time
        out_y[i, :3], out_y[i, 3:6] = f.landing_position, f.landing_velocity
        out_y[i, 6], out_y[i, 7] = f.control_effort, f.delta_v
        status[i] = LANDED if f.landed else (
            LEFT_TERRAIN if not np.isfinite(ground_of(i)(*f.r[-1, :2])) else TIMEOUT)
        umax[i] = f.max_lateral_accel
        nfev[i] = f.nfev
        if record:
            flights[i] = f
    if record:
        for i in range(N):
            if flights[i] is None:
                steps = hist if any(np.any(idx == i) for idx, _, _ in hist) else [
                    (np.array([i]), np.array([float(t0)]), out_y[i:i + 1].copy())]  # unflown
                flights[i] = _flight_of(i, steps, fun, law_of(i), status[i], nfev[i],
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
    saved = fun.law.cache(ii)
    # re-evaluated from fresh warm starts: the scalar flight records the command of each
    # state's FSAL evaluation, with the warm start of the integration (the same root, to
    # Newton's 1e-9 tolerance)
    fun.law.forget(ii)
    cmds = [fun.applied(ii, t[j:j + 1], Y[j:j + 1]) for j in range(t.size)]
    fun.law.restore(ii, saved)
    u_v, u_h, t_go = (np.array([c[k][0] for c in cmds]) for k in range(3))
    return Flight.from_history(law, t, Y, u_v, u_h, t_go, landed=status == LANDED,
                               message=_STATUS_TEXT[int(status)], nfev=nfev,
                               thruster_elevation=thruster_elevation)
