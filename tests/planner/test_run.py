"""Missions end to end: paper cases, traverses, γ_f choice, aim compensation, routing."""

import dataclasses
import math
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from hopmission.guidance import InfeasibleHop
from hopmission.planner.decide.choose import (
    ROBUST_NOMINAL,
    TIE_DRIFT,
    choose_impact_angle,
    predict_chain,
)
from hopmission.planner.decide.route import build_graph, direct_problem
from hopmission.planner.execute.results import HOP_FIGURES
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.tables import HOP_COLUMNS, hop_table
from hopmission.planner.mission import load_mission, parse_mission
from hopmission.planner.resolution import ERROR_RESOLUTION

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.fixture(scope="module")
def runs(planned):
    """Each example mission run once (shared by the tests below and the rest of the suite)."""
    return lambda name: planned(MISSIONS / name)


def flat_drift(V, gamma, mu, g, stop):
    """Exact drift of the specular chain on level ground: a sum of ballistic ranges."""
    total, v = 0.0, V
    while mu * v >= stop:
        v *= mu
        total += v * v * math.sin(2 * abs(gamma)) / g
    return total


def test_paper_case_1_flat_drift_matches_closed_form(runs):
    r = runs("paper-case-1.yaml")
    drifts = {}
    for run in r.runs:
        (h,) = run.hops
        assert h.flight.miss < 0.05 and abs(math.degrees(h.flight.impact_angle_error)) < 0.5
        V = float(np.linalg.norm(h.flight.landing_velocity))
        expected = flat_drift(V, h.flight.impact_angle, 0.6, 4.9, 1.0)
        assert h.drift == pytest.approx(expected, rel=1e-6, abs=1e-6)
        drifts[run.label] = h.drift
    # the physics of the paper's own model: the range of a bounce goes as sin 2γ, so −30° and
    # −60° drift exactly as far, and a vertical landing stays put
    assert drifts["gamma_f=-60"] == pytest.approx(drifts["gamma_f=-30"], rel=1e-4)
    assert drifts["gamma_f=-90"] < 0.01
    assert drifts["gamma_f=-60"] == pytest.approx(17.727, abs=1e-3)


def test_paper_case_2_launch_angle_changes_drift_through_the_landing_speed(runs):
    r = runs("paper-case-2.yaml")
    for run in r.runs:
        (h,) = run.hops
        assert abs(math.degrees(h.flight.impact_angle_error)) < 0.5 and h.flight.miss < 0.05
        V = float(np.linalg.norm(h.flight.landing_velocity))
        expected = flat_drift(V, h.flight.impact_angle, 0.6, 4.9, 1.0)
        assert h.drift == pytest.approx(expected, rel=1e-6)
    d = {run.label: run.hops[0].drift for run in r.runs}
    # same γ_f, so the drift scales with V² = g d / sin 2γ_i: smallest at 45°-ish launches
    assert d["gamma_i=50"] < d["gamma_i=30"] < d["gamma_i=70"]


def test_paper_case_3_drift_is_not_monotonic_in_slope(runs):
    r = runs("paper-case-3.yaml")
    d = {run.label: run.hops[0] for run in r.runs}
    for h in d.values():
        assert h.flight.miss < 0.05 and abs(math.degrees(h.flight.impact_angle_error)) < 0.5
    # specular on a 25° slope: γ' = 2β − γ = 110°, the robot goes back down the slope
    back = d["beta=25"]
    first_out = back.bounces.v_out[0]
    heading = np.array([20.0, 30.0]) / math.hypot(20.0, 30.0)
    assert float(first_out[:2] @ heading) < 0.0
    assert d["beta=15"].drift < d["beta=5"].drift
    assert d["beta=25"].drift > d["beta=15"].drift  # the paper expects less, physics gives more


def test_paper_case_4_vertical_landing_bounces_back_down_the_slope(runs):
    r = runs("paper-case-4.yaml")
    d = {run.label: run.hops[0] for run in r.runs}
    heading = np.array([20.0, 30.0]) / math.hypot(20.0, 30.0)
    for h in d.values():
        assert h.flight.miss < 0.05 and abs(math.degrees(h.flight.impact_angle_error)) < 0.5
    # γ_f = −90° on a 15° slope: bounce angle 2·15 + 90 = 120° (specular) > 90°: backwards
    v = d["gamma_f=-90"].bounces.v_out[0]
    assert math.degrees(math.atan2(v[2], float(v[:2] @ heading))) == pytest.approx(120.0, abs=0.1)
    assert float((d["gamma_f=-90"].settle - d["gamma_f=-90"].flight.landing_position)[:2]
                 @ heading) < 0.0
    # −50° leaves forward (2·15 + 50 = 80°) and drifts least of the four
    assert min(d, key=lambda k: d[k].drift) == "gamma_f=-50"


