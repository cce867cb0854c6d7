"""What a mission run and a dispersion campaign produce: result objects and per-hop figures.

* :func:`hop_figures` is the one place the per-hop figures of a flown hop are computed (miss,
  impact angle and its error, drift, final error, bounces, effort, times; :data:`HOP_FIGURES`)
  from its :class:`Launch`, :class:`HopGoal` and :class:`Touchdown`: a :class:`HopRecord` of
  ``hopmission plan`` and every run of a campaign's :class:`RunTable` get theirs from it, so a
  replayed campaign run reports what the campaign did.
* :class:`HopRecord`, :class:`VariantRun`, :class:`MissionResult` and :class:`Event`: one
  mission run (:func:`hopmission.planner.execute.run.run_mission`), with its JSON summary.
* :class:`RunTable` and :class:`Campaign`: a dispersion campaign
  (:func:`hopmission.planner.execute.campaign.run_campaign`), with its JSON summary.

The JSON summaries are declared, and built, in :mod:`hopmission.planner.execute.summaries`
(:func:`campaign_summary` and :func:`ellipse_95` are importable from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hopmission.guidance import Flight, HopPlan
from hopmission.guidance.navigation import NavFlight, NavKnowledge

from ..decide.choose import ImpactChoice
from ..events import Event
from ..expect import THRESHOLDS
from ..mission import Mission
from ..world.bounce import Bounces
from .summaries import (
    CHI2_95_2D,
    HOP_FIGURES,
    campaign_summary,
    ellipse_95,
    hop_summary,
    plan_summary,
    run_row,
)

__all__ = [
    "HOP_FIGURES",
    "CHI2_95_2D",
    "Event",
    "Launch",
    "HopGoal",
    "Touchdown",
    "HopRecord",
    "VariantRun",
    "MissionResult",
    "RunTable",
    "Campaign",
    "hop_figures",
    "hop_events",
    "run_success",
    "ellipse_95",
    "campaign_summary",
]

@dataclass(frozen=True, eq=False)
class Launch:
    """Where and when a hop left the ground.

    Attributes
    ----------
    start : ndarray, shape (3,)
        Launch point (m).
    velocity : ndarray, shape (3,)
        Actual launch velocity, dispersion included (m/s).
    time : float
        Mission time of the launch (s).
    """

    start: np.ndarray
    velocity: np.ndarray
    time: float


@dataclass(frozen=True, eq=False)
class HopGoal:
    """What a hop was flown for.

    Attributes
    ----------
    aim : ndarray, shape (3,)
        The aim point (m).
    target : ndarray, shape (3,)
        The hop's target (m): its waypoint, or the site routing or an approach put in.
    gamma_f : float
        Commanded impact angle (rad).
    """

    aim: np.ndarray
    target: np.ndarray
    gamma_f: float


@dataclass(frozen=True, eq=False)
class Touchdown:
    """How a guided flight met the ground, and what it spent on the way.

    Attributes
    ----------
    position : ndarray, shape (3,)
        Ground contact (m).
    velocity : ndarray, shape (3,)
        Velocity at the contact (m/s).
    flight_time : float
        Launch to contact (s).
    control_effort : float
        ½∫|u|²dt of the thruster (m²/s³).
    delta_v : float
        ∫|u|dt (m/s).
    max_lateral_accel : float
        The largest |u| of the flight (m/s²).
    """

    position: np.ndarray
    velocity: np.ndarray
    flight_time: float
    control_effort: float
    delta_v: float
    max_lateral_accel: float

    @classmethod
    def of(cls, flight: Flight) -> Touchdown:
        """The touchdown of one flight (:class:`hopmission.guidance.Flight`)."""
        return cls(flight.landing_position, flight.landing_velocity, flight.flight_time,
                   flight.control_effort, flight.delta_v, flight.max_lateral_accel)

    @classmethod
    def of_row(cls, flights, j: int) -> Touchdown:
        """The touchdown of row ``j`` of a batch of flights (its ``landing_position``,
        ``landing_velocity``, ``landing_time``, ... arrays)."""
        return cls(flights.landing_position[j], flights.landing_velocity[j],
                   flights.landing_time[j], flights.control_effort[j], flights.delta_v[j],
                   flights.max_lateral_accel[j])


def hop_figures(launch: Launch, goal: HopGoal, touchdown: Touchdown, chain: Bounces):
    """The per-hop figures (:data:`HOP_FIGURES`) of one flown and settled hop.

    Parameters
    ----------
    launch : Launch
        Launch point (m), actual launch velocity (m/s) and mission time (s).
    goal : HopGoal
        The hop's aim point and target (m) and its commanded impact angle (rad).
    touchdown : Touchdown
        Ground contact (m), velocity there (m/s), flight time (s), and the flight's effort
        (m²/s³), Δv (m/s) and largest |u| (m/s²).
    chain : hopmission.planner.world.bounce.Bounces
        The after-landing chain (or any object with its ``settle``, ``bounces`` and
        ``duration``: a campaign's row of :class:`hopmission.planner.world.bounce.SettleBatch`).

    Returns
    -------
    dict
        ``miss = |landing - aim|``; ``impact_angle_deg = atan2(v_z, |v_xy|)`` at contact and
        ``impact_angle_error_deg`` its difference to ``gamma_f`` (degrees); ``drift`` and
        ``final_error``, the horizontal distances of the settle point to the landing and to the
        target (m); ``settle_time = launch_time + flight_time + chain duration`` (s).
    """
    rl, vl, st = touchdown.position, touchdown.velocity, chain.settle
    aim, target = goal.aim, goal.target
    gamma = math.atan2(vl[2], math.hypot(vl[0], vl[1]))
    t0, ft = float(launch.time), float(touchdown.flight_time)
    return {
        "start": launch.start,
        "launch_velocity": launch.velocity,
        "landing": rl,
        "landing_velocity": vl,
        "settle": st,
        "miss": float(np.linalg.norm(rl - aim)),
        "impact_angle_deg": math.degrees(gamma),
        "impact_angle_error_deg": math.degrees(gamma - goal.gamma_f),
        "drift": float(np.hypot(st[0] - rl[0], st[1] - rl[1])),
        "final_error": float(np.hypot(st[0] - target[0], st[1] - target[1])),
        "bounces": int(chain.bounces),
        "control_effort": float(touchdown.control_effort),
        "delta_v": float(touchdown.delta_v),
        "max_lateral_accel": float(touchdown.max_lateral_accel),
        "flight_time": ft,
        "launch_time": t0,
        "settle_time": t0 + ft + float(chain.duration),
    }


# ------------------------------------------------------------------------------ a mission run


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
        Inserted by routing or an approach (its target is not the waypoint).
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
    navigation : hopmission.guidance.navigation.NavFlight or None
        The navigated flight (truth, estimate, covariance) of a mission with ``navigation:``.
    knowledge : hopmission.guidance.navigation.NavKnowledge or None
        The robot's knowledge at rest after the settle: the next hop starts from it.
    kind : {"waypoint", "via", "route", "correction"}
        What the hop is for: onto its waypoint, onto the via site of an approach
        (:mod:`hopmission.planner.decide.approach`), onto a site inserted by routing
        (:mod:`hopmission.planner.decide.route`).
    waypoint_label : str or None
        The waypoint's ``label`` in the mission file.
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
    navigation: NavFlight | None = None
    knowledge: NavKnowledge | None = None
    kind: str = "waypoint"
    waypoint_label: str | None = None

    @cached_property
    def figures(self):
        """The hop's per-hop figures (:func:`hop_figures`)."""
        return hop_figures(Launch(self.start, self.launch_velocity, self.launch_time),
                           HopGoal(self.choice.aim, self.target, self.choice.gamma_f),
                           Touchdown.of(self.flight), self.bounces)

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
        return self.figures["settle_time"]

    @property
    def settle(self):
        """Settle point (m)."""
        return self.bounces.settle

    @property
    def drift(self):
        """Horizontal ``|settle - landing|`` (m)."""
        return self.figures["drift"]

    @property
    def final_error(self):
        """Horizontal ``|settle - target|`` (m)."""
        return self.figures["final_error"]

    def summary(self):
        """The hop record of the JSON summary, degrees and SI
        (:data:`hopmission.planner.execute.summaries.HOP`)."""
        return hop_summary(self)


def hop_events(h: HopRecord):
    """The log events of one flown hop: choice, launch, landing, bounce impacts, settle."""
    k = h.index
    c = h.choice
    ev = [
        Event(
            h.launch_time,
            k,
            "choice",
            f"hop {k}: γ_f {math.degrees(c.gamma_f):.2f}° ({c.mode}), predicted drift "
            f"{c.predicted_drift:.3f} m, final error {c.predicted_final_error:.3f} m"
            + ("" if math.isnan(c.predicted_final_error_q) else
               f" (p{100 * c.risk_quantile:g} {c.predicted_final_error_q:.3f} m)")
            + f", predicted effort {c.predicted_effort:.3f} m²/s³",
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
            f"hop {k}: landing {h.figures['miss']:.4f} m from the aim at "
            f"{h.figures['impact_angle_deg']:.2f}°",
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
        """The JSON summary (plus ``variants`` and ``seed``).

        On a heightmap read from a raster (a map frame), the summary also holds ``map`` (the
        frame: CRS, where the grid's origin lies in map coordinates, the local axes, and the
        decimation the grid was read with, 1 for every point) and, per
        hop, ``map``: ``start``, ``target``, ``aim``, ``landing``, ``settle`` as ``[E, N, z]``
        in the raster's CRS (m). The other fields stay local. A dispersed campaign run
        replayed (``plan --seed``) carries ``"replay": true``, and ``"variant"`` (its label)
        when it is a run of one variant's campaign (``plan --variant L --seed S``).
        Per hop onto a waypoint, ``predicted_first_try_rate``: the plan's probability that a
        dispersed run rests within the tolerance at the first try (:func:`predicted_first_try`;
        null in nominal mode and on the other hops), and with ``planner.max_corrections``
        ``predicted_corrections_mean``, ``1 −`` it (every missed first try corrected once).
        ``warnings``: one line per waypoint the plan does not reach within its tolerance
        (:func:`hopmission.planner.reach.unreached`), empty when every one is reached.
        """
        return plan_summary(self, recording)


# ------------------------------------------------------------------------------ a campaign


@dataclass(eq=False)
class RunTable:
    """Per-run, per-hop figures of some runs (``nan`` where a run did not get that far).

    Attributes
    ----------
    runs : ndarray of int, shape (R,)
        Run indices.
    seeds : ndarray of int (object), shape (R,)
        Run seeds.
    hops_done : ndarray of int, shape (R,)
        Hops completed (flown, landed and settled).
    failure : list of str
        Why a run stopped early ("" for runs that completed every hop).
    data : dict of ndarray
        :data:`HOP_FIGURES`, each of shape ``(R, H, ...)``.
    records : list or None
        With ``record=True``: each run's hop records (``hopmission.planner.execute.run.HopRecord``).
    """

    runs: np.ndarray
    seeds: np.ndarray
    hops_done: np.ndarray
    failure: list
    data: dict
    records: list | None = None

    @classmethod
    def empty(cls, runs, seeds, n_hops, record=False, extra=()):
        """A table of ``runs`` that have not flown any of their ``n_hops`` hops yet.

        ``extra`` names scalar per-hop figures beside :data:`HOP_FIGURES` (a navigated
        campaign's).
        """
        R = len(runs)
        shapes = {**HOP_FIGURES, **dict.fromkeys(extra, ())}
        return cls(runs, seeds, np.zeros(R, dtype=np.int64), [""] * R,
                   {k: np.full((R, n_hops) + s, np.nan) for k, s in shapes.items()},
                   [[] for _ in range(R)] if record else None)

    @property
    def completed(self):
        """Runs that flew every hop, and every correction they tried (bool array)."""
        H = self.data["miss"].shape[1]
        return (self.hops_done == H) & np.array([not f for f in self.failure], dtype=bool)

    def put(self, j, k, figures):
        """Store hop ``k`` of run ``j`` (:func:`hop_figures`) and count it done."""
        for name, v in figures.items():
            self.data[name][j, k] = v
        self.hops_done[j] = k + 1

    @classmethod
    def concat(cls, parts):
        parts = list(parts)
        return cls(
            runs=np.concatenate([p.runs for p in parts]),
            seeds=np.concatenate([p.seeds for p in parts]),
            hops_done=np.concatenate([p.hops_done for p in parts]),
            failure=[f for p in parts for f in p.failure],
            data={k: np.concatenate([p.data[k] for p in parts]) for k in parts[0].data},
        )

    def row(self, i):
        """Run ``i`` of the table as a JSON-able mapping (SI, degrees;
        :data:`hopmission.planner.execute.summaries.RUN_ROW`)."""
        return run_row(self, i)


def run_success(kit_or_expect, table: RunTable):
    """Runs that completed every hop, ended every waypoint within the tolerance and met every
    ``expect:`` threshold on every hop onto a waypoint (bool array).

    A waypoint's final error is the one after its corrections (``end_error``, when the table
    has it); the tolerance is the kit's (``planner.tolerance``, :func:`~.reach.tolerance`).

    The thresholds are the mission's, for its waypoints: a hop onto an approach's via site or
    a routed site is not judged by them (it must only be flown). Given only the ``Expect``
    (no hops to tell apart), every hop is judged.
    """
    expect = getattr(kit_or_expect, "expect", kit_or_expect)
    H = table.data["miss"].shape[1]
    ok = table.completed.copy()
    hops = getattr(kit_or_expect, "hops", None)
    onto = (np.ones(H, bool) if hops is None
            else np.array([not h.intermediate for h in hops], bool).reshape(H))
    end = table.data.get("end_error")  # after the corrections, when the campaign keeps it
    tol = getattr(kit_or_expect, "tolerance", None)
    if tol is not None and end is not None:  # every waypoint ends within the tolerance
        ok &= np.all(np.where(~onto, True, end <= tol), axis=1)
    if expect is not None:
        for t in THRESHOLDS:
            limit = getattr(expect, t.key)
            if limit is None:
                continue
            v = table.data[t.column] if (t.column != "final_error" or end is None) else end
            if t.absolute:
                v = np.abs(v)
            ok &= np.all(np.where(np.isnan(v) | ~onto, True, v <= limit), axis=1)
    return ok


@dataclass(eq=False)
class Campaign:
    """A finished campaign.

    Attributes
    ----------
    mission : Mission
    nominal : MissionResult
        The plan, flown without errors.
    seed : int
        Campaign seed.
    table : RunTable
        Every run, in run order.
    success : ndarray of bool
        Per run: completed and met the mission's ``expect:``.
    """

    mission: Mission
    nominal: MissionResult
    seed: int
    table: RunTable
    success: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def runs(self):
        """Number of runs."""
        return int(self.table.runs.size)

    def summary(self, recording=None, rows=False):
        """The campaign's JSON summary (see :func:`campaign_summary`)."""
        return campaign_summary(self, recording=recording, rows=rows)
