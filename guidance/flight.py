"""Closed-loop flight of one hop until ground contact.

The robot is a point mass under gravity and a lateral thruster (eq. (1) in Cartesian form):

.. math:: \\dot{\\mathbf r} = \\mathbf v, \\qquad
          \\dot{\\mathbf v} = \\mathbf g + u_v\\,\\hat n_v + u_h\\,\\hat n_h,

with ``n̂_v``, ``n̂_h`` the velocity-frame normals (:mod:`hopmission.guidance.frames`). The thrust
is normal to the velocity, so ``d|v|²/dt = 2 v·g`` and the speed obeys ``V² = V₀² - 2 g (z - z₀)``
exactly; the integrator is not told this, so the relation is a check of the integration. The effort
``½∫|u|²dt`` and ``∫|u|dt`` are integrated as two extra states; with the default integrator the
reported effort is Simpson's rule on ``½|u|²`` over each accepted step, its midpoint on the
step's Hermite interpolant (``Hooks.quadrature`` of :func:`~hopmission.guidance.integrate.dopri45`),
not the stages' sum: at the stages the state is of lower order and the feedback command noisy,
which on a small effort made it percents low. On random hops at the default tolerances it is
within 3e-5 of the effort at rtol 1e-11 (``tests/guidance/test_faults.py``).

Ground contact is a terminal event ``z - ground(x, y) = 0`` crossed downward, located by
root-finding (not by step overshoot): on exact sub-steps with the default integrator
(:mod:`hopmission.guidance.integrate`), on the dense output with :func:`scipy.integrate.solve_ivp`.
A landing is on the ground to :data:`CONTACT_TOL` (a root bracketed to the last bit of time but
farther, on a ground not continuous, is moved onto it when within :data:`SNAP_LIMIT`; farther
still, the flight has not landed and says so).
The right-hand side has the ``fun(t, y)`` form, so any ``solve_ivp`` method can be used
(``Solver.method``). The law is any :mod:`hopmission.guidance.laws` law (its ``evaluate`` on
floats is called), or any callable ``law(t, r, v) -> Command`` with the attributes ``aim``,
``gamma_f`` and ``heading``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from itertools import chain

import numpy as np

from .errors import InfeasibleHop
from .frames import hop_frame_scalar
from .integrate import Hooks, StepControl, dopri45
from .launch import Hop, Launch, ballistic_launch_speed, launch_velocity, seed_launch_speed
from .laws import PLAN_ACCEL_MARGIN, REGISTRY, LawSettings
from .thruster import Thruster, attitude_correction, thruster_direction

__all__ = [
    "Flight",
    "FlightEnd",
    "Surface",
    "Solver",
    "Hop",
    "Launch",
    "LawSettings",
    "Thruster",
    "fly",
    "fly_hop",
    "prepare_hop",
    "launch_speed_for",
    "check_ground",
    "launch_blocked",
    "check_clearance",
    "check_arrival",
    "flight_bounds",
    "hover_time",
    "hover_late",
    "HOVER_SPEED",
    "HOVER_LATE",
    "MAX_FLIGHT_STEPS",
    "surface_angle",
    "PLAN_ACCEL_MARGIN",
    "TIME_TO_GO_MODES",
]

TIME_TO_GO_MODES = tuple(REGISTRY)
"""The names of the guidance laws (:data:`hopmission.guidance.laws.REGISTRY`)."""
STALL_SPEED = 0.1
"""Below this speed (m/s) the lateral thrust is faded out linearly to zero at rest."""
HOVER_STALLS = 4.0
"""A flight below :data:`STALL_SPEED` for longer than ``max(1 s, HOVER_STALLS · STALL_SPEED / g)``
hovers and is ended (not landed). Thrust normal to the velocity keeps ``V² = V₀² - 2 g Δz``, so
that slow is within ``STALL_SPEED² / 2g`` of the energy ceiling; an arc passes it in at most
``2 STALL_SPEED / g``, and only a law holding the robot up against gravity stays."""


HOVER_SPEED = 0.5
"""A flight that follows a plan and is still in the air :data:`HOVER_LATE` times the plan's
flight time after its start also hovers once it has stayed below this speed (m/s) for longer
than ``hover_time(g, HOVER_SPEED)`` since then (a slow spell is counted from that time at the
earliest: a short correction hop held slow near its apex for about a second before it comes
down would otherwise be cut short just before landing). Slow is then within
``HOVER_SPEED² / 2g`` of the energy ceiling (3.4 cm on Mars), which an arc passes in at most
``2 HOVER_SPEED / g``. The test at :data:`STALL_SPEED` alone misses a law that holds the robot
there in a limit cycle: the thrust fades out below STALL_SPEED, the robot sinks and speeds up,
the thrust turns it back up, and the speed swings between about 0.05 and 0.4 m/s for as long as
the flight is let."""
HOVER_LATE = 1.5
"""See :data:`HOVER_SPEED`: the share of the plan's flight time after which it applies (the
dispersed runs of a hop land within a few per cent of its flight time)."""


def hover_time(g, speed=STALL_SPEED):
    """How long a flight may stay below ``speed`` (m/s; default :data:`STALL_SPEED`) before
    it counts as hovering (s): ``max(1 s, HOVER_STALLS · speed / g)``."""
    return max(1.0, HOVER_STALLS * speed / g)


def hover_late(law):
    """The time after a flight's start (s) past which :data:`HOVER_SPEED`'s hover test holds:
    :data:`HOVER_LATE` times the flight time of ``law``'s plan, or None for a law without one."""
    plan = getattr(law, "plan", None)
    return None if plan is None else HOVER_LATE * float(plan.t_f)