def test_compensated_traverse_ends_every_hop_near_its_waypoint(runs):
    r = runs("lunar-heightmap-traverse.yaml")
    hops = r.hops
    assert len(hops) >= 6
    assert r.mission.planner.aim == "compensate"
    for h in hops:
        assert h.final_error < 0.3, f"hop {h.index}: {h.final_error:.3f} m"
        assert h.flight.miss < 0.05
    # compensation is doing the work: the drift is far larger than the final error
    assert np.mean([h.drift for h in hops]) > 5 * np.mean([h.final_error for h in hops])


def test_same_traverse_aimed_at_the_waypoints_shows_the_raw_drift(runs):
    m = load_mission(MISSIONS / "lunar-heightmap-traverse.yaml")
    raw = run_mission(dataclasses.replace(m, planner=dataclasses.replace(m.planner,
                                                                         aim="waypoint")))
    for h in raw.hops:
        # aimed at the waypoint: the final error is the drift (within the landing miss)
        assert h.final_error == pytest.approx(h.drift, abs=h.flight.miss + 1e-6)
    assert max(h.final_error for h in raw.hops) > 0.3
    comp = runs("lunar-heightmap-traverse.yaml")
    assert sum(h.final_error for h in comp.hops) < 0.2 * sum(h.final_error for h in raw.hops)


AUTO_MISSIONS = ["lunar-heightmap-traverse.yaml", "mars-points-traverse.yaml",
                 "profile-ridge-traverse.yaml", "examples/route-around-ridge.yaml"]


@pytest.mark.parametrize("name", AUTO_MISSIONS)
def test_auto_impact_angle_never_drifts_more_than_a_fixed_one(name, runs):
    """Least predicted drift; a fixed angle may only beat it inside the documented tie band,
    and then it costs more effort (the tie rule)."""
    r = runs(name)
    checked = ties = 0
    for h in r.hops:
        c = h.choice
        if c.mode != "auto":
            continue
        m = r.runs[0].mission
        lo, hi = m.planner.impact_angle_range
        if m.planner.aim == "compensate" and c.objective == "robust":
            # the objective is a quantile, among the pairs within ROBUST_NOMINAL of it
            checked += 1
            assert c.predicted_final_error <= ROBUST_NOMINAL + 1e-12
            continue
        if m.planner.aim == "compensate":
            # the objective is the final error: never worse than any whole degree aimed at
            # the waypoint (whose drift IS its final error)
            for d in range(math.ceil(math.degrees(lo)), math.floor(math.degrees(hi)) + 1):
                chain = predict_chain(m, h.start, h.target, math.radians(d))
                if chain is not None:
                    checked += 1
                    assert c.predicted_final_error <= chain.drift_horizontal + 1e-12
            continue
        deg = np.arange(math.ceil(math.degrees(lo)), math.floor(math.degrees(hi)) + 1)
        for gf in np.radians(deg).tolist():
            chain = predict_chain(m, h.start, c.aim, gf)
            if chain is None:
                continue
            checked += 1
            if c.predicted_drift <= chain.drift_horizontal:
                continue
            ties += 1
            msg = (f"hop {h.index}: auto {c.predicted_drift:.6f} m vs fixed "
                   f"{math.degrees(gf):.0f}°: {chain.drift_horizontal:.6f} m")
            assert c.predicted_drift <= chain.drift_horizontal + TIE_DRIFT, msg
            at_aim = dataclasses.replace(m, planner=dataclasses.replace(m.planner, aim="waypoint"))
            fixed_effort = choose_impact_angle(at_aim, h.start, c.aim, fixed=gf).predicted_effort
            assert c.predicted_effort <= fixed_effort, msg
    assert checked > 0


def test_ties_are_broken_by_lower_effort():
    """On ground where every angle settles at once (high stop speed), choose the cheapest."""
    m = parse_mission("""
name: ties
gravity: 1.62
terrain: {type: flat, restitution: 0.3}
robot: {launch_angle_deg: 50}
bounce: {stop_speed: 50}
planner: {impact_angle_range_deg: [-85, -25]}
waypoints: [[0, 0], [30, 0]]
""")
    c = choose_impact_angle(m, m.waypoints[0].position, m.waypoints[1].position)
    assert np.all(c.scan_drift[np.isfinite(c.scan_drift)] <= TIE_DRIFT)
    # the unguided arc's own impact angle (−50° on level ground) needs no thrust at all
    assert math.degrees(c.gamma_f) == pytest.approx(-50.0, abs=1e-9)
    assert c.predicted_effort < 1e-6
    assert np.nanmin(c.curve_effort) >= c.predicted_effort


