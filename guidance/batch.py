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
from dataclasses import dataclass, replace

import numpy as np

from . import integrate
from .flight import (
    HOVER_SPEED,
    MAX_FLIGHT_STEPS,
    STALL_PROGRESS,
    STALL_SPEED,
    STALL_WINDOW,
    Flight,
    FlightEnd,
    Solver,
    Surface,
    fly,
    hover_late,
    hover_time,
)
from .frames import hop_frame_scalar
from .thruster import Thruster

__all__ = ["Runs", "BatchFlight", "fly_batch", "BATCH_SOLVER", "LANDED", "TIMEOUT",
           "LEFT_TERRAIN", "BELOW_GROUND", "HOVERING"]

LANDED, TIMEOUT, LEFT_TERRAIN, BELOW_GROUND, HOVERING = 0, 1, 2, 3, 4

BATCH_SOLVER = Solver(max_steps=MAX_FLIGHT_STEPS)
"""The default :class:`~hopmission.guidance.flight.Solver` of :func:`fly_batch`: a run gives
up (``TIMEOUT``) after trying :data:`~hopmission.guidance.flight.MAX_FLIGHT_STEPS` steps, as a
mission's scalar flight does: a law that drives the step down would otherwise take hours of
1e-8 s steps."""

_STALL, _HALF = np.asarray(STALL_SPEED), np.asarray(0.5)  # 0-d arrays (:class:`_Rhs`)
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
class Runs:
    """``N`` launches of one hop, and what else differs from run to run (the ground's error
    under each run: :attr:`hopmission.guidance.flight.Surface.offset`).

    Attributes
    ----------
    r0, v0 : ndarray, shape (N, 3)
        Launch positions (m) and velocities (m/s).
    thrust_scale : array_like, shape (N,), or float, optional
        Delivered / commanded acceleration per run, ``> 0`` (default 1), times the thruster's
        own ``scale``.
    moves : hopmission.guidance.laws.base.Moves, optional
        Run ``i`` flies the law moved by its move (``law.moved(*moves.one(i))``: turned about
        the vertical through the aim and shifted), all in one batch. Default: every run the
        law as it is.
    """

    r0: np.ndarray
    v0: np.ndarray
    thrust_scale: object = None
    moves: object = None

    def __post_init__(self):
        r0 = np.atleast_2d(np.asarray(self.r0, dtype=float))
        v0 = np.atleast_2d(np.asarray(self.v0, dtype=float))
        N = r0.shape[0]
        if r0.shape != (N, 3) or v0.shape != (N, 3):
            raise ValueError(f"r0 and v0 must have shape (N, 3), got {r0.shape} and {v0.shape}")
        if not (np.all(np.isfinite(r0)) and np.all(np.isfinite(v0))):
            raise ValueError("launch positions r0 and velocities v0 must be finite")
        if np.any(np.linalg.norm(v0, axis=1) <= 0.0):
            raise ValueError("launch velocities v0 must be nonzero")
        if self.moves is not None and self.moves.n != N:
            raise ValueError(f"{self.moves.n} moves for {N} runs")
        object.__setattr__(self, "r0", r0)
        object.__setattr__(self, "v0", v0)

    @property
    def n(self):
        """Number of runs."""
        return int(self.r0.shape[0])

    def scales(self, thruster):
        """Each run's delivered / commanded acceleration with ``thruster`` (shape (N,))."""
        N = self.n
        scale = np.ones(N) if self.thrust_scale is None else np.broadcast_to(
            np.asarray(self.thrust_scale, dtype=float), (N,)).copy()
        scale = scale * float(thruster.scale)
        if not np.all(np.isfinite(scale) & (scale > 0.0)):
            raise ValueError("Runs.thrust_scale (times Thruster.scale) must be finite and > 0")
        return scale

    def law_of(self, law, i):
        """Run ``i``'s law, as flown."""
        return law if self.moves is None else law.moved(*self.moves.one(i))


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
        its ``STALL_SPEED`` for longer than its hover time, or late and below its
        ``HOVER_SPEED``).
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

    @classmethod
    def of(cls, flights, surface):
        """The batch of ``flights`` flown one by one by :func:`hopmission.guidance.flight.fly`
        over ``surface`` (:class:`~hopmission.guidance.flight.Surface` with ``height``; a run
        that ended over no terrain has status :data:`LEFT_TERRAIN`), their histories kept."""
        n = len(flights)
        out = _Outcome(n, 0.0, Runs(np.array([f.r[0] for f in flights]).reshape(n, 3),
                                    np.array([f.v[0] for f in flights]).reshape(n, 3)))
        out.scalar[:] = True
        for i, f in enumerate(flights):
            out.take(i, f, surface.ground_of(i))
        return out.result(flights)