@dataclass(frozen=True, eq=False)
class Surface:
    """What a hop flies over: the gravity and the ground it meets.

    Attributes
    ----------
    g : float
        Gravity (m/s²), along -z.
    ground : callable or None
        ``ground(x, y) -> float``, terrain height (m) at a horizontal position (``nan``
        outside the terrain). Default: ``height`` on one point.
    height : callable or None
        The same on arrays (``height(x, y)``, m), as
        :meth:`hopmission.planner.world.terrain.Terrain.height`: the ground of
        :func:`hopmission.guidance.batch.fly_batch`, which needs it.
    offset : callable or None
        ``offset(runs, x, y) -> dz`` (m): run ``runs[i]`` meets the ground raised by ``dz``
        (e.g. an error of the elevation map), ``runs`` the run indices (``0 … N-1``) and
        ``x, y`` arrays of one size; a single flight is run 0. Default none.
    """

    g: float
    ground: object = None
    height: object = None
    offset: object = None

    def point_ground(self):
        """The scalar ``ground(x, y)`` (m): :attr:`ground`, else :attr:`height` on one point
        (without the offset)."""
        if self.ground is not None:
            return self.ground
        height = self.height
        if height is None:
            raise ValueError("Surface: give ground (or height) to fly over")

        def ground(x, y):
            return float(height(np.array([x]), np.array([y]))[0])
        return ground

    def ground_of(self, run):
        """The scalar ground run ``run`` meets (m): :meth:`point_ground` raised by its
        :attr:`offset`."""
        ground = self.point_ground()
        offset = self.offset
        if offset is None:
            return ground

        def lifted(x, y):
            dz = offset(np.array([run]), np.array([x]), np.array([y]))
            return ground(x, y) + float(dz[0])
        return lifted


@dataclass(frozen=True)
class Solver:
    """How a flight is integrated, and for how long.

    Attributes
    ----------
    method : str
        ``"dp45"`` (default): the lean Dormand–Prince 5(4) of
        :mod:`hopmission.guidance.integrate`; or, for :func:`fly`, any
        :func:`scipy.integrate.solve_ivp` method name (``"RK45"``, ``"DOP853"``, ``"LSODA"``...).
    rtol, atol : float
        Integrator tolerances (default 1e-6).
    max_step : float
        Longest integration step (s, default 0.2); the histories are recorded at every step.
    max_steps : int
        With the default integrator, give up (not landed) after this many steps (default
        100 000; :func:`~hopmission.guidance.batch.fly_batch`'s default solver has
        :data:`MAX_FLIGHT_STEPS`).
    t0 : float
        Start time (s).
    t_max : float or None
        Give up after this flight time (s). Default: 60 s or 20× the plan's flight time
        (:func:`flight_bounds` gives a mission's).
    """

    method: str = "dp45"
    rtol: float = 1e-6
    atol: float = 1e-6
    max_step: float = 0.2
    max_steps: int = 100000
    t0: float = 0.0
    t_max: float | None = None

    def duration(self, law):
        """:attr:`t_max`, or its default for ``law`` (s)."""
        if self.t_max is not None:
            return self.t_max
        plan = getattr(law, "plan", None)
        return max(60.0, 20.0 * plan.t_f) if plan is not None else 60.0


@dataclass(frozen=True)
class FlightEnd:
    """How a flight ended.

    Attributes
    ----------
    landed : bool
        Whether it met the ground (see :attr:`Flight.landed`).
    message : str
        Integrator status.
    nfev : int
        Right-hand-side evaluations.
    """

    landed: bool
    message: str
    nfev: int