ROUTE = MISSIONS / "examples" / "route-around-ridge.yaml"


def test_blocked_hop_is_routed_and_the_route_is_the_cheapest_in_its_graph(runs):
    m = load_mission(ROUTE)
    start, target = m.waypoints[0].position, m.waypoints[1].position
    with pytest.raises(InfeasibleHop):
        choose_impact_angle(m, start, target)  # no direct arc clears the ridge
    assert direct_problem(m, start, target) is None  # ... though slope and speed are fine
    r = runs("examples/route-around-ridge.yaml")
    hops = r.hops
    assert [h.intermediate for h in hops[:-1]] == [True] * (len(hops) - 1)
    assert not hops[-1].intermediate and len(hops) >= 2
    for h in hops:  # every hop of the route was flown and landed on its aim
        assert h.flight.landed and h.flight.miss < 0.05
    assert hops[-1].final_error < 5.0
    # the route is the shortest path of its graph: compare with an independent algorithm and
    # with every alternative of up to three hops
    rg = build_graph(m, start, target)
    G = rg.graph
    route = nx.dijkstra_path(G, rg.start, rg.target, weight="weight")
    cost = rg.path_cost(route)
    # integer weights in steps of the planner's resolution: exact path lengths
    length = nx.bellman_ford_path_length(G, rg.start, rg.target)
    assert isinstance(length, int) and cost == ERROR_RESOLUTION * length
    alternatives = list(nx.all_simple_paths(G, rg.start, rg.target, cutoff=3))
    assert alternatives
    assert all(cost <= rg.path_cost(p) + 1e-9 for p in alternatives)
    # what was flown is that route
    flown = [tuple(np.round(h.target[:2], 9)) for h in hops]
    planned = [tuple(np.round(G.nodes[n]["pos"][:2], 9)) for n in route[1:]]
    assert flown == planned


def test_routing_off_refuses_the_blocked_hop():
    m = load_mission(ROUTE)
    m = dataclasses.replace(m, planner=dataclasses.replace(m.planner, routing="off"))
    pattern = r"waypoints\[1\].*cannot be flown directly.*routing is off"
    with pytest.raises(InfeasibleHop, match=pattern):
        run_mission(m)


def test_launch_speed_limit_routes_a_long_hop_through_shorter_ones():
    m = parse_mission("""
name: long-hop
gravity: 1.62
terrain: {type: flat, restitution: 0.4}
robot: {launch_angle_deg: 45, max_launch_speed: 7.0}
planner: {routing: auto}
waypoints: [[0, 0], [55, 0]]
""")
    r = run_mission(m)
    assert len(r.hops) >= 2
    for h in r.hops:
        assert h.launch_speed <= 7.0 + 1e-9
        assert h.flight.miss < 0.05
    off = dataclasses.replace(m, planner=dataclasses.replace(m.planner, routing="off"))
    with pytest.raises(InfeasibleHop, match="max_launch_speed"):
        run_mission(off)


def test_each_hop_starts_where_the_previous_settled(runs):
    r = runs("mars-points-traverse.yaml")
    hops = r.hops
    for a, b in zip(hops, hops[1:], strict=False):
        np.testing.assert_array_equal(b.start, a.settle)
        assert b.launch_time == pytest.approx(a.settle_time)
    terrain = r.mission.terrain
    for h in hops:
        s = h.settle
        assert abs(s[2] - float(terrain.height(s[0], s[1]))) < 1e-9  # settled on the surface


def test_summary_has_the_contract_keys(runs):
    s = runs("mars-points-traverse.yaml").summary(recording="x.rrd")
    assert {"mission", "gravity", "recording", "hops"} <= s.keys()
    keys = {"index", "start", "target", "aim", "launch_angle_deg", "launch_speed",
            "impact_angle_cmd_deg", "impact_angle_deg", "landing", "landing_velocity", "miss",
            "bounces", "settle", "drift", "final_error", "flight_time", "control_effort",
            "delta_v", "max_lateral_accel", "intermediate"}
    # the via sites of its approaches are its only intermediate hops
    approaches = [e for e in runs("mars-points-traverse.yaml").runs[0].events
                  if e.kind == "approach"]
    assert len(approaches) >= 1
    assert sum(h["intermediate"] for h in s["hops"]) == len(approaches)
    for h in s["hops"]:
        assert keys <= h.keys()
        assert isinstance(h["intermediate"], bool)
        v = h["landing_velocity"]
        assert h["impact_angle_deg"] == pytest.approx(
            math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))), abs=1e-12)


