"""Mission files: validation, error messages, limits, variants, examples.

Every error is checked for the exact ``<file>:<line>: <field>: `` prefix: the expected line
is the line of the YAML text marked with ``#<``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest

from hopmission.planner.errors import MissionError
from hopmission.planner.expect import EXPECT_KEYS, THRESHOLDS
from hopmission.planner.mission import (
    EARTH_GRAVITY,
    MAX_BYTES,
    SECTIONS,
    Expect,
    Mission,
    load_mission,
    parse_mission,
)

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "missions"
DEG = math.pi / 180

FLAT = "terrain:\n  type: flat\n"
WP = "waypoints:\n  - [0, 0]\n  - [10, 0]\n"


def doc(extra="", *, name="name: t\n", gravity="gravity: 4.9\n", terrain=FLAT, waypoints=WP):
    """A valid mission with ``extra`` appended (or one section replaced)."""
    return name + gravity + terrain + waypoints + extra


def marker_line(text: str) -> int:
    lines = [i for i, ln in enumerate(text.splitlines(), 1) if "#<" in ln]
    assert len(lines) == 1, "a case needs exactly one '#<' marker"
    return lines[0]


def check(text, field, fragment, *, source="m.yaml", base_dir=None):
    """Assert the MissionError of ``text``: one line, ``source:line: field: ...fragment...``."""
    line = marker_line(text)
    prefix = f"{source}:{line}: {field}: "
    with pytest.raises(MissionError, match=re.escape(prefix)) as info:
        parse_mission(text, source=source, base_dir=base_dir)
    msg = str(info.value)
    assert msg.startswith(prefix), msg
    assert "\n" not in msg and "Traceback" not in msg
    assert re.search(fragment, msg), msg
    return msg


# --------------------------------------------------------------------------------------------
# One table of bad inputs: (id, text, field, fragment of the message)
# --------------------------------------------------------------------------------------------

BAD = [
    # ---- top level
    ("name missing", "gravity: 4.9 #<\n" + FLAT + WP, "name", "is required"),
    ("name empty", doc(name="name: '' #<\n"), "name", "empty"),
    ("name chars", doc(name="name: 'a b/c' #<\n"), "name", r"letters, digits.*got 'a b/c'"),
    ("name number", doc(name="name: 12 #<\n"), "name", "got 12; quote it"),
    ("unknown top key", doc("nmae: x #<\n"), "nmae", "unknown key 'nmae'; allowed: name,"),
    ("gravity missing", "name: t #<\n" + FLAT + WP, "gravity", "is required"),
    ("gravity zero", doc(gravity="gravity: 0 #<\n"), "gravity", r"in \[0.001, 100\], got 0$"),
    ("gravity negative", doc(gravity="gravity: -1.62 #<\n"), "gravity", "got -1.62"),
    ("gravity bool", doc(gravity="gravity: true #<\n"), "gravity", r"got true \(a boolean\)"),
    ("gravity yes", doc(gravity="gravity: yes #<\n"), "gravity", r"got yes \(a boolean\)"),
    ("gravity string", doc(gravity="gravity: moon #<\n"), "gravity", "got 'moon'"),
    ("gravity nan", doc(gravity="gravity: .nan #<\n"), "gravity", r"not finite"),
    ("gravity inf", doc(gravity="gravity: .inf #<\n"), "gravity", r"not finite"),
    ("gravity list", doc(gravity="gravity: [1] #<\n"), "gravity", "got a list of 1 item"),
    ("earth fraction 0", doc(gravity="gravity: {earth_fraction: 0} #<\n"),
     "gravity.earth_fraction", r"in \[0.0001, 10\], got 0"),
    ("earth fraction key", doc(gravity="gravity: {earth_fraction: 1, g: 2} #<\n"),
     "gravity.g", "unknown key 'g'; allowed: earth_fraction"),
    ("earth fraction missing", doc(gravity="gravity: {} #<\n"), "gravity.earth_fraction",
     "is required"),
    ("seed negative", doc("seed: -1 #<\n"), "seed", "integer >= 0, got -1"),
    ("seed float", doc("seed: 1.5 #<\n"), "seed", "integer >= 0, got 1.5"),
    ("seed bool", doc("seed: true #<\n"), "seed", "boolean"),
    ("description number", doc("description: 5 #<\n"), "description", "string, got 5"),
    ("duplicate key", doc("name: u #<\n"), "name", "duplicate key \\(first on line 1\\)"),
    # ---- terrain (general)
    ("terrain missing", "name: t #<\ngravity: 1\n" + WP, "terrain", "is required"),
    ("terrain not mapping", doc(terrain="terrain: flat #<\n"), "terrain", "must be a mapping"),
    ("terrain type missing", doc(terrain="terrain: #<\n  z: 0\n"), "terrain.type",
     "is required: one of flat, profile, points, heightmap"),
    ("terrain type bad", doc(terrain="terrain:\n  type: crater #<\n"), "terrain.type",
     "one of flat, profile, points, heightmap, got 'crater'"),
    ("flat unknown key", doc(terrain="terrain:\n  type: flat\n  stations: [] #<\n"),
     "terrain.stations", "unknown key 'stations'; allowed: type, z, restitution"),
    ("flat z string", doc(terrain="terrain:\n  type: flat\n  z: high #<\n"), "terrain.z",
     "number in \\[-1e\\+06, 1e\\+06\\], got 'high'"),
    ("flat restitution high", doc(terrain="terrain:\n  type: flat\n  restitution: 1.5 #<\n"),
     "terrain.restitution", r"in \(0, 1\], got 1.5"),
    ("flat restitution zero", doc(terrain="terrain:\n  type: flat\n  restitution: 0 #<\n"),
     "terrain.restitution", r"in \(0, 1\], got 0"),
    ("flat restitution bool", doc(terrain="terrain:\n  type: flat\n  restitution: true #<\n"),
     "terrain.restitution", "boolean"),
    # ---- profile
    ("profile toward and heading",
     doc(terrain="terrain: #<\n  type: profile\n  origin: [0, 0]\n  toward: [1, 0]\n"
                 "  heading_deg: 0\n  stations: [[0, 0], [20, 0]]\n"),
     "terrain", "exactly one of toward.*both"),
    ("profile neither direction",
     doc(terrain="terrain: #<\n  type: profile\n  origin: [0, 0]\n  stations: [[0, 0], [20, 0]]\n"),
     "terrain", "exactly one of toward.*neither"),
    ("profile origin missing",
     doc(terrain="terrain: #<\n  type: profile\n  heading_deg: 0\n  stations: [[0, 0], [20, 0]]\n"),
     "terrain.origin", "is required in terrain"),
    ("profile toward = origin",
     doc(terrain="terrain:\n  type: profile\n  origin: [1, 2]\n  toward: [1, 2] #<\n"
                 "  stations: [[0, 0], [20, 0]]\n"),
     "terrain.toward", "must differ from origin"),
    ("profile stations not increasing",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n  stations:\n"
                 "    - [0, 0]\n    - [10, 1]\n    - [10, 2] #<\n"),
     "terrain.stations[2]", "s must increase.*got s = 10 after 10"),
    ("profile station length",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n  stations:\n"
                 "    - [0, 0]\n    - [10, 1, 3] #<\n"),
     "terrain.stations[1]", r"\[s, z\]"),
    ("profile one station",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0]] #<\n"),
     "terrain.stations", "at least 2"),
    ("profile restitution count",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [10, 0], [20, 1]]\n  restitution: [0.5] #<\n"),
     "terrain.restitution", "list of 2 \\(one per segment\\)"),
    ("profile restitution item",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [10, 0], [20, 1]]\n  restitution:\n    - 0.5\n"
                 "    - 1.2 #<\n"),
     "terrain.restitution[1]", "got 1.2"),
    ("profile half width",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [20, 0]]\n  half_width: 0 #<\n"),
     "terrain.half_width", r"in \(0, 1e\+06\], got 0"),
    ("profile unknown key",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading: 0 #<\n"
                 "  stations: [[0, 0], [20, 0]]\n"),
     "terrain.heading", "unknown key 'heading'.*heading_deg"),
    # ---- points
    ("points too few",
     doc(terrain="terrain:\n  type: points\n  points: [[0, 0, 0], [1, 0, 0]] #<\n"),
     "terrain.points", "at least 3"),
    ("points item length",
     doc(terrain="terrain:\n  type: points\n  points:\n    - [0, 0, 0]\n    - [1, 0] #<\n"
                 "    - [0, 1, 0]\n"),
     "terrain.points[1]", r"\[x, y, z\]"),
    ("points collinear (Terrain)",
     doc(terrain="terrain:\n  type: points\n  points: #<\n    - [0, 0, 0]\n    - [1, 1, 0]\n"
                 "    - [2, 2, 0]\n"),
     "terrain.points", "collinear"),
    ("points duplicate (Terrain)",
     doc(terrain="terrain:\n  type: points\n  points:\n    - [0, 0, 0]\n    - [10, 0, 0]\n"
                 "    - [0, 10, 0]\n    - [10, 0, 1] #<\n"),
     "terrain.points[3]", r"terrain.points\[1\]"),
    ("points restitution count",
     doc(terrain="terrain:\n  type: points\n  points: [[0, 0, 0], [10, 0, 0], [0, 10, 0]]\n"
                 "  restitution: [0.5, 0.5] #<\n"),
     "terrain.restitution", "list of 3 \\(one per point\\)"),
    ("points restitution string",
     doc(terrain="terrain:\n  type: points\n  points: [[0, 0, 0], [10, 0, 0], [0, 10, 0]]\n"
                 "  restitution: rubber #<\n"),
     "terrain.restitution", "got 'rubber'"),
    ("heightmap file missing key",
     doc(terrain="terrain: #<\n  type: heightmap\n  cell_size: 1\n"), "terrain.file",
     "is required"),
    # ---- robot
    ("launch angle 90", doc("robot:\n  launch_angle_deg: 90 #<\n"), "robot.launch_angle_deg",
     r"number in \(0, 90\), got 90"),
    ("launch angle 0", doc("robot:\n  launch_angle_deg: 0 #<\n"), "robot.launch_angle_deg",
     r"\(0, 90\), got 0"),
    ("launch angle string", doc("robot:\n  launch_angle_deg: steep #<\n"),
     "robot.launch_angle_deg", "got 'steep'"),
    ("launch angle bool", doc("robot:\n  launch_angle_deg: false #<\n"),
     "robot.launch_angle_deg", "boolean"),
    ("launch speed word", doc("robot:\n  launch_speed: fast #<\n"), "robot.launch_speed",
     "'ballistic' or 'seed' or a number in \\(0, 1000\\], got 'fast'"),
    ("launch speed zero", doc("robot:\n  launch_speed: 0 #<\n"), "robot.launch_speed",
     r"in \(0, 1000\], got 0"),
    ("launch speed bool", doc("robot:\n  launch_speed: true #<\n"), "robot.launch_speed",
     "boolean"),
    ("max lateral accel", doc("robot:\n  max_lateral_accel: 0 #<\n"), "robot.max_lateral_accel",
     r"in \(0, 1000\], got 0"),
    ("max launch speed", doc("robot:\n  max_launch_speed: -3 #<\n"), "robot.max_launch_speed",
     r"in \(0, 1000\], got -3"),
    ("thruster order", doc("robot:\n  thruster_elevation_deg: [30, -30] #<\n"),
     "robot.thruster_elevation_deg", "θ_min must be less than θ_max, got \\[30, -30\\]"),
    ("thruster range", doc("robot:\n  thruster_elevation_deg:\n    - -30\n    - 200 #<\n"),
     "robot.thruster_elevation_deg[1]", r"\[-180, 180\], got 200"),
    ("thruster length", doc("robot:\n  thruster_elevation_deg: [30] #<\n"),
     "robot.thruster_elevation_deg", "θ_min, θ_max"),
    ("launch_dispersion replaced", doc("robot:\n  launch_dispersion: {angle_deg: 1} #<\n"),
     "robot.launch_dispersion", r"replaced: launch errors must be given in the top-level "
     r"dispersions: \(launch_angle_deg, launch_heading_deg, launch_speed in m/s; .*\), got a "
     r"mapping"),
    # ---- dispersions (campaigns)
    ("dispersions key", doc("dispersions:\n  launch_angle: 1 #<\n"),
     "dispersions.launch_angle", "unknown key 'launch_angle'.*launch_angle_deg"),
    ("dispersions negative", doc("dispersions:\n  launch_speed: -0.1 #<\n"),
     "dispersions.launch_speed", r"in \[0, 100\], got -0.1"),
    ("dispersions angle range", doc("dispersions:\n  launch_heading_deg: 45 #<\n"),
     "dispersions.launch_heading_deg", r"\[0, 30\], got 45"),
    ("dispersions thrust", doc("dispersions: {thrust_scale: 0.3} #<\n"),
     "dispersions.thrust_scale", r"\[0, 0.25\], got 0.3"),
    ("dispersions restitution", doc("dispersions: {restitution: 0.6} #<\n"),
     "dispersions.restitution", r"\[0, 0.5\], got 0.6"),
    ("dispersions word", doc("dispersions: {start_position: far} #<\n"),
     "dispersions.start_position", "number"),
    ("dispersions not mapping", doc("dispersions: 0.1 #<\n"), "dispersions",
     "must be a mapping"),
    ("robot unknown key", doc("robot:\n  launch_angle: 50 #<\n"), "robot.launch_angle",
     "unknown key 'launch_angle'.*launch_angle_deg"),
    ("robot not mapping", doc("robot: [50] #<\n"), "robot", "must be a mapping, got a list"),
    # ---- guidance
    ("order 7", doc("guidance:\n  order: 7 #<\n"), "guidance.order", r"\[0, 6\], got 7"),
    ("order -1", doc("guidance:\n  order: -1 #<\n"), "guidance.order", "got -1"),
    ("order float", doc("guidance:\n  order: 1.5 #<\n"), "guidance.order", "integer"),
    ("order bool", doc("guidance:\n  order: true #<\n"), "guidance.order", "boolean"),
    ("time to go", doc("guidance:\n  time_to_go: exact #<\n"), "guidance.time_to_go",
     "one of planned, min_effort, range, got 'exact'"),
    ("guidance unknown", doc("guidance:\n  gain: 3 #<\n"), "guidance.gain", "unknown key"),
    # ---- bounce
    ("bounce model", doc("bounce:\n  model: elastic #<\n"), "bounce.model",
     "one of specular, seed, impulse, mujoco, got 'elastic'"),
    ("stop speed", doc("bounce:\n  stop_speed: 0 #<\n"), "bounce.stop_speed",
     r"in \[0.001, 1000\], got 0"),
    ("max bounces", doc("bounce:\n  max_bounces: -1 #<\n"), "bounce.max_bounces",
     r"in \[0, 1000\]"),
    ("max bounces float", doc("bounce:\n  max_bounces: 2.5 #<\n"), "bounce.max_bounces",
     "integer"),
    ("bounce unknown", doc("bounce:\n  mu: 0.6 #<\n"), "bounce.mu", "unknown key 'mu'"),
    # ---- planner
    ("impact angle 0", doc("planner:\n  impact_angle_deg: 0 #<\n"), "planner.impact_angle_deg",
     r"'auto' or a number in \[-90, 0\), got 0"),
    ("impact angle -91", doc("planner:\n  impact_angle_deg: -91 #<\n"),
     "planner.impact_angle_deg", "got -91"),
    ("impact angle word", doc("planner:\n  impact_angle_deg: steep #<\n"),
     "planner.impact_angle_deg", "got 'steep'"),
    ("impact angle bool", doc("planner:\n  impact_angle_deg: true #<\n"),
     "planner.impact_angle_deg", "boolean"),
    ("impact range order", doc("planner:\n  impact_angle_range_deg: [-20, -90] #<\n"),
     "planner.impact_angle_range_deg", r"lo must be less than hi, got \[-20, -90\]"),
    ("impact range high", doc("planner:\n  impact_angle_range_deg:\n    - -90\n    - 0 #<\n"),
     "planner.impact_angle_range_deg[1]", r"\[-90, 0\), got 0"),
    ("impact range low", doc("planner:\n  impact_angle_range_deg:\n    - -95 #<\n    - -20\n"),
     "planner.impact_angle_range_deg[0]", "got -95"),
    ("candidates", doc("planner:\n  candidates: 1 #<\n"), "planner.candidates",
     r"\[2, 1000\], got 1"),
    ("aim", doc("planner:\n  aim: target #<\n"), "planner.aim",
     "one of waypoint, compensate, got 'target'"),
    ("landing slope", doc("planner:\n  max_landing_slope_deg: 90 #<\n"),
     "planner.max_landing_slope_deg", r"\(0, 90\), got 90"),
    ("routing", doc("planner:\n  routing: yes #<\n"), "planner.routing",
     "one of auto, off, got yes"),
    ("planner unknown", doc("planner:\n  impact_angle: -60 #<\n"), "planner.impact_angle",
     "unknown key"),
    # ---- waypoints
    ("waypoints missing", "name: t #<\ngravity: 1\n" + FLAT, "waypoints", "is required"),
    ("one waypoint", doc(waypoints="waypoints: #<\n  - [0, 0]\n"), "waypoints",
     "at least 2 waypoints"),
    ("waypoints mapping", doc(waypoints="waypoints: {a: 1} #<\n"), "waypoints",
     "list of at least 2"),
    ("waypoint scalar", doc(waypoints="waypoints:\n  - [0, 0]\n  - here #<\n"), "waypoints[1]",
     r"must be \[x, y\], \[x, y, z\] or \{at: "),
    ("waypoint short", doc(waypoints="waypoints:\n  - [0, 0]\n  - [1] #<\n"), "waypoints[1]",
     r"\[x, y\] or \[x, y, z\], got a list of 1 item"),
    ("waypoint long", doc(waypoints="waypoints:\n  - [0, 0]\n  - [1, 2, 3, 4] #<\n"),
     "waypoints[1]", "got a list of 4 items"),
    ("waypoint coordinate", doc(waypoints="waypoints:\n  - [0, 0]\n  - [1, east] #<\n"),
     "waypoints[1][1]", "number in \\[-1e\\+06, 1e\\+06\\], got 'east'"),
    ("waypoint coordinate bool", doc(waypoints="waypoints:\n  - [0, 0]\n  - [1, true] #<\n"),
     "waypoints[1][1]", "boolean"),
    ("waypoint without at",
     doc(waypoints="waypoints:\n  - [0, 0]\n  - {impact_angle_deg: -60} #<\n"),
     "waypoints[1].at", "is required in waypoints\\[1\\]"),
    ("waypoint unknown key",
     doc(waypoints="waypoints:\n  - [0, 0]\n  - at: [1, 0]\n    angle: -60 #<\n"),
     "waypoints[1].angle", "allowed: at, impact_angle_deg, label"),
    ("impact angle on start",
     doc(waypoints="waypoints:\n  - {at: [0, 0], impact_angle_deg: -60} #<\n  - [10, 0]\n"),
     "waypoints[0].impact_angle_deg", "not allowed on the start"),
    ("waypoint impact angle",
     doc(waypoints="waypoints:\n  - [0, 0]\n  - [10, 0]\n  - at: [20, 0]\n"
                   "    impact_angle_deg: steep #<\n"),
     "waypoints[2].impact_angle_deg", r"must be a number in \[-90, 0\), got 'steep'"),
    ("waypoint impact angle positive",
     doc(waypoints="waypoints:\n  - [0, 0]\n  - {at: [10, 0], impact_angle_deg: 30} #<\n"),
     "waypoints[1].impact_angle_deg", "got 30"),
    ("waypoint label", doc(waypoints="waypoints:\n  - [0, 0]\n  - {at: [10, 0], label: 5} #<\n"),
     "waypoints[1].label", "string, got 5"),
    ("waypoint z off flat",
     doc(waypoints="waypoints:\n  - [0, 0]\n  - [10, 0, 3.0] #<\n"), "waypoints[1]",
     r"z = 3 is not on the terrain \(terrain height there is 0.000 m\); omit z"),
    ("waypoint repeated",
     doc(waypoints="waypoints:\n  - [0, 0]\n  - [10, 0]\n  - [10, 0] #<\n"), "waypoints[2]",
     r"same as waypoints\[1\]"),
    ("waypoint off profile",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [50, 0]]\n  half_width: 10\n",
         waypoints="waypoints:\n  - [5, 0]\n  - [60, 5] #<\n"),
     "waypoints[1]", r"\(x, y\) = \(60, 5\) is outside the terrain \(it is at s = 60\.000 m "
                     r"along the section and 5\.000 m off it; the profile covers s in \[0, 50\] "
                     r"and ±10 m\)"),
    ("waypoint off points",
     doc(terrain="terrain:\n  type: points\n  points: [[0, 0, 0], [20, 0, 0], [0, 20, 0]]\n",
         waypoints="waypoints:\n  - [1, 1]\n  - {at: [15, 15]} #<\n"),
     "waypoints[1]", r"\(15, 15\) is outside the terrain \(the convex hull of the survey "
                     r"points, within x in \[0, 20\], y in \[0, 20\]\)"),
    ("waypoint z off profile",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [50, 5]]\n",
         waypoints="waypoints:\n  - [0, 0, 0]\n  - [20, 0, 0] #<\n"),
     "waypoints[1]", r"z = 0 is not on the terrain \(terrain height there is 2.000 m\)"),
    # ---- expect
    ("expect unknown", doc("expect:\n  max_error: 1 #<\n"), "expect.max_error",
     "unknown key 'max_error'; allowed: max_final_error, max_miss"),
    ("expect negative", doc("expect:\n  max_drift: -1 #<\n"), "expect.max_drift", ">= 0, got -1"),
    ("expect bounces float", doc("expect:\n  max_bounces: 2.5 #<\n"), "expect.max_bounces",
     "integer >= 0, got 2.5"),
    ("expect bool", doc("expect:\n  max_miss: true #<\n"), "expect.max_miss", "boolean"),
    # ---- variants
    ("variants mapping", doc("variants: {a: 1} #<\n"), "variants", "must be a list"),
    ("variant label missing", doc("variants:\n  - {robot: {launch_angle_deg: 40}} #<\n"),
     "variants[0].label", "is required"),
    ("variant label number", doc("variants:\n  - {label: 3} #<\n"), "variants[0].label",
     "string, got 3; quote it"),
    ("variant label duplicate", doc("variants:\n  - {label: a}\n  - {label: a} #<\n"),
     "variants[1].label", r"duplicate label 'a' \(also variants\[0\]\)"),
    ("variant unknown key", doc("variants:\n  - label: a\n    name: other #<\n"),
     "variants[0].name", "unknown key 'name'; allowed: label, gravity, terrain"),
    ("variant override error",
     doc("planner:\n  impact_angle_deg: -60\nvariants:\n  - {label: a}\n  - label: b\n"
         "    planner:\n      impact_angle_deg: 10 #<\n"),
     "variants[1].planner.impact_angle_deg", r"\[-90, 0\), got 10"),
    ("variant override unknown nested",
     doc("variants:\n  - label: a\n    robot:\n      launch_angle: 3 #<\n"),
     "variants[0].robot.launch_angle", "unknown key"),
    ("variant duplicate nested key",
     doc("variants:\n  - label: a\n    robot:\n      launch_angle_deg: 40\n"
         "      launch_angle_deg: 45 #<\n"),
     "variants[0].robot.launch_angle_deg", "duplicate key"),
    ("variant terrain makes waypoint off",
     doc(terrain="terrain:\n  type: points\n  points: [[0, 0, 0], [20, 0, 0], [0, 20, 0], "
                 "[20, 20, 0]]\n",
         waypoints="waypoints:\n  - [1, 1]\n  - [15, 15] #<\n",
         extra="variants:\n  - label: small\n    terrain:\n      points: [[0, 0, 0], [20, 0, 0],"
               " [0, 20, 0]]\n"),
     "variants[0].waypoints[1]", "outside the terrain"),
    ("variant gravity", doc("variants:\n  - {label: a, gravity: -1} #<\n"), "variants[0].gravity",
     r"in \[0.001, 100\], got -1"),
]


@pytest.mark.parametrize(("text", "field", "fragment"), [c[1:] for c in BAD],
                         ids=[c[0] for c in BAD])
def test_bad_input(text, field, fragment):
    check(text, field, fragment)


def test_the_brief_example_message():
    text = doc(waypoints="waypoints:\n  - [0, 0]\n  - [10, 0]\n  - {at: [20, 0], "
                         "impact_angle_deg: steep} #<\n")
    msg = check(text, "waypoints[2].impact_angle_deg", "", source="missions/x.yaml")
    assert msg == ("missions/x.yaml:8: waypoints[2].impact_angle_deg: must be a number in "
                   "[-90, 0), got 'steep'")


# --------------------------------------------------------------------------------------------
# YAML level: syntax, documents, limits, safe loading
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        ("name: t\ngravity: 4.9\nterrain:\n  type: flat\n bad: 1\n", 5, "expected <block end>"),
        ("name: t\ngravity: [4.9\nterrain: 1\n", 3, "expected ',' or ']'"),
        ("name: t\n\tgravity: 1\n", 2, "cannot start any token"),
        ("name: 'unterminated\n", 2, "unexpected end of stream|found unexpected end"),
        ("name: t\x00\n", 1, "special characters are not allowed"),
        ("name: *nowhere\n", 1, "undefined alias"),
    ],
    ids=["indentation", "flow", "tab", "quote", "nul", "undefined alias"],
)
def test_yaml_syntax_error_names_the_line(text, line, fragment):
    with pytest.raises(MissionError, match=re.escape(f"m.yaml:{line}: YAML syntax error: ")) as e:
        parse_mission(text, source="m.yaml")
    assert re.search(fragment, str(e.value)) and "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", r"^m\.yaml:1: the mission file is empty"),
        ("# only a comment\n", r"^m\.yaml:1: the mission file is empty"),
        ("- 1\n- 2\n", r"^m\.yaml:1: the top level must be a mapping .*got a list of 2 items"),
        ("just text\n", r"^m\.yaml:1: the top level must be a mapping .*got 'just text'"),
        (doc() + "---\nname: u\n", r"^m\.yaml:8: more than one YAML document"),
    ],
    ids=["empty", "comment", "list", "scalar", "two documents"],
)
def test_document_shape(text, expected):
    with pytest.raises(MissionError, match=expected):
        parse_mission(text, source="m.yaml")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (doc("robot:\n  launch_angle_deg: !!python/object/apply:os.system ['true']\n"),
         r"^m\.yaml:9: robot\.launch_angle_deg: unsupported YAML tag "
         r"'!!python/object/apply:os\.system'"),
        (doc("description: !!python/name:os.system\n"),
         r"^m\.yaml:8: description: unsupported YAML tag"),
        ("name: t\nwaypoints: [[1, 2], !point [3, 4]]\n",
         r"^m\.yaml:2: waypoints\[1\]: unsupported YAML tag '!point'"),
        (doc("description: !!binary aGVsbG8=\n"), r"^m\.yaml:8: description: unsupported YAML tag"),
        (doc("robot:\n  <<: {launch_angle_deg: 40}\n"),
         r"^m\.yaml:9: robot\.<<: YAML merge keys \('<<'\) are not supported"),
    ],
    ids=["python object", "python name", "custom tag", "binary", "merge key"],
)
def test_only_plain_yaml(text, expected):
    with pytest.raises(MissionError, match=expected):
        parse_mission(text, source="m.yaml")


def test_size_limit_text_and_file(tmp_path):
    big = doc() + "description: '" + "x" * MAX_BYTES + "'\n"
    with pytest.raises(MissionError, match=r"^m\.yaml: the mission text is larger than 1048576"):
        parse_mission(big, source="m.yaml")
    path = tmp_path / "big.yaml"
    path.write_text(big)
    with pytest.raises(MissionError, match=r"big\.yaml: the mission file is larger than 1048576 "
                                           r"bytes \(1 MiB\)"):
        load_mission(path)
    # just under the limit is fine
    ok = doc() + "description: '" + "x" * (MAX_BYTES - len(doc()) - 20) + "'\n"
    assert len(ok.encode()) <= MAX_BYTES
    assert parse_mission(ok).description.startswith("xxx")


def test_alias_bomb_is_refused_quickly():
    lines = ["a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i, name in enumerate("bcdefghi"):
        prev = "abcdefghi"[i]
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 10) + "]")
    text = "\n".join(lines) + "\n"  # 10^9 nodes when expanded
    with pytest.raises(MissionError, match=r"^m\.yaml:5: YAML aliases expand the document to "
                                           r"more than 100000 nodes"):
        parse_mission(text, source="m.yaml")


def test_small_aliases_are_fine():
    text = doc("robot: &r {launch_angle_deg: 40}\nvariants:\n  - {label: a, robot: *r}\n")
    m = parse_mission(text)
    assert m.variants[0].mission.robot.launch_angle == pytest.approx(40 * DEG)


@pytest.mark.parametrize("text", ["a: &a [*a]\n", "a: &a {b: [1, *a]}\n"])
def test_recursive_alias(text):
    with pytest.raises(MissionError, match=r"^m\.yaml:1: a YAML alias refers to a collection "
                                           r"that contains it"):
        parse_mission(text, source="m.yaml")


@pytest.mark.parametrize("depth", [65, 100_000])
def test_nesting_depth(depth):
    text = "name: " + "[" * depth + "]" * depth + "\n"
    with pytest.raises(MissionError, match=r"^m\.yaml:1: YAML nesting deeper than 64 levels"):
        parse_mission(text, source="m.yaml")


def test_unreadable_files(tmp_path):
    with pytest.raises(MissionError, match=r"nope\.yaml: cannot read the mission file: No such"):
        load_mission(tmp_path / "nope.yaml")
    with pytest.raises(MissionError, match=r": cannot read the mission file: Is a directory"):
        load_mission(tmp_path)
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"name: t\ndescription: caf\xe9\n")
    with pytest.raises(MissionError, match=r"latin1\.yaml:2: the mission file is not UTF-8"):
        load_mission(bad)


def test_nothing_is_written_on_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.yaml"
    bad.write_text(doc("planner:\n  impact_angle_deg: 10\n"))
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(MissionError):
        load_mission(bad)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_every_error_is_one_line():
    # Values with newlines, long values, odd keys: the message stays on one line.
    texts = [
        "[a, b]: 1\n",
        doc('description: "two\\nlines"\nseed: "x\\ny"\n'),
        doc("robot:\n  launch_speed: |\n    very\n    fast\n"),
        doc("'odd\\nkey': 1\n"),
        doc("planner:\n  aim: '" + "z" * 500 + "'\n"),
        "name: t\ngravity: 1\nterrain: {type: points, points: [[0, 0, 0], [1, 1, 1], [2, 2, 2]]}\n"
        + WP,
    ]
    for text in texts:
        with pytest.raises(MissionError) as e:
            parse_mission(text, source="m.yaml")
        msg = str(e.value)
        assert "\n" not in msg and len(msg) < 400, msg
        assert re.match(r"m\.yaml:\d+: ", msg), msg


# --------------------------------------------------------------------------------------------
# Values: defaults, units, booleans, numbers
# --------------------------------------------------------------------------------------------


def test_defaults_and_units():
    m = parse_mission(doc())
    assert isinstance(m, Mission)
    assert m.name == "t" and m.gravity == 4.9 and m.seed is None and m.expect is None
    assert m.robot.launch_angle == pytest.approx(50 * DEG)
    assert m.robot.launch_speed == "ballistic"
    assert m.robot.max_lateral_accel is None and m.robot.thruster_elevation is None
    assert m.robot.launch_dispersion is None and m.robot.max_launch_speed is None
    assert (m.guidance.order, m.guidance.time_to_go) == (0, "planned")
    assert (m.bounce.model, m.bounce.stop_speed, m.bounce.max_bounces) == ("specular", 1.0, 50)
    assert m.planner.impact_angle == "auto"
    assert m.planner.impact_angle_range == pytest.approx((-90 * DEG, -20 * DEG))
    assert m.planner.candidates == 15 and m.planner.aim == "waypoint"
    assert m.planner.max_landing_slope == pytest.approx(35 * DEG)
    assert m.planner.routing == "auto"
    assert m.terrain_spec == {"type": "flat", "z": 0.0, "restitution": 0.6}
    assert [w.position.tolist() for w in m.waypoints] == [[0, 0, 0], [10, 0, 0]]
    assert m.variants == () and m.source is None and len(m.source_sha256) == 64


def test_every_field_is_read():
    text = doc(
        "description: all of it\nseed: 42\n"
        "robot:\n  launch_angle_deg: 60\n  launch_speed: 12.5\n  max_lateral_accel: 3\n"
        "  thruster_elevation_deg: [-45, 135]\n  max_launch_speed: 20\n"
        "guidance: {order: 2, time_to_go: min_effort}\n"
        "bounce: {model: seed, stop_speed: 0.5, max_bounces: 0}\n"
        "planner:\n  impact_angle_deg: -60\n  impact_angle_range_deg: [-80, -30]\n"
        "  candidates: 7\n  aim: compensate\n  max_landing_slope_deg: 20\n  routing: off\n"
        "expect: {max_final_error: 0.5, max_miss: 0.1, max_drift: 2, max_impact_angle_error: 1,"
        " max_control_effort: 30, max_bounces: 5}\n",
        gravity="gravity: {earth_fraction: 0.165}\n",
    )
    m = parse_mission(text)
    assert m.gravity == pytest.approx(0.165 * EARTH_GRAVITY)
    assert m.description == "all of it" and m.seed == 42
    r = m.robot
    assert r.launch_angle == pytest.approx(60 * DEG) and r.launch_speed == 12.5
    assert r.max_lateral_accel == 3.0 and r.max_launch_speed == 20.0
    assert r.thruster_elevation == pytest.approx((-45 * DEG, 135 * DEG))
    assert r.launch_dispersion is None
    assert (m.guidance.order, m.guidance.time_to_go) == (2, "min_effort")
    assert (m.bounce.model, m.bounce.stop_speed, m.bounce.max_bounces) == ("seed", 0.5, 0)
    p = m.planner
    assert p.impact_angle == pytest.approx(-60 * DEG)
    assert p.impact_angle_range == pytest.approx((-80 * DEG, -30 * DEG))
    assert (p.candidates, p.aim, p.routing) == (7, "compensate", "off")  # `off` is YAML false
    assert p.max_landing_slope == pytest.approx(20 * DEG)
    e = m.expect
    assert (e.max_final_error, e.max_miss, e.max_drift) == (0.5, 0.1, 2.0)
    assert e.max_impact_angle_error == 1.0  # degrees, a report threshold
    assert (e.max_control_effort, e.max_bounces) == (30.0, 5)


def test_null_means_default_and_numbers_in_any_yaml_spelling():
    m = parse_mission(doc("robot:\n  launch_angle_deg: null\n  max_lateral_accel: ~\n"
                          "planner: {candidates: 0x10, impact_angle_deg: -6.0e+1}\n",
                          gravity="gravity: 1e1\n"))
    assert m.robot.launch_angle == pytest.approx(50 * DEG) and m.robot.max_lateral_accel is None
    assert m.planner.candidates == 16
    assert m.planner.impact_angle == pytest.approx(-60 * DEG)
    assert m.gravity == 10.0  # `1e1` (a string to YAML 1.1) is read as a number


def test_quoted_numbers_are_not_numbers():
    check(doc(gravity="gravity: '4.9' #<\n"), "gravity", "got '4.9'")


def test_waypoint_forms_and_terrain_height():
    text = doc(
        terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  toward: [10, 0]\n"
                "  stations: [[-10, 0], [0, 0], [100, 10]]\n",
        waypoints="waypoints:\n  - [0, 0]\n  - [50, 3, 5.0004]\n"
                  "  - {at: [80, -2], impact_angle_deg: -45, label: top}\n",
    )
    m = parse_mission(text)
    w0, w1, w2 = m.waypoints
    np.testing.assert_allclose(w0.position, [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(w1.position, [50, 3, 5.0], atol=1e-12)  # snapped to the ground
    np.testing.assert_allclose(w2.position, [80, -2, 8.0], atol=1e-12)
    assert w2.impact_angle == pytest.approx(-45 * DEG) and w2.label == "top"
    assert w0.impact_angle is None and w1.label is None
    assert [w.line for w in m.waypoints] == [9, 10, 11]
    with pytest.raises(ValueError):
        w1.position[0] = 1.0  # read-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.gravity = 1.0


def test_line_of_maps_fields_to_lines():
    text = doc("robot:\n  launch_angle_deg: 40\nplanner:\n  impact_angle_deg: -60\n"
               "variants:\n  - label: a\n    planner: {impact_angle_deg: -30}\n")
    m = parse_mission(text, source="x.yaml")
    lo = m.line_of
    assert (lo["name"], lo["gravity"], lo["terrain"], lo["terrain.type"]) == (1, 2, 3, 4)
    assert (lo["waypoints"], lo["waypoints[0]"], lo["waypoints[1]"]) == (5, 6, 7)
    assert (lo["robot"], lo["robot.launch_angle_deg"], lo["planner.impact_angle_deg"]) == (8, 9, 11)
    assert lo["variants[0]"] == 13 and lo["variants[0].planner.impact_angle_deg"] == 14
    assert lo["variants[0].waypoints[1]"] == 7
    v = m.variants[0].mission
    assert v.line_of["planner.impact_angle_deg"] == 14 and v.line_of["waypoints[1]"] == 7
    assert v.field_prefix == "variants[0]."
    assert v.where("waypoints[1]") == "x.yaml:7: variants[0].waypoints[1]"
    assert m.where("waypoints[1].at") == "x.yaml:7: waypoints[1].at"  # nearest known parent


# --------------------------------------------------------------------------------------------
# Terrain types and files
# --------------------------------------------------------------------------------------------


def test_profile_heading_and_per_segment_restitution():
    m = parse_mission(doc(
        terrain="terrain:\n  type: profile\n  origin: [1, 2]\n  heading_deg: 90\n"
                "  stations: [[0, 0], [10, 0], [20, 5]]\n  half_width: 5\n"
                "  restitution: [0.3, 0.8]\n",
        waypoints="waypoints:\n  - [1, 7]\n  - [3, 17]\n"))
    t = m.terrain
    assert t.bounds == pytest.approx((-4, 6, 2, 22))
    assert float(t.height(0, 17)) == pytest.approx(2.5)
    assert float(t.restitution_at(1, 5)) == 0.3 and float(t.restitution_at(1, 15)) == 0.8
    assert m.terrain_spec["heading_deg"] == 90 and m.terrain_spec["restitution"] == [0.3, 0.8]


def test_points_per_point_restitution():
    m = parse_mission(doc(
        terrain="terrain:\n  type: points\n  points: [[0, 0, 0], [10, 0, 0], [0, 10, 3]]\n"
                "  restitution: [0.3, 0.6, 0.9]\n",
        waypoints="waypoints:\n  - [1, 1]\n  - [2, 5]\n"))
    assert float(m.terrain.restitution_at(1, 1)) == pytest.approx(0.6)  # mean of the vertices
    assert m.waypoints[1].position[2] == pytest.approx(1.5)


HEIGHTMAP = ("terrain:\n  type: heightmap\n  file: {file}\n  cell_size: [2, 1]\n"
             "  origin: [10, 20]\n  z_scale: 2\n{extra}")


@pytest.fixture
def grid_dir(tmp_path):
    """A mission folder with data files: heights (npy, npz, csv) and restitution grids."""
    data = tmp_path / "site" / "data"
    data.mkdir(parents=True)
    z = np.add.outer(np.arange(4.0), np.arange(5.0))  # 4 rows (+y) x 5 columns (+x): z = i + j
    np.save(data / "z.npy", z)
    np.savez(data / "z.npz", first=z * 0, heights=z)
    np.savetxt(data / "z.csv", z, delimiter=",")
    np.save(data / "mu.npy", np.full_like(z, 0.4))
    np.save(data / "mu_bad_shape.npy", np.full((3, 3), 0.4))
    np.save(data / "mu_bad_value.npy", np.full_like(z, 1.4))
    (data / "z.txt").write_text("1 2\n3 4\n")
    return tmp_path / "site"


def heightmap_doc(file, extra="", waypoints="waypoints:\n  - [10, 20]\n  - [16, 23]\n"):
    return doc(terrain=HEIGHTMAP.format(file=file, extra=extra), waypoints=waypoints)


def test_heightmap_relative_path_resolves_against_the_mission_file(grid_dir, tmp_path,
                                                                    monkeypatch):
    mission = grid_dir / "m.yaml"
    mission.write_text(heightmap_doc("data/z.npy", "  restitution: data/mu.npy\n"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    m = load_mission(mission)
    assert m.source == mission and m.source_name == str(mission)
    assert m.terrain.bounds == pytest.approx((10, 18, 20, 23))
    # element [j, i] = i + j at (10 + 2 i, 20 + j), scaled by 2
    assert m.waypoints[1].position[2] == pytest.approx(2 * (3 + 3))
    assert float(m.terrain.restitution_at(12, 21)) == pytest.approx(0.4)
    assert m.terrain_spec["file"] == str(grid_dir / "data" / "z.npy")
    assert m.terrain_spec["restitution"] == str(grid_dir / "data" / "mu.npy")
    assert m.terrain_spec["cell_size"] == [2.0, 1.0] and m.terrain_spec["z_scale"] == 2.0
    # relative to the cwd the file does not exist: parse_mission without base_dir fails
    with pytest.raises(MissionError, match=r"terrain\.file: file 'data/z\.npy' not found"):
        parse_mission(mission.read_text())
    assert parse_mission(mission.read_text(), base_dir=grid_dir).terrain.kind == "heightmap"


@pytest.mark.parametrize(("file", "key"), [("data/z.csv", None), ("data/z.npz", "heights")])
def test_heightmap_csv_and_npz(grid_dir, file, key):
    extra = f"  key: {key}\n" if key else ""
    m = parse_mission(heightmap_doc(file, extra), base_dir=grid_dir)
    assert m.waypoints[1].position[2] == pytest.approx(12.0)


HEIGHTMAP_BAD = [
    ("data/missing.npy", "", "terrain.file", r"file 'data/missing\.npy' not found"),
    ("data/z.txt", "", "terrain.file", r"unsupported file type '\.txt'"),
    ("data/z.npz", "  key: nope\n", "terrain.file", r"has no array 'nope'"),
    ("data/z.npy", "  restitution: data/mu_bad_shape.npy\n", "terrain.restitution",
     r"shape \(3, 3\), the heightmap \(4, 5\)"),
    ("data/z.npy", "  restitution: data/mu_bad_value.npy\n", "terrain.restitution",
     r"must be in \(0, 1\], got \[1\.4, 1\.4\]"),
    ("data/z.npy", "  restitution: data/none.npy\n", "terrain.restitution", "not found"),
    ("data/z.npy", "  restitution: 2\n", "terrain.restitution", r"a file path or a number"),
    ("data/z.npy", "  height: 3\n", "terrain.height", "unknown key 'height'"),
]


@pytest.mark.parametrize(("file", "extra", "field", "fragment"), HEIGHTMAP_BAD,
                         ids=[f"{c[2]}-{i}" for i, c in enumerate(HEIGHTMAP_BAD)])
def test_heightmap_bad_files(grid_dir, file, extra, field, fragment):
    text = heightmap_doc(file, extra)
    lines = text.splitlines()
    key = field.split(".")[1]
    target = next(i for i, ln in enumerate(lines) if ln.strip().startswith(f"{key}:")
                  and (key != "file" or "file:" in ln))
    lines[target] += "  #<"
    check("\n".join(lines) + "\n", field, fragment, base_dir=grid_dir)


def test_heightmap_unknown_key(grid_dir):
    check(heightmap_doc("data/z.npy", "  cell_size_x: 1 #<\n"), "terrain.cell_size_x",
          "unknown key 'cell_size_x'; allowed: type, file, key, cell_size", base_dir=grid_dir)


@pytest.mark.parametrize(
    ("cell", "field", "fragment"),
    [("0", "terrain.cell_size", r"in \[0.001, 10000\], got 0"),
     ("[1, -1]", "terrain.cell_size[1]", "got -1"),
     ("[1]", "terrain.cell_size", r"\[dx, dy\]"), ("true", "terrain.cell_size", "boolean")],
)
def test_heightmap_cell_size(grid_dir, cell, field, fragment):
    text = heightmap_doc("data/z.npy").replace("cell_size: [2, 1]", f"cell_size: {cell}  #<")
    check(text, field, fragment, base_dir=grid_dir)


def test_heightmap_z_scale_and_waypoint_off_grid(grid_dir):
    text = heightmap_doc("data/z.npy").replace("z_scale: 2", "z_scale: 0  #<")
    check(text, "terrain.z_scale", r"in \[1e-06, 1000\], got 0", base_dir=grid_dir)
    text = heightmap_doc("data/z.npy", waypoints="waypoints:\n  - [10, 20]\n  - [9, 20] #<\n")
    check(text, "waypoints[1]", r"\(9, 20\) is outside the terrain \(x in \[10, 18\], "
                                r"y in \[20, 23\]\)", base_dir=grid_dir)


# --------------------------------------------------------------------------------------------
# Variants
# --------------------------------------------------------------------------------------------


def test_variants_deep_merge():
    text = doc(
        "robot:\n  launch_angle_deg: 40\n  launch_speed: seed\n"
        "planner: {impact_angle_deg: -60, aim: compensate}\n"
        "variants:\n"
        "  - label: steeper\n"
        "    robot: {launch_angle_deg: 70}\n"
        "  - label: flat high\n"
        "    terrain: {z: 2}\n"
        "    waypoints: [[0, 0], [20, 0], [40, 0]]\n"
        "  - label: points\n"
        "    terrain: {type: points, points: [[-5, -5, 1], [50, -5, 1], [0, 50, 1]]}\n"
        "  - {label: moon, gravity: 1.62, expect: {max_miss: 0.2}}\n"
    )
    m = parse_mission(text)
    assert [v.label for v in m.variants] == ["steeper", "flat high", "points", "moon"]
    a, b, c, d = (v.mission for v in m.variants)
    # mappings merge key by key
    assert a.robot.launch_angle == pytest.approx(70 * DEG) and a.robot.launch_speed == "seed"
    assert a.planner.impact_angle == pytest.approx(-60 * DEG) and a.planner.aim == "compensate"
    assert a.terrain is m.terrain  # an untouched terrain is built once
    # terrain without type merges; lists replace
    assert b.terrain_spec == {"type": "flat", "z": 2.0, "restitution": 0.6}
    assert [w.position.tolist() for w in b.waypoints] == [[0, 0, 2], [20, 0, 2], [40, 0, 2]]
    # terrain with type replaces as a whole (no `z` of the flat base leaks into points)
    assert c.terrain.kind == "points" and "z" not in c.terrain_spec
    assert d.gravity == 1.62 and d.expect.max_miss == 0.2 and m.expect is None
    # the base mission is unchanged and variants have no variants of their own
    assert m.robot.launch_angle == pytest.approx(40 * DEG) and m.gravity == 4.9
    assert all(v.mission.variants == () and v.mission.name == "t" for v in m.variants)


def test_variant_can_unset_with_null():
    m = parse_mission(doc("robot: {max_lateral_accel: 3}\n"
                          "variants:\n  - {label: free, robot: {max_lateral_accel: null}}\n"))
    assert m.robot.max_lateral_accel == 3.0
    assert m.variants[0].mission.robot.max_lateral_accel is None


def test_invalid_base_is_reported_before_variants():
    check(doc("seed: -2 #<\nvariants:\n  - {label: a, gravity: -1}\n"), "seed", "got -2")


# --------------------------------------------------------------------------------------------
# The example missions
# --------------------------------------------------------------------------------------------

ALL_MISSIONS = sorted(MISSIONS.glob("*.yaml")) + sorted(MISSIONS.glob("examples/*.yaml"))


@pytest.fixture(scope="module")
def loaded():
    return {p.stem: load_mission(p) for p in ALL_MISSIONS}


def test_there_are_the_missions_the_brief_asks_for():
    names = {p.stem for p in ALL_MISSIONS}
    assert {f"paper-case-{i}" for i in (1, 2, 3, 4)} <= names
    assert {"lunar-heightmap-traverse", "mars-points-traverse", "profile-ridge-traverse",
            "route-around-ridge"} <= names


@pytest.mark.parametrize("path", ALL_MISSIONS, ids=lambda p: p.stem)
def test_every_mission_loads(path, loaded):
    m = loaded[path.stem]
    assert m.name == path.stem
    assert m.source == path and m.description
    for mission in [m] + [v.mission for v in m.variants]:
        for w in mission.waypoints:
            assert bool(mission.terrain.contains(*w.position[:2]))
            assert w.position[2] == pytest.approx(float(mission.terrain.height(*w.position[:2])))
        # every example mission is a pytest scenario with the acceptance accuracy (on the true
        # state: a navigated mission's miss is its navigation error, bounded by its own expect)
        assert mission.expect is not None
        if mission.navigation is None:
            assert mission.expect.max_miss == 0.05
            assert mission.expect.max_impact_angle_error == 0.5
        else:
            assert mission.expect.max_miss is not None


def paper_common(m):
    assert m.gravity == 4.9
    assert m.robot.launch_speed == "seed"
    assert (m.bounce.model, m.bounce.stop_speed) == ("specular", 1.0)
    assert m.terrain_spec["restitution"] == 0.6
    np.testing.assert_allclose(m.waypoints[0].position, [30, 20, 0], atol=1e-12)
    assert len(m.waypoints) == 2


def test_paper_case_1(loaded):
    m = loaded["paper-case-1"]
    paper_common(m)
    assert m.terrain.kind == "flat"
    np.testing.assert_allclose(m.waypoints[1].position, [50, 50, 0])
    assert m.robot.launch_angle == pytest.approx(50 * DEG)
    got = [(v.label, v.mission.planner.impact_angle / DEG) for v in m.variants]
    assert [g[1] for g in got] == pytest.approx([-90, -60, -30])
    for v in m.variants:
        paper_common(v.mission)
        assert v.mission.robot.launch_angle == pytest.approx(50 * DEG)


def test_paper_case_2(loaded):
    m = loaded["paper-case-2"]
    paper_common(m)
    assert [v.mission.robot.launch_angle / DEG for v in m.variants] == pytest.approx([30, 50, 70])
    for v in m.variants:
        paper_common(v.mission)
        assert v.mission.planner.impact_angle == pytest.approx(-60 * DEG)
        assert v.mission.terrain.kind == "flat"


def incline_checks(mission, beta_deg):
    t = mission.terrain
    assert t.kind == "profile"
    target = mission.waypoints[1].position
    np.testing.assert_allclose(target, [50, 50, 3], atol=1e-9)
    assert float(t.slope_at(50, 50)) / DEG == pytest.approx(beta_deg, abs=1e-9)
    # the incline rises along the hop (its downhill normal points back toward the start)
    n = np.asarray(t.normal_at(50, 50), dtype=float)
    assert n[:2] @ np.array([20.0, 30.0]) < 0
    # flat at the start and 3 m before the foot; flat on top a few metres past the target
    assert float(t.slope_at(30, 20)) == 0.0 and float(t.height(30, 20)) == 0.0
    u = np.array([20.0, 30.0]) / math.hypot(20, 30)
    top = np.array([50.0, 50.0]) + 8 * u
    assert float(t.slope_at(*top)) == 0.0
    assert float(t.height(*top)) == pytest.approx(3 + 5 * math.tan(beta_deg * DEG), abs=1e-9)
    behind = np.array([30.0, 20.0]) - 20 * u  # room for backward bounces on flat ground
    assert bool(t.contains(*behind)) and float(t.height(*behind)) == 0.0


def test_paper_case_3(loaded):
    m = loaded["paper-case-3"]
    paper_common(m)
    assert m.robot.launch_angle == pytest.approx(70 * DEG)
    assert [v.label for v in m.variants] == ["beta=5", "beta=15", "beta=25"]
    for v, beta in zip(m.variants, (5, 15, 25), strict=True):
        paper_common(v.mission)
        assert v.mission.planner.impact_angle == pytest.approx(-60 * DEG)
        assert v.mission.robot.launch_angle == pytest.approx(70 * DEG)
        incline_checks(v.mission, beta)
    incline_checks(m, 15)


def test_paper_case_4(loaded):
    m = loaded["paper-case-4"]
    paper_common(m)
    incline_checks(m, 15)
    assert [v.mission.planner.impact_angle / DEG for v in m.variants] == pytest.approx(
        [-90, -70, -50, -30])
    for v in m.variants:
        assert v.mission.robot.launch_angle == pytest.approx(70 * DEG)
        assert v.mission.terrain is m.terrain


@pytest.mark.parametrize(
    ("stem", "kind", "gravity"),
    [("lunar-heightmap-traverse", "heightmap", 1.62), ("mars-points-traverse", "points", 3.71),
     ("profile-ridge-traverse", "profile", 1.315)],
)
def test_traverses(loaded, stem, kind, gravity):
    m = loaded[stem]
    assert m.terrain.kind == kind and m.gravity == gravity
    assert len(m.waypoints) - 1 >= 6
    pos = np.array([w.position for w in m.waypoints])
    hops = np.hypot(*np.diff(pos[:, :2], axis=0).T)
    assert hops.min() >= 15 and hops.max() <= 40, hops
    assert 45 * DEG <= m.robot.launch_angle <= 65 * DEG
    # restitution varies over the terrain
    assert np.ptp(m.terrain.restitution) > 0.2
    # slopes: mostly gentle, some steeper patches; every waypoint is a landing site
    slopes = np.asarray(m.terrain.slopes) / DEG
    assert np.median(slopes) < 25 and slopes.max() > 25
    at = np.asarray(m.terrain.slope_at(pos[:, 0], pos[:, 1]), dtype=float)
    assert np.all(at < m.planner.max_landing_slope), at / DEG


def test_one_traverse_compensates(loaded):
    aims = {s: loaded[s].planner.aim for s in ("lunar-heightmap-traverse",
                                                "mars-points-traverse", "profile-ridge-traverse")}
    assert aims["lunar-heightmap-traverse"] == "compensate"


def test_route_around_ridge_is_blocked_for_the_direct_arc(loaded):
    m = loaded["route-around-ridge"]
    assert m.planner.routing == "auto"
    a, b = m.waypoints[0].position, m.waypoints[1].position
    d = math.hypot(*(b - a)[:2])
    apex = d / 4 * math.tan(m.robot.launch_angle) / math.tan(45 * DEG)  # level arc: d tanγ / 4
    s = np.linspace(0, 1, 61)
    ground = m.terrain.height(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
    assert np.max(ground) > apex + 10


# --------------------------------------------------------------------------------------------
# The data files and their generator
# --------------------------------------------------------------------------------------------


def _make_terrains():
    spec = importlib.util.spec_from_file_location("make_terrains",
                                                  MISSIONS / "data" / "make_terrains.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_data_files_are_small_and_regenerate_identically(loaded):
    for f in (MISSIONS / "data").iterdir():
        assert f.stat().st_size < 300_000, f
    mt = _make_terrains()
    z, mu = mt.lunar_site()
    np.testing.assert_array_equal(np.load(MISSIONS / "data" / "lunar-site.npy"), z)
    np.testing.assert_array_equal(np.load(MISSIONS / "data" / "lunar-restitution.npy"), mu)
    pts, mu_pts = mt.mars_points()
    assert mt._mars_block(pts, mu_pts) in (MISSIONS / "mars-points-traverse.yaml").read_text()
    mars = loaded["mars-points-traverse"]
    np.testing.assert_allclose(mars.terrain_spec["points"], pts)
    np.testing.assert_allclose(mars.terrain_spec["restitution"], mu_pts)


# --------------------------------------------------------------------------------------------
# The CLI maps MissionError to exit 2 (only when the CLI exists)
# --------------------------------------------------------------------------------------------


def test_cli_validate_exit_2(tmp_path, capsys):
    cli = pytest.importorskip("hopmission.planner.io.cli")
    bad = tmp_path / "bad.yaml"
    bad.write_text(doc("planner:\n  impact_angle_deg: 10\n"))
    try:
        code = cli.main(["validate", str(bad)])
    except SystemExit as exc:
        code = exc.code
    except TypeError:
        pytest.skip("hopmission.planner.io.cli.main does not take an argument list")
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "planner.impact_angle_deg" in err and ":9:" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_dispersions_parsed_in_si():
    m = parse_mission(doc("dispersions:\n  launch_angle_deg: 1.5\n  launch_heading_deg: 0.5\n"
                          "  launch_speed: 0.2\n  restitution: 0.05\n  start_position: 0.3\n"
                          "  thrust_scale: 0.04\n"))
    d = m.dispersions
    assert d.launch_angle == pytest.approx(1.5 * DEG) and d.launch_heading == pytest.approx(
        0.5 * DEG)
    assert (d.launch_speed, d.restitution, d.start_position, d.thrust_scale) == (
        0.2, 0.05, 0.3, 0.04)
    assert not d.zero
    assert parse_mission(doc("dispersions: {}\n")).dispersions.zero
    assert parse_mission(doc()).dispersions is None


# --------------------------------------------------------------------------------------------
# The section tables
# --------------------------------------------------------------------------------------------

SECTION_KEYS = [(name, k) for name, sec in SECTIONS.items() for k in sec.keys]


def test_every_field_of_a_section_is_set_by_one_key():
    for name, sec in SECTIONS.items():
        attrs = [k.attr or k.key for k in sec.keys]
        assert sorted(attrs) == sorted(f.name for f in dataclasses.fields(sec.cls)), name
        assert len(set(sec.allowed)) == len(sec.allowed), name


def test_expect_has_one_field_per_threshold():
    assert tuple(f.name for f in dataclasses.fields(Expect)) == EXPECT_KEYS
    assert SECTIONS["expect"].allowed == EXPECT_KEYS
    assert {t.integer for t in THRESHOLDS} == {True, False}
    for t in THRESHOLDS:  # a limit below zero is refused for every key; a count must be whole
        check(doc(f"expect:\n  {t.key}: -1 #<\n"), f"expect.{t.key}",
              "must be an integer >= 0" if t.integer else "must be a number >= 0")
    m = parse_mission(doc("expect:\n" + "".join(f"  {k}: 2\n" for k in EXPECT_KEYS)))
    assert dataclasses.astuple(m.expect) == (2,) * len(EXPECT_KEYS)
    assert isinstance(m.expect.max_bounces, int) and isinstance(m.expect.max_miss, float)


@pytest.mark.parametrize(("section", "key"), SECTION_KEYS,
                         ids=[f"{s}.{k.key}" for s, k in SECTION_KEYS])
def test_every_key_of_every_section_is_validated_at_its_line(section, key):
    # a list of five is no valid value for any key: the error names the key's path and line
    text = doc(f"{section}:\n  {key.key}: [1, 2, 3, 4, 5] #<\n")
    msg = check(text, f"{section}.{key.key}", "must be")
    assert "a list of 5 items" in msg


@pytest.mark.parametrize("section", sorted(SECTIONS))
def test_an_unknown_key_lists_the_table_in_order(section):
    allowed = ", ".join(SECTIONS[section].allowed)
    check(doc(f"{section}:\n  no_such_key: 1 #<\n"), f"{section}.no_such_key",
          re.escape(f"unknown key 'no_such_key'; allowed: {allowed}"))


def test_an_absent_or_null_section_gives_the_defaults():
    m = parse_mission(doc("robot: null\nguidance: {order: null}\n"))
    for name in ("robot", "guidance", "bounce", "planner"):
        assert getattr(m, name) == SECTIONS[name].cls()
    assert m.expect is None and m.dispersions is None
