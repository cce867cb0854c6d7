"""Approach hops (``planner.approach: auto``): a short last hop, climbing, onto a waypoint whose
direct hop would settle widely under the mission's dispersions."""

from __future__ import annotations

import numpy as np
import pytest

from hopmission import run_mission
from hopmission.planner.decide.approach import (
    APPROACH_ABOVE,
    APPROACH_BEARINGS,
    APPROACH_GAIN,
    APPROACH_SHARES,
    _sites,
)
from hopmission.planner.execute.campaign import _run_campaign
from hopmission.planner.mission import MissionError, parse_mission

# a 12° ramp falling along +x: the direct hop lands going downhill, so every rebound leans
# forward and the settle points spread with the restitution error
RAMP = """
name: ramp
gravity: 1.62
seed: 4
terrain:
  type: profile
  origin: [0, 0]
  toward: [1, 0]
  stations: [[0, 10], [100, -11]]
  half_width: 60
  restitution: 0.5
robot: {launch_angle_deg: 55, launch_speed: ballistic}
bounce: {model: specular, stop_speed: 0.5, max_bounces: 50}
dispersions: {launch_speed: 0.05, restitution: 0.03, start_position: 0.05}
planner:
  impact_angle_deg: auto
  impact_angle_range_deg: [-85, -35]
  aim: compensate
  approach: APPROACH
waypoints: [[10, 0], [45, 0]]
"""


def ramp(approach="auto", **replace):
    text = RAMP.replace("APPROACH", approach)
    for a, b in replace.items():
        text = text.replace(a, b)
    return parse_mission(text)


@pytest.fixture(scope="module")
def ramp_runs():
    """The ramp mission planned and flown as 300-run campaigns, direct and with approach (each
    campaign from that plan: the ramp has no launch dispersion or corrections, so it is the
    campaign's nominal plan)."""
    out = {}
    for ap in ("direct", "auto"):
        m = ramp(ap)
        plan = run_mission(m)
        out[ap] = (plan, _run_campaign(m, 300, seed=5, workers=1, nominal=plan).summary())
    return out


@pytest.mark.slow
def test_a_waypoint_on_a_falling_patch_is_reached_through_a_via_site_on_its_downhill_side(
        ramp_runs):
    direct, _ = ramp_runs["direct"]
    auto, _ = ramp_runs["auto"]
    (d,) = direct.runs[0].hops
    via, last = auto.runs[0].hops
    assert not d.intermediate and via.intermediate and not last.intermediate
    assert via.waypoint == last.waypoint == 1
    np.testing.assert_allclose(last.target[:2], (45.0, 0.0))
    # the first via site tried: a quarter of the hop's length past the waypoint, downhill (+x)
    np.testing.assert_allclose(via.target[:2], (45.0 + APPROACH_SHARES[0] * 35.0, 0.0),
                               atol=1e-9)
    q_direct = d.choice.predicted_final_error_q
    q_last = last.choice.predicted_final_error_q
    assert q_direct > APPROACH_ABOVE
    assert q_last <= APPROACH_GAIN * q_direct
    # both come to rest on their targets in the nominal flight
    assert d.final_error < 0.05 and last.final_error < 0.1
    events = [e for e in auto.runs[0].events if e.kind == "approach"]
    assert len(events) == 1 and "via site (53.8, 0.0)" in events[0].text


@pytest.mark.slow
def test_the_approach_cuts_the_measured_quantile_and_its_prediction_holds(ramp_runs):
    _, s_direct = ramp_runs["direct"]
    _, s_auto = ramp_runs["auto"]
    measured_direct = s_direct["hops"][0]["final_error_q"]
    last = s_auto["hops"][-1]
    assert not last["intermediate"]
    assert measured_direct > 2.0  # metres: the direct hop's rebounds lean downhill
    assert last["final_error_q"] <= 0.1 * measured_direct
    # calibration: the measured p95 within 30 % of the predicted one, on both hops that land
    # on the waypoint
    for s in (s_direct["hops"][0], last):
        assert abs(s["final_error_q"] - s["predicted_final_error_q"]) <= \
            0.3 * s["predicted_final_error_q"]


def test_no_approach_where_the_direct_hop_already_settles_tightly():
    # the same hop over level ground, free to land vertically: the rebounds stand up
    m = ramp("auto", **{"[[0, 10], [100, -11]]": "[[0, 0], [100, 0]]",
                        "[-85, -35]": "[-90, -35]"})
    r = run_mission(m)
    (h,) = r.runs[0].hops
    assert h.choice.predicted_final_error_q <= APPROACH_ABOVE
    assert not h.intermediate
    assert not [e for e in r.runs[0].events if e.kind == "approach"]


