"""The JSON summaries and their JSON Schemas come from one declaration
(:mod:`hopmission.planner.execute.summaries`): every key a summary holds is declared, every
declared key is written, each value has its declared type, and the schema is the declared
fields the tables read."""

import dataclasses
import json
import math
from pathlib import Path

import pytest

from hopmission.planner.execute.campaign import run_campaign
from hopmission.planner.execute.run import run_mission
from hopmission.planner.execute.summaries import (
    CAMPAIGN,
    ELLIPSE,
    PLAN,
    REQUIRED,
    STATS,
    Field,
    Shape,
)
from hopmission.planner.io.summary_schema import summary_schema
from hopmission.planner.mission import parse_mission

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden"

FLAT = """\
name: summaries
gravity: 1.62
terrain: {type: flat, restitution: 0.3}
robot: {launch_angle_deg: 55}
planner: {impact_angle_deg: -65, routing: off, tolerance: 0.3, max_corrections: 1}
waypoints:
  - [0, 0]
  - [8, 3]
  - [16, 5]
"""
VARIANTS = """\
variants:
  - {label: steep, planner: {impact_angle_deg: -75}}
  - {label: shallow}
"""
NAV = """\
navigation:
  imu: {rate: 40, accel_noise: 0.003, accel_bias: 0.01, gyro_noise_deg: 0.02,
        gyro_bias_deg: 0.005}
  beacon: {position: [-2, 0, 1.5], rate: 2, range_noise: 0.05, bearing_noise_deg: 0.2,
           rest_fixes: 20}
"""
DISP = "dispersions: {launch_angle_deg: 0.5, thrust_scale: 0.02, restitution: 0.02}\n"


def _walk(doc, shape: Shape, where: str, undeclared: list, written: set):
    """Note every key of ``doc`` not declared in ``shape`` (recursively, by field path), and
    every declared key written (``(shape name, key)``)."""
    fields = {f.key: f for f in shape.fields}
    for key, value in doc.items():
        at = f"{where}.{key}" if where else key
        f = fields.get(key)
        if f is None:
            undeclared.append(f"{shape.name}: {at}")
            continue
        written.add((shape.name, key))
        if isinstance(f.kind, Shape) and value is not None:
            for i, item in enumerate(value if f.many else [value]):
                _walk(item, f.kind, f"{at}[{i}]" if f.many else at, undeclared, written)


def _declared(shape: Shape, out=None):
    """``{(shape name, key)}`` of every field built by the summaries (not the ones others add),
    through the nested shapes."""
    out = set() if out is None else out
    for f in shape.fields:
        if f.get is not None:
            out.add((shape.name, f.key))
        if isinstance(f.kind, Shape):
            _declared(f.kind, out)
    return out


def _keys_check(docs, shape):
    undeclared, written = [], set()
    for doc in docs:
        _walk(json.loads(json.dumps(doc)), shape, "", undeclared, written)
    return sorted(set(undeclared)), sorted(_declared(shape) - written)


@pytest.fixture(scope="module")
def plans():
    result = run_mission(parse_mission(FLAT + VARIANTS))
    replayed = dataclasses.replace(result, meta={"replay": True, "variant": "steep"})
    golden = [json.loads(p.read_text()) for p in sorted(GOLDEN.glob("*.json"))]
    return [result.summary(), replayed.summary(recording="x.rrd"), *golden]


@pytest.fixture(scope="module")
def campaigns():
    c = run_campaign(parse_mission(FLAT + NAV + DISP), 6, seed=5, workers=1)
    of_variant = dataclasses.replace(c, meta={**c.meta, "variant": "a"})
    plain = run_campaign(parse_mission(FLAT + DISP), 4, seed=2, workers=1)
    return [c.summary(rows=True), of_variant.summary(recording="x.rrd"), plain.summary()]


def test_every_key_of_a_plan_summary_is_declared_and_every_declared_key_is_written(plans):
    assert _keys_check(plans, PLAN) == ([], [])


def test_every_key_of_a_campaign_summary_is_declared_and_every_declared_key_is_written(
        campaigns):
    assert _keys_check(campaigns, CAMPAIGN) == ([], [])


def test_the_check_fails_on_a_key_on_one_side_only(plans):
    # a key the builder writes beside the declaration, and a declared key it never writes
    doc = json.loads(json.dumps(plans[0]))
    doc["hops"][0]["extra"] = 1.0
    assert _keys_check([doc], PLAN)[0] == ["plan hop: hops[0].extra"]
    more = dataclasses.replace(PLAN, fields=PLAN.fields + (
        Field("never", "number", get=lambda s: 0.0, when=lambda s: False),))
    assert _keys_check(plans, more)[1] == [("plan summary", "never")]


_PY = {"number": (int, float), "integer": (int,), "string": (str,), "boolean": (bool,),
       "object": (dict,), "counts": (dict,), "array": (list,), "vec3": (list,), "vec2": (list,)}


def _types(doc, shape: Shape, where=""):
    """Where a value departs from its declared type or nullability."""
    bad = []
    for f in shape.fields:
        if f.key not in doc:
            continue
        at = f"{where}.{f.key}" if where else f.key
        items = doc[f.key] if f.many else [doc[f.key]]
        for v in items:
            if v is None:
                if not f.nullable or f.many:
                    bad.append(at)
            elif isinstance(f.kind, Shape):
                bad += _types(v, f.kind, at)
            elif (isinstance(v, bool) and f.kind != "boolean") or not isinstance(v, _PY[f.kind]):
                bad.append(at)
            elif f.kind in ("vec3", "vec2") and len(v) != int(f.kind[-1]):
                bad.append(at)
    return bad


def test_every_value_has_its_declared_type(plans, campaigns):
    assert [p for doc in plans for p in _types(doc, PLAN)] == []
    assert [p for doc in campaigns for p in _types(doc, CAMPAIGN)] == []


def test_a_distribution_and_an_ellipse_of_no_values_are_null():
    assert STATS.build([math.nan, math.inf]) == {"n": 0, "mean": None, "std": None,
                                                 "p50": None, "p95": None, "max": None}
    assert ELLIPSE.build([[1.0, 2.0]]) == {"n": 1, "center": [1.0, 2.0], "semi_major": None,
                                           "semi_minor": None, "angle_deg": None}


@pytest.mark.parametrize("campaign", [False, True])
def test_the_schema_is_the_declared_fields_the_tables_read(campaign):
    shape = CAMPAIGN if campaign else PLAN
    schema = summary_schema(campaign=campaign)
    assert list(schema["properties"]) == [f.key for f in shape.fields if f.check]
    assert schema["required"] == [f.key for f in shape.fields if f.check == REQUIRED]
    hop = schema["properties"]["hops"]
    assert hop["items"]["properties"]["index"] == {"type": "integer",
                                                   "description": "hop index" if campaign
                                                   else "hop index within its run"}
