"""The closed loop: moved hops, re-decision at every rest, corrections, their figures."""

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hopmission.planner.execute.campaign as pc
from hopmission.guidance import fly, launch_velocity, prepare_hop
from hopmission.guidance.batch import fly_batch
from hopmission.guidance.laws.base import Moves
from hopmission.planner.decide.policy import (
    RING_RATIO,
    SECTORS,
    cell_centre,
    correction_cell,
    redecide,
)
from hopmission.planner.errors import MissionError
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.cli import main
from hopmission.planner.mission import parse_mission
from hopmission.planner.reach import unreached

SLOPE = """\
hopmission: 1
name: slope-redecide
gravity: 1.62
terrain:
  type: profile
  origin: [0, 0]
  toward: [1, 0]
  stations: [[-10, 0], [40, 8.8]]
  half_width: 30
  restitution: 0.6
robot: {launch_angle_deg: 60}
planner: {aim: compensate, objective: nominal}
dispersions: {start_position: 0.3}
waypoints: [[0, 0], [22, 3]]
"""

FLAT = """\
hopmission: 1
name: flat-corrections
gravity: 1.62
terrain: {type: flat, restitution: 0.6}
robot: {launch_angle_deg: 60}
planner: {impact_angle_deg: -60, tolerance: 0.3, max_corrections: 2}
dispersions: {launch_angle_deg: 1.0, launch_speed: 0.05, restitution: 0.03}
waypoints: [[0, 0], [15, 0], [25, 8]]
"""


def _flat(g=1.62):
    def height(x, y):
        return np.zeros_like(np.asarray(x, float))
    return height


@pytest.mark.parametrize("time_to_go", ["planned", "min_effort"])
def test_a_moved_batch_flies_each_run_as_its_moved_law_alone(time_to_go):
    g, gi = 1.62, math.radians(60)
    start, aim = np.array([0.0, 0.0, 0.0]), np.array([30.0, 5.0, 0.0])
    law = prepare_hop(start, aim, gi, math.radians(-60), g, speed=8.0, time_to_go=time_to_go,
                      order=1)
    rng = np.random.default_rng(3)
    n = 5
    sh = rng.normal(0, 1.0, (n, 3))
    sh[:, 2] = 0.0
    mv = Moves(rng.normal(0, 0.1, n), sh)
    r0 = mv.point(start, aim) + rng.normal(0, 0.3, (n, 3)) * (1, 1, 0)
    v0 = np.array([launch_velocity(r0[j], aim + sh[j], gi, 8.0) for j in range(n)])
    bf = fly_batch(law, r0, v0, g, _flat(), moves=mv)
    for j in range(n):
        alone = fly(law.moved(*mv.one(j)), r0[j], v0[j], g, lambda x, y: 0.0)
        assert np.abs(alone.landing_position - bf.landing_position[j]).max() < 1e-9
        # the moved hop lands at its moved aim (the law's accuracy, as unmoved)
        assert np.linalg.norm(bf.landing_position[j] - (aim + sh[j])) < 1e-3


def test_moves_refuse_shapes_that_do_not_match():
    with pytest.raises(ValueError, match=r"rotation \(n,\) and shift \(n, 3\)"):
        Moves(np.zeros(3), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="must be finite"):
        Moves(np.array([np.nan]), np.zeros((1, 3)))
    law = prepare_hop(np.zeros(3), np.array([10.0, 0, 0]), 1.0, -1.0, 1.62, speed=5.0)
    with pytest.raises(ValueError, match="2 moves for 3 runs"):
        fly_batch(law, np.zeros((3, 3)), np.tile([1.0, 0, 2.0], (3, 1)), 1.62, _flat(),
                  moves=Moves(np.zeros(2), np.zeros((2, 3))))


@pytest.fixture(scope="module")
def slope():
    m = parse_mission(SLOPE)
    return m, pc._nominal(m)


def _redecide(m, h, believed, compensate=True):
    return redecide(believed, start=h.start, aim=h.aim, target=h.choice.predicted.settle,
                    gamma_f=h.choice.gamma_f,
                    speed=h.launch_speed, g=m.gravity, terrain=m.terrain, bounce=m.bounce,
                    compensate=compensate)


def test_redecided_from_the_nominal_start_the_aim_stays(slope):
    m, nominal = slope
    h = nominal.hops[0]
    rd = _redecide(m, h, h.start[None, :])
    assert np.abs(rd.moves.shift).max() < 1e-9
    assert rd.predicted_error[0] < 1e-9


def test_a_redecided_aim_never_predicts_worse_than_the_nominal_aim(slope):
    m, nominal = slope
    h = nominal.hops[0]
    rng = np.random.default_rng(5)
    b = h.start + np.c_[rng.normal(0, 0.6, (40, 2)), np.zeros(40)]
    b[:, 2] = m.terrain.height(b[:, 0], b[:, 1])
    re, fixed = _redecide(m, h, b), _redecide(m, h, b, compensate=False)
    assert np.all(re.predicted_error <= fixed.predicted_error + 1e-12)
    near = np.hypot(*(b[:, :2] - h.start[:2]).T) <= 0.05 * np.hypot(*(h.aim - h.start)[:2])
    # near the nominal start the re-aim puts the prediction back where the nominal one was
    assert np.median(re.predicted_error[near]) < 0.2 * np.median(fixed.predicted_error[near])
    assert np.all(re.moves.rotation == 0.0)  # the nominal hop plane