@dataclass(frozen=True, eq=False)
class Flight:
    """One guided hop from launch to ground contact.

    Histories are recorded at every accepted integration step (at most ``max_step`` apart),
    from the launch to the contact instant; they have length ``N`` along the first axis.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s).
    r, v : ndarray, shape (N, 3)
        Position (m) and velocity (m/s).
    gamma, psi : ndarray, shape (N,)
        Flight-path angle and heading (rad).
    u_v, u_h : ndarray, shape (N,)
        Applied lateral acceleration along ``n̂_v`` and ``n̂_h`` (m/s²): with the default
        integrator, the command of the state's own evaluation during the integration (its
        FSAL stage), not a second evaluation of the law.
    theta_d : ndarray, shape (N,)
        Desired thruster elevation ``γ ± 90°`` (rad), section 4.1.
    alpha : ndarray, shape (N,)
        Attitude correction (rad), zero inside the thruster's elevation range.
    t_go : ndarray, shape (N,)
        Time to go the law used (s).
    aim : ndarray, shape (3,)
        Aim point (m).
    gamma_f_cmd : float
        Commanded impact angle (rad).
    landing_time : float
        Time of ground contact (s).
    landing_position, landing_velocity : ndarray, shape (3,)
        State at contact (m, m/s).
    control_effort : float
        ``½ ∫ |u|² dt`` (m²/s³).
    delta_v : float
        ``∫ |u| dt`` (m/s).
    landed : bool
        False if ``t_max`` passed without contact, or the contact could not be located on the
        ground (``message`` says where). A landing is on the ground to :data:`CONTACT_TOL`.
    message : str
        Integrator status.
    nfev : int
        Right-hand-side evaluations.
    """

    t: np.ndarray
    r: np.ndarray
    v: np.ndarray
    gamma: np.ndarray
    psi: np.ndarray
    u_v: np.ndarray
    u_h: np.ndarray
    theta_d: np.ndarray
    alpha: np.ndarray
    t_go: np.ndarray
    aim: np.ndarray
    gamma_f_cmd: float
    landing_time: float
    landing_position: np.ndarray
    landing_velocity: np.ndarray
    control_effort: float
    delta_v: float
    landed: bool
    message: str
    nfev: int

    @classmethod
    def from_history(cls, law, t, Y, commands, end, thruster=None):
        """The flight of ``law`` from its recorded states.

        Parameters
        ----------
        law
            The law flown (its ``aim``, ``gamma_f`` and ``heading``).
        t : ndarray, shape (N,)
            Times (s).
        Y : ndarray, shape (N, 8)
            States: position (m), velocity (m/s), effort ``½∫|u|²dt`` and ``∫|u|dt``; the last
            one is the contact (or where the flight ended).
        commands : ndarray, shape (N, 3)
            The applied command ``(u_v, u_h)`` (m/s²) and the law's time to go (s) at the
            states.
        end : FlightEnd
            How the flight ended.
        thruster : Thruster, optional
            Its ``elevation`` range for the attitude correction (default unlimited).
        """
        r, v = Y[:, 0:3].copy(), Y[:, 3:6].copy()
        vh = np.hypot(v[:, 0], v[:, 1])
        gamma = np.arctan2(v[:, 2], vh)
        psi = np.where(vh > 1e-9 * np.abs(v[:, 2]), np.arctan2(v[:, 1], v[:, 0]),
                       float(law.heading))
        u_v, u_h, t_go = commands.T
        theta_d = thruster_direction(gamma, u_v)
        lo, hi = (Thruster() if thruster is None else thruster).elevation_range
        y_end = Y[-1]
        return cls(
            t=t,
            r=r,
            v=v,
            gamma=gamma,
            psi=psi,
            u_v=u_v,
            u_h=u_h,
            theta_d=theta_d,
            alpha=attitude_correction(theta_d, lo, hi),
            t_go=t_go,
            aim=np.asarray(law.aim, dtype=float),
            gamma_f_cmd=float(law.gamma_f),
            landing_time=float(t[-1]),
            landing_position=y_end[0:3].copy(),
            landing_velocity=y_end[3:6].copy(),
            control_effort=max(float(y_end[6]), 0.0),
            delta_v=float(y_end[7]),
            landed=bool(end.landed),
            message=str(end.message),
            nfev=int(end.nfev),
        )

    @property
    def flight_time(self):
        """Launch to contact (s)."""
        return float(self.landing_time - self.t[0])

    @property
    def miss(self):
        """``|landing - aim|`` (m)."""
        return float(np.linalg.norm(self.landing_position - self.aim))

    @property
    def impact_angle(self):
        """Flight-path angle at contact, ``atan2(v_z, |v_xy|)`` (rad)."""
        v = self.landing_velocity
        return float(math.atan2(v[2], math.hypot(v[0], v[1])))

    @property
    def impact_angle_error(self):
        """Achieved minus commanded impact angle (rad)."""
        return self.impact_angle - self.gamma_f_cmd

    @cached_property
    def lateral_accel(self):
        """``|u|`` history (m/s²)."""
        return np.hypot(self.u_v, self.u_h)

    @property
    def max_lateral_accel(self):
        """Largest sampled ``|u|`` (m/s²)."""
        return float(np.max(self.lateral_accel))

    @property
    def speed(self):
        """Speed history (m/s)."""
        return np.linalg.norm(self.v, axis=1)


