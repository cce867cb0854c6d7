"""Faults found in flight and planning off the tested grid, each from its reproduction."""

import math

import numpy as np
import pytest

from hopmission.guidance import InfeasibleHop
from hopmission.guidance.launch import ballistic_launch_speed
from hopmission.planner.decide.choose import _Hop, choose_impact_angle, predict_chain
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.cli import main
from hopmission.planner.mission import load_mission, parse_mission
from hopmission.planner.world.bounce import settle

SAWTOOTH = """
name: route
gravity: 1.62
terrain:
  type: profile
  origin: [0, 0]
  toward: [1, 0]
  stations: [[-20, 0], [40, 0.0], [43, 3.0], [46, 0.0], [49, 3.0], [52, 0.0], [55, 3.0],
             [58, 0.0], [61, 3.0], [64, 0.0], [67, 3.0], [70, 0.0], [200, 0]]
  half_width: 30
  restitution: 0.5
robot: {launch_angle_deg: 45, max_launch_speed: 9.0}
guidance: {order: 0}
bounce: {model: specular, stop_speed: 0.3}
planner: {impact_angle_deg: auto, aim: compensate, max_landing_slope_deg: 35, routing: auto}
waypoints: [[0, 0], [120, 0]]
"""


def sawtooth(tmp_path, **planner):
    text = SAWTOOTH
    for k, v in planner.items():
        text = text.replace(f"{k}: auto", f"{k}: {v}", 1)
    p = tmp_path / "route.yaml"
    p.write_text(text)
    return p


