"""The JSON summaries of a mission run and of a campaign, declared once: each key, what it holds
and how it is computed.

A summary is a tree of objects; each kind of object is a :class:`Shape`, the tuple of its
:class:`Field` s in the order the summary writes them. A field names its key, its JSON type
(or the shape of the object or list of objects it holds), whether it may be null, its unit and
meaning, and how its value is read from the object the summary describes. Two things derive
from that one statement:

* the summary dict (:meth:`Shape.build`):
  :meth:`hopmission.planner.execute.results.MissionResult.summary` (``hopmission plan
  --json``), :func:`campaign_summary` (``hopmission montecarlo --json``),
  :meth:`hopmission.planner.execute.results.HopRecord.summary`, :func:`ellipse_95`;
* its JSON Schema (:meth:`Shape.json_schema`;
  :func:`hopmission.planner.io.summary_schema.summary_schema`,
  ``hopmission schema --summary plan|campaign``), which lists the fields the hop and campaign
  tables read (:attr:`Field.check`) and describes each with its unit and meaning.

The shapes: :data:`PLAN` (its hops :data:`PLAN_HOP`, the hop record's own :data:`HOP`) and
:data:`CAMPAIGN` (:data:`CAMPAIGN_HOP`, :data:`WAYPOINT`, :data:`TOTALS`, :data:`WORST_RUN`,
:data:`RUN_ROW`, ...), and :data:`STATS` and :data:`ELLIPSE`, the distribution and the 95 %
ellipse every campaign figure is reported as. SI units and degrees.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..mission import Dispersions
from ..reach import tolerance, unreached

__all__ = [
    "CHI2_95_2D", "HOP_FIGURES", "REQUIRED", "OPTIONAL", "Field", "Shape", "STATS", "ELLIPSE",
    "HOP", "PLAN_HOP", "PLAN", "CAMPAIGN_HOP", "WAYPOINT", "TOTALS", "WORST_RUN", "RUN_ROW",
    "CAMPAIGN", "plan_summary", "hop_summary", "campaign_summary", "run_row", "ellipse_95",
    "predicted_first_try",
]

CHI2_95_2D = -2.0 * math.log(0.05)
"""χ²(2) quantile of 0.95: the 95 % ellipse of a 2-D normal is ``dᵀΣ⁻¹d = 5.991``."""

#: Per-hop figures of a flown hop (:func:`hopmission.planner.execute.results.hop_figures`; a
#: campaign's rows report them): name → trailing shape. SI, degrees.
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

REQUIRED = "required"
"""A field the tables read, that a summary must hold (:attr:`Field.check`)."""
OPTIONAL = "optional"
"""A field the tables read when it is there (older recordings, plans without variants)."""

_SCALARS = {"number": {"type": "number"}, "integer": {"type": "integer"},
            "string": {"type": "string"}, "boolean": {"type": "boolean"},
            "object": {"type": "object"}, "array": {"type": "array"},
            "vec3": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
            "vec2": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
            "counts": {"type": "object", "additionalProperties": {"type": "integer"}}}


@dataclass(frozen=True)
class Field:
    """One key of a summary object.

    Attributes
    ----------
    key : str
        The JSON key.
    kind : str or Shape
        Its JSON type: ``"number"``, ``"integer"``, ``"string"``, ``"boolean"``, ``"vec3"``
        (``[x, y, z]``), ``"vec2"``, ``"counts"`` (name → integer), ``"object"`` or ``"array"``
        (not declared further); or the :class:`Shape` of the object it holds.
    unit : str
        Its unit (``"m"``, ``"deg"``, ...; ``""``: none).
    doc : str
        What it holds.
    get : callable or None
        ``get(source) -> value``: the value, from the object the summary describes (for a
        :class:`Shape` kind, the source of the nested object or, with :attr:`many`, the list
        of them). ``None``: not built here (:attr:`doc` says who adds it).
    nullable : bool
        The value may be null.
    check : str
        :data:`REQUIRED` or :data:`OPTIONAL`: the tables read it, and the JSON Schema checks
        it (required, or when present); ``""``: the schema does not list it.
    when : callable or None
        ``when(source) -> bool``: the key is written only when true (None: always).
    many : bool
        The value is a list of :attr:`kind`.
    """

    key: str
    kind: Any
    unit: str = ""
    doc: str = ""
    get: Callable[[Any], Any] | None = None
    nullable: bool = False
    check: str = ""
    when: Callable[[Any], bool] | None = None
    many: bool = False

    def value(self, source):
        """The field's value in the summary of ``source``."""
        v = self.get(source)
        if isinstance(self.kind, Shape):
            if self.many:
                return [self.kind.build(x) for x in v]
            return None if v is None else self.kind.build(v)
        return v

    @property
    def description(self) -> str:
        """The JSON Schema's ``description``: meaning and unit."""
        return f"{self.doc} ({self.unit})" if self.unit and self.doc else self.doc or self.unit

    def json_schema(self) -> dict:
        """The field's JSON Schema (its kind, null allowed when :attr:`nullable`, a list with
        :attr:`many`), described."""
        if isinstance(self.kind, Shape):
            out = self.kind.json_schema(nullable=self.nullable and not self.many)
        else:
            out = dict(_SCALARS[self.kind])
            if self.nullable:
                out["type"] = [out["type"], "null"]
        if self.many:
            out = {"type": "array", "items": out}
        if self.description:
            out["description"] = self.description
        return out


