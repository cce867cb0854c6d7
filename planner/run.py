"""Sequential execution of a mission: choose → (route) → fly → land → bounce → settle → next.

Hop ``k + 1`` starts at rest on the terrain where hop ``k`` settled. For every hop the planner
chooses the impact angle and aim (:mod:`hopmission.planner.choose`), makes the pre-launch plan
(:func:`hopmission.guidance.prepare_hop`), launches with the launch rule from the *actual* start
(plus the mission's launch dispersion, drawn from the seed), flies the closed loop to ground contact
on the terrain (:func:`hopmission.guidance.fly`), and runs the bounce chain from the actual landing
state (:func:`hopmission.planner.bounce.settle`). A hop that cannot be flown directly is routed
through intermediate landing sites (:mod:`hopmission.planner.route`) when ``planner.routing: auto``.

Mission time runs on: a hop launches at the instant the previous one settled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hopmission.guidance import (
    Flight,
    HopPlan,
    InfeasibleHop,
    PlannedLaw,
    fly,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.flight import check_ground

from .bounce import Bounces, settle
from .choose import ImpactChoice, choose_impact_angle
from .mission import Mission

__all__ = ["HopRecord", "Event", "VariantRun", "MissionResult", "run_mission", "fly_leg"]


@dataclass(frozen=True, eq=False)
class Event:
    """Something that happened during the run, for the recording's log.

    Attributes
    ----------
    time : float
        Mission time (s).
    hop : int
        Hop index within its run (-1 for run-level events).
    kind : str
        ``"launch"``, ``"landing"``, ``"impact"``, ``"settle"``, ``"route"``, ``"choice"``.
    text : str
        One line for the log.
    level : str
        ``"INFO"`` or ``"WARN"``.
    """

    time: float
    hop: int
    kind: str
    text: str
    level: str = "INFO"


@dataclass(frozen=True, eq=False)
class HopRecord:
    """One flown hop: the choice, the flight and the bounce chain.

    Attributes
    ----------
    index : int
        Hop index within its run.
    variant : str or None
        Variant label, ``None`` for a mission without variants.
    waypoint : int
        Index of the waypoint the hop (or the routed leg it belongs to) heads for.
    intermediate : bool
        Inserted by routing.
    start, target : ndarray, shape (3,)
        Launch point (the previous settle point) and the hop's target (m).
    launch_angle : float
        Planned launch angle (rad).
    launch_speed : float
        Planned launch speed (m/s).
    launch_velocity : ndarray, shape (3,)
        Actual launch velocity, dispersion included (m/s).
    launch_time : float
        Mission time of the launch (s).
    choice : ImpactChoice
        Impact angle, aim point and candidate curves.
    flight : Flight
        The guided flight.
    bounces : Bounces
        The after-landing chain.
    plan : HopPlan or None
        The pre-launch minimum-effort plan the flight followed (``None`` for the GENEX laws).
    """

    index: int
    variant: str | None
    waypoint: int
    intermediate: bool
    start: np.ndarray
    target: np.ndarray
    launch_angle: float
    launch_speed: float
    launch_velocity: np.ndarray
    launch_time: float
    choice: ImpactChoice
    flight: Flight
    bounces: Bounces
    plan: HopPlan | None = None

    @property
    def aim(self):
        """Aim point (m)."""
        return self.choice.aim

    @property
    def landing_time(self):
        """Mission time of the ground contact (s)."""
        return self.launch_time + self.flight.flight_time

    @property
    def settle_time(self):
        """Mission time at which the robot settles (s)."""
        return self.landing_time + float(self.bounces.times[-1])

    @property
    def settle(self):
        """Settle point (m)."""
        return self.bounces.settle

    @property
    def drift(self):
        """Horizontal ``|settle - landing|`` (m)."""
        return float(np.hypot(*(self.bounces.settle[:2] - self.flight.landing_position[:2])))

    @property
    def final_error(self):
        """Horizontal ``|settle - target|`` (m)."""
        return float(np.hypot(*(self.bounces.settle[:2] - self.target[:2])))

    def summary(self):
        """The hop record of the JSON summary (CONTRACTS §3), degrees and SI."""
        f, b, c = self.flight, self.bounces, self.choice
        return {
            "index": self.index,
            "variant": self.variant,
            "waypoint": self.waypoint,
            "intermediate": self.intermediate,
            "start": _list(self.start),
            "target": _list(self.target),
            "aim": _list(c.aim),
            "launch_angle_deg": math.degrees(self.launch_angle),
            "launch_speed": float(self.launch_speed),
            "impact_angle_cmd_deg": math.degrees(c.gamma_f),
            "impact_angle_deg": math.degrees(f.impact_angle),
            "impact_angle_mode": c.mode,
            "landing": _list(f.landing_position),
            "landing_velocity": _list(f.landing_velocity),
            "miss": f.miss,
            "bounces": int(b.bounces),
            "settled": bool(b.settled),
            "settle": _list(b.settle),
            "drift": self.drift,
            "predicted_drift": float(c.predicted_drift),
            "final_error": self.final_error,
            "launch_time": float(self.launch_time),
            "flight_time": f.flight_time,
            "control_effort": f.control_effort,
            "predicted_effort": float(c.predicted_effort),
            "delta_v": f.delta_v,
            "max_lateral_accel": f.max_lateral_accel,
        }


def _list(a):
    return [float(x) for x in np.asarray(a, dtype=float).tolist()]


@dataclass(frozen=True, eq=False)
class VariantRun:
    """The hops of one run: the mission itself, or one of its variants."""

    label: str | None
    mission: Mission
    hops: tuple
    events: tuple


@dataclass(frozen=True, eq=False)
class MissionResult:
    """Everything a mission run produced.

    Attributes
    ----------
    mission : Mission
        The mission as loaded.
    runs : tuple of VariantRun
        One run per variant (a single run labelled ``None`` without variants).
    seed : int
        Seed of the launch dispersion.
    """

    mission: Mission
    runs: tuple
    seed: int = 0
    meta: dict = field(default_factory=dict)

    @property
    def hops(self):
        """All hop records, run after run."""
        return tuple(h for r in self.runs for h in r.hops)

    def summary(self, recording=None):
        """The JSON summary of CONTRACTS §3 (plus ``variants`` and ``seed``)."""
        return {
            "mission": self.mission.name,
            "gravity": float(self.mission.gravity),
            "recording": None if recording is None else str(recording),
            "seed": int(self.seed),
            "variants": [r.label for r in self.runs if r.label is not None],
            "hops": [h.summary() for h in self.hops],
        }


def _dispersed_velocity(m, start, aim, speed, rng):
    d = m.robot.launch_dispersion
    gi = m.robot.launch_angle
    if d is None:
        return launch_velocity(start, aim, gi, speed)
    dg, dpsi, dv = rng.normal(0.0, 1.0, 3) * np.array([d.angle, d.heading, d.speed])
    return launch_velocity(start, aim, gi + dg, speed * (1.0 + dv), dpsi)


def fly_leg(
    m,
    start,
    target,
    *,
    index,
    waypoint,
    fixed_angle,
    intermediate,
    t_launch,
    rng,
    variant,
    choice=None,
):
    """Choose, plan, launch, fly and settle one hop; returns its :class:`HopRecord`.

    Raises
    ------
    InfeasibleHop
        With the hop named, if the hop cannot be planned or flown.
    """
    label = f"hop {index}"
    if choice is None:
        choice = choose_impact_angle(m, start, target, fixed=fixed_angle, label=label)
    gi = m.robot.launch_angle
    speed = choice.launch_speed
    if m.robot.max_launch_speed is not None and speed > m.robot.max_launch_speed:
        raise InfeasibleHop(
            f"needs a launch speed of {speed:.3f} m/s, more than robot.max_launch_speed "
            f"= {m.robot.max_launch_speed:.3f} m/s"
        )
    if m.guidance.time_to_go == "planned" and choice.plan is not None:
        law = PlannedLaw(choice.plan, m.guidance.order)  # planned while choosing γ_f
    else:
        law = prepare_hop(
            start,
            choice.aim,
            gi,
            choice.gamma_f,
            m.gravity,
            speed=speed,
            time_to_go=m.guidance.time_to_go,
            order=m.guidance.order,
            max_lateral_accel=m.robot.max_lateral_accel,
        )
    ground = m.terrain.ground()
    check_ground(law, ground, start, gi)
    v0 = _dispersed_velocity(m, start, choice.aim, speed, rng)
    f = fly(
        law,
        start,
        v0,
        m.gravity,
        ground,
        t0=0.0,
        max_lateral_accel=m.robot.max_lateral_accel,
        thruster_elevation=m.robot.thruster_elevation,
    )
    if not f.landed:
        raise InfeasibleHop(f"did not meet the ground within {f.t[-1]:.1f} s ({f.message})")
    b = settle(
        m.terrain,
        f.landing_position,
        f.landing_velocity,
        m.gravity,
        m.bounce,
        label=label,
        heading=law.heading,
    )
    return HopRecord(
        index=index,
        variant=variant,
        waypoint=waypoint,
        intermediate=intermediate,
        start=np.asarray(start, float).copy(),
        target=np.asarray(target, float).copy(),
        launch_angle=gi,
        launch_speed=speed,
        launch_velocity=v0,
        launch_time=t_launch,
        choice=choice,
        flight=f,
        bounces=b,
        plan=getattr(law, "plan", None),
    )


def _events(h: HopRecord):
    k = h.index
    c = h.choice
    ev = [
        Event(
            h.launch_time,
            k,
            "choice",
            f"hop {k}: γ_f {math.degrees(c.gamma_f):.2f}° ({c.mode}), predicted drift "
            f"{c.predicted_drift:.3f} m, predicted effort {c.predicted_effort:.3f} m²/s³",
        ),
        Event(
            h.launch_time,
            k,
            "launch",
            f"hop {k}: launch at {math.degrees(h.launch_angle):.1f}°, "
            f"{float(np.linalg.norm(h.launch_velocity)):.3f} m/s toward "
            f"({h.aim[0]:.2f}, {h.aim[1]:.2f}, {h.aim[2]:.2f})"
            + (" [intermediate]" if h.intermediate else ""),
        ),
        Event(
            h.landing_time,
            k,
            "landing",
            f"hop {k}: landing {h.flight.miss:.4f} m from the aim at "
            f"{math.degrees(h.flight.impact_angle):.2f}°",
        ),
    ]
    b = h.bounces
    for i in range(1, len(b.times)):
        ev.append(
            Event(
                h.landing_time + float(b.times[i]),
                k,
                "impact",
                f"hop {k}: bounce impact {i} at ({b.impacts[i, 0]:.2f}, "
                f"{b.impacts[i, 1]:.2f}), patch {int(b.patches[i])}",
            )
        )
    ev.append(
        Event(
            h.settle_time,
            k,
            "settle",
            f"hop {k}: settled after {b.bounces} bounces, drift {h.drift:.3f} m, "
            f"final error {h.final_error:.3f} m",
            "INFO" if b.settled else "WARN",
        )
    )
    return ev


def _run_one(m: Mission, label, rng, progress):
    from .route import plan_route  # local import: route uses choose/run helpers

    hops = []
    events = []
    pos = np.asarray(m.waypoints[0].position, dtype=float)
    t = 0.0
    for w in range(1, len(m.waypoints)):
        wp = m.waypoints[w]
        where = m.where(f"waypoints[{w}]")
        legs, route_events = plan_route(m, pos, wp, w, t, len(hops))
        events.extend(route_events)
        for j, (target, intermediate, choice) in enumerate(legs):
            k = len(hops)
            fixed = wp.impact_angle if not intermediate and j == len(legs) - 1 else None
            if progress is not None:
                progress(
                    f"{m.name}{'' if label is None else ' [' + label + ']'}: hop {k} "
                    f"toward waypoints[{w}]"
                )
            try:
                h = fly_leg(
                    m,
                    pos,
                    target,
                    index=k,
                    waypoint=w,
                    fixed_angle=fixed,
                    intermediate=intermediate,
                    t_launch=t,
                    rng=rng,
                    variant=label,
                    choice=choice,
                )
            except InfeasibleHop as exc:
                reason = str(exc).removeprefix(f"hop {k}: ")
                raise InfeasibleHop(f"{where}: hop {k} cannot be flown: {reason}") from exc
            hops.append(h)
            events.extend(_events(h))
            pos = h.settle
            t = h.settle_time
    return VariantRun(label=label, mission=m, hops=tuple(hops), events=tuple(events))


def run_mission(mission: Mission, seed=None, progress=None) -> MissionResult:
    """Fly every hop of a mission (each variant in turn) and return the result.

    Parameters
    ----------
    mission : Mission
        A validated mission (:func:`hopmission.planner.mission.load_mission`).
    seed : int, optional
        Seed of the launch dispersion; default the mission's ``seed``, else 0.
    progress : callable, optional
        Called with a one-line status before each hop.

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
    runs = []
    variants = mission.variants or ()
    if variants:
        for v in variants:
            runs.append(_run_one(v.mission, v.label, np.random.default_rng(seed), progress))
    else:
        runs.append(_run_one(mission, None, np.random.default_rng(seed), progress))
    return MissionResult(mission=mission, runs=tuple(runs), seed=int(seed))
