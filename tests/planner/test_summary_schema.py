"""The JSON summaries' shapes are JSON Schemas: valid draft 2020-12, met by every saved example
summary, and checked by :func:`mismatch` exactly as a JSON Schema validator checks them."""

import json
from pathlib import Path

import jsonschema
import pytest

from hopmission.planner.io.summary_schema import mismatch, summary_schema

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden"

HOP = {"index": 0, "target": [1.0, 2.0, 0.0], "impact_angle_cmd_deg": -70.0,
       "impact_angle_deg": -70.0, "miss": 0.0, "bounces": 2, "drift": 1.0, "final_error": 1.0,
       "control_effort": 1.0, "delta_v": 1.0, "flight_time": 3.0}
PLAN = {"mission": "x", "gravity": 1.6, "recording": None, "hops": [HOP]}
STATS = {"p50": 1.0, "p95": 2.0, "max": 3.0}
CHOP = {"index": 0, "intermediate": False, "reached": 3, "completed": 3, "miss": STATS,
        "drift": STATS, "final_error": STATS,
        "settle_ellipse_95": {"semi_major": 1.0, "semi_minor": 0.5, "angle_deg": 10.0}}
CAMP = {"mission": "c", "runs": 3, "seed": 0, "hops": [CHOP], "success_rate": 1.0,
        "completed_rate": 1.0, "failures": {"left": 1}, "worst_run": None,
        "totals": {k: {"n": 3, "mean": 1.0, "p95": 2.0, "max": 3.0}
                   for k in ("hops", "delta_v", "control_effort", "time")}}


@pytest.mark.parametrize("campaign", [False, True])
def test_the_shapes_are_draft_2020_12_schemas(campaign):
    schema = summary_schema(campaign=campaign)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)


@pytest.mark.parametrize("path", sorted(GOLDEN.glob("*.json")), ids=lambda p: p.stem)
def test_every_saved_example_summary_meets_the_plan_shape(path):
    doc = json.loads(path.read_text())
    assert list(jsonschema.Draft202012Validator(summary_schema()).iter_errors(doc)) == []
    assert mismatch(doc, summary_schema()) is None


@pytest.mark.parametrize("doc, campaign, problem", [
    (PLAN, False, None),
    ({**PLAN, "hops": [{**HOP, "variant": "a", "kind": "waypoint", "extra": [1]}]}, False, None),
    ({"mission": "x", "hops": [HOP]}, False, "gravity: missing"),
    ({**PLAN, "gravity": "1.6"}, False, "gravity: expected a number"),
    ({**PLAN, "gravity": True}, False, "gravity: expected a number"),
    ({**PLAN, "hops": [{**HOP, "miss": "0"}]}, False, "hops[0].miss: expected a number or null"),
    ({**PLAN, "hops": [{**HOP, "target": [1, 2]}]}, False,
     "hops[0].target: expected three numbers"),
    ({**PLAN, "hops": [{**HOP, "target": [1, 2, "3"]}]}, False,
     "hops[0].target: expected three numbers"),
    ({**PLAN, "hops": [{**HOP, "bounces": True}]}, False, "hops[0].bounces: expected an integer"),
    ({**PLAN, "hops": ["hop"]}, False, "hops[0]: expected an object"),
    ({**PLAN, "hops": {}}, False, "hops: expected a list"),
    (CAMP, True, None),
    ({**CAMP, "worst_run": {"run": 1, "seed": 2, "completed": True, "final_error": None,
                            "failure": None}}, True, None),
    ({**CAMP, "failures": {"left": "2"}}, True, "failures.left: expected an integer"),
    ({**CAMP, "worst_run": {"run": 1}}, True, "worst_run.seed: missing"),
    ({**CAMP, "worst_run": 3}, True, "worst_run: expected an object or null"),
    ({**CAMP, "hops": [{**CHOP, "miss": {"p50": 1.0}}]}, True, "hops[0].miss.p95: missing"),
    ({**CAMP, "totals": {**CAMP["totals"], "time": {"n": 3}}}, True, "totals.time.mean: missing"),
])
def test_the_check_names_the_field_and_agrees_with_a_schema_validator(doc, campaign, problem):
    schema = summary_schema(campaign=campaign)
    assert mismatch(doc, schema) == problem
    valid = not list(jsonschema.Draft202012Validator(schema).iter_errors(doc))
    assert valid == (problem is None)


@pytest.mark.parametrize("which", ["plan", "campaign"])
def test_hopmission_schema_prints_the_summary_shape(which, capsys):
    from hopmission.planner.io.cli import main

    assert main(["schema", "--summary", which]) == 0
    assert json.loads(capsys.readouterr().out) == summary_schema(campaign=which == "campaign")