@dataclass(frozen=True)
class Shape:
    """A kind of summary object: its fields, in the order the summary writes them.

    Attributes
    ----------
    name : str
        What the object is (for messages and docs).
    fields : tuple of Field
        Its keys.
    prepare : callable or None
        ``prepare(value) -> source``: what the fields read, from the value the parent field's
        ``get`` gives (a distribution's finite values, an ellipse's fit); None: the value.
    """

    name: str
    fields: tuple[Field, ...]
    prepare: Callable[[Any], Any] | None = None

    def build(self, source) -> dict:
        """The summary object of ``source``: every field built here whose ``when`` holds."""
        if self.prepare is not None:
            source = self.prepare(source)
        return {f.key: f.value(source) for f in self.fields
                if f.get is not None and (f.when is None or f.when(source))}

    def json_schema(self, nullable: bool = False) -> dict:
        """The JSON Schema of the object, as far as the tables read it: the checked fields
        (:attr:`Field.check`), the required ones required; other keys are allowed."""
        checked = [f for f in self.fields if f.check]
        return {"type": ["object", "null"] if nullable else "object",
                "properties": {f.key: f.json_schema() for f in checked},
                "required": [f.key for f in checked if f.check == REQUIRED]}

    def checking(self, *keys: str) -> Shape:
        """The shape with only ``keys`` checked (required) by the JSON Schema: what one use of
        a shared shape (a distribution, an ellipse) has the tables read."""
        return dataclasses.replace(self, fields=tuple(
            dataclasses.replace(f, check=REQUIRED if f.key in keys else "") for f in self.fields))

    def extended(self, name: str, *fields: Field) -> Shape:
        """The shape with ``fields`` added at its end."""
        return dataclasses.replace(self, name=name, fields=self.fields + fields)


def _finite_or_none(v):
    """A figure for the JSON summary: the float, or None where it is nan or infinite."""
    v = float(v)
    return v if math.isfinite(v) else None


def _list(a):
    return [float(x) for x in np.asarray(a, dtype=float).tolist()]