def fly(law, r0, v0, surface, *, thruster=None, solver=None):
    """Fly a hop in closed loop from ``(r0, v0)`` until it meets the ground.

    Parameters
    ----------
    law : Law or callable
        A :mod:`hopmission.guidance.laws` law, or a callable ``law(t, r, v) -> Command`` with
        the attributes ``aim``, ``gamma_f`` and ``heading``.
    r0, v0 : array_like, shape (3,)
        Initial position (m) and velocity (m/s): any state, not only the planned launch.
    surface : Surface
        Gravity (m/s², along -z) and the ground ``ground(x, y) -> float`` (m) the hop meets
        (raised by the offset of run 0, if any).
    thruster : Thruster, optional
        Saturation ``max_lateral_accel`` (m/s²: the command is scaled down to
        ``|u| <= max_lateral_accel``), the elevation range of the attitude correction (rad) and
        the delivered ``scale`` of the command (``> 0``; the histories and the effort are of
        the delivered acceleration). Default: unlimited, exact. Below :data:`STALL_SPEED` the
        thrust is also faded out, since at rest no direction is normal to the velocity (without
        this a point mass could hover on lateral thrust).
    solver : Solver, optional
        Integrator, tolerances, step limits, start time and ``t_max`` (default :class:`Solver`).

    Returns
    -------
    Flight
    """
    thruster = Thruster() if thruster is None else thruster
    solver = Solver() if solver is None else solver
    r0, v0, thrust_scale = _start(r0, v0, thruster.scale)
    ground = surface.ground_of(0)
    t0, t_max = solver.t0, solver.duration(law)
    if hasattr(law, "reset"):
        law.reset()  # the laws' warm starts are caches; start each flight from scratch
    rhs, last = _flight_rhs(law, surface.g, thruster.max_lateral_accel, thrust_scale)

    def contact(t, y):
        return y[2] - ground(y[0], y[1])

    contact.terminal = True
    contact.direction = -1.0

    y0 = np.concatenate([r0, v0, [0.0, 0.0]])
    if contact(t0, y0) < -1e-9:
        raise InfeasibleHop(
            f"the hop starts {-contact(t0, y0):.3g} m below the ground "
            f"at ({r0[0]:.3f}, {r0[1]:.3f})"
        )
    span = (t0, t0 + t_max)
    if solver.method == "dp45":
        ts, Y, cmds, end = _integrate_dp45(rhs, last, contact, span, y0, solver,
                                           _hover_check(surface.g, t0, hover_late(law)))
    else:
        ts, Y, cmds, end = _integrate_solve_ivp(rhs, last, contact, span, y0, solver)
    landed, message = end.landed, end.message
    if landed:
        landed, message = _on_ground(Y, contact, ts[-1], message)
    return Flight.from_history(law, ts, Y.T, cmds, FlightEnd(landed, message, end.nfev),
                               thruster)


def _start(r0, v0, thrust_scale):
    """``(r0, v0, thrust_scale)`` of :func:`fly`, checked."""
    r0 = np.asarray(r0, dtype=float)
    thrust_scale = float(thrust_scale)
    if not (math.isfinite(thrust_scale) and thrust_scale > 0.0):
        raise ValueError(f"Thruster.scale must be a finite number > 0, got {thrust_scale!r}")
    v0 = np.asarray(v0, dtype=float)
    if not (np.all(np.isfinite(r0)) and np.all(np.isfinite(v0))):
        raise ValueError("initial position r0 and velocity v0 must be finite")
    if float(np.linalg.norm(v0)) <= 0.0:
        raise ValueError("initial velocity v0 must be nonzero")
    return r0, v0, thrust_scale


def _flight_rhs(law, g, max_lateral_accel, thrust_scale):
    """``(rhs, last)``: eq. (1) with the law, the stall fade, the saturation and the thrust
    scale, as ``rhs(t, s) -> ds/dt`` on the 8 floats of a flight's state; ``last[0]`` is the
    applied ``(u_v, u_h, t_go)`` of its last call."""
    heading = float(law.heading)
    lx, ly = -math.sin(heading), math.cos(heading)
    a_max = None if max_lateral_accel is None else float(max_lateral_accel)

    command = getattr(law, "evaluate", None)  # (t, (x, y, z, vx, vy, vz)) -> (u_v, u_h, t_go)
    if command is None:

        def command(t, s):
            x, yy, z, vx, vy, vz = s
            cmd = law(t, (x, yy, z), (vx, vy, vz))
            return cmd.u_v, cmd.u_h, cmd.t_go

    last = [None]  # the applied (u_v, u_h, t_go) of the last right-hand-side call
    sqrt, stall, scaled, frame = math.sqrt, STALL_SPEED, thrust_scale != 1.0, hop_frame_scalar

    def rhs(t, s):
        x, yy, z, vx, vy, vz, _, _ = s
        u_v, u_h, t_go = command(t, (x, yy, z, vx, vy, vz))
        V = sqrt(vx * vx + vy * vy + vz * vz)
        if V < stall:  # no direction normal to a velocity at rest: fade the thrust out
            u_v, u_h = u_v * V / stall, u_h * V / stall
        if a_max is not None:
            m = math.hypot(u_v, u_h)
            if m > a_max:
                u_v, u_h = u_v * a_max / m, u_h * a_max / m
        if scaled:
            u_v, u_h = u_v * thrust_scale, u_h * thrust_scale
        last[0] = (u_v, u_h, t_go)
        nx, ny, nz, hx, hy, hz = frame((vx, vy, vz), (lx, ly))
        ax = u_v * nx + u_h * hx
        ay = u_v * ny + u_h * hy
        az = u_v * nz + u_h * hz - g
        uu = u_v * u_v + u_h * u_h
        return [vx, vy, vz, ax, ay, az, 0.5 * uu, sqrt(uu)]

    return rhs, last