def test_routing_over_a_sawtooth_drops_the_grazing_candidates_instead_of_crashing(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(["plan", str(sawtooth(tmp_path)), "--json", "--no-record"])
    out, err = capsys.readouterr()
    assert code in (0, 3), err
    assert "internal error" not in err and "Traceback" not in err
    if code == 3:
        assert len(err.strip().splitlines()) == 1


def test_a_landing_at_a_valley_vertex_shallower_than_the_slope_before_it_is_no_candidate(
        tmp_path):
    # the valley at x = 46 between two 45° slopes: the central-difference slope there is 0°,
    # but an arc arriving at -30° would have met the downslope before it (v points out of the
    # approach-side patch) -- the chain is not a landing
    m = load_mission(sawtooth(tmp_path, routing="off"))
    start, aim = np.array([0.0, 0.0, 0.0]), np.array([46.0, 0.0, 0.0])
    hop = _Hop(m, start, aim)
    steep, shallow = math.radians(-60.0), math.radians(-30.0)
    with pytest.raises(ValueError, match="does not point into the terrain"):
        v = hop.state.v_land
        settle(m.terrain, aim, (v * math.cos(shallow), 0.0, v * math.sin(shallow)), m.gravity,
               hop.settings)
    assert hop.ends(shallow, "hop") is None
    assert hop.drift(shallow, "hop") == math.inf
    assert hop.chain(shallow, "hop") is None
    assert predict_chain(m, start, aim, shallow) is None
    # a steeper arrival is a landing, the same through both paths
    assert hop.ends(steep, "hop") is not None
    assert hop.drift(steep, "hop") == predict_chain(m, start, aim, steep).drift_horizontal
    # the choice at that aim only takes landings
    c = choose_impact_angle(m, start, aim)
    n = m.terrain.normals[c.predicted.patches[0]]
    assert float(np.dot(c.predicted.v_in[0], n)) < 0.0


RIM_LANDING = """
name: rim-landing
gravity: {g!r}
terrain:
  type: profile
  origin: [0.0, 0.0]
  toward: [1.0, 0.0]
  stations: {stations}
  half_width: 50.0
  restitution: 0.5
robot:
  launch_angle_deg: {gi!r}
  launch_speed: {v0!r}
bounce:
  max_bounces: 0
planner:
  impact_angle_deg: {gf!r}
  routing: off
waypoints:
  - [0.0, 0.0]
  - [{aim!r}, 0.0]
"""


def rim_mission(g, stations, gi, gf, v0, aim):
    return parse_mission(RIM_LANDING.format(g=g, stations=[list(s) for s in stations], gi=gi,
                                            gf=gf, v0=v0, aim=aim))


def test_a_landing_5_cm_past_the_rim_of_a_pit_is_on_the_ground():
    # the 80° far wall of a 2 m pit, the aim 5 cm past its rim: the contact location crept
    # along the flat top from the wall side and stopped 0.23 mm below the ground
    stations = [(-20.0, 0.0), (10.73567268232547, 0.0), (10.835672682325471, 1.3176067632306845),
                (24.934147954748934, 1.3176067632306845), (25.434147954748934, -0.6823932367693155),
                (25.786801916165864, 1.3176067632306845), (2025.8368019161658, 1.3176067632306845)]
    m = rim_mission(4.9, stations, 58.04125594335841, -28.305411227719304, 10.897006136762428,
                    25.836801916165864)
    hop = run_mission(m).runs[0].hops[0]
    f = hop.flight
    x, y, z = f.landing_position.tolist()
    assert abs(z - m.terrain.ground()(x, y)) <= 1e-9
    assert x > stations[5][0]  # past the rim, on the flat top
    assert f.miss < 1e-3 and abs(f.impact_angle_error) < math.radians(0.01)


def _random_edge_hop(rng, kind):
    """A hop from the origin to 5 cm past the far rim of a pit (2 m deep, 80° far wall) on a
    plateau, or of a deep V valley with steep walls."""
    g = float(rng.uniform(1.62, 9.81))
    if kind == "pit":
        up, top = float(rng.uniform(8.0, 12.0)), float(rng.uniform(0.3, 2.0))
        rim = float(rng.uniform(up + 8.0, 40.0))
        wall = 2.0 / math.tan(math.radians(80.0))
        stations = [(-20.0, 0.0), (up, 0.0), (up + 0.1, top), (rim - wall - 0.5, top),
                    (rim - wall, top - 2.0), (rim, top), (rim + 2000.0, top)]
    else:
        depth = float(rng.uniform(10.0, 30.0))
        rim = float(rng.uniform(15.0, 50.0))
        far = depth / math.tan(math.radians(rng.uniform(70.0, 85.0)))
        near = depth / math.tan(math.radians(rng.uniform(55.0, 80.0)))
        top = 0.0
        stations = [(-20.0, 0.0), (rim - far - near, 0.0), (rim - far, -depth), (rim, 0.0),
                    (rim + 2000.0, 0.0)]
    aim = rim + 0.05
    gi = float(rng.uniform(35.0, 70.0))
    gf = float(rng.uniform(-85.0, -20.0))
    v0 = ballistic_launch_speed(np.zeros(3), np.array([aim, 0.0, top]), math.radians(gi), g)
    return rim_mission(g, stations, gi, gf, float(v0 * rng.uniform(0.95, 1.15)), aim)


@pytest.mark.parametrize("kind", ["pit", "valley"])
def test_random_hops_just_past_a_sharp_rim_land_on_the_ground_or_are_refused(kind):
    rng = np.random.default_rng(20261215 + (kind == "valley"))
    landed = 0
    for _ in range(40):
        m = _random_edge_hop(rng, kind)
        try:
            f = run_mission(m).runs[0].hops[0].flight
        except InfeasibleHop:
            continue
        x, y, z = f.landing_position.tolist()
        assert abs(z - m.terrain.ground()(x, y)) <= 1e-9
        landed += 1
    assert landed >= 20


MIN_EFFORT_HOVER = """
name: min-effort-hover
gravity: 9.81
terrain:
  type: profile
  origin: [0.0, 0.0]
  toward: [1.0, 0.0]
  stations: [[-20.0, 0.0], [10.031252454984239, 0.0], [10.13125245498424, 3.2388499037965435],
             [2013.4487321700324, 3.2388499037965435]]
  half_width: 50.0
  restitution: 0.5
robot:
  launch_angle_deg: 40.20478757723936
  launch_speed: 14.693903976002979
guidance:
  time_to_go: min_effort
bounce:
  max_bounces: 0
planner:
  impact_angle_deg: -86.8723401176242
  routing: off
waypoints:
  - [0.0, 0.0]
  - [13.448732170032283, 0.0]
"""


def test_a_min_effort_flight_that_hovers_at_its_ceiling_is_refused_early(tmp_path,
                                                                          monkeypatch, capsys):
    # GENEX with the min-effort time to go overshoots to x = 44 m and holds itself up at the
    # energy ceiling (0.075 m/s, thrust = g) instead of coming down: refused as a hover a
    # second after it stalls, not flown on to t_max = 60 s
    m = parse_mission(MIN_EFFORT_HOVER)
    with pytest.raises(InfeasibleHop, match=r"within [0-9.]+ s \(the robot hovers at its "
                                            r"energy ceiling"):
        run_mission(m)
    p = tmp_path / "hover.yaml"
    p.write_text(MIN_EFFORT_HOVER)
    monkeypatch.chdir(tmp_path)
    assert main(["plan", str(p), "--no-record"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hovers" in err[0]
    t = float(err[0].split("within ")[1].split(" s")[0])
    assert t < 10.0
