"""Sequential execution of a mission: choose → (route) → fly → land → bounce → settle → next.

Hop ``k + 1`` starts at rest on the terrain where hop ``k`` settled. For every hop the planner
chooses the impact angle and aim (:mod:`hopmission.planner.decide.choose`), makes the pre-launch
plan (:func:`hopmission.guidance.prepare_hop`), launches with the launch rule from the *actual*
start (plus the mission's launch dispersion, drawn from the seed), flies the closed loop to ground
contact on the terrain and runs the bounce chain from the actual landing state, through the hop
pipeline that campaigns and robust choices use (:func:`hopmission.planner.world.hops.fly_one`,
the one-launch form of :func:`~hopmission.planner.world.hops.fly_rows`, and
:func:`~hopmission.planner.world.hops.settle_landed`). A hop that cannot be flown directly
is routed through intermediate landing sites (:mod:`hopmission.planner.decide.route`) when
``planner.routing: auto``.

Mission time runs on: a hop launches at the instant the previous one settled.

The result types (:class:`HopRecord`, :class:`Event`, :class:`VariantRun`, :class:`MissionResult`)
live in :mod:`hopmission.planner.execute.results` and are importable from here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hopmission.guidance import InfeasibleHop
from hopmission.guidance.flight import (
    T_MAX_FACTOR,
    check_arrival,
    check_ground,
    flight_bounds,
)
from hopmission.guidance.genex import predicted_effort
from hopmission.guidance.navigation import initial_knowledge, settle_knowledge

from ..decide.choose import ChoiceContext, HopToChoose, Spread, choose_impact_angle
from ..decide.policy import correction_choice
from ..decide.route import plan_route
from ..decide.workers import using
from ..errors import MissionError
from ..events import Event
from ..mission import Mission
from ..reach import tolerance
from ..world.bounce import rest_point
from ..world.hops import (
    BounceShifts,
    HopToFly,
    LaunchErrors,
    Launches,
    Vehicle,
    World,
    fly_one,
    launch_velocities,
    settle_landed,
)
from .results import HopRecord, MissionResult, VariantRun, hop_events

__all__ = ["HopRecord", "Event", "VariantRun", "MissionResult", "Leg", "run_mission", "fly_leg"]


def _launch_velocity(m, start, aim, speed, rng=None):
    """The launch velocity (m/s) toward ``aim`` from ``start``, by the launch rules of
    :mod:`hopmission.planner.world.hops`; with ``rng`` and the mission's
    ``robot.launch_dispersion``, its errors drawn (elevation and heading in rad, the speed
    error relative to the planned speed)."""
    d = m.robot.launch_dispersion
    errors = LaunchErrors.none(1)
    if rng is not None and d is not None:
        dg, dpsi, dv = rng.normal(0.0, 1.0, 3) * np.array([d.angle, d.heading, d.speed])
        errors = LaunchErrors(np.array([dg]), np.array([dpsi]), np.array([speed * dv]))
    start = np.asarray(start, dtype=float)
    return launch_velocities(start[None], aim, m.robot.launch_angle, speed, errors)[0]


def _law_effort(law, start, v0, m):
    """Predicted effort of a hop without a finite planned one (m²/s³): the plan's, else the
    open-loop GENEX solution's from the launch over the law's time to go there."""
    plan = getattr(law, "plan", None)
    if plan is not None:
        return float(plan.effort)
    T = float(law.time_to_go_at(start, v0))
    law.reset()
    return float(predicted_effort((start, v0), (law.aim, law.final_velocity(start, v0)), T,
                                  m.guidance.order, m.gravity))


MAX_NAVIGATED_SAMPLES = 25_000
"""A hop flown on the estimated state takes at most this many IMU samples in its expected
flight time (8 min at 50 Hz): the navigated flight steps the filter sample by sample, about
0.5 ms each, and a longer one would hold a plan for minutes."""


@dataclass(frozen=True, eq=False)
class Leg:
    """One hop of a run to fly (:func:`fly_leg`).

    Attributes
    ----------
    hop : hopmission.planner.decide.choose.HopToChoose
        The hop as it is chosen: from where the robot believes it starts (its navigation
        estimate, else the true start) toward its target, with its fixed angle, label and
        index, what the robot knows and where the dispersed runs start (robust mode).
    start : ndarray, shape (3,)
        Where the robot truly starts (m).
    waypoint : int
        Index of the waypoint the hop serves.
    kind : str
        What the hop is for (:attr:`HopRecord.kind`): ``"waypoint"``, ``"via"``, ``"route"``
        or ``"correction"``.
    waypoint_label : str or None
        The waypoint's label.
    t_launch : float
        Mission time of the launch (s).
    choice : ImpactChoice or None
        The choice already made (while routing, or a correction's); None: chosen here.
    """

    hop: object
    start: np.ndarray
    waypoint: int
    kind: str = "waypoint"
    waypoint_label: str | None = None
    t_launch: float = 0.0
    choice: object = None

    @property
    def intermediate(self):
        """Whether the hop lands short of its waypoint (a via or routed site)."""
        return self.kind in ("via", "route")


def fly_leg(context, leg, rng, variant=None):
    """Choose, plan, launch, fly and settle one hop; returns its :class:`HopRecord`.

    With ``m.navigation`` the hop is planned and launched from ``leg.hop.knowledge`` (the
    robot's estimate of its start, :class:`hopmission.guidance.navigation.NavKnowledge`) and
    flown on its estimated state (:func:`hopmission.guidance.navigation.fly_navigated`); the
    record carries the navigated flight and the knowledge at rest after the settle.

    Parameters
    ----------
    context : hopmission.planner.decide.choose.ChoiceContext
        The mission run.
    leg : Leg
        The hop to fly.
    rng : numpy.random.Generator
        The run's draws (launch dispersion, navigation).
    variant : str, optional
        The label of the variant flown.

    Raises
    ------
    InfeasibleHop
        With the hop named, if the hop cannot be planned or flown.
    """
    m = context.mission
    hop = leg.hop
    choice = leg.choice if leg.choice is not None else choose_impact_angle(context, hop)
    speed = choice.launch_speed
    if m.robot.max_launch_speed is not None and speed > m.robot.max_launch_speed:
        raise InfeasibleHop(
            f"needs a launch speed of {speed:.3f} m/s, more than robot.max_launch_speed "
            f"= {m.robot.max_launch_speed:.3f} m/s"
        )
    # the plan was made while choosing γ_f
    law = HopToFly(hop.start, choice.aim, choice.gamma_f, speed, choice.plan).law(
        Vehicle.of(m.robot), m.guidance, m.gravity)
    bf, v0, v_nominal = _fly(m, leg, law, choice, rng)
    navigated = None if m.navigation is None else bf.flights[0]
    f = bf.flights[0] if navigated is None else navigated.flight
    if not np.isfinite(choice.predicted_effort):  # no plan: the law's own prediction
        choice = replace(choice, predicted_effort=_law_effort(law, hop.start, v_nominal, m))
    b = _settle(m, bf, law, hop.label)
    known = None if navigated is None else settle_knowledge(navigated, b.settle, m.navigation,
                                                            rng)
    return HopRecord(
        index=hop.index,
        variant=variant,
        waypoint=leg.waypoint,
        intermediate=leg.intermediate,
        kind=leg.kind,
        waypoint_label=leg.waypoint_label,
        start=np.asarray(leg.start, float).copy(),
        target=np.asarray(hop.target, float).copy(),
        launch_angle=m.robot.launch_angle,
        launch_speed=speed,
        launch_velocity=v0,
        launch_time=leg.t_launch,
        choice=choice,
        flight=f,
        bounces=b,
        plan=getattr(law, "plan", None),
        navigation=navigated,
        knowledge=known,
        rest=rest_point(m.terrain, b),
    )


def _fly(m, leg, law, choice, rng):
    """Launch the hop's ``law`` from the true start and fly it to the ground, one row of the
    hop pipeline (:func:`~hopmission.planner.world.hops.fly_one`, its history recorded):
    ``(batch, launch velocity, nominal launch velocity)``; on the estimated state with the
    mission's navigation. The nominal launch must arrive: the chain was predicted from the aim.

    Raises
    ------
    InfeasibleHop
        The launch does not clear the ground, the navigated flight would take too many IMU
        samples, the flight does not land, or the nominal one misses its arrival.
    """
    nav = m.navigation
    start, speed, gi = leg.hop.start, choice.launch_speed, m.robot.launch_angle
    check_ground(law, m.terrain.ground(), start, gi)
    v_nominal = _launch_velocity(m, start, choice.aim, speed)
    v0 = _launch_velocity(m, start, choice.aim, speed, rng)
    bounds = flight_bounds(law, start, v_nominal)
    world, vehicle = _world(m), Vehicle.of(m.robot, nav)
    knowledge = None
    if nav is not None:  # flown on the estimate, from the true start
        t_e = bounds[0] / T_MAX_FACTOR  # the hop's expected flight time (flight_bounds)
        samples = t_e * nav.imu.rate
        if samples > MAX_NAVIGATED_SAMPLES:
            raise InfeasibleHop(
                f"flown on the estimated state it would take {samples:,.0f} IMU samples "
                f"({t_e:.0f} s at navigation.imu.rate {nav.imu.rate:g} Hz), more than "
                f"{MAX_NAVIGATED_SAMPLES:,}: shorten the hop or lower the rate")
        k = leg.hop.knowledge
        knowledge = None if k is None else tuple(
            a[None] for a in (k.estimate, k.covariance, k.errors))
    bf = fly_one(law, Launches(np.asarray(leg.start, float)[None], v0[None], knowledge=knowledge,
                               rngs=rng, bounds=bounds), world, vehicle)
    f = bf.flights[0] if nav is None else bf.flights[0].flight
    if not f.landed:
        raise InfeasibleHop(f"did not meet the ground within {f.t[-1]:.1f} s ({f.message})")
    if nav is None:  # the nominal launch must arrive: the chain was predicted from the aim
        nominal = f if m.robot.launch_dispersion is None else fly_one(
            law, Launches(np.asarray(start, float)[None], v_nominal[None], bounds=bounds), world,
            vehicle).flights[0]
        if nominal.landed:
            check_arrival(nominal, m.robot.max_lateral_accel,
                          f"the {m.guidance.time_to_go} law")
    return bf, v0, v_nominal


def _world(m):
    """The mission's :class:`~hopmission.planner.world.hops.World`."""
    return World(m.terrain, m.gravity, m.bounce_settings)


def _settle(m, bf, law, label):
    """The recorded chain of the batch of one's landing
    (:func:`~hopmission.planner.world.hops.settle_landed`); raises what
    :func:`~hopmission.planner.world.bounce.settle` raises. Flown on the estimate, MuJoCo's
    body meets the ground face-first as the robot believes: turned by its attitude knowledge
    error at contact."""
    shifts = None
    if m.navigation is not None and m.bounce.model == "mujoco":
        shifts = BounceShifts(tilt=bf.errors[:, 3:6])
    landed = settle_landed(_world(m), bf, heading=law.heading, label=label, shifts=shifts)
    err = landed.chains.error(0)
    if err is not None:
        raise err
    return landed.records[0]


def _progress_line(m, label, k, w, what="toward"):
    """The progress line before hop ``k`` toward (or correcting toward) waypoint ``w``."""
    return f"{m.name}{'' if label is None else ' [' + label + ']'}: hop {k} {what} waypoints[{w}]"


def _run_one(context, label, rng, progress):
    """Fly one variant's run (its mission is ``context.mission``, its draws ``rng``): every
    waypoint's legs in turn, each from where the last one settled, then its corrections."""
    m = context.mission
    hops = []
    events = []
    pos = np.asarray(m.waypoints[0].position, dtype=float)
    know = None if m.navigation is None else initial_knowledge(pos, m.navigation, rng)
    t = 0.0
    spread = None  # robust mode: where the dispersed runs start the next hop, what they know
    for w in range(1, len(m.waypoints)):
        wp = m.waypoints[w]
        where = m.where(f"waypoints[{w}]")
        believed = pos if know is None else know.position
        k = len(hops)
        legs, route_events = plan_route(context, HopToChoose(
            believed, wp.position, fixed=wp.impact_angle, label=f"hop {k}", index=k,
            knowledge=know, spread=spread), w, t)
        events.extend(route_events)
        # an intermediate leg is an approach's via site when the legs came with its event
        via = any(e.kind == "approach" for e in route_events)
        for j, (target, intermediate, choice) in enumerate(legs):
            k = len(hops)
            fixed = wp.impact_angle if not intermediate and j == len(legs) - 1 else None
            if progress is not None:
                progress(_progress_line(m, label, k, w))
            hop = HopToChoose(pos if know is None else know.position, target, fixed=fixed,
                              label=f"hop {k}", index=k, knowledge=know, spread=spread)
            leg = Leg(hop, pos, w, "waypoint" if not intermediate else ("via" if via else "route"),
                      wp.label, t, choice)
            try:
                h = fly_leg(context, leg, rng, label)
            except InfeasibleHop as exc:
                reason = str(exc).removeprefix(f"hop {k}: ")
                raise InfeasibleHop(f"{where}: hop {k} cannot be flown: {reason}") from exc
            hops.append(h)
            events.extend(hop_events(h))
            pos, know, t = h.rest, h.knowledge, h.settle_time
            samples, known = h.choice.settle_samples, h.choice.knowledge_samples
            if samples is not None:  # centred on where this run settled (as far as it knows)
                samples = samples + ((pos if know is None else know.position)
                                     - h.choice.predicted.settle)
            spread = Spread.of(samples, known)  # the next hop's decision starts here
        for h in _corrections(context, wp, w, hops, label, rng, progress):
            hops.append(h)
            events.extend(hop_events(h))
            pos, know, t = h.rest, h.knowledge, h.settle_time
            spread = None  # a correction's choice is nominal: no outcomes to carry
    return VariantRun(label=label, mission=m, hops=tuple(hops), events=tuple(events))


def _corrections(context, wp, w, hops, label, rng, progress):
    """The correction hops toward waypoint ``w`` after its hop (``planner.max_corrections``):
    while the robot believes it rests farther than the tolerance from it, one more hop toward
    it, chosen in full from there (:func:`hopmission.planner.decide.policy.correction_choice`).
    Yields their records. A correction that cannot be planned ends the corrections (the
    waypoint stays missed); one that is planned and cannot be flown raises, as any hop.

    Raises
    ------
    InfeasibleHop
        A correction's flight that does not land, naming the waypoint and the hop.
    """
    m = context.mission
    tol = tolerance(m)
    if m.planner.max_corrections <= 0 or tol is None:
        return
    target = np.asarray(wp.position, float)
    h = hops[-1]
    for _ in range(m.planner.max_corrections):
        at = h.rest  # where it rests; what it believes:
        rest = at if h.knowledge is None else h.knowledge.position
        if not np.hypot(rest[0] - target[0], rest[1] - target[1]) > tol:
            return
        k = len(hops)
        if progress is not None:
            progress(_progress_line(m, label, k, w, "corrects toward"))
        try:
            choice = correction_choice(m, rest, target, f"hop {k}")
        except InfeasibleHop:  # no correction can be planned from here: the waypoint stays
            return  # missed, and the plan says so (planner.reach)
        leg = Leg(HopToChoose(rest, target, label=f"hop {k}", index=k, knowledge=h.knowledge),
                  at, w, "correction", wp.label, h.settle_time, choice)
        try:  # a correction that is planned and then cannot be flown fails like any hop
            h = fly_leg(context, leg, rng, label)
        except InfeasibleHop as exc:
            reason = str(exc).removeprefix(f"hop {k}: ")
            raise InfeasibleHop(f"{m.where(f'waypoints[{w}]')}: hop {k} (a correction) "
                                f"cannot be flown: {reason}") from exc
        yield h


def run_mission(mission: Mission, seed=None, progress=None, *,
                plan_navigation=None, workers=1) -> MissionResult:
    """Fly every hop of a mission (each variant in turn) and return the result.

    Parameters
    ----------
    mission : Mission
        A validated mission (:func:`hopmission.planner.mission.load_mission`).
    seed : int, optional
        Seed of the launch dispersion; default the mission's ``seed``, else 0.
    progress : callable, optional
        Called with a one-line status before each hop.
    plan_navigation : hopmission.guidance.navigation.NavSettings, optional
        For a mission flown on the truth (a campaign's nominal plan): the navigation its
        robust-mode outcomes fly with
        (:func:`~hopmission.planner.decide.choose.choose_impact_angle`).
    workers : int or None, optional
        Processes that evaluate a hop's independent candidates (an approach's via sites), this
        one included (:mod:`hopmission.planner.decide.workers`); None: every core. Default 1. The
        plan is the same for any number.

    Returns
    -------
    MissionResult

    Raises
    ------
    InfeasibleHop
        A hop that cannot be planned or flown; the message names the waypoint, its YAML line,
        the hop and the reason.
    """
    if seed is None:
        seed = mission.seed if mission.seed is not None else 0
    if workers is not None and (isinstance(workers, bool) or not isinstance(
            workers, (int, np.integer)) or workers < 1):
        raise MissionError(f"workers: must be an integer >= 1, got {workers!r}")
    runs = []
    variants = mission.variants or ()
    with using(workers, [mission, *(v.mission for v in variants)]) as pool:
        if variants:
            for v in variants:
                runs.append(_run_one(ChoiceContext(v.mission, workers=pool), v.label,
                                     np.random.default_rng(seed), progress))
        else:
            runs.append(_run_one(ChoiceContext(mission, plan_navigation, pool), None,
                                 np.random.default_rng(seed), progress))
    return MissionResult(mission=mission, runs=tuple(runs), seed=int(seed))
