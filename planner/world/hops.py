"""One hop flown for many rows at once: launched, flown, landed and settled.

A campaign flies each hop for all its runs, a robust choice flies a candidate pair's dispersed
outcomes, and a plan flies its one launch; they launch by the same rules, here, stated once:

* **Heading**: a row launches toward the aim from where it *believes* it starts -- its
  navigation estimate, which is the true start when the mission has no ``navigation:`` -- plus
  its heading error. The robot can only point the launch from what it knows; the flight then
  starts from the true start.
* **Elevation**: the launch angle plus the row's error.
* **Speed**: the planned launch speed plus the row's error (m/s), kept at least
  :data:`MIN_SPEED_SHARE` of the planned speed: a launch error never reverses the launch.
* **Thrust**: the delivered / commanded acceleration, ``1 +`` the row's error, kept at least
  :data:`MIN_THRUST_SCALE` (:meth:`LaunchErrors.drawn`).

:func:`fly_rows` flies the launches (:func:`hopmission.guidance.batch.fly_batch`, or
:func:`hopmission.guidance.navigation.fly_navigated_runs` on the estimated state) and
:func:`settle_landed` runs the settle chains of every landed row in one batch
(:func:`hopmission.planner.world.bounce.settle_many`), over the map raised by its error where a
row's ground is (:func:`hopmission.planner.decide.robust.map_raise`).

The plan flies its one launch here too (:func:`fly_one`, recorded: the flight's history and
the chain's arcs, for the recording): a plan, a campaign and a robust choice launch, fly and
settle a hop by the same rules and code. One un-navigated launch is flown by the scalar driver
(:func:`hopmission.guidance.fly`, the same method on floats), which in a plan costs a thirtieth
of the batched driver on one row (bench/RESULTS.md, "The plan's flight").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hopmission.guidance import Hop, LawSettings, Surface, Thruster, fly, prepare_hop
from hopmission.guidance.batch import BATCH_SOLVER, LANDED, BatchFlight, Runs, fly_batch

from .bounce import LandingState, settle_many

__all__ = ["MIN_SPEED_SHARE", "MIN_THRUST_SCALE", "Vehicle", "World", "HopToFly", "LaunchErrors",
           "launch_speeds", "launch_velocities", "Launches", "fly_rows", "fly_one", "BounceShifts",
           "TILT_STREAM", "touchdown_tilts", "Landed", "settle_landed"]

MIN_SPEED_SHARE = 0.01
"""A dispersed launch speed is at least this share of the planned one."""
MIN_THRUST_SCALE = 0.05
"""A dispersed thrust scale (delivered / commanded acceleration) is at least this."""


@dataclass(frozen=True, eq=False)
class Vehicle:
    """What flies every hop of a mission.

    Attributes
    ----------
    launch_angle : float
        Planned launch elevation (rad), ``robot.launch_angle_deg``.
    max_lateral_accel : float or None
        Thruster limit (m/s²), ``robot.max_lateral_accel``.
    thruster_elevation : float or None
        Fixed thruster elevation in the hop frame (rad), ``robot.thruster_elevation_deg``.
    navigation : hopmission.guidance.navigation.NavSettings or None
        Fly on the estimated state with these settings; None: on the true state.
    """

    launch_angle: float
    max_lateral_accel: float | None = None
    thruster_elevation: float | None = None
    navigation: object = None

    @classmethod
    def of(cls, robot, navigation=None):
        """The vehicle of a mission's ``robot`` (:class:`~hopmission.planner.mission.Robot`)
        and its ``navigation`` settings."""
        return cls(float(robot.launch_angle), robot.max_lateral_accel,
                   robot.thruster_elevation, navigation)


@dataclass(frozen=True, eq=False)
class World:
    """Where a hop lands and settles.

    Attributes
    ----------
    terrain : hopmission.planner.world.terrain.Terrain
        The map.
    g : float
        Gravity (m/s²).
    bounce : hopmission.planner.world.bounce.BounceSettings
        The bounce settings.
    """

    terrain: object
    g: float
    bounce: object


@dataclass(frozen=True, eq=False)
class HopToFly:
    """One hop as it was decided, the input of its guidance law.

    Attributes
    ----------
    start : ndarray, shape (3,)
        Where the law is planned from (m): the hop's start, or where the robot believes it is.
    aim : ndarray, shape (3,)
        The aim (m).
    gamma_f : float
        Commanded impact angle (rad).
    speed : float
        Launch speed (m/s).
    plan : hopmission.guidance.plan.HopPlan or None
        The pre-launch minimum-effort plan the ``planned`` law tracks (made while choosing).
    """

    start: np.ndarray
    aim: np.ndarray
    gamma_f: float
    speed: float
    plan: object = None

    def law(self, vehicle, guidance, g):
        """The hop's guidance law (:func:`hopmission.guidance.prepare_hop`) for ``vehicle``
        under the mission's ``guidance`` settings and gravity ``g`` (m/s²)."""
        return prepare_hop(Hop(self.start, self.aim, vehicle.launch_angle, self.gamma_f), g,
                           speed=self.speed,
                           settings=LawSettings(guidance.time_to_go, guidance.order),
                           thruster=Thruster(vehicle.max_lateral_accel), plan=self.plan)