class _Rhs:
    """Eq. (1) with the batched law, saturation, stall fade and thrust scale."""

    def __init__(self, law, g, heading, a_max, scale):
        self.law = law  # the law's batched form
        # the constants as 0-d arrays: numpy's operations with them skip the conversion of a
        # Python float (the same numbers, ~0.2 µs less a call)
        self.g = np.asarray(float(g))
        if np.ndim(heading):  # one hop plane per run (moved hops)
            self.lxy = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
            self.lx = self.ly = None
        else:
            self.lx, self.ly = np.asarray(-math.sin(heading)), np.asarray(math.cos(heading))
        self.a_max = None if a_max is None else np.asarray(float(a_max))
        self.scale = scale

    def applied(self, idx, t, Y):
        """The delivered ``(u_v, u_h, t_go)`` at the rows' states ``Y``."""
        return self._delivered(idx, t, Y)[:3]

    def _delivered(self, idx, t, Y):
        """:meth:`applied` and the rows' speeds ``|v|`` (m/s)."""
        x, y, z, vx, vy, vz = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3], Y[:, 4], Y[:, 5]
        u_v, u_h, t_go = self.law(idx, t, (x, y, z, vx, vy, vz))
        V = np.sqrt(vx * vx + vy * vy + vz * vz)
        slow = V < _STALL
        if np.count_nonzero(slow):  # elsewhere the fade is 1, and x * 1.0 is x
            fade = np.where(slow, V / _STALL, 1.0)
            u_v, u_h = u_v * fade, u_h * fade
        if self.a_max is not None:
            m = np.hypot(u_v, u_h)
            k = np.where(m > self.a_max, self.a_max / np.where(m > 0.0, m, 1.0), 1.0)
            u_v, u_h = u_v * k, u_h * k
        sc = self.scale[idx]
        return u_v * sc, u_h * sc, t_go, V

    def __call__(self, idx, t, Y):
        u_v, u_h, _, V = self._delivered(idx, t, Y)
        vx, vy, vz = Y[:, 3], Y[:, 4], Y[:, 5]
        lx, ly = (self.lx, self.ly) if self.lx is not None else self.lxy[idx].T
        nx, ny, nz, hx, hy, hz = hop_frame_scalar((vx, vy, vz), (lx, ly), np.sqrt, V)
        uu = u_v * u_v + u_h * u_h
        # the columns written in place: [v, u_v n̂_v + u_h n̂_h - g ẑ, ½|u|², |u|]
        F = np.empty((Y.shape[0], 8))
        F[:, 0:3] = Y[:, 3:6]
        np.add(u_v * nx, u_h * hx, out=F[:, 3])
        np.add(u_v * ny, u_h * hy, out=F[:, 4])
        np.subtract(u_v * nz + u_h * hz, self.g, out=F[:, 5])
        np.multiply(_HALF, uu, out=F[:, 6])
        np.sqrt(uu, out=F[:, 7])
        return F

    def commands(self, idx, t, Y):
        """Delivered ``(u_v, u_h, t_go)`` at recorded states (the law's warm starts are kept)."""
        saved = self.law.cache(idx)
        out = self.applied(idx, t, Y)
        self.law.restore(idx, saved)
        return out