def _hovers(speed, spell, y, when=""):
    """Why a flight hovers: below ``speed`` (m/s) for ``spell`` s at the state ``y``."""
    return (f"the robot hovers at its energy ceiling: below {speed:g} m/s for {spell:.2f} s at "
            f"({y[0]:.2f}, {y[1]:.2f}, {y[2]:.2f}), {when}held up by the lateral thrust (the "
            f"law cannot bring it to the aim)")


def _hover_check(g, t0=0.0, late=None):
    """``stop(t, y)`` of a flight started at ``t0`` (s): why it hovers, or None. Below
    :data:`STALL_SPEED` for longer than :func:`hover_time`; or below :data:`HOVER_SPEED` for
    longer than ``hover_time(g, HOVER_SPEED)`` counted from ``late`` s after ``t0`` (a planned
    flight's :func:`hover_late`; None: never) at the earliest."""
    t_hover, t_crawl = hover_time(g), hover_time(g, HOVER_SPEED)
    stall, crawl = STALL_SPEED, HOVER_SPEED
    slow_since = [None]  # when the speed last fell below STALL_SPEED (None: it is above)
    crawl_since = [None]  # ... below HOVER_SPEED

    def hovering(t, y):
        vx, vy, vz = y[3], y[4], y[5]
        V2 = vx * vx + vy * vy + vz * vz
        if V2 >= crawl * crawl:
            slow_since[0] = crawl_since[0] = None
            return None
        if crawl_since[0] is None:
            crawl_since[0] = t
        if V2 >= stall * stall:
            slow_since[0] = None
        elif slow_since[0] is None:
            slow_since[0] = t
        if slow_since[0] is not None and t - slow_since[0] > t_hover:
            return _hovers(stall, t - slow_since[0], y)
        if late is not None and t - max(crawl_since[0], t0 + late) > t_crawl:
            return _hovers(crawl, t - crawl_since[0], y,
                           f"{t - t0:.2f} s after the start, {HOVER_LATE:g} times the plan's "
                           f"flight time and more, ")
        return None

    return hovering


def _integrate_dp45(rhs, last, contact, span, y0, solver, hovering):
    """The flight on :func:`~hopmission.guidance.integrate.dopri45`: ``(t, Y (8, N), commands
    (N, 3), FlightEnd)``, the command at each recorded state the one of its FSAL evaluation."""
    res = dopri45(
        rhs,
        span,
        y0.tolist(),
        control=StepControl(rtol=solver.rtol, atol=solver.atol, max_step=solver.max_step,
                            max_steps=solver.max_steps,
                            stall=(STALL_WINDOW, STALL_PROGRESS * (span[1] - span[0]))),
        hooks=Hooks(event=contact, aux=lambda: last[0], stop=hovering,
                    quadrature=(6,)),  # the effort by Simpson's rule on the accepted steps
    )
    ts = np.array(res.t)
    N = len(res.t)  # np.fromiter on the flattened lists: a third of np.array's time
    Y = np.fromiter(chain.from_iterable(res.y), float, count=8 * N).reshape(N, 8).T
    cmds = np.fromiter(chain.from_iterable(res.aux), float, count=3 * N).reshape(N, 3)
    return ts, Y, cmds, FlightEnd(res.event and res.located, res.message, res.nfev)


def _integrate_solve_ivp(rhs, last, contact, span, y0, solver):
    """The flight on :func:`scipy.integrate.solve_ivp` (``solver.method``): as
    :func:`_integrate_dp45`, the commands evaluated again at the recorded states."""
    from scipy.integrate import solve_ivp  # imported here: slow to import, off by default

    sol = solve_ivp(
        lambda t, y: rhs(t, y.tolist()),
        span,
        y0,
        method=solver.method,
        rtol=solver.rtol,
        atol=solver.atol,
        events=contact,
        max_step=solver.max_step,
    )
    landed = sol.status == 1 and len(sol.t_events[0]) > 0
    ts, Y = sol.t, sol.y
    if landed:
        ts = np.append(ts[:-1], sol.t_events[0][0])
        Y = np.column_stack([Y[:, :-1], sol.y_events[0][0]])

    def applied(t, y):
        rhs(t, y)
        return last[0]

    cmds = np.array([applied(ti, yi) for ti, yi in zip(ts.tolist(), Y.T.tolist(), strict=True)])
    return ts, Y, cmds, FlightEnd(landed, sol.message, sol.nfev)