def test_replan_halves_the_flown_p95_on_a_slope(slope):
    """Runs start up and down the slope: their landing speeds differ, so do their drifts.
    Re-deciding the aim from each start is confirmed by the flights."""
    m, nominal = slope
    out = {}
    for replan in (False, True):
        mm = dataclasses.replace(m, planner=dataclasses.replace(m.planner, replan=replan))
        c = pc.run_campaign(mm, 48, seed=2, workers=1, nominal=nominal)
        out[replan] = c.table.data["final_error"][:, 0]
    assert np.percentile(out[True], 95) < 0.7 * np.percentile(out[False], 95)
    assert np.median(out[True]) < 0.7 * np.median(out[False])
    assert out[True].max() <= out[False].max() + 1e-3


@settings(max_examples=60, deadline=None)
@given(r=st.floats(0.02, 50.0), th=st.floats(-math.pi, math.pi))
def test_a_correction_cell_holds_its_centre(r, th):
    class Flat:
        @staticmethod
        def height(x, y):
            return np.zeros_like(x)
    w = np.array([3.0, -2.0, 0.0])
    p = w + [r * math.cos(th), r * math.sin(th), 0.0]
    ring, sector = correction_cell(p[None, :], w)
    c = cell_centre(ring[0], sector[0], w, Flat)
    ring2, sector2 = correction_cell(c[None, :], w)
    assert (ring2[0], sector2[0]) == (ring[0], sector[0])
    # the cell is small against the distance: a ring is RING_RATIO wide, a sector 15°
    assert np.hypot(*(c - p)[:2]) <= r * (RING_RATIO - 1 + 2 * math.pi / SECTORS)


@pytest.fixture(scope="module")
def corrected():
    m = parse_mission(FLAT)
    return m, pc.run_campaign(m, 24, seed=4, workers=1)


def test_corrections_bring_every_run_within_the_tolerance_or_use_the_budget(corrected):
    m, c = corrected
    d = c.table.data
    wp = [k for k, h in enumerate(c.nominal.hops) if h.kind == "waypoint"]
    assert wp == [0, 1]
    assert all(h.kind != "correction" for h in c.nominal.hops)
    n = d["corrections"][:, wp]
    assert n.max() <= 2 and n.sum() > 0  # the fixed γ_f drifts ~1 m: corrections are flown
    end, first = d["end_error"][:, wp], d["final_error"][:, wp]
    ok = end <= 0.3
    assert np.all(ok | (n == 2))
    assert np.all(np.where(n == 0, (end == first) & (first <= 0.3), True))
    s = c.summary()
    for w in s["waypoints"]:
        assert w["reached_rate"] >= w["first_try_rate"]
        assert sum(w["corrections"].values()) == c.runs
    assert s["totals"]["hops"]["mean"] == pytest.approx(2 + n.sum() / c.runs)
    # the last hop's settle time holds the corrections before it; add the last waypoint's
    end = d["settle_time"][:, 1] + d["correction_time"][:, 1]
    assert s["totals"]["time"]["mean"] == pytest.approx(end.mean())
    assert s["mission_stats"]["mission_time"]["max"] == pytest.approx(end.max())
    assert np.all(d["settle_time"][:, 1] >= d["settle_time"][:, 0] + d["correction_time"][:, 0])
    per_run = np.nansum(d["delta_v"], axis=1) + d["correction_delta_v"].sum(axis=1)
    assert s["totals"]["delta_v"]["max"] == pytest.approx(per_run.max())
    assert s["success_rate"] == pytest.approx(np.mean(np.all(ok, axis=1)))


def test_corrected_runs_do_not_depend_on_their_chunk_and_replay_exactly(corrected):
    m, c = corrected
    kit = pc._kit(m, c.nominal)
    alone = pc.fly_runs(kit, c.table.runs[:7], c.table.seeds[:7])
    for key in ("end_error", "corrections", "correction_delta_v", "settle"):
        np.testing.assert_array_equal(alone.data[key], c.table.data[key][:7])
    j = int(np.argmax(c.table.data["corrections"].sum(axis=1)))
    r = pc.replay_run(m, int(c.table.seeds[j]), nominal=c.nominal)
    kinds = [h.kind for h in r.hops]
    assert kinds.count("correction") == int(c.table.data["corrections"][j].sum()) > 0
    assert [h.index for h in r.hops] == list(range(len(r.hops)))
    last = {}
    for h in r.hops:
        last[h.waypoint] = h
    for k, h in enumerate(c.nominal.hops):
        assert last[h.waypoint].final_error == pytest.approx(
            c.table.data["end_error"][j, k], abs=1e-9)