def fly_batch(law, runs, surface, *, thruster=None, solver=None, record=False):
    """Fly ``N`` launches of one hop to ground contact, vectorized over the runs.

    Parameters
    ----------
    law : Law
        The hop's law (the same object for every run), flown in its batched form
        (:meth:`~hopmission.guidance.laws.base.Law.batched`; the law's own warm starts are not
        used). A law without one is flown run by run by :func:`hopmission.guidance.flight.fly`.
    runs : Runs
        The launches (``r0``, ``v0``, shape (N, 3)), each run's thrust scale and move of the
        law.
    surface : hopmission.guidance.flight.Surface
        Gravity (m/s²) and the ground: ``height(x, y)`` on arrays (m, ``nan`` outside the
        terrain, :meth:`hopmission.planner.world.terrain.Terrain.height`), needed; the scalar
        ``ground(x, y)`` for runs flown by :func:`hopmission.guidance.flight.fly` (default
        ``height`` on one point); each run's ``offset`` of it.
    thruster : Thruster, optional
        As :func:`hopmission.guidance.flight.fly`; its ``scale`` multiplies each run's
        ``thrust_scale``.
    solver : hopmission.guidance.flight.Solver, optional
        As :func:`hopmission.guidance.flight.fly` (method ``"dp45"`` only). Default
        :data:`BATCH_SOLVER`: a run gives up (``TIMEOUT``, not landed) after trying
        :data:`~hopmission.guidance.flight.MAX_FLIGHT_STEPS` integration steps.
    record : bool, optional
        Also return every run's :class:`~hopmission.guidance.flight.Flight` (histories).

    Returns
    -------
    BatchFlight
    """
    thruster = Thruster() if thruster is None else thruster
    solver = BATCH_SOLVER if solver is None else solver
    if solver.method != "dp45":
        raise ValueError(f"fly_batch integrates with 'dp45' only, got method {solver.method!r}")
    if surface.height is None:
        raise ValueError("fly_batch needs the ground on arrays: Surface.height")
    N = runs.n
    scale = runs.scales(thruster)
    solver = replace(solver, t_max=solver.duration(law))  # the moved laws' too
    out = _Outcome(N, float(solver.t0), runs)
    hist = [] if record else None
    blaw = _batched_law(law, N, runs.moves)
    fun = None
    if blaw is not None:
        heading = float(law.heading) if runs.moves is None else (
            float(law.heading) + runs.moves.rotation)
        a_max = None if thruster.max_lateral_accel is None else float(thruster.max_lateral_accel)
        fun = _Rhs(blaw, surface.g, heading, a_max, scale)
        _integrate_rows(fun, runs, surface, solver, out, hist, hover_late(law))
    else:
        out.scalar[:] = True
    flights = [None] * N if record else None
    for i in np.flatnonzero(out.scalar).tolist():
        ground = surface.ground_of(i)
        f = fly(runs.law_of(law, i), runs.r0[i], runs.v0[i], Surface(surface.g, ground),
                thruster=replace(thruster, scale=float(scale[i])), solver=solver)
        out.take(i, f, ground)
        if record:
            flights[i] = f
    if record:
        for i in range(N):
            if flights[i] is None:
                steps = hist if any(np.any(idx == i) for idx, _, _ in hist) else [
                    (np.array([i]), np.array([float(solver.t0)]), out.y[i:i + 1].copy())]  # unflown
                why = (f"gave up after {solver.max_steps} steps, or sooner where the step fell "
                       f"too small to advance" if out.gave_up[i] else None)
                flights[i] = _flight_of(i, steps, fun, runs.law_of(law, i), (out.status[i], why),
                                        out.nfev[i], thruster)
                out.umax[i] = flights[i].max_lateral_accel  # the same samples, one number
    return out.result(flights)


class _Outcome:
    """Where each run of :func:`fly_batch` ended, filled in as the runs are flown."""

    def __init__(self, N, t0, runs):
        self.status = np.full(N, TIMEOUT, dtype=np.int64)
        self.gave_up = np.zeros(N, dtype=bool)  # a TIMEOUT at the step budget, not at t_max
        self.scalar = np.zeros(N, dtype=bool)
        self.t = np.full(N, t0)
        self.y = np.zeros((N, 8))
        self.y[:, :3], self.y[:, 3:6] = runs.r0, runs.v0
        self.umax = np.zeros(N)
        self.nfev = np.zeros(N, dtype=np.int64)

    def take(self, i, f, ground):
        """Run ``i`` from its scalar :class:`Flight` ``f`` over ``ground``."""
        self.t[i] = f.landing_time
        self.y[i, :3], self.y[i, 3:6] = f.landing_position, f.landing_velocity
        self.y[i, 6], self.y[i, 7] = f.control_effort, f.delta_v
        self.status[i] = LANDED if f.landed else (
            LEFT_TERRAIN if not np.isfinite(ground(*f.r[-1, :2])) else TIMEOUT)
        self.umax[i] = f.max_lateral_accel
        self.nfev[i] = f.nfev

    def result(self, flights):
        """The :class:`BatchFlight` (``flights``: every run's, or None)."""
        return BatchFlight(
            landing_time=self.t,
            landing_position=self.y[:, :3].copy(),
            landing_velocity=self.y[:, 3:6].copy(),
            control_effort=np.maximum(self.y[:, 6], 0.0),
            delta_v=self.y[:, 7].copy(),
            max_lateral_accel=self.umax,
            status=self.status,
            scalar=self.scalar,
            nfev=self.nfev,
            flights=None if flights is None else tuple(flights),
        )