CONTACT_TOL = 1e-9
"""A landing is on the ground to this (m): ``|z - ground(x, y)| <= CONTACT_TOL``."""
SNAP_LIMIT = 1e-6
"""A located contact farther than :data:`CONTACT_TOL` from the ground, but within this (m), is
moved onto it (the root bracketed to the last bit of time on a face too steep or a ground
not continuous); farther is no contact."""


def _on_ground(Y, contact, t, message):
    """``(landed, message)`` of a located contact, its height in ``Y[:, -1]`` snapped onto the
    ground when it is within :data:`SNAP_LIMIT` of it but not :data:`CONTACT_TOL`."""
    y_end = Y[:, -1]
    gap = contact(t, y_end)
    if abs(gap) <= CONTACT_TOL:
        return True, message
    if abs(gap) <= SNAP_LIMIT:
        y_end[2] -= gap
        return True, message
    return False, (f"the ground contact was not located: the state found is {gap:+.3g} m from "
                   f"the ground at ({y_end[0]:.3f}, {y_end[1]:.3f})")


def launch_speed_for(rule, start, aim, gamma_i, g, slope=0.0):
    """Launch speed by rule: ``"ballistic"``, ``"seed"`` (paper, section 5) or a number (m/s)."""
    if isinstance(rule, str):
        if rule == "ballistic":
            return ballistic_launch_speed(start, aim, gamma_i, g)
        if rule == "seed":
            return seed_launch_speed(start, aim, gamma_i, g, slope)
        raise ValueError(f"launch speed rule must be 'ballistic', 'seed' or a number, got {rule!r}")
    speed = float(rule)
    if not speed > 0.0:
        raise ValueError(f"launch speed must be > 0 m/s, got {rule!r}")
    return speed


MIN_SURFACE_ANGLE = math.radians(2.0)
"""Launch and impact must make at least this angle with the ground along the hop (rad)."""


def surface_angle(ground, point, heading, step=1e-3):
    """Inclination of the ground along the heading at a point (rad, positive rising).

    Central difference of ``ground`` over ``±step`` metres along the heading.
    """
    c, s = math.cos(heading), math.sin(heading)
    x, y = float(point[0]), float(point[1])
    rise = ground(x + step * c, y + step * s) - ground(x - step * c, y - step * s)
    return math.atan2(rise, 2.0 * step)


def launch_blocked(ground, start, heading, gamma_i):
    """Why a launch at ``gamma_i`` (rad) along ``heading`` (rad) from ``start`` does not clear
    the ground (by :data:`MIN_SURFACE_ANGLE`), or None when it does."""
    up = surface_angle(ground, start, heading)
    if gamma_i - up >= MIN_SURFACE_ANGLE:
        return None
    return (f"launch at {math.degrees(gamma_i):.2f}° does not clear the ground, which rises at "
            f"{math.degrees(up):.2f}° along the hop at the start")


def check_ground(law, ground, start, gamma_i):
    """Refuse hops the ground makes impossible, before launch.

    Raises :class:`InfeasibleHop` when the launch points into the ground, when the commanded
    impact is shallower than the ground along the hop at the aim (the robot would meet the
    ground before the aim), each with less than :data:`MIN_SURFACE_ANGLE` to spare, or when
    the planned path passes below the ground.

    Parameters
    ----------
    law : Law
        The prepared hop (its ``heading``, ``aim``, ``gamma_f`` and ``plan``).
    ground : callable
        ``ground(x, y) -> height`` (m).
    start : array_like, shape (3,)
        Launch point (m).
    gamma_i : float
        Launch flight-path angle (rad).
    """
    heading, aim = law.heading, law.aim
    blocked = launch_blocked(ground, start, heading, gamma_i)
    if blocked:
        raise InfeasibleHop(blocked)
    down = surface_angle(ground, aim, heading)
    if down - law.gamma_f < MIN_SURFACE_ANGLE:
        raise InfeasibleHop(
            f"impact angle {math.degrees(law.gamma_f):.2f}° is not "
            f"{math.degrees(MIN_SURFACE_ANGLE):.0f}° steeper than the ground at the aim "
            f"({math.degrees(down):.2f}° along the hop): the robot would meet the ground first"
        )
    plan = getattr(law, "plan", None)
    if plan is not None:
        check_clearance(plan, ground)