@dataclass(frozen=True, eq=False)
class LaunchErrors:
    """The launch errors of ``N`` rows.

    Attributes
    ----------
    angle, heading : ndarray, shape (N,)
        Elevation and heading errors (rad).
    speed : ndarray, shape (N,)
        Launch-speed error (m/s).
    thrust : ndarray, shape (N,) or None
        Thrust scale, delivered / commanded acceleration (None: 1).
    """

    angle: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    thrust: np.ndarray | None = None

    @classmethod
    def drawn(cls, dispersions, z_angle, z_heading, z_speed, z_thrust):
        """The errors of standard normal draws under the mission's ``dispersions:`` (their
        standard deviations times the draws; the thrust scale ``1 + σ z``, kept at least
        :data:`MIN_THRUST_SCALE`)."""
        d = dispersions
        return cls(angle=float(d.launch_angle) * z_angle,
                   heading=float(d.launch_heading) * z_heading,
                   speed=float(d.launch_speed) * z_speed,
                   thrust=np.maximum(1.0 + float(d.thrust_scale) * z_thrust, MIN_THRUST_SCALE))

    @classmethod
    def none(cls, n):
        """``n`` rows without errors."""
        z = np.zeros(n)
        return cls(angle=z, heading=z, speed=z)

    def take(self, rows):
        """The errors of ``rows`` (an index array)."""
        return LaunchErrors(self.angle[rows], self.heading[rows], self.speed[rows],
                            None if self.thrust is None else self.thrust[rows])


def launch_speeds(speed, error):
    """Dispersed launch speeds (m/s): the planned ``speed`` plus ``error``, kept at least
    :data:`MIN_SPEED_SHARE` of it (arrays broadcast)."""
    return np.maximum(speed + error, MIN_SPEED_SHARE * speed)


def launch_velocities(believed, aim, launch_angle, speed, errors):
    """Launch velocities (m/s) of ``N`` rows by the rules of the module docstring.

    Parameters
    ----------
    believed : ndarray, shape (N, 3)
        Where each row believes it starts (m).
    aim : array_like, shape (3,) or (N, 3)
        The aim, or each row's (m).
    launch_angle : float
        Planned launch elevation (rad).
    speed : float
        Planned launch speed (m/s).
    errors : LaunchErrors
        Each row's errors.

    Returns
    -------
    ndarray, shape (N, 3)
    """
    aim = np.asarray(aim, dtype=float)
    psi = np.arctan2(aim[..., 1] - believed[:, 1], aim[..., 0] - believed[:, 0])
    psi = psi + errors.heading
    gam = launch_angle + errors.angle
    V = launch_speeds(speed, errors.speed)
    c = np.cos(gam)
    return V[:, None] * np.stack([c * np.cos(psi), c * np.sin(psi), np.sin(gam)], axis=1)


@dataclass(frozen=True, eq=False)
class Launches:
    """``N`` launches of one hop, as :func:`fly_rows` flies them.

    Attributes
    ----------
    start : ndarray, shape (N, 3)
        True starts (m).
    velocity : ndarray, shape (N, 3)
        Launch velocities (m/s, :func:`launch_velocities`).
    thrust : ndarray, shape (N,) or None
        Thrust scale per row (None: 1).
    lift : callable or None
        The map's error under each row (``ground_offset`` of
        :func:`~hopmission.guidance.batch.fly_batch`;
        :func:`hopmission.planner.decide.robust.map_raise`).
    moves : hopmission.guidance.laws.base.Moves or None
        Row ``i`` flies the law moved by its move.
    knowledge : tuple of ndarray or None
        With navigation: each row's ``(X, P, E)`` at the start.
    rngs : numpy.random.Generator or list of them, or None
        With navigation: the sensor draws, one generator or one per row.
    bounds : tuple of float or None
        ``(t_max, max_step)`` (s) of every row's flight,
        :func:`~hopmission.guidance.flight.flight_bounds` of the hop's nominal launch (a
        navigated flight takes ``t_max``); None: those of
        :data:`~hopmission.guidance.batch.BATCH_SOLVER` (60 s or 20× the plan's flight time,
        0.2 s).
    """

    start: np.ndarray
    velocity: np.ndarray
    thrust: np.ndarray | None = None
    lift: object = None
    moves: object = None
    knowledge: tuple | None = None
    rngs: object = None
    bounds: tuple | None = None

    def solver(self):
        """The rows' integration: :data:`~hopmission.guidance.batch.BATCH_SOLVER` within
        :attr:`bounds`."""
        if self.bounds is None:
            return BATCH_SOLVER
        t_max, max_step = self.bounds
        return replace(BATCH_SOLVER, t_max=t_max, max_step=max_step)

    def surface(self, world):
        """Gravity and the ground of ``world``, raised under each row by :attr:`lift`."""
        return Surface(world.g, world.terrain.ground(), world.terrain.height, self.lift)