def test_hop_figures_agree_with_the_flight_and_the_chain(runs):
    # hop_figures against the Flight's own properties and plain numpy distances
    r = runs("mars-points-traverse.yaml")
    for h in r.hops:
        f, x = h.flight, h.figures
        assert set(x) == set(HOP_FIGURES)
        assert x["miss"] == pytest.approx(f.miss, abs=1e-12)
        assert x["impact_angle_deg"] == pytest.approx(math.degrees(f.impact_angle), abs=1e-12)
        assert x["impact_angle_error_deg"] == pytest.approx(
            math.degrees(f.impact_angle_error), abs=1e-9)
        assert x["drift"] == pytest.approx(
            np.linalg.norm(h.settle[:2] - f.landing_position[:2]), abs=1e-12)
        assert x["final_error"] == pytest.approx(
            np.linalg.norm(h.settle[:2] - h.target[:2]), abs=1e-12)
        assert x["settle_time"] == pytest.approx(
            h.launch_time + f.flight_time + h.bounces.times[-1], abs=1e-12)
        assert x["bounces"] == h.bounces.bounces
        s = h.summary()
        for key in ("miss", "drift", "final_error", "impact_angle_deg", "bounces",
                    "control_effort", "flight_time"):
            assert s[key] == x[key]


def test_result_types_are_importable_where_they_were():
    import hopmission.planner.execute.campaign as campaign
    import hopmission.planner.execute.results as results
    import hopmission.planner.execute.run as run

    for name in ("Event", "HopRecord", "VariantRun", "MissionResult"):
        assert getattr(run, name) is getattr(results, name)
    for name in ("Campaign", "RunTable", "campaign_summary", "ellipse_95", "run_success"):
        assert getattr(campaign, name) is getattr(results, name)


def _plain(cell):
    return cell.replace("–", "-").replace(" (intermediate)", "*")


@pytest.mark.parametrize("name", ["examples/route-around-ridge.yaml", "paper-case-2.yaml"])
def test_hop_table_text_and_markdown_show_the_same_cells(name, runs):
    # one column list, two renderings: every column both show has the same cells
    s = runs(name).summary()
    text = hop_table(s)
    md = hop_table(s, markdown=True)
    assert len(text) == 1 + len(s["hops"]) and len(md) == 2 + len(s["hops"])
    md_rows = [[c.strip() for c in line.strip("|").split("|")] for line in md]
    md_head = md_rows[0]
    text_head = [c.text for c in HOP_COLUMNS if c.text is not None]
    has_variants = bool(s["variants"])
    if not has_variants:
        text_head = text_head[1:]  # the variant column is left out
    assert len(text.pop(0).split()) >= len(text_head)
    for k, line in enumerate(text):
        cells = line.split()
        md_cells = dict(zip(md_head, md_rows[2 + k], strict=True))
        assert cells[-1] == md_cells["flight s"] and cells[-2] == md_cells["Δv m/s"]
        assert _plain(md_cells["hop"]) == cells[1 if has_variants else 0]
        assert md_cells["miss m"] in cells and md_cells["final error m"] in cells
        h = s["hops"][k]
        assert md_cells["run"] == (h["variant"] or "mission")
        assert float(md_cells["predicted drift m"]) == pytest.approx(h["predicted_drift"],
                                                                     abs=5e-4)


@pytest.mark.parametrize("name,kinds", [
    ("route-around-ridge.yaml", {"route", "waypoint"}),
    ("profile-ridge-traverse.yaml", {"waypoint"}),
])
def test_every_hop_says_what_it_is_for(runs, name, kinds):
    """``kind`` in the summary and the table: onto a waypoint, a routed site or a via site,
    with the waypoint it serves and its label."""
    from hopmission.planner.io.cli import format_table

    r = runs(f"examples/{name}" if name.startswith("route") else name)
    s = r.summary()
    assert {h["kind"] for h in s["hops"]} == kinds
    for h in s["hops"]:
        assert h["kind"] == ("waypoint" if not h["intermediate"] else "route")
        assert h["waypoint_label"] == r.mission.waypoints[h["waypoint"]].label
    table = format_table(s).splitlines()
    n_wp = len(r.mission.waypoints) - 1
    assert table[0].endswith(f"{n_wp} waypoint{'s' * (n_wp != 1)}, {len(s['hops'])} hops")
    assert table[1].split()[:3] == ["hop", "waypoint", "kind"]
    for line, h in zip(table[2:], s["hops"], strict=False):
        assert line.split()[1] == f"W{h['waypoint']}" and h["kind"] in line.split()


@pytest.mark.slow
def test_an_approachs_via_hop_is_kind_via(planned):
    s = planned(MISSIONS / "mars-points-traverse.yaml").summary()
    assert [h["kind"] for h in s["hops"][:2]] == ["via", "waypoint"]
    assert {h["kind"] for h in s["hops"] if h["intermediate"]} == {"via"}