def check_clearance(plan, ground, height=None):
    """Refuse a planned hop whose path passes below the ground or leaves it.

    Parameters
    ----------
    plan : HopPlan
        The planned hop.
    ground : callable
        ``ground(x, y) -> height`` (m), ``nan`` outside the terrain.
    height : callable, optional
        The same on arrays (one call for all the plan's nodes); used instead of ``ground``
        when given.

    Raises
    ------
    InfeasibleHop
        Naming where and when the planned path meets the ground, or leaves the terrain.
    """
    P = plan.positions[1:-1]
    if height is not None:
        h = np.asarray(height(P[:, 0], P[:, 1]), dtype=float)
    else:
        h = np.array([ground(x, y) for x, y in P[:, :2].tolist()])
    if not np.all(np.isfinite(h)):
        k = int(np.flatnonzero(~np.isfinite(h))[0])
        raise InfeasibleHop(
            f"the planned arc leaves the terrain at ({P[k, 0]:.2f}, {P[k, 1]:.2f}), "
            f"{plan.t[k + 1]:.2f} s after launch"
        )
    gap = P[:, 2] - h
    tol = 1e-6 * max(1.0, float(np.hypot(plan.x[-1], plan.z[-1])))
    if np.any(gap < -tol):
        k = int(np.argmin(gap))
        raise InfeasibleHop(
            f"the planned arc passes {-gap[k]:.3f} m below the ground at "
            f"({P[k, 0]:.2f}, {P[k, 1]:.2f}), {plan.t[k + 1]:.2f} s after launch"
        )


ARRIVAL_TOL = 0.05
"""An unsaturated flight of a law must land this close to its aim (m), or within
:data:`ARRIVAL_REL` of the hop's length if that is more, else the hop is refused
(:func:`check_arrival`)."""
ARRIVAL_REL = 1e-5
"""The arrival tolerance relative to the hop's length (a 2 000 km hop lands metres off)."""
T_MAX_FACTOR = 20.0
"""A flight is given at most this many times the hop's expected flight time (and 60 s at
least) to meet the ground (:func:`flight_bounds`)."""
STEPS_PER_FLIGHT = 500
"""The longest integration step is the expected flight time over this (and 0.2 s at least), so
a flight takes at most ``T_MAX_FACTOR · STEPS_PER_FLIGHT`` steps of that length
(:func:`flight_bounds`)."""
MAX_FLIGHT_STEPS = 10 * STEPS_PER_FLIGHT
"""A mission's flight gives up after this many steps (not landed): ten times as many as a
flight at its longest step takes to its expected flight time (a flight that lands at its aim
takes a few hundred, at most 800 over random hops of every law), so more means the law has
driven the step down (a command of thousands of m/s² that does not bring the robot down:
minutes of integration)."""


STALL_WINDOW = 100
"""A flight that advances less than :data:`STALL_PROGRESS` of its ``t_max`` over this many tries
of its integrator gives up (not landed) as it would at its step budget: a law that drives the
step down to nanoseconds would otherwise spend the rest of the budget (and, batched, hold the
whole batch for it)."""
STALL_PROGRESS = 1e-4
"""See :data:`STALL_WINDOW` (a fraction of ``t_max``, itself at least 60 s)."""


def flight_bounds(law, r0, v0):
    """``(t_max, max_step)`` for :func:`fly` (s): the work of a flight, bounded by the hop.

    The expected flight time ``t_e`` is the plan's ``t_f`` for a law that follows one, else the
    law's time to go at launch (``law.time_to_go_at``); ``t_max = max(60 s, T_MAX_FACTOR t_e)``
    and ``max_step = max(0.2 s, t_e / STEPS_PER_FLIGHT)``: a slow hop on a small body (flight
    times of hours) is given its time, in a bounded number of steps, and a hop of a few
    seconds keeps the 0.2 s step and 60 s limit of :func:`fly`.
    """
    plan = getattr(law, "plan", None)
    t_e = None
    if plan is not None:
        t_e = float(plan.t_f)
    elif hasattr(law, "time_to_go_at"):
        t_e = float(law.time_to_go_at(np.asarray(r0, float), np.asarray(v0, float)))
        if hasattr(law, "reset"):
            law.reset()
    if t_e is None or not math.isfinite(t_e) or t_e <= 0.0:
        return 60.0, 0.2
    return max(60.0, T_MAX_FACTOR * t_e), max(0.2, t_e / STEPS_PER_FLIGHT)