def test_plan_corrects_a_waypoint_it_misses():
    m = parse_mission(FLAT.replace("dispersions: {launch_angle_deg: 1.0, launch_speed: 0.05, "
                                   "restitution: 0.03}\n", ""))
    res = run_mission(m)
    kinds = [h.kind for h in res.hops]
    assert kinds[0] == "waypoint" and "correction" in kinds
    assert [h.index for h in res.hops] == list(range(len(res.hops)))
    for w in (1, 2):
        last = [h for h in res.hops if h.waypoint == w][-1]
        assert last.final_error <= 0.3
    assert unreached(res) == []
    plain = run_mission(dataclasses.replace(m, planner=dataclasses.replace(
        m.planner, max_corrections=0)))
    assert [h.kind for h in plain.hops] == ["waypoint", "waypoint"]
    assert len(unreached(plain)) == 2  # the drift carries it ~1 m off each


@pytest.mark.parametrize("line, message", [
    ("planner: {replan: 3}", r"planner\.replan: must be true or false, got 3"),
    ("planner: {max_corrections: -1}", r"planner\.max_corrections"),
    ("planner: {max_corrections: 1}", r"planner\.max_corrections: needs a distance to "
                                      r"correct to"),
    ("planner: {replan: true}", r"planner\.replan: true needs planner\.aim: compensate"),
])
def test_closed_loop_keys_are_checked(line, message):
    text = FLAT.replace("planner: {impact_angle_deg: -60, tolerance: 0.3, max_corrections: 2}",
                        line)
    with pytest.raises(MissionError, match=message):
        parse_mission(text)


def test_montecarlo_reports_waypoints_and_totals(tmp_path, capsys):
    p = tmp_path / "flat.yaml"
    p.write_text(FLAT)
    assert main(["montecarlo", str(p), "--runs", "16", "--workers", "1", "--json",
                 "--output", str(tmp_path / "mc.rrd")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["tolerance"] == 0.3
    assert [w["waypoint"] for w in s["waypoints"]] == [1, 2]
    for w in s["waypoints"]:
        assert set(w) >= {"waypoint", "reached_rate", "first_try_rate",
                          "predicted_first_try_rate", "corrections"}
        assert w["predicted_first_try_rate"] is None  # a nominal choice has no outcomes
    assert set(s["totals"]) == {"hops", "delta_v", "control_effort", "time"}
    assert set(s["totals"]["hops"]) == {"n", "mean", "std", "p50", "p95", "max"}
    assert main(["inspect", str(tmp_path / "mc.rrd"), "--campaign"]) == 0
    out = capsys.readouterr().out
    assert "waypoints (within 0.3 m)" in out and "W2 hop 1: first try" in out
    assert "per completed run (mean / p95 / max): hops" in out


def test_expectations_judge_a_corrected_waypoint_on_its_last_correction():
    from hopmission.planner.io.pytest_plugin import check_expectations

    text = FLAT.replace("dispersions: {launch_angle_deg: 1.0, launch_speed: 0.05, "
                        "restitution: 0.03}\n", "") + "expect: {max_final_error: 0.3}\n"
    m = parse_mission(text)
    lines, figures = check_expectations(m.expect, run_mission(m).hops)
    # the two corrections are judged; the two hops they corrected are not
    assert lines == [] and [f for f, _ in figures] == ["hop[1].final_error", "hop[3].final_error"]
    plain = dataclasses.replace(m, planner=dataclasses.replace(m.planner, max_corrections=0))
    lines, _ = check_expectations(m.expect, run_mission(plain).hops)
    assert len(lines) == 2 and all("final_error" in ln and "> 0.3" in ln for ln in lines)


def test_a_correction_keeps_the_known_map_error_at_every_iterate(slope):
    """A run resting on ground 0.5 m above the map lands its correction there: each iterate's
    aim is on the map raised by the offset."""
    m, nominal = slope
    h = nominal.hops[0]
    b = h.start + np.array([[0.3, 0.2, 0.0], [-0.2, 0.1, 0.0]])
    b[:, 2] = m.terrain.height(b[:, 0], b[:, 1]) + 0.5
    rd = redecide(b, start=h.start, aim=h.aim, target=h.choice.predicted.settle,
                  gamma_f=h.choice.gamma_f, speed=h.launch_speed, g=m.gravity,
                  terrain=m.terrain, bounce=m.bounce, offset=np.full(2, 0.5), max_offset=0.5)
    ground = m.terrain.height(rd.aim[:, 0], rd.aim[:, 1])
    np.testing.assert_allclose(rd.aim[:, 2] - ground, 0.5, atol=1e-12)
    assert np.all(np.isfinite(rd.predicted_error))


def test_a_run_whose_last_correction_fails_is_not_completed():
    from hopmission.planner.execute.results import RunTable

    t = RunTable.empty(np.arange(3), np.arange(3), 2)
    t.hops_done[:] = 2
    t.failure[1] = "hop 1 correction 1: the flight did not meet the ground in time"
    assert t.completed.tolist() == [True, False, True]
