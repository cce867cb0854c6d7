"""γ_f choice internals: the drift scan's lattice, the fast drift path, warm plans."""

import math
from pathlib import Path

import numpy as np
import pytest

from hopmission.guidance import HopToPlan, PlanSettings, plan_hop
from hopmission.guidance.flight import PLAN_ACCEL_MARGIN
from hopmission.planner.decide.choose import (
    TIE_DRIFT,
    ChoiceContext,
    HopToChoose,
    _Hop,
    choose_impact_angle,
    predict_chain,
)
from hopmission.planner.mission import load_mission
from hopmission.planner.resolution import snap_gamma

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
AUTO = ["lunar-heightmap-traverse.yaml", "mars-points-traverse.yaml",
        "profile-ridge-traverse.yaml", "examples/route-around-ridge.yaml"]
AIMED = ["profile-ridge-traverse.yaml", "examples/route-around-ridge.yaml"]  # aim: waypoint


def first_hops(name, n=2):
    m = load_mission(MISSIONS / name)
    wps = [w.position for w in m.waypoints]
    return m, [(wps[i], wps[i + 1]) for i in range(min(n, len(wps) - 1))]


@pytest.mark.parametrize("name", [*AUTO, "paper-case-4.yaml"])
def test_fast_drift_is_the_chains_drift_exactly(name):
    m, hops = first_hops(name)
    if m.variants:
        m = m.variants[0].mission
    lo, hi = m.planner.impact_angle_range
    n = 0
    for start, aim in hops:
        hop = _Hop(m, start, aim)
        for gf in np.linspace(lo, hi, 37).tolist():
            chain = predict_chain(m, start, aim, gf)
            d = hop.drift(gf, "hop")
            if chain is None:
                assert d == math.inf
            else:
                n += 1
                assert d == chain.drift_horizontal  # bit for bit: the same arithmetic
            assert hop.drift(gf, "hop") == d  # memoised
    assert n > 5


@pytest.mark.parametrize("name", AIMED)
def test_scan_holds_every_whole_degree_and_a_fine_lattice_around_the_choice(name):
    m, hops = first_hops(name, 1)
    (start, target), = hops
    if name.startswith("examples/"):
        start, target = m.waypoints[0].position, m.waypoints[0].position + [12.0, 3.0, 0.0]
        target[2] = float(m.terrain.height(target[0], target[1]))
    c = choose_impact_angle(ChoiceContext(m), HopToChoose(start, target))
    lo, hi = m.planner.impact_angle_range
    scanned = set(c.scan_gamma.tolist())
    deg = range(math.ceil(math.degrees(lo)), math.floor(math.degrees(hi)) + 1)
    assert {math.radians(d) for d in deg} <= scanned  # the very floats a fixed γ_f uses
    assert lo in scanned and hi in scanned
    assert np.all(np.diff(c.scan_gamma) > 0)
    # the chosen angle (on the 0.01° lattice unless it is the unguided angle or an end) lies
    # within 0.04° of a 0.05° lattice point around which the drift is known at 0.01° to ±0.05°
    k = round(math.degrees(c.gamma_f) * 100)
    if math.radians(k / 100) == c.gamma_f:
        def covered(c2):
            return all(math.radians(j / 100) in scanned for j in range(c2 - 5, c2 + 6)
                       if lo <= math.radians(j / 100) <= hi)
        assert any(covered(c2) for c2 in range(k - 4, k + 5) if c2 % 5 == 0)
    fin = np.isfinite(c.scan_drift)
    assert c.predicted_drift <= np.min(c.scan_drift[fin]) + TIE_DRIFT
    # far fewer chains than an exhaustive 0.25° + 0.01° scan
    assert len(c.scan_gamma) < 0.5 * (math.degrees(hi - lo) / 0.25)


def test_fixed_angle_keeps_the_whole_degree_scan_only():
    m, ((start, target),) = first_hops("mars-points-traverse.yaml", 1)
    c = choose_impact_angle(ChoiceContext(m), HopToChoose(start, target,
                                                              fixed=math.radians(-62.5)))
    assert c.mode == "fixed" and c.gamma_f == math.radians(-62.5)
    lo, hi = m.planner.impact_angle_range
    whole = {math.radians(d) for d in range(-90, -29)} | {lo, hi}
    scanned = set(c.scan_gamma.tolist())
    ballistic = _Hop(m, start, c.aim).ballistic_angle()
    # the unguided arc's angle on the planner's lattice of angles
    assert whole <= scanned and scanned - whole <= {snap_gamma(ballistic)}
    assert abs(snap_gamma(ballistic) - ballistic) <= math.radians(0.5e-6)
    assert np.all(np.isnan(c.curve_effort)) and c.curve_drift.shape == c.curve_gamma.shape