def check_arrival(flight, max_lateral_accel=None, name="the law", tol=None):
    """Refuse a hop whose flight, with the thruster unsaturated, does not land at the aim.

    An unsaturated guided flight that lands farther than ``tol`` from its aim shows that the
    law cannot fly the hop (its time to go is inconsistent with the path the lateral thrust
    can bend, or the ground is met before the aim): the landing the planner predicted the
    bounces from is not where the robot arrives.

    Parameters
    ----------
    flight : Flight
        A landed flight of the nominal launch.
    max_lateral_accel : float, optional
        Thruster limit (m/s²); a flight that reached it is not checked (its miss is the
        thruster's).
    name : str, optional
        Names the law in the message.
    tol : float, optional
        Largest miss (m); default the larger of :data:`ARRIVAL_TOL` and :data:`ARRIVAL_REL`
        times the distance from the flight's start to its aim.

    Raises
    ------
    InfeasibleHop
    """
    if max_lateral_accel is not None and flight.max_lateral_accel >= max_lateral_accel * (
            1.0 - 1e-9):
        return
    if tol is None:
        tol = max(ARRIVAL_TOL, ARRIVAL_REL * float(np.linalg.norm(flight.aim - flight.r[0])))
    if not flight.miss <= tol:
        x, y, _ = flight.landing_position.tolist()
        raise InfeasibleHop(
            f"{name} does not bring the robot to the aim: its flight lands {flight.miss:.3g} m "
            f"from it, at ({x:.2f}, {y:.2f}) after {flight.flight_time:.3g} s, with the "
            f"thruster unsaturated"
        )


def prepare_hop(hop, g, *, speed, settings=None, thruster=None, plan=None):
    """Everything done before launch: the in-flight law for the hop.

    Parameters
    ----------
    hop : Hop
        Start and aim (m), launch and commanded impact flight-path angles (rad).
    g : float
        Gravity (m/s²).
    speed : float
        Planned launch speed (m/s).
    settings : LawSettings, optional
        The law, by its name ``time_to_go`` in :data:`hopmission.guidance.laws.REGISTRY`:
        ``"planned"`` (default) plans the minimum-effort hop
        (:func:`hopmission.guidance.plan.plan_hop`) and follows it
        (:class:`hopmission.guidance.laws.PlannedLaw`); the others fly
        :class:`hopmission.guidance.laws.GenexLaw` with that time-to-go estimator. With its
        GENEX ``order``, terminal floor ``t_floor`` (s) and, for the GENEX laws,
        ``gravity_compensation``.
    thruster : Thruster, optional
        Its limit ``max_lateral_accel`` (m/s²); the plan uses at most
        :data:`PLAN_ACCEL_MARGIN` of it.
    plan : HopPlan, optional
        A plan of this hop made beforehand (while choosing ``γ_f``), for the laws that follow
        one (``"planned"``, which then does not plan again); the others ignore it.

    Returns
    -------
    Law
        :class:`~hopmission.guidance.laws.PlannedLaw` or
        :class:`~hopmission.guidance.laws.GenexLaw` for the names above.
    """
    settings = LawSettings() if settings is None else settings
    time_to_go = settings.time_to_go
    prepare = REGISTRY.get(time_to_go) if isinstance(time_to_go, str) else None
    if prepare is None:
        raise ValueError(f"time_to_go must be one of {TIME_TO_GO_MODES}, got {time_to_go!r}")
    return prepare(hop, g, speed=speed, settings=settings, thruster=thruster, plan=plan)


def fly_hop(hop, surface, *, launch=None, settings=None, thruster=None, solver=None):
    """Plan, launch and fly one hop.

    Parameters
    ----------
    hop : Hop
        Start and aim (m), launch and commanded impact flight-path angles (rad).
    surface : Surface
        Gravity (m/s²) and the ground ``ground(x, y) -> height`` (m). Without a ground: the
        plane through ``start`` and ``aim`` that is level across the hop.
    launch : Launch, optional
        The launch speed rule (:func:`launch_speed_for`), the landing slope of the ``"seed"``
        rule (rad) and the launch error ``(Δγ (rad), Δψ (rad), ΔV/V)`` of the actual launch
        against the planned one: the plan is made for the planned launch, the flight starts
        from the actual one. Default: ballistic, exact.
    settings : LawSettings, optional
        The law (see :func:`prepare_hop`).
    thruster : Thruster, optional
        See :func:`fly` (its limit also bounds the plan, :func:`prepare_hop`).
    solver : Solver, optional
        See :func:`fly`.

    Returns
    -------
    Flight
    """
    launch = Launch() if launch is None else launch
    start, aim, gamma_i, g = hop.start, hop.aim, hop.gamma_i, surface.g
    speed = launch_speed_for(launch.speed, start, aim, gamma_i, g, launch.slope)
    law = prepare_hop(hop, g, speed=speed, settings=settings, thruster=thruster)
    d_gamma, d_psi, d_speed = launch.error
    v0 = launch_velocity(start, aim, gamma_i + d_gamma, speed * (1.0 + d_speed), d_psi)
    if surface.ground is None and surface.height is None:
        surface = replace(surface, ground=_ramp(start, aim))
    check_ground(law, surface.ground_of(0), start, gamma_i)
    return fly(law, start, v0, surface, thruster=thruster, solver=solver)


def _ramp(start, aim):
    """Plane through start and aim, level across the hop direction."""
    sx, sy, sz = start.tolist()
    dx, dy, dz = (aim - start).tolist()
    L2 = dx * dx + dy * dy
    k = dz / L2

    def ground(x, y):
        return sz + k * ((x - sx) * dx + (y - sy) * dy)

    return ground