def fly_rows(law, launches, world, vehicle, *, record=False, reference=False):
    """Fly ``N`` launches of one hop to the ground.

    Parameters
    ----------
    law : Law
        The hop's law (:func:`hopmission.guidance.prepare_hop`).
    launches : Launches
        The rows: true starts, launch velocities, thrust scales, the map's error, moves, and
        with navigation what each row knows and its sensor draws.
    world : World
        The map and gravity.
    vehicle : Vehicle
        Thruster limits, and the navigation that flies on the estimate.
    record : bool, optional
        Keep every row's flight history (and :func:`settle_landed` then every chain's).
    reference : bool, optional
        With navigation: also fly each row on the true state, for the landing the estimate
        cost it (:attr:`~hopmission.guidance.navigation.NavBatch.reference_landing`).

    Returns
    -------
    hopmission.guidance.batch.BatchFlight
        With navigation, the navigated batch (its estimates and covariances at landing).
    """
    nav = vehicle.navigation
    start, v0, thrust = launches.start, launches.velocity, launches.thrust
    moves, rngs, knowledge = launches.moves, launches.rngs, launches.knowledge
    surface, solver = launches.surface(world), launches.solver()
    if nav is None:
        return fly_batch(law, Runs(start, v0, thrust, moves), surface,
                         thruster=Thruster(vehicle.max_lateral_accel, vehicle.thruster_elevation),
                         solver=solver, record=record)
    from hopmission.guidance.navigation import Launches, NavOptions, fly_navigated_runs

    return fly_navigated_runs(law, Launches(start, v0, rngs, knowledge, thrust, moves), surface,
                              nav, NavOptions(t_max=solver.t_max,
                                              max_lateral_accel=vehicle.max_lateral_accel,
                                              thruster_elevation=vehicle.thruster_elevation,
                                              reference=reference), record=record)


def fly_one(law, launches, world, vehicle):
    """:func:`fly_rows` of one launch, recorded and with its reference: the plan's flight of
    each hop.

    Un-navigated, the launch is flown by the scalar driver
    (:func:`hopmission.guidance.flight.fly`: the same Dormand-Prince method on floats, to the
    same bounds): in a plan's flights the batched driver on one row costs about 30 times the
    scalar one's CPU, 14 % more for the whole plan (bench/RESULTS.md, "The plan's flight").
    On the estimate it is the navigated loop of :func:`fly_rows`, whose one-row form is its
    own.

    Parameters
    ----------
    law, launches, world, vehicle
        As :func:`fly_rows`, ``launches`` of one row.

    Returns
    -------
    hopmission.guidance.batch.BatchFlight
        One row, its flight recorded (with navigation, the navigated batch).
    """
    if vehicle.navigation is not None or len(launches.start) != 1:
        return fly_rows(law, launches, world, vehicle, record=True, reference=True)
    surface = launches.surface(world)
    runs = Runs(launches.start, launches.velocity, launches.thrust, launches.moves)
    thruster = Thruster(vehicle.max_lateral_accel, vehicle.thruster_elevation)
    f = fly(runs.law_of(law, 0), runs.r0[0], runs.v0[0], surface,
            thruster=replace(thruster, scale=float(runs.scales(thruster)[0])),
            solver=launches.solver())
    return BatchFlight.of([f], surface)


@dataclass(frozen=True, eq=False)
class BounceShifts:
    """Each row's shift of the surface coefficients in its settle chain, and of its body's
    attitude at touchdown.

    Attributes
    ----------
    restitution : ndarray, shape (N,) or None
        Added to every patch's restitution (clipped to [0, 1]).
    friction : ndarray, shape (N,) or None
        Added to the friction coefficient (the ``impulse`` model).
    tilt : ndarray, shape (N, 3) or None
        Turns the body's attitude at touchdown by this rotation vector (rad, world axes; the
        ``mujoco`` model, :attr:`~.chain.LandingState.tilt`).
    """

    restitution: np.ndarray | None = None
    friction: np.ndarray | None = None
    tilt: np.ndarray | None = None