@pytest.mark.parametrize("name", ["mars-points-traverse.yaml", "lunar-heightmap-traverse.yaml"])
def test_warm_started_candidate_curve_has_the_cold_efforts(name):
    m, ((start, target),) = first_hops(name, 1)
    c = choose_impact_angle(ChoiceContext(m), HopToChoose(start, target))
    a = m.robot.max_lateral_accel
    a_plan = None if a is None else PLAN_ACCEL_MARGIN * a
    for gf, e in zip(c.curve_gamma.tolist(), c.curve_effort.tolist(), strict=True):
        if not math.isfinite(e):
            continue
        cold = plan_hop(HopToPlan(start, c.aim, m.robot.launch_angle, c.launch_speed,
                                  m.gravity), gf,
                        PlanSettings(max_lateral_accel=a_plan, method="slsqp"))
        assert e == pytest.approx(cold.effort, rel=1e-6, abs=1e-9)
    # the chosen plan is the flown one, at the chosen angle and aim
    assert c.plan is not None and c.plan.gamma_f == c.gamma_f
    np.testing.assert_array_equal(c.plan.aim, c.aim)
    assert c.plan.effort == c.predicted_effort


def test_candidates_sets_the_effort_curve_not_the_angles_tried():
    """``planner.candidates`` (as docs/missions.md says) is the number of evenly spaced γ_f of
    the recording's effort curve: with a ballistic launch the scan, and so the choice, are the
    same for any number of candidates."""
    import dataclasses

    m, ((start, target),) = first_hops("profile-ridge-traverse.yaml", 1)
    lo, hi = m.planner.impact_angle_range
    out = []
    for k in (2, 41):
        mk = dataclasses.replace(m, planner=dataclasses.replace(m.planner, candidates=k))
        c = choose_impact_angle(ChoiceContext(mk), HopToChoose(start, target))
        np.testing.assert_array_equal(c.curve_gamma, np.linspace(lo, hi, k))
        assert np.isfinite(c.curve_effort).sum() >= k // 2
        out.append(c)
    a, b = out
    assert a.gamma_f == b.gamma_f
    np.testing.assert_array_equal(a.scan_gamma, b.scan_gamma)
    np.testing.assert_array_equal(a.scan_drift, b.scan_drift)


def test_a_site_off_the_map_leaves_the_current_aim_a_landing_site():
    """The landing-site test of a search: an aim off the terrain is none, and the aim tested
    before it still is one (and the hop is aimed there again)."""
    from hopmission.planner.decide.choose import _Sites

    m = load_mission(MISSIONS / "lunar-heightmap-traverse.yaml")
    start = np.asarray(m.waypoints[0].position, float)
    target = np.asarray(m.waypoints[1].position, float)
    hop = _Hop(m, start, target)
    sites = _Sites(hop, target, m.planner.max_landing_slope, m.robot.max_launch_speed)
    near = (float(target[0]) + 0.5, float(target[1]))
    assert sites.at(near)
    aimed = hop.aim.copy()
    assert not sites.at((1e6, 1e6))  # off the map
    assert sites.at(near)
    np.testing.assert_array_equal(hop.aim, aimed)
    assert sites.at((float(target[0]), float(target[1])))
    assert hop.aim[0] == target[0] and hop.aim[2] == target[2]
    assert sites.at(near) and hop.aim[0] == near[0]


@pytest.mark.parametrize("name, aim", [("lunar-heightmap-traverse.yaml", "compensate"),
                                       ("profile-ridge-traverse.yaml", "waypoint")])
def test_candidate_curves_are_made_when_read_and_equal_a_fresh_scan(name, aim):
    """The drift scan and candidate curve are computed on first read: the scan equals a fresh
    hop's at the chosen aim bit for bit (the same chains), and a pickled choice carries them
    computed (a worker's choice), equal to the original's and without its hop."""
    import dataclasses
    import pickle

    from hopmission.planner.decide.choose import _scan

    m, ((start, target),) = first_hops(name, 1)
    m = dataclasses.replace(m, planner=dataclasses.replace(m.planner, aim=aim,
                                                           impact_angle=math.radians(-60.0)
                                                           if aim == "waypoint" else "auto"))
    c = choose_impact_angle(ChoiceContext(m), HopToChoose(start, target))
    assert c.evidence._values is None  # nothing drawn yet: nothing computed
    copy = pickle.loads(pickle.dumps(c))
    assert c.evidence._values is not None and c.evidence._hop is None
    lo, hi = m.planner.impact_angle_range
    if c.mode == "fixed":
        lo, hi = min(lo, c.gamma_f), max(hi, c.gamma_f)
    hop = _Hop(m, start, c.aim)
    b = hop.ballistic_angle()
    gam, drift = _scan(hop, lo, hi, [] if b is None else [b], "hop")
    np.testing.assert_array_equal(c.scan_gamma, gam)
    np.testing.assert_array_equal(c.scan_drift, drift)
    assert np.isfinite(drift).sum() > 5
    for k in ("scan_gamma", "scan_drift", "curve_gamma", "curve_effort", "curve_drift"):
        np.testing.assert_array_equal(getattr(copy, k), getattr(c, k))
    assert c.curve_gamma.size == m.planner.candidates
    np.testing.assert_array_equal(c.curve_drift,
                                  [hop.drift(g, "hop") for g in c.curve_gamma.tolist()])
    if c.mode == "fixed":
        assert np.all(np.isnan(c.curve_effort))
    else:
        assert np.isfinite(c.curve_effort).sum() >= c.curve_gamma.size // 2
