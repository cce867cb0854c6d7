"""A terrain kind is one module: a kind declared and registered here, in a test file, is read
from a mission file (its errors naming the field and line), described by the JSON Schema, and
flown."""

import json
import math

import jsonschema
import numpy as np
import pytest

from hopmission.planner.errors import MissionError
from hopmission.planner.execute.run import run_mission
from hopmission.planner.fields import Key, KindKeys, num
from hopmission.planner.io.cli import main
from hopmission.planner.io.schema import mission_schema
from hopmission.planner.mission import parse_mission
from hopmission.planner.world.terrain import KINDS, ProfileTerrain, register_kind
from hopmission.planner.world.terrain.keys import RESTITUTION, restitution


def _ramp(src):
    v = src.values
    if v["width"] > v["length"]:
        src.fail("width", f"must be at most the length ({v['length']:g} m), got {v['width']:g}")
    rise = v["length"] * math.tan(math.radians(v["slope_deg"]))
    terrain = src.make(RampTerrain.build, [0.0, 0.0], np.array([[0.0, 0.0], [v["length"], rise]]),
                       v["width"], v["restitution"], heading=0.0)
    return terrain, {"type": "ramp", **v}


class RampTerrain(ProfileTerrain):
    """A plane rising along +x from x = 0: a toy kind, registered by the fixture."""

    kind = "ramp"
    mission_keys = KindKeys(
        keys=(
            Key("slope_deg", num(lo=-30, hi=30), required=True, doc="degrees, rise along +x"),
            Key("length", num(lo=1, hi=1e4), value=200.0, doc="m, along +x from x = 0"),
            Key("width", num(lo=0, lo_open=True, hi=1e4), value=50.0, doc="m, either side"),
            Key("restitution", restitution, value=RESTITUTION),
        ),
        build=_ramp, doc="a toy plane rising along +x")


@pytest.fixture
def ramp():
    register_kind(RampTerrain)
    try:
        yield RampTerrain
    finally:
        del KINDS["ramp"]


def mission(terrain="{type: ramp, slope_deg: 5}", waypoints="[[10, 0], [40, 5]]"):
    return ("name: ramp\n"
            "gravity: 1.62\n"
            f"terrain: {terrain}\n"
            "robot: {launch_angle_deg: 55}\n"
            f"waypoints: {waypoints}\n")


def test_a_mission_names_the_kind_and_gets_its_terrain(ramp):
    m = parse_mission(mission("{type: ramp, slope_deg: 5, length: 100, restitution: 0.4}"))
    assert m.terrain.kind == "ramp"
    assert float(m.terrain.height(50.0, 0.0)) == pytest.approx(50 * math.tan(math.radians(5)))
    assert m.terrain_spec == {"type": "ramp", "slope_deg": 5.0, "length": 100.0, "width": 50.0,
                              "restitution": 0.4}
    assert m.waypoints[1].position[2] == pytest.approx(40 * math.tan(math.radians(5)))


@pytest.mark.parametrize("terrain, message", [
    ("{type: ramp, slope_deg: 45}", r"<string>:3: terrain\.slope_deg: must be a number in "
                                    r"\[-30, 30\], got 45$"),
    ("{type: ramp}", r"<string>:3: terrain\.slope_deg: is required in terrain$"),
    ("{type: ramp, slope_deg: 5, length: true}",
     r"<string>:3: terrain\.length: must be a number in \[1, 10000\], got true \(a boolean\)$"),
    ("{type: ramp, slope_deg: 5, z: 1}",
     r"<string>:3: terrain\.z: unknown key 'z'; allowed: type, slope_deg, length, width, "
     r"restitution$"),
    ("{type: ramp, slope_deg: 5, length: 20, width: 30}",
     r"<string>:3: terrain\.width: must be at most the length \(20 m\), got 30$"),
    ("{type: ramp, slope_deg: 5, restitution: 0}",
     r"<string>:3: terrain\.restitution: must be a number in \(0, 1\], got 0$"),
    ("{type: rmap}", r"terrain\.type: must be one of flat, profile, points, heightmap, ramp, "
                     r"got 'rmap'$"),
])
def test_bad_values_name_the_field_and_line(ramp, terrain, message):
    with pytest.raises(MissionError, match=message):
        parse_mission(mission(terrain))


def test_a_bad_value_on_a_block_mapping_names_its_own_line(ramp):
    text = mission().replace("terrain: {type: ramp, slope_deg: 5}\n",
                             "terrain:\n  type: ramp\n  slope_deg: 5\n  width: -1\n")
    with pytest.raises(MissionError, match=r"^<string>:6: terrain\.width: must be a number "
                                           r"in \(0, 10000\], got -1$"):
        parse_mission(text)


def test_a_waypoint_off_it_is_refused_with_its_extent(ramp):
    with pytest.raises(MissionError, match=r"<string>:5: waypoints\[1\]: \(x, y\) = \(300, 0\) "
                                           r"is outside the terrain \(x in \[0, 200\]"):
        parse_mission(mission(waypoints="[[10, 0], [300, 0]]"))


def test_the_json_schema_describes_it(ramp):
    schema = mission_schema()
    kinds = {k["properties"]["type"]["const"]: k
             for k in schema["properties"]["terrain"]["oneOf"]}
    assert kinds["ramp"]["required"] == ["type", "slope_deg"]
    assert kinds["ramp"]["properties"]["slope_deg"] == {
        "type": "number", "minimum": -30, "maximum": 30, "description": "degrees, rise along +x"}
    assert {"type": "number", "minimum": 1, "maximum": 1e4} in \
        kinds["ramp"]["properties"]["length"]["anyOf"]  # or null: the default
    v = jsonschema.Draft202012Validator(schema)
    good = {"name": "r", "gravity": 1.62, "terrain": {"type": "ramp", "slope_deg": 5},
            "waypoints": [[10, 0], [40, 5]]}
    assert list(v.iter_errors(good)) == []
    assert list(v.iter_errors({**good, "terrain": {"type": "ramp", "slope_deg": 45}}))
    assert list(v.iter_errors({**good, "terrain": {"type": "ramp"}}))
    # without the registration the kind is not in the schema
    del KINDS["ramp"]
    try:
        assert list(jsonschema.Draft202012Validator(mission_schema()).iter_errors(good))
    finally:
        register_kind(RampTerrain)


def test_it_flies(ramp):
    result = run_mission(parse_mission(mission()))
    (hop,) = result.hops
    assert hop.final_error < 5.0  # it lands and settles near the waypoint up the ramp


def test_hopmission_plan_flies_it(ramp, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ramp.yaml").write_text(mission(), encoding="utf-8")
    assert main(["plan", "ramp.yaml", "--no-record", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mission"] == "ramp" and len(summary["hops"]) == 1
    assert not (tmp_path / "ramp.rrd").exists()
    assert main(["validate", "ramp.yaml"]) == 0