def _mean(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else None


# ------------------------------------------------------------------------------ distributions


def _finite(x):
    x = np.asarray(x, dtype=float)
    return x[np.isfinite(x)]


def _of_finite(stat):
    """A distribution's figure ``stat(x)`` of its finite values ``x``; None without any."""
    return lambda x: float(stat(x)) if x.size else None


STATS = Shape("distribution", (
    Field("n", "integer", "", "number of finite values", lambda x: int(x.size), check=REQUIRED),
    Field("mean", "number", "", "mean", _of_finite(np.mean), nullable=True, check=REQUIRED),
    Field("std", "number", "", "standard deviation (ddof = 0)", _of_finite(np.std),
          nullable=True),
    Field("p50", "number", "", "median", _of_finite(lambda x: np.percentile(x, 50)),
          nullable=True, check=REQUIRED),
    Field("p95", "number", "", "95th percentile", _of_finite(lambda x: np.percentile(x, 95)),
          nullable=True, check=REQUIRED),
    Field("max", "number", "", "largest value", _of_finite(np.max), nullable=True,
          check=REQUIRED),
), prepare=_finite)
"""A distribution over runs (its finite values; null figures without any), in the unit of the
figure."""

_P_STATS = STATS.checking("p50", "p95", "max")
_TOTAL_STATS = STATS.checking("n", "mean", "p95", "max")


@dataclass(frozen=True)
class _Ellipse:
    """The 95 % ellipse fitted to finite 2-D points (:func:`ellipse_95`)."""

    n: int
    center: list | None
    semi_major: float | None = None
    semi_minor: float | None = None
    angle_deg: float | None = None

    @classmethod
    def fit(cls, points) -> _Ellipse:
        P = np.asarray(points, dtype=float)
        P = P[np.all(np.isfinite(P), axis=1)]
        n = int(P.shape[0])
        if n < 2:
            return cls(n, None if n == 0 else [float(v) for v in P[0]])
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
        return cls(n, [float(c[0]), float(c[1])], float(math.sqrt(CHI2_95_2D * lam[1])),
                   float(math.sqrt(CHI2_95_2D * lam[0])), float(ang))


ELLIPSE = Shape("95 % ellipse", (
    Field("n", "integer", "", "number of finite points", lambda e: e.n),
    Field("center", "vec2", "m", "mean [x, y] (the point itself for one point)",
          lambda e: e.center, nullable=True),
    Field("semi_major", "number", "m", "semi-major axis, sqrt(5.991 λ₁)",
          lambda e: e.semi_major, nullable=True, check=REQUIRED),
    Field("semi_minor", "number", "m", "semi-minor axis, sqrt(5.991 λ₂)",
          lambda e: e.semi_minor, nullable=True, check=REQUIRED),
    Field("angle_deg", "number", "deg", "the major axis from +x, in (-90, 90]",
          lambda e: e.angle_deg, nullable=True, check=REQUIRED),
), prepare=_Ellipse.fit)
"""The 95 % ellipse of a 2-D normal fitted to points (null axes for fewer than 2)."""


def ellipse_95(points):
    """The 95 % ellipse of a 2-D normal fitted to ``points`` (N, 2).

    Returns
    -------
    dict
        ``center`` [x, y] (m), ``semi_major``, ``semi_minor`` (m), ``angle_deg`` (of the major
        axis from +x, in (-90, 90]), ``n``; the axes are ``sqrt(5.991 λ)`` for the eigenvalues
        ``λ`` of the sample covariance (``ddof = 1``). ``None`` values for fewer than 2 points.
    """
    return ELLIPSE.build(points)


# ------------------------------------------------------------------------------ a mission run


def predicted_first_try(choice, target, tol):
    """The plan's probability that a hop rests within ``tol`` of ``target`` at the first try:
    the fraction of its robust-mode dispersed outcomes (``choice.settle_samples``) that do;
    None without them (nominal mode) or without a tolerance."""
    S = getattr(choice, "settle_samples", None)
    if S is None or tol is None or len(S) == 0:
        return None
    S = np.asarray(S, float)
    return float(np.mean(np.hypot(S[:, 0] - target[0], S[:, 1] - target[1]) <= tol))


class _Hop:
    """A hop record as its summary reads it: the hop, the mission of its run (None for the
    record alone) and the map frame of the terrain (None without one)."""

    def __init__(self, hop, mission=None, frame=None):
        self.hop, self.mission, self.frame = hop, mission, frame
        self.x, self.c, self.nav = hop.figures, hop.choice, hop.navigation

    @cached_property
    def first_try(self):
        """The plan's first-try rate onto the hop's waypoint (None on the other hops)."""
        h = self.hop
        return predicted_first_try(h.choice, h.target, tolerance(self.mission)) \
            if h.kind == "waypoint" else None

    def point(self, key):
        """The hop's ``start``, ``target``, ``aim``, ``landing`` or ``settle`` (m)."""
        if key in ("start", "target"):
            return getattr(self.hop, key)
        return self.c.aim if key == "aim" else self.x[key]

    def on_map(self, point):
        """``[E, N, z]`` (m) of a local ``[x, y, z]`` in the map frame."""
        p = _list(point)
        e, n = self.frame.to_map(p[0], p[1])
        return [float(e), float(n), float(p[2])]


def _nav(attr):
    return lambda s: None if s.nav is None else getattr(s.nav, attr)


HOP = Shape("hop", (
    Field("index", "integer", "", "hop index within its run", lambda s: s.hop.index,
          check=REQUIRED),
    Field("variant", "string", "", "variant label (null without variants)",
          lambda s: s.hop.variant, nullable=True, check=OPTIONAL),
    Field("waypoint", "integer", "", "index of the waypoint the hop serves",
          lambda s: s.hop.waypoint, check=OPTIONAL),
    Field("waypoint_label", "string", "", "the waypoint's label in the mission file",
          lambda s: s.hop.waypoint_label, nullable=True, check=OPTIONAL),
    Field("intermediate", "boolean", "", "inserted by routing or an approach",
          lambda s: s.hop.intermediate, check=OPTIONAL),
    Field("kind", "string", "", "what the hop is for: waypoint, via, route or correction",
          lambda s: s.hop.kind, check=OPTIONAL),
    Field("start", "vec3", "m", "launch point", lambda s: _list(s.point("start"))),
    Field("target", "vec3", "m", "the hop's target", lambda s: _list(s.point("target")),
          check=REQUIRED),
    Field("aim", "vec3", "m", "aim point", lambda s: _list(s.point("aim"))),
    Field("launch_angle_deg", "number", "deg", "planned launch angle",
          lambda s: math.degrees(s.hop.launch_angle)),
    Field("launch_speed", "number", "m/s", "planned launch speed",
          lambda s: float(s.hop.launch_speed)),
    Field("impact_angle_cmd_deg", "number", "deg", "commanded impact angle γ_f",
          lambda s: math.degrees(s.c.gamma_f), nullable=True, check=REQUIRED),
    Field("impact_angle_deg", "number", "deg", "flown impact angle, atan2(v_z, |v_xy|)",
          lambda s: s.x["impact_angle_deg"], nullable=True, check=REQUIRED),
    Field("impact_angle_mode", "string", "", "how γ_f was chosen", lambda s: s.c.mode),
    Field("landing", "vec3", "m", "ground contact", lambda s: _list(s.point("landing"))),
    Field("landing_velocity", "vec3", "m/s", "velocity at the contact",
          lambda s: _list(s.x["landing_velocity"])),
    Field("miss", "number", "m", "|landing − aim|", lambda s: s.x["miss"], nullable=True,
          check=REQUIRED),
    Field("nav_error_at_landing", "number", "m", "|estimate − truth| at the contact (null "
          "without navigation)", _nav("nav_error_at_landing"), nullable=True),
    Field("nav_miss", "number", "m", "the estimated landing's distance from the aim (null "
          "without navigation)", _nav("nav_miss"), nullable=True),
    Field("bounces", "integer", "", "bounces of the after-landing chain",
          lambda s: s.x["bounces"], check=REQUIRED),
    Field("settled", "boolean", "", "the chain came to rest",
          lambda s: bool(s.hop.bounces.settled)),
    Field("settle", "vec3", "m", "settle point", lambda s: _list(s.point("settle"))),
    Field("drift", "number", "m", "horizontal |settle − landing|", lambda s: s.x["drift"],
          nullable=True, check=REQUIRED),
    Field("predicted_drift", "number", "m", "the drift the choice predicted",
          lambda s: float(s.c.predicted_drift)),
    Field("final_error", "number", "m", "horizontal |settle − target|",
          lambda s: s.x["final_error"], nullable=True, check=REQUIRED),
    Field("predicted_final_error", "number", "m", "the final error the choice predicted",
          lambda s: _finite_or_none(s.c.predicted_final_error), nullable=True),
    Field("predicted_final_error_q", "number", "m", "robust mode: the predicted final error "
          "at planner.risk_quantile (null where more than 1 − q of the dispersed outcomes find "
          "no valid landing, and in nominal mode)",
          lambda s: _finite_or_none(s.c.predicted_final_error_q), nullable=True),
    Field("predicted_final_error_spread", "number", "m", "robust mode: the largest distance "
          "of a dispersed outcome from the predicted settle point",
          lambda s: _finite_or_none(s.c.predicted_final_error_spread), nullable=True),
    Field("objective", "string", "", "the planner's objective", lambda s: s.c.objective),
    Field("launch_time", "number", "s", "mission time of the launch",
          lambda s: s.x["launch_time"]),
    Field("flight_time", "number", "s", "launch to contact", lambda s: s.x["flight_time"],
          nullable=True, check=REQUIRED),
    Field("control_effort", "number", "m²/s³", "½∫|u|²dt of the thruster",
          lambda s: s.x["control_effort"], nullable=True, check=REQUIRED),
    Field("predicted_effort", "number", "m²/s³", "the effort the choice predicted",
          lambda s: float(s.c.predicted_effort)),
    Field("delta_v", "number", "m/s", "∫|u|dt", lambda s: s.x["delta_v"], nullable=True,
          check=REQUIRED),
    Field("max_lateral_accel", "number", "m/s²", "largest |u| of the flight",
          lambda s: s.x["max_lateral_accel"]),
))
"""A flown hop (:meth:`hopmission.planner.execute.results.HopRecord.summary`)."""

_MAP_POINTS = Shape("hop in the map frame", tuple(
    Field(k, "vec3", "m", f"{k} as [E, N, z] in the raster's CRS",
          lambda s, k=k: s.on_map(s.point(k)))
    for k in ("start", "target", "aim", "landing", "settle")))

PLAN_HOP = HOP.extended(
    "plan hop",
    Field("predicted_first_try_rate", "number", "", "per hop onto a waypoint: the plan's "
          "probability that a dispersed run rests within the tolerance at the first try (null "
          "in nominal mode and on the other hops)", lambda s: s.first_try, nullable=True),
    Field("predicted_corrections_mean", "number", "", "with planner.max_corrections: "
          "1 − predicted_first_try_rate, every missed first try corrected once",
          lambda s: None if s.first_try is None or not s.mission.planner.max_corrections
          else 1.0 - s.first_try, nullable=True),
    Field("map", _MAP_POINTS, "", "on a raster's map frame: the hop's points in its CRS",
          lambda s: s, when=lambda s: s.frame is not None),
)
"""A hop of the plan summary: the hop record and what the plan predicts of it."""


class _Plan:
    """A mission run as its summary reads it."""

    def __init__(self, result, recording):
        self.result, self.recording = result, recording
        self.mission, self.meta = result.mission, result.meta
        self.frame = self.mission.terrain_spec.get("map")

    def hops(self):
        return [_Hop(h, run.mission, self.frame) for run in self.result.runs for h in run.hops]

    def map(self):
        spec = self.mission.terrain_spec
        return {"coordinates": spec["coordinates"], **self.frame.describe(),
                "decimate": spec["decimate"]}


PLAN = Shape("plan summary", (
    Field("mission", "string", "", "mission name", lambda s: s.mission.name, check=REQUIRED),
    Field("gravity", "number", "m/s²", "gravity", lambda s: float(s.mission.gravity),
          check=REQUIRED),
    Field("recording", "string", "", "the recording written (null: none)",
          lambda s: None if s.recording is None else str(s.recording), nullable=True,
          check=OPTIONAL),
    Field("seed", "integer", "", "seed of the launch dispersion", lambda s: int(s.result.seed)),
    Field("variants", "string", "", "variant labels", many=True,
          get=lambda s: [r.label for r in s.result.runs if r.label is not None]),
    Field("hops", PLAN_HOP, "", "every hop, run after run", lambda s: s.hops(), many=True,
          check=REQUIRED),
    Field("warnings", "string", "", "one line per waypoint the plan does not reach within its "
          "tolerance", lambda s: [u.text() for u in unreached(s.result)], many=True),
    Field("replay", "boolean", "", "a dispersed campaign run replayed (plan --seed)",
          lambda s: True, when=lambda s: s.meta.get("replay")),
    Field("variant", "string", "", "the variant whose campaign run is replayed",
          lambda s: str(s.meta["variant"]), when=lambda s: s.meta.get("variant") is not None),
    Field("map", "object", "", "on a raster's map frame: its CRS (coordinates), where the "
          "grid's origin lies in map coordinates, the local axes and the decimation",
          lambda s: s.map(), when=lambda s: s.frame is not None),
    Field("verify", "object", "", "plan --verify mujoco adds it: every hop settled again with "
          "MuJoCo (hopmission.planner.execute.verify)"),
))
"""The summary of ``hopmission plan --json``
(:meth:`hopmission.planner.execute.results.MissionResult.summary`)."""


def hop_summary(hop) -> dict:
    """The summary of one hop record (:data:`HOP`)."""
    return HOP.build(_Hop(hop))


def plan_summary(result, recording=None) -> dict:
    """The JSON summary of a mission run (:data:`PLAN`)."""
    return PLAN.build(_Plan(result, recording))


# ------------------------------------------------------------------------------ a campaign


class _Campaign:
    """A campaign as its summary reads it, with the figures several fields share."""

    def __init__(self, c, recording, rows):
        self.c, self.recording, self.rows = c, recording, rows
        self.t = c.table
        self.d = self.t.data
        self.R = self.t.runs.size
        self.H = len(c.nominal.hops)
        self.completed = self.t.completed
        self.q = float(c.mission.planner.risk_quantile)
        self.tol = c.meta.get("tolerance")
        self.zero = np.zeros(self.d["miss"].shape)
        self.corr = self.d.get("corrections", self.zero)
        self.end = self.d.get("end_error", self.d["final_error"])

    def per_run(self, key):
        """Per completed run, the sum of figure ``key`` over its hops (nan for the others)."""
        return np.where(self.completed, np.nansum(self.d[key], axis=1), np.nan)

    def mission_time(self):
        d, H = self.d, self.H
        return (d["settle_time"][:, H - 1] + (
            d["correction_time"][:, H - 1] if "correction_time" in d else 0.0)) \
            if H else np.zeros(0)

    def worst(self):
        """The worst run: the one with the worst hop onto a waypoint (a via site's final error
        is not the mission's; a failed run is worse than any); None without runs or hops."""
        if not (self.R and self.H):
            return None
        onto = np.array([not h.intermediate for h in self.c.nominal.hops])
        fe = np.where(onto, self.d.get("end_error", self.d["final_error"]), -np.inf)
        completed = self.completed
        per_run = np.max(fe, axis=1, initial=-np.inf, where=completed[:, None])
        j = int(np.argmax(np.where(completed, per_run, np.inf)))
        k = int(np.argmax(fe[j])) if completed[j] else None
        return _Worst(self.t, j, k, None if k is None else float(fe[j, k]), bool(completed[j]))

    def totals(self):
        """Per completed run: hops, Δv, effort and mission time, corrections included."""
        d, H, R = self.d, self.H, self.R
        hops = self.t.hops_done + np.nansum(self.corr, axis=1)
        extra = {key: np.nansum(d.get(f"correction_{key}", self.zero), axis=1)
                 for key in ("delta_v", "effort", "time")}
        # the last hop's settle time holds the corrections before it (each launch waits for
        # them)
        end_time = (d["settle_time"][:, H - 1] + d.get("correction_time", self.zero)[:, H - 1]) \
            if H else np.zeros(R)
        done = self.completed
        return {
            "hops": np.where(done, hops, np.nan),
            "delta_v": np.where(done, np.nansum(d["delta_v"], axis=1) + extra["delta_v"], np.nan),
            "control_effort": np.where(done, np.nansum(d["control_effort"], axis=1)
                                       + extra["effort"], np.nan),
            "time": np.where(done, end_time, np.nan),
        }


@dataclass(frozen=True, eq=False)
class _Worst:
    t: Any
    j: int
    hop: int | None
    final_error: float | None
    completed: bool


WORST_RUN = Shape("worst run", (
    Field("run", "integer", "", "run index", lambda w: int(w.t.runs[w.j]), check=REQUIRED),
    Field("seed", "integer", "", "run seed (plan --seed replays it)",
          lambda w: int(w.t.seeds[w.j]), check=REQUIRED),
    Field("completed", "boolean", "", "the run completed every hop", lambda w: w.completed,
          check=REQUIRED),
    Field("hop", "integer", "", "its worst hop onto a waypoint (null for a failed run)",
          lambda w: w.hop, nullable=True),
    Field("final_error", "number", "m", "that hop's final error after its corrections",
          lambda w: w.final_error, nullable=True, check=REQUIRED),
    Field("failure", "string", "", "why the run stopped (null: it did not)",
          lambda w: w.t.failure[w.j] or None, nullable=True, check=REQUIRED),
))
"""The run whose worst hop onto a waypoint has the largest final error after its corrections,
or a failed run if there is one."""


class _CampaignHop:
    """Hop ``k`` of the nominal plan, and every run's figures of it."""

    def __init__(self, s: _Campaign, k: int, h):
        self.s, self.k, self.h = s, k, h

    def figure(self, key):
        return self.s.d[key][:, self.k]

    @cached_property
    def finite_final_error(self):
        fe = self.figure("final_error")
        return fe[np.isfinite(fe)]

    def final_error_q(self):
        fe, q = self.finite_final_error, self.s.q
        return float(np.percentile(fe, 100.0 * q)) if fe.size else None


_NOMINAL = Shape("nominal hop", (
    Field("miss", "number", "m", "|landing − aim|", lambda h: float(h.figures["miss"])),
    Field("drift", "number", "m", "horizontal |settle − landing|", lambda h: float(h.drift)),
    Field("final_error", "number", "m", "horizontal |settle − target|",
          lambda h: float(h.final_error)),
    Field("settle", "vec3", "m", "settle point", lambda h: [float(v) for v in h.settle]),
))

_NEES = Shape("mean NEES", tuple(
    Field(w, "number", "", f"the filter's average NEES at {w} (15 degrees of freedom)",
          lambda s, w=w: _mean(s.figure(f"nees_{w}")), nullable=True)
    for w in ("launch", "apex", "landing")))


def _navigated(s):
    return "nav_miss" in s.s.d


CAMPAIGN_HOP = Shape("campaign hop", (
    Field("index", "integer", "", "hop index", lambda s: s.k, check=REQUIRED),
    Field("waypoint", "integer", "", "index of the waypoint the hop serves",
          lambda s: int(s.h.waypoint), check=OPTIONAL),
    Field("waypoint_label", "string", "", "the waypoint's label in the mission file",
          lambda s: s.h.waypoint_label, nullable=True, check=OPTIONAL),
    Field("intermediate", "boolean", "", "inserted by routing or an approach",
          lambda s: bool(s.h.intermediate), check=OPTIONAL),
    Field("kind", "string", "", "what the hop is for: waypoint, via or route",
          lambda s: s.h.kind, check=OPTIONAL),
    Field("target", "vec3", "m", "the hop's target", lambda s: [float(v) for v in s.h.target]),
    Field("aim", "vec3", "m", "the nominal aim point", lambda s: [float(v) for v in s.h.aim]),
    Field("impact_angle_cmd_deg", "number", "deg", "commanded impact angle γ_f",
          lambda s: math.degrees(s.h.choice.gamma_f)),
    Field("reached", "integer", "", "runs that reached the start of the hop",
          lambda s: int(np.count_nonzero(s.s.t.hops_done >= s.k)), check=REQUIRED),
    Field("completed", "integer", "", "runs that completed it",
          lambda s: int(np.count_nonzero(s.s.t.hops_done > s.k)), check=REQUIRED),
    Field("miss", _P_STATS, "m", "|landing − aim|", lambda s: s.figure("miss"),
          check=REQUIRED),
    Field("drift", _P_STATS, "m", "horizontal |settle − landing|", lambda s: s.figure("drift"),
          check=REQUIRED),
    Field("final_error", _P_STATS, "m", "horizontal |settle − target|, first try",
          lambda s: s.figure("final_error"), check=REQUIRED),
    Field("impact_angle_error_deg", STATS, "deg", "|flown − commanded impact angle|",
          lambda s: np.abs(s.figure("impact_angle_error_deg"))),
    Field("control_effort", STATS, "m²/s³", "½∫|u|²dt", lambda s: s.figure("control_effort")),
    Field("landing_ellipse_95", ELLIPSE, "m", "95 % ellipse of the landing points",
          lambda s: s.s.d["landing"][:, s.k, :2]),
    Field("settle_ellipse_95", ELLIPSE.checking("semi_major", "semi_minor", "angle_deg"), "m",
          "95 % ellipse of the settle points", lambda s: s.s.d["settle"][:, s.k, :2],
          check=REQUIRED),
    Field("nominal", _NOMINAL, "", "the plan's own figures of the hop", lambda s: s.h),
    Field("objective", "string", "", "the planner's objective",
          lambda s: s.h.choice.objective),
    Field("risk_quantile", "number", "", "planner.risk_quantile", lambda s: s.s.q),
    Field("final_error_q", "number", "m", "the measured final error at risk_quantile",
          lambda s: s.final_error_q(), nullable=True),
    Field("predicted_final_error", "number", "m", "the plan's predicted final error",
          lambda s: _finite_or_none(s.h.choice.predicted_final_error), nullable=True),
    Field("predicted_final_error_q", "number", "m", "robust mode: the plan's predicted final "
          "error at risk_quantile (null otherwise)",
          lambda s: _finite_or_none(s.h.choice.predicted_final_error_q), nullable=True),
    Field("nav_error_at_landing", STATS, "m", "navigation: |estimate − truth| at the contact",
          lambda s: s.figure("nav_error_at_landing"), when=_navigated),
    Field("nav_miss", STATS, "m", "navigation: the estimated landing's distance from the aim",
          lambda s: s.figure("nav_miss"), when=_navigated),
    Field("nees_mean", _NEES, "", "navigation: the filter's average NEES", lambda s: s,
          when=_navigated),
))
"""A hop of the campaign summary: how many runs reached and completed it and the
distributions of its figures over the runs."""


class _Waypoint:
    """The campaign's figures of hop ``k``, onto its waypoint."""

    def __init__(self, s: _Campaign, k: int, h):
        self.s, self.k, self.h = s, k, h
        self.reached = s.t.hops_done > k
        self.n = np.where(self.reached, s.corr[:, k], np.nan)
        self.first_try = predicted_first_try(h.choice, h.target, s.tol)

    def rate(self, errors):
        """The share of the runs that reached the waypoint within the tolerance."""
        s = self.s
        return None if s.tol is None or not s.R else float(np.mean(
            np.where(self.reached, errors[:, self.k] <= s.tol, False)))

    def corrections(self):
        n = self.n
        counts = np.unique(n[np.isfinite(n)].astype(int), return_counts=True)
        return {str(int(a)): int(b) for a, b in zip(*counts, strict=True)}


WAYPOINT = Shape("waypoint", (
    Field("waypoint", "integer", "", "waypoint index", lambda w: int(w.h.waypoint),
          check=OPTIONAL),
    Field("waypoint_label", "string", "", "its label in the mission file",
          lambda w: w.h.waypoint_label, nullable=True, check=OPTIONAL),
    Field("hop", "integer", "", "the hop onto it", lambda w: w.k, check=REQUIRED),
    Field("reached_rate", "number", "", "share of the runs within the tolerance after the "
          "corrections (null without a tolerance)", lambda w: w.rate(w.s.end), nullable=True,
          check=REQUIRED),
    Field("first_try_rate", "number", "", "share of the runs within the tolerance at the first "
          "try", lambda w: w.rate(w.s.d["final_error"]), nullable=True, check=REQUIRED),
    Field("predicted_first_try_rate", "number", "", "the plan's first-try rate (null in "
          "nominal mode)", lambda w: w.first_try, nullable=True, check=REQUIRED),
    # each missed first try needs a correction, which (short, onto the waypoint's own patch)
    # almost always reaches it
    Field("predicted_corrections_mean", "number", "", "with corrections: 1 − "
          "predicted_first_try_rate", nullable=True,
          get=lambda w: None if w.first_try is None or not w.s.c.meta.get("max_corrections")
          else 1.0 - w.first_try),
    Field("corrections", "object", "", "number of corrections → runs",
          lambda w: w.corrections(), check=REQUIRED),
    Field("corrections_mean", "number", "", "mean number of corrections",
          lambda w: _mean(w.n), nullable=True),
    Field("final_error_end", STATS, "m", "final error after the corrections",
          lambda w: w.s.end[:, w.k]),
))
"""The closed loop's figures of one waypoint."""

TOTALS = Shape("totals per run", tuple(
    Field(k, _TOTAL_STATS, unit, f"{what} per completed run, corrections included",
          lambda s, k=k: s[k], check=REQUIRED)
    for k, unit, what in (("hops", "", "hops"), ("delta_v", "m/s", "Δv"),
                          ("control_effort", "m²/s³", "control effort"),
                          ("time", "s", "mission time"))))
"""Per completed run: hops, Δv, control effort and mission time."""

RUN_ROW = Shape("run", (
    Field("run", "integer", "", "run index", lambda r: int(r.t.runs[r.i])),
    Field("seed", "integer", "", "run seed", lambda r: int(r.t.seeds[r.i])),
    Field("completed", "boolean", "", "the run completed every hop",
          lambda r: r.H == r.t.data["miss"].shape[1] and not r.t.failure[r.i]),
    Field("failure", "string", "", "why it stopped (null: it did not)",
          lambda r: r.t.failure[r.i] or None, nullable=True),
    Field("hops", "array", "", "per hop flown: index and its figures (HOP_FIGURES; a "
          "navigated campaign's besides, nan as null)",
          lambda r: r.hops()),
))
"""One run of a campaign (``--rows``; :meth:`hopmission.planner.execute.results.RunTable.row`)."""


class _Row:
    """Run ``i`` of a campaign's table."""

    def __init__(self, table, i):
        self.t, self.i = table, i
        self.H = int(table.hops_done[i])

    def hops(self):
        out = []
        d = self.t.data
        for k in range(self.H):
            rec = {"index": k}
            for name, shape in HOP_FIGURES.items():
                v = d[name][self.i, k]
                rec[name] = [float(x) for x in v] if shape else (
                    int(v) if name == "bounces" else float(v))
            for name in [n for n in d if n not in HOP_FIGURES]:  # navigation: nan = null
                v = float(d[name][self.i, k])
                rec[name] = v if math.isfinite(v) else None
            out.append(rec)
        return out


def run_row(table, i: int) -> dict:
    """Run ``i`` of a :class:`hopmission.planner.execute.results.RunTable` (:data:`RUN_ROW`)."""
    return RUN_ROW.build(_Row(table, i))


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


def _deg(attr):
    return lambda disp: math.degrees(getattr(disp, attr))


_DISPERSIONS = Shape("dispersions", (
    Field("launch_angle_deg", "number", "deg", "σ of the launch angle", _deg("launch_angle")),
    Field("launch_heading_deg", "number", "deg", "σ of the launch heading",
          _deg("launch_heading")),
    Field("launch_speed", "number", "", "σ of the launch speed, relative",
          lambda disp: disp.launch_speed),
    Field("restitution", "number", "", "σ of the restitution", lambda disp: disp.restitution),
    Field("start_position", "number", "m", "σ of the start position",
          lambda disp: disp.start_position),
    Field("thrust_scale", "number", "", "σ of the thrust scale", lambda disp: disp.thrust_scale),
    Field("terrain_height", "number", "m", "σ of the elevation map's error",
          lambda disp: disp.terrain_height),
    Field("friction", "number", "", "σ of the ground's friction coefficient",
          lambda disp: disp.friction),
    Field("touchdown_tilt_deg", "number", "deg", "σ of the attitude at touchdown, about each "
          "horizontal axis of the hop", _deg("touchdown_tilt")),
))

_MISSION_STATS = Shape("mission statistics", (
    Field("miss", STATS, "m", "over every hop of every run", lambda s: s.d["miss"].ravel()),
    Field("drift", STATS, "m", "over every hop of every run", lambda s: s.d["drift"].ravel()),
    Field("final_error", STATS, "m", "over every hop of every run",
          lambda s: s.d["final_error"].ravel()),
    Field("control_effort_per_run", STATS, "m²/s³", "each completed run's total",
          lambda s: s.per_run("control_effort")),
    Field("mission_time", STATS, "s", "each run's last settle, corrections included",
          lambda s: s.mission_time()),
))


def _rate(flags):
    return lambda s: float(np.mean(flags(s))) if s.R else 0.0


CAMPAIGN = Shape("campaign summary", (
    Field("mission", "string", "", "mission name", lambda s: s.c.mission.name, check=REQUIRED),
    Field("runs", "integer", "", "number of runs", lambda s: int(s.R), check=REQUIRED),
    Field("seed", "integer", "", "campaign seed", lambda s: int(s.c.seed), check=REQUIRED),
    Field("recording", "string", "", "the recording written (null: none)",
          lambda s: None if s.recording is None else str(s.recording), nullable=True,
          check=OPTIONAL),
    Field("dispersions", _DISPERSIONS, "", "the standard deviations flown",
          lambda s: s.c.mission.dispersions or Dispersions()),
    Field("hops", CAMPAIGN_HOP, "", "per hop of the nominal plan", many=True, check=REQUIRED,
          get=lambda s: [_CampaignHop(s, k, h) for k, h in enumerate(s.c.nominal.hops)]),
    Field("success_rate", "number", "", "share of the runs that completed and met expect:",
          _rate(lambda s: s.c.success), check=REQUIRED),
    Field("completed_rate", "number", "", "share of the runs that completed every hop",
          _rate(lambda s: s.completed), check=REQUIRED),
    Field("final_error", STATS, "m", "the last hop's final error",
          lambda s: s.d["final_error"][:, s.H - 1] if s.H else np.zeros(0)),
    Field("mission_stats", _MISSION_STATS, "", "over every hop of every run, and per completed "
          "run", lambda s: s),
    Field("worst_run", WORST_RUN, "", "the run to replay first (null without runs)",
          lambda s: s.worst(), nullable=True, check=OPTIONAL),
    Field("failures", "counts", "", "failed runs per reason, numbers as n",
          lambda s: _failure_counts(s.t.failure), check=REQUIRED),
    Field("tolerance", "number", "m", "the closed loop's tolerance",
          lambda s: s.c.meta.get("tolerance"), nullable=True, check=OPTIONAL),
    Field("waypoints", WAYPOINT, "", "per hop onto a waypoint", many=True, check=OPTIONAL,
          get=lambda s: [_Waypoint(s, k, h) for k, h in enumerate(s.c.nominal.hops)
                         if h.kind == "waypoint"]),
    Field("totals", TOTALS, "", "per completed run", lambda s: s.totals(), check=OPTIONAL),
    Field("variant", "string", "", "the variant of the mission flown",
          lambda s: str(s.c.meta["variant"]), when=lambda s: s.c.meta.get("variant") is not None),
    Field("rows", RUN_ROW, "", "montecarlo --rows: every run", many=True,
          get=lambda s: [_Row(s.t, i) for i in range(s.R)], when=lambda s: s.rows),
))
"""The summary of ``hopmission montecarlo --json`` (:func:`campaign_summary`)."""


def campaign_summary(c, recording=None, rows=False):
    """``{"mission", "runs", "seed", "hops": [...], "success_rate", ...}`` of a campaign
    (:data:`CAMPAIGN`).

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
    return CAMPAIGN.build(_Campaign(c, recording, rows))