def test_candidate_sites_sit_around_the_direction_the_patch_falls_toward():
    m = ramp("auto")
    W = np.array([45.0, 0.0, float(m.terrain.height(45.0, 0.0))])
    start = np.array([10.0, 0.0, float(m.terrain.height(10.0, 0.0))])
    sites = _sites(m, start, W)
    nb = len(APPROACH_BEARINGS)
    assert len(sites) == len(APPROACH_SHARES) * nb
    r = np.hypot(sites[:, 0] - W[0], sites[:, 1] - W[1])
    # on the planner's 10 µm lattice of aims
    np.testing.assert_allclose(r, np.repeat(APPROACH_SHARES, nb) * 35.0, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(sites[:, :2], np.round((sites[:, :2] - W[:2]) / 1e-5) * 1e-5
                                  + W[:2])
    bearing = np.degrees(np.arctan2(sites[:, 1] - W[1], sites[:, 0] - W[0]))
    np.testing.assert_allclose(bearing, np.tile(APPROACH_BEARINGS, len(APPROACH_SHARES)),
                               atol=1e-4)  # downhill is +x
    assert np.all(sites[:, 2] < W[2])  # all below the waypoint: the last hop climbs
    # a hop already this short has nothing to shorten
    near = np.array([W[0] - 2.2, 0.0, float(m.terrain.height(W[0] - 2.2, 0.0))])
    assert _sites(m, near, W).shape == (0, 3)


def test_on_level_ground_the_sites_face_back_toward_the_start():
    m = ramp("auto", **{"[[0, 10], [100, -11]]": "[[0, 0], [100, 0]]"})
    W = np.array([45.0, 0.0, 0.0])
    sites = _sites(m, np.array([10.0, 0.0, 0.0]), W)
    bearing = np.degrees(np.arctan2(sites[:, 1], sites[:, 0] - W[0]))
    np.testing.assert_allclose(np.abs(bearing), [180.0, 150.0, 150.0] * 2, atol=1e-9)


NOMINAL = RAMP.replace("APPROACH", "auto").replace(
    "dispersions: {launch_speed: 0.05, restitution: 0.03, start_position: 0.05}\n", "")


def test_approach_errors_name_the_field_and_its_line():
    with pytest.raises(MissionError, match=r":19: planner\.approach: auto needs planner\.aim: "
                                           r"compensate"):
        parse_mission(RAMP.replace("APPROACH", "auto").replace("aim: compensate",
                                                                "aim: waypoint"))
    with pytest.raises(MissionError,
                       match=r"planner\.approach: must be one of direct, auto, got 'sideways'"):
        parse_mission(RAMP.replace("APPROACH", "sideways"))
    # the nominal objective takes approach hops too (below)
    assert parse_mission(NOMINAL).planner.approach == "auto"
    nominal = RAMP.replace("APPROACH", "auto").replace(
        "  approach: auto\n", "  approach: auto\n  objective: nominal\n")
    assert parse_mission(nominal).planner.approach == "auto"


def _nominal_ramp(drop, tolerance=None):
    text = NOMINAL.replace("[[0, 10], [100, -11]]", f"[[0, 10], [100, {drop}]]")
    if tolerance is not None:
        text = text.replace("  approach: auto\n", f"  approach: auto\n  tolerance: {tolerance}\n")
    return parse_mission(text)


def test_nominal_approach_where_the_direct_hop_misses_the_tolerance():
    """Without dispersions, a waypoint whose direct hop predicts a final error beyond the
    tolerance is tried through the via sites on the nominal predictions; a via site is kept
    when its last hop predicts at most APPROACH_GAIN of the direct error, and the flight holds
    the prediction."""
    m = _nominal_ramp(-30, tolerance=0.001)
    direct = run_mission(_nominal_ramp(-30)).runs[0].hops[0]  # tolerance 0.3 m: no approach
    assert not direct.intermediate
    q0 = direct.choice.predicted_final_error
    assert q0 > 0.001
    r = run_mission(m)
    via, last = r.runs[0].hops
    assert (via.kind, last.kind) == ("via", "waypoint")
    assert last.choice.objective == "nominal"
    assert last.choice.predicted_final_error <= APPROACH_GAIN * q0
    assert float(last.final_error) <= last.choice.predicted_final_error + 0.05
    np.testing.assert_allclose(last.start, via.bounces.settle, atol=1e-9)
    (ev,) = [e for e in r.runs[0].events if e.kind == "approach"]
    assert "predicted final error" in ev.text and "direct" in ev.text


def test_a_via_hop_whose_quantile_sits_on_a_cliff_of_its_outcomes_is_refused():
    from types import SimpleNamespace

    from hopmission.planner.decide.approach import APPROACH_CLIFF, _cliff

    rng = np.random.default_rng(3)
    site = np.array([10.0, 5.0, 0.0])
    near = site + np.column_stack([rng.normal(0, 0.3, (400, 2)), np.zeros(400)])
    assert not _cliff(SimpleNamespace(settle_samples=near, risk_quantile=0.95), site)
    # 6 % of the outcomes in a far mode 4 m off: the 93rd and 97th percentiles straddle it
    far = near.copy()
    far[:24, 0] += 4.0
    e = np.hypot(*(far[:, :2] - site[:2]).T)
    lo, hi = np.quantile(e, [0.93, 0.97])
    assert hi > APPROACH_CLIFF * lo
    assert _cliff(SimpleNamespace(settle_samples=far, risk_quantile=0.95), site)
    # an outcome that does not land counts as infinitely far
    lost = near.copy()
    lost[:24] = np.nan
    assert _cliff(SimpleNamespace(settle_samples=lost, risk_quantile=0.95), site)


def test_a_hop_without_dispersed_outcomes_counts_as_a_cliff():
    """A via (or last) hop whose robust search found no pair it could fly falls back to aiming
    at its site: no outcomes, no prediction; the site is refused instead of crashing."""
    from types import SimpleNamespace

    from hopmission.planner.decide.approach import _cliff

    assert _cliff(SimpleNamespace(settle_samples=None, risk_quantile=0.95), [0.0, 0.0])
    tight = np.column_stack([np.linspace(0.1, 0.2, 400), np.zeros(400), np.zeros(400)])
    assert not _cliff(SimpleNamespace(settle_samples=tight, risk_quantile=0.95), [0.0, 0.0])