TILT_STREAM = 0x74696c74
"""Key of the streams of attitude tilts at touchdown (``dispersions.touchdown_tilt_deg``), two
normals per hop (about the hop's along- and cross-track axes): a campaign run's
``SeedSequence([seed, TILT_STREAM])``, a robust choice's ``SeedSequence([seed, 7919, hop,
TILT_STREAM])``; a stream of their own, so that every other draw is as without them."""


def touchdown_tilts(sigma, heading, z):
    """Tilts of the attitude at touchdown (rotation vectors, rad, world axes) of standard normal
    draws: ``σ (z_a e_along + z_c e_across)``, ``e_along = (cos ψ, sin ψ, 0)`` and ``e_across =
    (-sin ψ, cos ψ, 0)`` the hop's horizontal along- and cross-track axes.

    Parameters
    ----------
    sigma : float
        σ of the turn about each axis (rad), ``dispersions.touchdown_tilt_deg``.
    heading : float or ndarray, shape (...)
        The hop's heading ψ (rad), broadcast against the draws' leading axes.
    z : ndarray, shape (..., 2)
        Standard normal draws: about the along-track axis, about the cross-track axis.

    Returns
    -------
    ndarray, shape (..., 3)
        :attr:`BounceShifts.tilt` (:attr:`~.chain.LandingState.tilt`): horizontal vectors.
    """
    c, s = np.cos(heading), np.sin(heading)
    zero = np.zeros_like(c)
    along, across = np.stack([c, s, zero], axis=-1), np.stack([-s, c, zero], axis=-1)
    return sigma * (z[..., 0:1] * along + z[..., 1:2] * across)


@dataclass(frozen=True, eq=False)
class Landed:
    """The settle chains of the landed rows of a batch of flights.

    Attributes
    ----------
    rows : ndarray of int, shape (L,)
        The landed rows (positions in the batch).
    raise_ : ndarray, shape (L,)
        The map's error under each landing (m): the chains ran on the map lowered by it.
    chains : hopmission.planner.world.chain.SettleBatch
        Their chains, on the lowered map (with :attr:`~.chain.SettleBatch.records` when the
        flights were recorded).
    """

    rows: np.ndarray
    raise_: np.ndarray
    chains: object

    @property
    def records(self):
        """Each landed row's whole chain (:class:`~.chain.Bounces`), raised back onto the true
        ground, None where it failed; None when the flights were not recorded."""
        if self.chains.records is None:
            return None
        return tuple(None if b is None else b.raised(float(dz))
                     for b, dz in zip(self.chains.records, self.raise_.tolist(), strict=True))

    @property
    def settle(self):
        """Settle points (m), raised back onto the true ground; nan where a chain failed."""
        return np.where(self.chains.ok[:, None],
                        self.chains.settle + self.raise_[:, None] * (0.0, 0.0, 1.0), np.nan)


def settle_landed(world, bf, *, heading, label, lift=None, shifts=None):
    """The settle chains of every landed row of ``bf`` at once (:class:`Landed`); of a
    recorded batch (``bf.flights``, :func:`fly_rows` with ``record``), with every chain's
    record, for the recording.

    Parameters
    ----------
    world : World
        The map, gravity and bounce settings.
    bf : hopmission.guidance.batch.BatchFlight
        The flights.
    heading : float or ndarray, shape (N,)
        The hop's heading (rad), for the chain of a vertical landing.
    label : str
        Names the hop in the failure messages.
    lift : callable, optional
        The map's error (:func:`fly_rows`): each chain runs from the landing lowered by it,
        on the map (its settle point then raised back, :attr:`Landed.settle`).
    shifts : BounceShifts, optional
        Each row's shift of the restitution and the friction coefficient.
    """
    shifts = BounceShifts() if shifts is None else shifts
    restitution_shift, friction_shift = shifts.restitution, shifts.friction
    rows = np.flatnonzero(bf.status == LANDED)
    rl, vl = bf.landing_position[rows], bf.landing_velocity[rows]
    raise_ = np.zeros(rows.size) if lift is None else np.asarray(
        lift(rows, rl[:, 0], rl[:, 1]), dtype=float)
    low = rl - np.stack([np.zeros(rows.size), np.zeros(rows.size), raise_], axis=1)
    hd = heading if np.ndim(heading) == 0 else np.asarray(heading)[rows]
    chains = settle_many(world.terrain, LandingState(
        low, vl, heading=hd,
        restitution_shift=None if restitution_shift is None
        else np.asarray(restitution_shift)[rows],
        friction_shift=None if friction_shift is None
        else np.asarray(friction_shift)[rows],
        tilt=None if shifts.tilt is None else np.asarray(shifts.tilt)[rows]), world.g,
        world.bounce, label=label,
        record=bf.flights is not None)
    return Landed(rows=rows, raise_=raise_, chains=chains)
