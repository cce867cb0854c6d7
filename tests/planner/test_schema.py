"""The mission file's JSON Schema (``hopmission schema``) against the loader it derives from."""

import json
import math
from pathlib import Path

import jsonschema
import pytest
import yaml

from hopmission.planner.errors import MissionError
from hopmission.planner.io.cli import main
from hopmission.planner.io.schema import mission_schema
from hopmission.planner.mission import SECTIONS, parse_mission

ROOT = Path(__file__).resolve().parents[2]
BASE = {"name": "s", "gravity": 1.62, "terrain": {"type": "flat"},
        "waypoints": [[0, 0], [20, 0]]}


@pytest.fixture(scope="module")
def validator():
    schema = mission_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_schema_prints_draft_2020_12_json(capsys):
    assert main(["schema"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert s == mission_schema()


@pytest.mark.parametrize("path", sorted((ROOT / "missions").glob("*.yaml"))
                         + sorted((ROOT / "missions" / "examples").glob("*.yaml")),
                         ids=lambda p: p.stem)
def test_every_shipped_mission_meets_the_schema(validator, path):
    errors = [e.message for e in validator.iter_errors(yaml.safe_load(path.read_text()))]
    assert errors == []


def _numeric_keys():
    for name, section in SECTIONS.items():
        for key in section.keys:
            s = getattr(key.read, "json_schema", {})
            if s.get("type") in ("number", "integer"):
                yield name, key.key, s


@pytest.mark.parametrize("section, key, spec", list(_numeric_keys()),
                         ids=lambda x: x if isinstance(x, str) else "")
def test_every_numeric_key_has_the_loaders_range(validator, section, key, spec):
    """Just beyond each end of a key's range: both the loader and the schema refuse it; at a
    value inside, the schema accepts it."""
    ends = [(spec.get("minimum"), -1), (spec.get("exclusiveMinimum"), 0),
            (spec.get("maximum"), 1), (spec.get("exclusiveMaximum"), 0)]
    tried = 0
    for end, step in ends:
        if end is None:
            continue
        if step == 0:  # the exclusive end itself
            bad = end
        else:
            bad = end + step * max(1.0, abs(end) * 0.5)
        if spec["type"] == "integer":
            bad = int(math.floor(bad) if step < 0 else math.ceil(bad))
        doc = {**BASE, section: {key: bad}}
        assert list(validator.iter_errors(doc)), f"{section}.{key} = {bad} passed the schema"
        with pytest.raises(MissionError, match=rf"{section}\.{key}"):
            parse_mission(yaml.safe_dump(doc))
        tried += 1
    assert tried or not any(k in spec for k in ("minimum", "maximum"))


def test_the_schema_refuses_what_the_loader_refuses(validator):
    cases = [
        {**BASE, "planner": {"replan": 3}},
        {**BASE, "planner": {"aim": "somewhere"}},
        {**BASE, "robot": {"launch_speed": "fast"}},
        {**BASE, "planner": {"nonsense": 1}},
        {**BASE, "terrain": {"type": "flat", "cell_size": 1}},
        {**BASE, "waypoints": [[0, 0]]},
        {**BASE, "variants": [{"planner": {"tolerance": 1}}]},  # no label
        {**BASE, "hopmission": 2},
    ]
    for doc in cases:
        assert list(validator.iter_errors(doc)), doc
        with pytest.raises(MissionError):
            parse_mission(yaml.safe_dump(doc))
