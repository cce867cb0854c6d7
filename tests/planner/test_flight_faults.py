"""Faults found in flight and planning off the tested grid, each from its reproduction."""

import math

import numpy as np
import pytest

from hopmission.planner.bounce import settle
from hopmission.planner.choose import _Hop, choose_impact_angle, predict_chain
from hopmission.planner.cli import main
from hopmission.planner.mission import load_mission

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
        v = hop._v_land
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
