"""What a mission run and a dispersion campaign produce: result objects, per-hop figures, summaries.

* :func:`hop_figures` is the one place the per-hop figures of a flown hop are computed (miss,
  impact angle and its error, drift, final error, bounces, effort, times; :data:`HOP_FIGURES`):
  a :class:`HopRecord` of ``hopmission plan`` and every run of a campaign's :class:`RunTable`
  get theirs from it, so a replayed campaign run reports what the campaign did.
* :class:`HopRecord`, :class:`VariantRun`, :class:`MissionResult` and :class:`Event`: one
  mission run (:func:`hopmission.planner.execute.run.run_mission`), with its JSON summary.
* :class:`RunTable`, :class:`Campaign` and :func:`campaign_summary`: a dispersion campaign
  (:func:`hopmission.planner.execute.campaign.run_campaign`) and its statistics.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hopmission.guidance import Flight, HopPlan
from hopmission.guidance.navigation import NavFlight, NavKnowledge

from ..decide.choose import ImpactChoice
from ..events import Event
from ..expect import THRESHOLDS
from ..mission import Dispersions, Mission
from ..reach import tolerance, unreached
from ..world.bounce import Bounces

__all__ = [
    "HOP_FIGURES",
    "CHI2_95_2D",
    "Event",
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

CHI2_95_2D = -2.0 * math.log(0.05)
"""χ²(2) quantile of 0.95: the 95 % ellipse of a 2-D normal is ``dᵀΣ⁻¹d = 5.991``."""

#: Per-hop figures of a flown hop (:func:`hop_figures`): name → trailing shape. SI, degrees.
HOP_FIGURES = {
    "start": (3,),
    "launch_velocity": (3,),
    "landing": (3,),
    "landing_velocity": (3,),
    "settle": (3,),
    "miss": (),
    "impact_angle_deg": (),
    "impact_angle_error_deg": (),
    "drift": (),
    "final_error": (),
    "bounces": (),
    "control_effort": (),
    "delta_v": (),
    "max_lateral_accel": (),
    "flight_time": (),
    "launch_time": (),
    "settle_time": (),
}


def _finite_or_none(v):
    """A figure for the JSON summary: the float, or None where it is nan or infinite."""
    v = float(v)
    return v if math.isfinite(v) else None


def hop_figures(*, start, launch_velocity, aim, target, gamma_f, launch_time, landing,
                landing_velocity, flight_time, control_effort, delta_v, max_lateral_accel,
                chain: Bounces):
    """The per-hop figures (:data:`HOP_FIGURES`) of one flown and settled hop.

    Parameters
    ----------
    start, launch_velocity : ndarray, shape (3,)
        Launch point (m) and actual launch velocity (m/s).
    aim, target : ndarray, shape (3,)
        The hop's aim point and target (m).
    gamma_f : float
        Commanded impact angle (rad).
    launch_time : float
        Mission time of the launch (s).
    landing, landing_velocity : ndarray, shape (3,)
        Ground contact (m) and velocity there (m/s).
    flight_time : float
        Launch to contact (s).
    control_effort, delta_v, max_lateral_accel : float
        ½∫|u|²dt (m²/s³), ∫|u|dt (m/s) and the largest |u| (m/s²) of the flight.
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
    rl, vl, st = landing, landing_velocity, chain.settle
    gamma = math.atan2(vl[2], math.hypot(vl[0], vl[1]))
    t0, ft = float(launch_time), float(flight_time)
    return {
        "start": start,
        "launch_velocity": launch_velocity,
        "landing": rl,
        "landing_velocity": vl,
        "settle": st,
        "miss": float(np.linalg.norm(rl - aim)),
        "impact_angle_deg": math.degrees(gamma),
        "impact_angle_error_deg": math.degrees(gamma - gamma_f),
        "drift": float(np.hypot(st[0] - rl[0], st[1] - rl[1])),
        "final_error": float(np.hypot(st[0] - target[0], st[1] - target[1])),
        "bounces": int(chain.bounces),
        "control_effort": float(control_effort),
        "delta_v": float(delta_v),
        "max_lateral_accel": float(max_lateral_accel),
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
        f = self.flight
        return hop_figures(
            start=self.start, launch_velocity=self.launch_velocity, aim=self.choice.aim,
            target=self.target, gamma_f=self.choice.gamma_f, launch_time=self.launch_time,
            landing=f.landing_position, landing_velocity=f.landing_velocity,
            flight_time=f.flight_time, control_effort=f.control_effort, delta_v=f.delta_v,
            max_lateral_accel=f.max_lateral_accel, chain=self.bounces)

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
        """The hop record of the JSON summary, degrees and SI."""
        x, b, c, nav = self.figures, self.bounces, self.choice, self.navigation
        return {
            "index": self.index,
            "variant": self.variant,
            "waypoint": self.waypoint,
            "waypoint_label": self.waypoint_label,
            "intermediate": self.intermediate,
            "kind": self.kind,
            "start": _list(self.start),
            "target": _list(self.target),
            "aim": _list(c.aim),
            "launch_angle_deg": math.degrees(self.launch_angle),
            "launch_speed": float(self.launch_speed),
            "impact_angle_cmd_deg": math.degrees(c.gamma_f),
            "impact_angle_deg": x["impact_angle_deg"],
            "impact_angle_mode": c.mode,
            "landing": _list(x["landing"]),
            "landing_velocity": _list(x["landing_velocity"]),
            "miss": x["miss"],
            "nav_error_at_landing": None if nav is None else nav.nav_error_at_landing,
            "nav_miss": None if nav is None else nav.nav_miss,
            "bounces": x["bounces"],
            "settled": bool(b.settled),
            "settle": _list(x["settle"]),
            "drift": x["drift"],
            "predicted_drift": float(c.predicted_drift),
            "final_error": x["final_error"],
            "predicted_final_error": _finite_or_none(c.predicted_final_error),
            # unbounded where more than 1 - q of the dispersed outcomes find no valid landing
            "predicted_final_error_q": _finite_or_none(c.predicted_final_error_q),
            "predicted_final_error_spread": _finite_or_none(c.predicted_final_error_spread),
            "objective": c.objective,
            "launch_time": x["launch_time"],
            "flight_time": x["flight_time"],
            "control_effort": x["control_effort"],
            "predicted_effort": float(c.predicted_effort),
            "delta_v": x["delta_v"],
            "max_lateral_accel": x["max_lateral_accel"],
        }


def _list(a):
    return [float(x) for x in np.asarray(a, dtype=float).tolist()]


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
        out = {
            "mission": self.mission.name,
            "gravity": float(self.mission.gravity),
            "recording": None if recording is None else str(recording),
            "seed": int(self.seed),
            "variants": [r.label for r in self.runs if r.label is not None],
            "hops": [h.summary() for h in self.hops],
        }
        of = {id(h): run.mission for run in self.runs for h in run.hops}
        for h, h_out in zip(self.hops, out["hops"], strict=True):
            # what the plan predicts of a dispersed run's first try onto each waypoint, and of
            # the corrections it then needs (each missed first try corrected once)
            p = predicted_first_try(h.choice, h.target, tolerance(of[id(h)])) \
                if h.kind == "waypoint" else None
            h_out["predicted_first_try_rate"] = p
            h_out["predicted_corrections_mean"] = None if p is None or not of[
                id(h)].planner.max_corrections else 1.0 - p
        out["warnings"] = [u.text() for u in unreached(self)]
        if self.meta.get("replay"):
            out["replay"] = True
        if self.meta.get("variant") is not None:
            out["variant"] = str(self.meta["variant"])
        frame = self.mission.terrain_spec.get("map")
        if frame is not None:
            spec = self.mission.terrain_spec
            out["map"] = {"coordinates": spec["coordinates"], **frame.describe(),
                          "decimate": spec["decimate"]}
            for hop in out["hops"]:
                hop["map"] = {k: _to_map(frame, hop[k])
                              for k in ("start", "target", "aim", "landing", "settle")}
        return out


def _to_map(frame, p):
    """``[E, N, z]`` (m) of a local ``[x, y, z]`` in the map frame ``frame``."""
    e, n = frame.to_map(p[0], p[1])
    return [float(e), float(n), float(p[2])]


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
        """Run ``i`` of the table as a JSON-able mapping (SI, degrees)."""
        H = int(self.hops_done[i])
        hops = []
        for k in range(H):
            rec = {"index": k}
            for name, shape in HOP_FIGURES.items():
                v = self.data[name][i, k]
                rec[name] = [float(x) for x in v] if shape else (
                    int(v) if name == "bounces" else float(v))
            for name in [n for n in self.data if n not in HOP_FIGURES]:  # navigation: nan = null
                v = float(self.data[name][i, k])
                rec[name] = v if math.isfinite(v) else None
            hops.append(rec)
        return {"run": int(self.runs[i]), "seed": int(self.seeds[i]),
                "completed": H == self.data["miss"].shape[1] and not self.failure[i],
                "failure": self.failure[i] or None,
                "hops": hops}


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


def _stats(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "mean": None, "std": None, "p50": None, "p95": None, "max": None}
    return {"n": int(x.size), "mean": float(np.mean(x)), "std": float(np.std(x)),
            "p50": float(np.percentile(x, 50)), "p95": float(np.percentile(x, 95)),
            "max": float(np.max(x))}


def ellipse_95(points):
    """The 95 % ellipse of a 2-D normal fitted to ``points`` (N, 2).

    Returns
    -------
    dict
        ``center`` [x, y] (m), ``semi_major``, ``semi_minor`` (m), ``angle_deg`` (of the major
        axis from +x, in (-90, 90]), ``n``; the axes are ``sqrt(5.991 λ)`` for the eigenvalues
        ``λ`` of the sample covariance (``ddof = 1``). ``None`` values for fewer than 2 points.
    """
    P = np.asarray(points, dtype=float)
    P = P[np.all(np.isfinite(P), axis=1)]
    n = int(P.shape[0])
    if n < 2:
        return {"n": n, "center": None if n == 0 else [float(v) for v in P[0]],
                "semi_major": None, "semi_minor": None, "angle_deg": None}
    c = P.mean(axis=0)
    C = np.cov(P.T, ddof=1)
    lam, vec = np.linalg.eigh(C)
    lam = np.maximum(lam, 0.0)
    major = vec[:, 1]
    ang = math.degrees(math.atan2(major[1], major[0]))
    if ang <= -90.0:
        ang += 180.0
    elif ang > 90.0:
        ang -= 180.0
    return {"n": n, "center": [float(c[0]), float(c[1])],
            "semi_major": float(math.sqrt(CHI2_95_2D * lam[1])),
            "semi_minor": float(math.sqrt(CHI2_95_2D * lam[0])), "angle_deg": float(ang)}


def campaign_summary(c: Campaign, recording=None, rows=False):
    """``{"mission", "runs", "seed", "hops": [...], "success_rate", ...}`` of a campaign.

    Per hop: how many runs reached and completed it, and the ``miss``, ``drift``,
    ``final_error``, ``impact_angle_error_deg``, ``control_effort`` distributions (n, mean, std,
    p50, p95, max), the 95 % ``landing_ellipse_95`` and ``settle_ellipse_95``, the measured
    ``final_error_q`` at ``planner.risk_quantile`` beside the plan's ``predicted_final_error_q``
    (robust mode; null otherwise), and for a mission with ``navigation:`` the
    ``nav_error_at_landing`` and ``nav_miss`` distributions and ``nees_mean`` (the filter's
    average NEES at launch, apex and landing, 15 degrees of freedom); the mission
    level adds the completion and success rates, the last hop's final error, ``mission_stats``
    (miss, drift and final error over every hop of every run; the control effort and the
    mission time of each completed run) and the worst run (with its seed, to replay it): the
    run whose worst hop onto a waypoint (not a via site) has the largest final error after its
    corrections (``hop``, ``final_error``), or a failed run if there is one. The closed loop
    adds ``tolerance`` (m, or null), per waypoint ``waypoints`` (``waypoint``, ``hop``,
    ``reached_rate`` after the corrections, ``first_try_rate``, the plan's
    ``predicted_first_try_rate`` (:func:`predicted_first_try`; null in nominal mode) and
    ``predicted_corrections_mean`` (``1 −`` it, with corrections: every missed first try
    corrected once), the histogram ``corrections`` (number → runs), ``corrections_mean`` and
    ``final_error_end``) and per completed run ``totals`` (``hops``, ``delta_v``,
    ``control_effort``, ``time``, corrections included).
    Nothing in it depends on the number of workers.
    """
    t = c.table
    d = t.data
    R = t.runs.size
    hops = []
    q = float(c.mission.planner.risk_quantile)
    for k, h in enumerate(c.nominal.hops):
        done = t.hops_done > k
        fe = d["final_error"][:, k]
        fe = fe[np.isfinite(fe)]
        pq = h.choice.predicted_final_error_q
        reached = t.hops_done >= k  # at the start of hop k
        hops.append({
            "index": k,
            "waypoint": int(h.waypoint),
            "waypoint_label": h.waypoint_label,
            "intermediate": bool(h.intermediate),
            "kind": h.kind,
            "target": [float(v) for v in h.target],
            "aim": [float(v) for v in h.aim],
            "impact_angle_cmd_deg": math.degrees(h.choice.gamma_f),
            "reached": int(np.count_nonzero(reached)),
            "completed": int(np.count_nonzero(done)),
            "miss": _stats(d["miss"][:, k]),
            "drift": _stats(d["drift"][:, k]),
            "final_error": _stats(d["final_error"][:, k]),
            "impact_angle_error_deg": _stats(np.abs(d["impact_angle_error_deg"][:, k])),
            "control_effort": _stats(d["control_effort"][:, k]),
            "landing_ellipse_95": ellipse_95(d["landing"][:, k, :2]),
            "settle_ellipse_95": ellipse_95(d["settle"][:, k, :2]),
            "nominal": {"miss": float(h.figures["miss"]), "drift": float(h.drift),
                        "final_error": float(h.final_error),
                        "settle": [float(v) for v in h.settle]},
            "objective": h.choice.objective,
            "risk_quantile": q,
            "final_error_q": float(np.percentile(fe, 100.0 * q)) if fe.size else None,
            "predicted_final_error": _finite_or_none(h.choice.predicted_final_error),
            "predicted_final_error_q": _finite_or_none(pq),
        })
        if "nav_miss" in d:  # a navigated campaign
            hops[-1].update(_nav_stats(d, k))
    H = len(c.nominal.hops)
    completed = t.completed
    last = d["final_error"][:, H - 1] if H else np.zeros(0)
    worst = None
    if R and H:
        # the worst run is the one with the worst hop onto a waypoint (a via site's final error
        # is not the mission's; a failed run is worse than any)
        onto = np.array([not h.intermediate for h in c.nominal.hops])
        fe = np.where(onto, d.get("end_error", d["final_error"]), -np.inf)  # after corrections
        per_run = np.max(fe, axis=1, initial=-np.inf, where=completed[:, None])
        j = int(np.argmax(np.where(completed, per_run, np.inf)))
        k = int(np.argmax(fe[j])) if completed[j] else None
        worst = {"run": int(t.runs[j]), "seed": int(t.seeds[j]),
                 "completed": bool(completed[j]), "hop": k,
                 "final_error": None if k is None else float(fe[j, k]),
                 "failure": t.failure[j] or None}
    disp = c.mission.dispersions or Dispersions()
    waypoints, totals = _closed_loop(c, completed)
    out = {
        "mission": c.mission.name,
        "runs": int(R),
        "seed": int(c.seed),
        "recording": None if recording is None else str(recording),
        "dispersions": {
            "launch_angle_deg": math.degrees(disp.launch_angle),
            "launch_heading_deg": math.degrees(disp.launch_heading),
            "launch_speed": disp.launch_speed,
            "restitution": disp.restitution,
            "start_position": disp.start_position,
            "thrust_scale": disp.thrust_scale,
            "terrain_height": disp.terrain_height,
        },
        "hops": hops,
        "success_rate": float(np.mean(c.success)) if R else 0.0,
        "completed_rate": float(np.mean(completed)) if R else 0.0,
        "final_error": _stats(last),
        "mission_stats": {
            # over every hop of every run, and per completed run
            "miss": _stats(d["miss"].ravel()),
            "drift": _stats(d["drift"].ravel()),
            "final_error": _stats(d["final_error"].ravel()),
            "control_effort_per_run": _stats(
                np.where(completed, np.nansum(d["control_effort"], axis=1), np.nan)),
            "mission_time": _stats((d["settle_time"][:, H - 1] + (
                d["correction_time"][:, H - 1] if "correction_time" in d else 0.0))
                if H else np.zeros(0)),
        },
        "worst_run": worst,
        "failures": _failure_counts(t.failure),
        "tolerance": c.meta.get("tolerance"),
        "waypoints": waypoints,
        "totals": totals,
    }
    if c.meta.get("variant") is not None:
        out["variant"] = str(c.meta["variant"])  # the variant of the mission flown
    if rows:
        out["rows"] = [t.row(i) for i in range(R)]
    return out


def predicted_first_try(choice, target, tol):
    """The plan's probability that a hop rests within ``tol`` of ``target`` at the first try:
    the fraction of its robust-mode dispersed outcomes (``choice.settle_samples``) that do;
    None without them (nominal mode) or without a tolerance."""
    S = getattr(choice, "settle_samples", None)
    if S is None or tol is None or len(S) == 0:
        return None
    S = np.asarray(S, float)
    return float(np.mean(np.hypot(S[:, 0] - target[0], S[:, 1] - target[1]) <= tol))


def _closed_loop(c, completed):
    """The campaign's per-waypoint figures and per-run totals (``waypoints``, ``totals``)."""
    t = c.table
    d = t.data
    tol = c.meta.get("tolerance")
    R = t.runs.size
    zero = np.zeros(d["miss"].shape)
    corr = d.get("corrections", zero)
    end = d.get("end_error", d["final_error"])
    waypoints = []
    for k, h in enumerate(c.nominal.hops):
        if h.kind != "waypoint":
            continue
        reached = t.hops_done > k
        n = np.where(reached, corr[:, k], np.nan)
        counts = np.unique(n[np.isfinite(n)].astype(int), return_counts=True)
        waypoints.append({
            "waypoint": int(h.waypoint),
            "waypoint_label": h.waypoint_label,
            "hop": k,
            "reached_rate": None if tol is None or not R else float(np.mean(
                np.where(reached, end[:, k] <= tol, False))),
            "first_try_rate": None if tol is None or not R else float(np.mean(
                np.where(reached, d["final_error"][:, k] <= tol, False))),
            "predicted_first_try_rate": (p := predicted_first_try(h.choice, h.target, tol)),
            # each missed first try needs a correction, which (short, onto the waypoint's own
            # patch) almost always reaches it
            "predicted_corrections_mean": None if p is None or not c.meta.get(
                "max_corrections") else 1.0 - p,
            "corrections": {str(int(a)): int(b) for a, b in zip(*counts, strict=True)},
            "corrections_mean": _mean(n),
            "final_error_end": _stats(end[:, k]),
        })
    hops = t.hops_done + np.nansum(corr, axis=1)
    extra = {key: np.nansum(d.get(f"correction_{key}", zero), axis=1)
             for key in ("delta_v", "effort", "time")}
    H = d["miss"].shape[1]
    # the last hop's settle time holds the corrections before it (each launch waits for them)
    end_time = (d["settle_time"][:, H - 1] + d.get("correction_time", zero)[:, H - 1]) \
        if H else np.zeros(R)
    totals = {
        "hops": _stats(np.where(completed, hops, np.nan)),
        "delta_v": _stats(np.where(completed, np.nansum(d["delta_v"], axis=1)
                                   + extra["delta_v"], np.nan)),
        "control_effort": _stats(np.where(completed, np.nansum(d["control_effort"], axis=1)
                                          + extra["effort"], np.nan)),
        "time": _stats(np.where(completed, end_time, np.nan)),
    }
    return waypoints, totals


def _nav_stats(d, k):
    """Hop ``k``'s navigation statistics of a navigated campaign's table data."""
    return {
        "nav_error_at_landing": _stats(d["nav_error_at_landing"][:, k]),
        "nav_miss": _stats(d["nav_miss"][:, k]),
        "nees_mean": {w: _mean(d[f"nees_{w}"][:, k]) for w in ("launch", "apex", "landing")},
    }


def _mean(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else None


def _failure_counts(failures):
    """Failed runs per reason: ``{"hop 3: bounce n leaves the terrain": 12, ...}``.

    The reason is the failure text without its coordinates, other numbers as ``n``.
    """
    out = {}
    for f in failures:
        if f:
            head, _, rest = f.partition(":")
            rest = re.sub(r"\s*(at )?x=[-+\d.e]+, y=[-+\d.e]+", "", rest)
            rest = re.sub(r"(?<![\w.])[-+]?\d+(\.\d+)?(e[-+]?\d+)?(?![\w.])", "n", rest)
            key = f"{head}: {' '.join(rest.split())}"
            out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))