def _batched_law(law, N, moves):
    """The law's batched form over ``N`` runs (moved by ``moves``), or None without one."""
    batched = getattr(law, "batched", None)
    try:
        return None if batched is None else (batched(N) if moves is None
                                             else batched(N, moves))
    except NotImplementedError:
        return None


def _integrate_rows(fun, runs, surface, solver, out, hist, late=None):
    """The runs with a batched law integrated together
    (:func:`~hopmission.guidance.integrate.dopri45_batch`), their ends written to ``out``;
    with ``hist`` (a list) every recorded state appended to it; ``late``: the law's
    :func:`~hopmission.guidance.flight.hover_late`."""
    height, ground_offset, N = surface.height, surface.offset, runs.n

    def event(rows, Y):
        z = height(Y[:, 0], Y[:, 1])
        if ground_offset is not None:
            z = z + ground_offset(rows, Y[:, 0], Y[:, 1])
        return Y[:, 2] - z

    def keep(idx, t, Y):  # every recorded state: the history, and the largest |u|
        hist.append((idx, t, Y))
        uv, uh, _ = fun.commands(idx, t, Y)
        out.umax[idx] = np.maximum(out.umax[idx], np.hypot(uv, uh))

    slow_since = np.full(N, np.nan)  # when each run last fell below STALL_SPEED
    crawl_since = np.full(N, np.nan)  # ... below HOVER_SPEED
    t_hover, t_crawl = hover_time(surface.g), hover_time(surface.g, HOVER_SPEED)

    def since(was, idx, t, now):  # when each run of idx fell below a speed (nan: above)
        s = np.where(now, np.where(np.isnan(was[idx]), t, was[idx]), np.nan)
        was[idx] = s
        return s

    def hovering(idx, t, Y):  # the scalar flight's hover check, per run
        V2 = np.einsum("ij,ij->i", Y[:, 3:6], Y[:, 3:6])
        slow = V2 < STALL_SPEED * STALL_SPEED
        ended = slow & (t - since(slow_since, idx, t, slow) > t_hover)
        if late is not None:
            crawl = V2 < HOVER_SPEED * HOVER_SPEED
            ended |= crawl & (t - np.maximum(since(crawl_since, idx, t, crawl), t0 + late)
                              > t_crawl)
        return ended

    below = ~(event(np.arange(N), out.y) >= -1e-9)
    out.status[below] = BELOW_GROUND
    live = np.flatnonzero(~below)
    if not live.size:
        return
    t0, t_max = float(solver.t0), solver.t_max
    t_end = t0 + float(t_max)
    control = integrate.StepControl(rtol=solver.rtol, atol=solver.atol,
                                    max_step=solver.max_step, max_steps=solver.max_steps,
                                    stall=(STALL_WINDOW, STALL_PROGRESS * t_max))
    hooks = integrate.Hooks(event=event, event_rows=True, stop=hovering,
                            record=keep if hist is not None else None, quadrature=(6,))
    res = integrate.dopri45_batch(fun, live, (t0, t_end), out.y[live], control=control,
                                  hooks=hooks)
    out.t[live], out.y[live], out.nfev[live] = res.t, res.y, res.nfev
    out.status[live] = _FROM_INTEGRATION[res.status]
    out.gave_up[live] = res.status == integrate.STALLED


def _flight_of(i, hist, fun, law, end, nfev, thruster):
    """The :class:`Flight` of batched run ``i`` from the recorded steps; ``end`` is its
    ``(status, message or None)`` (None: the status's text)."""
    status, why = end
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
    end = FlightEnd(status == LANDED, why or _STATUS_TEXT[int(status)], nfev)
    return Flight.from_history(law, t, Y, np.column_stack([u_v, u_h, t_go]), end, thruster)
