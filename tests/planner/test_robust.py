"""Robust pinpointing: the quantile, the dispersed outcomes, and calibration against campaigns."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from profiles import is_long

from hopmission import load_mission, run_campaign, run_mission
from hopmission.planner.decide.choose import objective
from hopmission.planner.decide.robust import REPORT_SAMPLES, SEARCH_SAMPLES, RobustModel, quantile
from hopmission.planner.errors import MissionError
from hopmission.planner.execute.campaign import _run_campaign
from hopmission.planner.mission import Dispersions, parse_mission
from hopmission.planner.world.hops import World

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_quantile_is_numpys_for_finite_errors_and_inf_among_failures():
    rng = np.random.default_rng(1)
    e = rng.exponential(1.0, (5, 64))
    np.testing.assert_allclose(quantile(e, 0.95), np.quantile(e, 0.95, axis=-1), rtol=1e-12)
    e[0, :2] = np.inf  # 2 of 64 failures: the 0.95 quantile is still finite
    assert np.isfinite(quantile(e, 0.95)[0])
    e[1, :5] = np.inf  # 5 of 64 (7.8 %): it is among the failures
    assert quantile(e, 0.95)[1] == np.inf


def test_landing_speeds_follow_energy_from_each_start():
    d = Dispersions(launch_speed=0.2, restitution=0.05)
    start_z = np.linspace(-1.0, 1.0, REPORT_SAMPLES)
    rm = RobustModel.for_hop(d, 0.9, seed=3, hop_index=2, start_z=start_z)
    v = rm.landing_speeds(6.0, 0.5, 1.62, REPORT_SAMPLES)
    v0 = np.maximum(6.0 + 0.2 * rm.z[:, 0], 0.06)
    np.testing.assert_allclose(v * v, v0 * v0 - 2 * 1.62 * (0.5 - start_z), rtol=1e-12)
    np.testing.assert_array_equal(rm.mu_shift, 0.05 * rm.z[:, 1])
    # the same (seed, hop) gives the same draws: common random numbers, reproducible plans
    again = RobustModel.for_hop(d, 0.9, seed=3, hop_index=2, start_z=start_z)
    np.testing.assert_array_equal(again.z, rm.z)
    other = RobustModel.for_hop(d, 0.9, seed=3, hop_index=3, start_z=start_z)
    assert not np.array_equal(other.z, rm.z)


def test_objective_defaults_to_robust_only_with_dispersions():
    base = """
name: o
gravity: 1.62
terrain: {type: flat}
waypoints: [[0, 0], [20, 0]]
"""
    assert objective(parse_mission(base)) == "nominal"
    with_d = parse_mission(base + "dispersions: {restitution: 0.02}\n")
    assert objective(with_d) == "robust"
    forced = parse_mission(base + "dispersions: {restitution: 0.02}\n"
                           "planner: {objective: nominal, risk_quantile: 0.9}\n")
    assert objective(forced) == "nominal" and forced.planner.risk_quantile == 0.9


@pytest.mark.parametrize("q, msg", [(1.0, r"\(0, 1\)"), (0, r"\(0, 1\)"), ("high", "number")])
def test_risk_quantile_is_validated(q, msg):
    with pytest.raises(ValueError, match=r"planner\.risk_quantile: .*" + msg):
        parse_mission(f"""
name: o
gravity: 1.62
terrain: {{type: flat}}
planner: {{risk_quantile: {q}}}
waypoints: [[0, 0], [20, 0]]
""")


@pytest.fixture(scope="module")
def mars4():
    """The Mars traverse's first four hops (robust mode: it has dispersions), flown direct (no
    via sites: the hops of both modes pair up)."""
    m = load_mission(MISSIONS / "mars-points-traverse.yaml")
    return dataclasses.replace(m, waypoints=m.waypoints[:5],
                               planner=dataclasses.replace(m.planner, approach="direct"))


@pytest.fixture(scope="module")
def mars4_plan(mars4):
    """``mars4`` planned and flown (robust mode), once for the tests that read it (they share
    an xdist group, so that they share this plan too): treat it as read-only."""
    return run_mission(mars4)


@pytest.mark.slow
@pytest.mark.xdist_group("mars4")
def test_predicted_quantile_is_calibrated_against_a_campaign(mars4, mars4_plan):
    nominal = mars4_plan
    c = _run_campaign(mars4, 300, seed=5, workers=1, nominal=nominal)
    s = c.summary()
    for h, hs in zip(nominal.runs[0].hops, s["hops"], strict=True):
        pred = h.choice.predicted_final_error_q
        meas = hs["final_error_q"]
        assert hs["predicted_final_error_q"] == pred
        assert abs(meas - pred) <= 0.3 * pred, (h.index, meas, pred)


@pytest.mark.xdist_group("mars4")
def test_free_angle_is_at_least_as_robust_as_the_nominal_modes_angle(mars4, mars4_plan):
    """Robust mode with γ_f free is (up to sampling noise) no worse than robust mode held at
    the angle nominal mode chose, scored on the same dispersed outcomes."""
    robust = mars4_plan.runs[0].hops
    nominal_m = dataclasses.replace(
        mars4, planner=dataclasses.replace(mars4.planner, objective="nominal"))
    nominal = run_mission(nominal_m).runs[0].hops
    q_robust = [h.choice.predicted_final_error_q for h in robust]
    assert all(math.isnan(h.choice.predicted_final_error_q) for h in nominal)
    # robust mode at each hop's nominal-mode angle, from the same start samples
    from hopmission.planner.decide.choose import (
        ChoiceContext,
        HopToChoose,
        Spread,
        choose_impact_angle,
    )

    samples = None
    for h_nom, q_r in zip(nominal, q_robust, strict=True):
        m_fixed = dataclasses.replace(mars4, planner=dataclasses.replace(
            mars4.planner, objective="robust", aim="compensate"))
        c = choose_impact_angle(ChoiceContext(m_fixed), HopToChoose(
            h_nom.start, h_nom.target, fixed=h_nom.choice.gamma_f, index=h_nom.index,
            spread=Spread.of(samples)))
        samples = c.settle_samples
        assert q_r <= 1.1 * c.predicted_final_error_q + 0.05, (h_nom.index, q_r,
                                                                c.predicted_final_error_q)
    # and it still comes to rest close to the waypoint when nothing is dispersed
    assert max(h.final_error for h in robust) <= 0.3


def test_map_error_moves_the_landing_along_the_arc_onto_the_raised_plane():
    """``dispersions.terrain_height`` in the search: on a plane the dispersed landing points
    lie on the plane raised by each draw, on the landing line through the aim."""
    from hopmission.planner.world.terrain import Terrain

    t = Terrain.profile([0.0, 0.0], [[-50.0, -5.0], [100.0, 10.0]], half_width=40.0,
                        toward=[1.0, 0.0])
    d = Dispersions(terrain_height=0.4)
    rm = RobustModel.for_hop(d, 0.95, seed=1, hop_index=0, start_z=np.zeros(REPORT_SAMPLES))
    aim = np.array([20.0, 1.0, float(t.height(20.0, 1.0))])
    g = math.radians(-70.0)
    u = np.array([math.cos(g) * math.cos(0.1), math.cos(g) * math.sin(0.1), math.sin(g)])
    r, v = rm.landings(World(t, 1.62, None), aim, u, 9.0, 8.0, 50)
    eps = rm.height_shift[:50]
    assert np.std(eps) > 0.2
    n = t.normal_at(aim[0], aim[1])
    true = r[1:] + eps[:, None] * (0, 0, 1)
    np.testing.assert_allclose((true - aim) @ n, n[2] * eps, atol=1e-9)  # on the raised plane
    off = (true - aim) - np.outer((true - aim) @ u, u)
    np.testing.assert_allclose(off, 0.0, atol=1e-9)  # on the landing line
    np.testing.assert_allclose(r[1:, 2], t.height(r[1:, 0], r[1:, 1]), atol=1e-12)  # on the map
    # the speed from energy at the true landing height (no launch-speed error here)
    np.testing.assert_allclose(np.linalg.norm(v[1:], axis=1) ** 2,
                               9.0 ** 2 - 2 * 1.62 * true[:, 2], rtol=1e-12)
    assert np.linalg.norm(v[0]) == pytest.approx(8.0)


@pytest.mark.slow
def test_predicted_quantile_with_a_map_error_is_calibrated_against_a_campaign():
    """The real-DEM traverse's first three hops with only ``terrain_height`` dispersed: the
    robot meets the raised ground early or late, where the terminal guidance has bent its arc;
    the reported quantile (its outcomes flown) matches a campaign's within 30 %. Without
    approach hops (their via sites are tried in the tests of the whole traverses), which
    would take four fifths of the plan's time."""
    m = load_mission(MISSIONS / "jacksboro-dem-traverse.yaml")
    m = dataclasses.replace(m, waypoints=m.waypoints[:4],
                            dispersions=Dispersions(terrain_height=0.3),
                            planner=dataclasses.replace(m.planner, approach="off"))
    nominal = run_mission(m)
    c = _run_campaign(m, 300, seed=5, workers=1, nominal=nominal)
    for h, hs in zip(nominal.runs[0].hops, c.summary()["hops"], strict=True):
        pred, meas = h.choice.predicted_final_error_q, hs["final_error_q"]
        assert h.choice.objective == "robust" and pred > 0.1
        assert abs(meas - pred) <= 0.3 * pred, (h.index, meas, pred)


NAV_BASE = """
name: nav-robust
seed: 7
gravity: 1.62
terrain: {type: flat, z: 0.0, restitution: 0.3}
robot: {launch_angle_deg: 55}
guidance: {order: 0, time_to_go: planned}
planner: {impact_angle_deg: -65, aim: compensate, routing: off}
dispersions: {launch_speed: 0.05, restitution: 0.03}
waypoints: [[2, 0], [16, 6], [30, 14]]
"""


def _nav(imu, attitude):
    return (f"navigation:\n  imu: {{rate: 50, {imu}}}\n"
            f"  thruster: {{attitude_error_deg: {attitude}, slew_rate_deg: 180, "
            "max_accel: 5.0}\n  position_sigma: 0.0\n  launch_velocity_sigma: 0.0\n")


def test_robust_mode_samples_navigation_errors():
    """With ``navigation:`` the dispersed outcomes fly on their estimated states: perfect
    sensors predict what the truth-flown outcomes do; a noisy IMU-only robot lands off its
    aim by its navigation error, which widens the predicted quantile."""
    truth = [h.choice for h in run_mission(parse_mission(NAV_BASE)).runs[0].hops]
    perfect = [h.choice for h in run_mission(parse_mission(
        NAV_BASE + _nav("accel_noise: 0, accel_bias: 0, gyro_noise_deg: 0, gyro_bias_deg: 0",
                        0.0))).runs[0].hops]
    noisy = [h.choice for h in run_mission(parse_mission(
        NAV_BASE + _nav("accel_noise: 0.02, accel_bias: 0.03, gyro_noise_deg: 0.05, "
                        "gyro_bias_deg: 0.02", 1.0))).runs[0].hops]
    for t, p, n in zip(truth, perfect, noisy, strict=True):
        assert t.objective == p.objective == n.objective == "robust"
        assert p.predicted_final_error_q == pytest.approx(t.predicted_final_error_q, rel=0.05)
        assert n.predicted_final_error_q > 1.3 * t.predicted_final_error_q
        # the noisy robot's outcomes settle wider around the waypoint
        def spread(c):
            return np.linalg.norm(np.nanstd(c.settle_samples[:, :2], axis=0))
        assert spread(n) > 1.3 * spread(t)


def test_variants_plan_under_the_missions_dispersions():
    """A variant flies under its mission's ``dispersions:`` (robust mode by default), as the
    mission does."""
    m = parse_mission(NAV_BASE + "variants:\n  - {label: a}\n"
                      "  - {label: b, planner: {objective: nominal}}\n")
    a, b = (v.mission for v in m.variants)
    assert a.dispersions == b.dispersions == m.dispersions
    assert objective(a) == "robust" and objective(b) == "nominal"


@pytest.mark.slow
def test_robust_quantile_with_navigation_is_calibrated_against_a_navigated_campaign():
    """The navigated outcomes carry their knowledge from hop to hop (IMU only: the estimate's
    error grows), as the campaign's runs do: the reported quantile matches the measured p95
    of a 300-run navigated campaign within 30 % on every hop."""
    m = parse_mission(NAV_BASE + _nav("accel_noise: 0.02, accel_bias: 0.03, gyro_noise_deg: 0.05, "
                                      "gyro_bias_deg: 0.02", 1.0))
    c = run_campaign(m, 300, seed=5, workers=1)
    hops = c.summary()["hops"]
    assert hops[1]["predicted_final_error_q"] > 1.5 * hops[0]["predicted_final_error_q"]
    for h in hops:
        pred, meas = h["predicted_final_error_q"], h["final_error_q"]
        assert abs(meas - pred) <= 0.3 * pred, (h["index"], meas, pred)



@pytest.mark.slow
def test_an_unbounded_predicted_quantile_is_null_in_the_summary_not_infinity(tmp_path):
    # found by the long fuzz profile: dispersed starts 100 m off a 160 x 200 m DEM site (the
    # first hop's) leave more than 5 % of the outcomes without a valid landing, the quantile is
    # unbounded, and the JSON summary must stay finite
    import contextlib
    import io
    import json

    from hopmission.planner.io.cli import main

    root = Path(__file__).resolve().parents[2] / "missions"
    text = (root / "jacksboro-dem-traverse.yaml").read_text()
    text = text.replace("start_position: 0.05", "start_position: 100")
    text = text.replace("  - [94, 124]\n", "").split("  - {at: [105, 95]")[0]  # two hops
    p = tmp_path / "edge.yaml"
    p.write_text(text.replace("file: data/", f"file: {root}/data/"))
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["plan", str(p), "--json", "--no-record"]) == 0

    def refuse(name):
        raise ValueError(f"{name} in the JSON")

    hops = json.loads(buf.getvalue(), parse_constant=refuse)["hops"]
    assert hops[0]["objective"] == "robust" and hops[0]["predicted_final_error_q"] is None
    assert hops[0]["predicted_final_error"] is not None


def _by_waypoint(summary):
    """The hops of a campaign summary that land on a waypoint (not on a via site)."""
    return [h for h in summary["hops"] if not h["intermediate"]]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mars-points-traverse", "jacksboro-dem-traverse"])
def test_robust_mode_narrows_every_wide_waypoint_and_predicts_its_quantile(name, planned):
    """Campaigns of the same seed in both modes: every waypoint whose nominal-mode p95 final
    error exceeds 1 m is reached with at most 0.6 of it in robust mode (through a via site
    where the mission's ``planner.approach: auto`` finds one); robust mode's predicted p95 is
    within 30 % of the measured one on every hop that lands on a waypoint, and on a via hop
    (whose settle points can have a far mode of a few per cent, putting the p95 in the gap
    between the modes) the share of runs beyond the predicted p95 is within 1-10 %."""
    runs = 1000 if is_long() else 200  # the long profile: bench_robust's count
    path = MISSIONS / f"{name}.yaml"
    m = load_mission(path)
    assert m.planner.approach == "auto"
    nominal = dataclasses.replace(m, planner=dataclasses.replace(m.planner,
                                                                 objective="nominal"))
    s_nom = run_campaign(nominal, runs, seed=11, workers=1).summary()
    c = _run_campaign(m, runs, seed=11, workers=1, nominal=planned(path))  # its robust plan
    s_rob = c.summary()
    wide = 0
    for hn, hr in zip(_by_waypoint(s_nom), _by_waypoint(s_rob), strict=True):
        assert hn["waypoint"] == hr["waypoint"]
        if hn["final_error_q"] > 1.0:
            wide += 1
            assert hr["final_error_q"] <= 0.6 * hn["final_error_q"], (hr["waypoint"], hn, hr)
        pred, meas = hr["predicted_final_error_q"], hr["final_error_q"]
        assert abs(meas - pred) <= 0.3 * pred, (hr["index"], meas, pred)
    assert wide >= 3  # the criterion is exercised, not vacuous
    assert s_rob["completed_rate"] == 1.0  # no approach leaves a run short of its waypoint
    vias = [h for h in s_rob["hops"] if h["intermediate"]]
    assert vias
    for h in vias:
        beyond = np.mean(~(c.table.data["final_error"][:, h["index"]]
                           <= h["predicted_final_error_q"]))
        assert 0.01 <= beyond <= 0.10, (h["index"], beyond)


@pytest.mark.parametrize("aim, ok", [("waypoint", False), ("compensate", True)])
def test_the_robust_objective_needs_the_pinpoint_search(aim, ok):
    """``objective: robust`` with ``aim: waypoint`` would be flown nominal without a word:
    it is refused, naming the field and its line."""
    text = ("name: r\ngravity: 1.62\nterrain: {type: flat}\nplanner:\n  objective: robust\n"
            f"  aim: {aim}\nwaypoints: [[0, 0], [20, 0]]\n")
    if ok:
        assert parse_mission(text).planner.objective == "robust"
    else:
        with pytest.raises(MissionError, match=r":5: planner\.objective: robust needs "
                                               r"planner\.aim: compensate"):
            parse_mission(text)


@pytest.mark.slow
@pytest.mark.xdist_group("mars4")
def test_the_robust_search_from_its_seeds_is_as_good_as_from_three_times_as_many(mars4, mars4_plan,
                                                                                monkeypatch):
    """The robust search refines ROBUST_SEEDS distinct seeds; refining three times as many
    finds no pair predicted better by more than the tie band, hop after hop."""
    from hopmission.planner.decide import choose
    from hopmission.planner.decide.pinpoint import TIE_FINAL
    from hopmission.planner.resolution import error_key

    hops = mars4_plan.runs[0].hops
    samples = None
    for h in hops[:3]:
        hop = choose.HopToChoose(h.start, h.target, index=h.index,
                                 spread=choose.Spread.of(samples))
        c = choose.choose_impact_angle(choose.ChoiceContext(mars4), hop)
        with monkeypatch.context() as mp:
            mp.setattr(choose, "ROBUST_SEEDS", 3 * choose.ROBUST_SEEDS)
            wide = choose.choose_impact_angle(choose.ChoiceContext(mars4), hop)
        assert error_key(c.predicted_final_error_q) <= error_key(
            wide.predicted_final_error_q) + error_key(TIE_FINAL), (h.index,)
        samples = c.settle_samples


def test_robust_outcomes_draw_their_touchdown_tilts_about_the_hops_axes():
    """``dispersions.touchdown_tilt_deg`` turns each robust outcome's attitude at touchdown
    about the hop's horizontal along- and cross-track axes by σ × its own two draws, from a
    stream of their own (every other draw is as without it), by the campaign's formula."""
    from types import SimpleNamespace

    from hopmission.planner.execute import campaign as pc
    from hopmission.planner.world.hops import TILT_STREAM

    base = Dispersions(launch_speed=0.2, restitution=0.05, friction=0.1, terrain_height=0.3)
    sigma = math.radians(3.0)
    plain = RobustModel.for_hop(base, 0.9, seed=3, hop_index=2, start_z=0.0)
    tilted = RobustModel.for_hop(dataclasses.replace(base, touchdown_tilt=sigma), 0.9, seed=3,
                                 hop_index=2, start_z=0.0)
    assert plain.tilt_z is None and plain.tilts(0.7, REPORT_SAMPLES) is None  # zero σ: none
    for f in ("z", "mu_shift", "friction_shift", "height_shift", "launch_errors"):
        np.testing.assert_array_equal(getattr(tilted, f), getattr(plain, f), err_msg=f)
    want = np.random.default_rng(np.random.SeedSequence([3, 7919, 2, TILT_STREAM]))
    np.testing.assert_array_equal(tilted.tilt_z, want.standard_normal((REPORT_SAMPLES, 2)))
    psi = 0.7
    t = tilted.tilts(psi, REPORT_SAMPLES)
    assert t.shape == (REPORT_SAMPLES, 3) and np.all(t[:, 2] == 0.0)  # horizontal axes
    along = t @ (math.cos(psi), math.sin(psi), 0.0)
    across = t @ (-math.sin(psi), math.cos(psi), 0.0)
    np.testing.assert_allclose(along, sigma * tilted.tilt_z[:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(across, sigma * tilted.tilt_z[:, 1], rtol=1e-12, atol=1e-15)
    # σ about each axis: the rms within sampling error of 400 draws (about 3.5 %)
    assert np.sqrt(np.mean(along ** 2)) == pytest.approx(sigma, rel=0.12)
    assert np.sqrt(np.mean(across ** 2)) == pytest.approx(sigma, rel=0.12)
    assert abs(np.corrcoef(along, across)[0, 1]) < 0.15
    # one pair per heading: each about its own axes, the hop at 90° turned by 90°
    pairs = tilted.tilts([0.0, math.pi / 2], SEARCH_SAMPLES)
    assert pairs.shape == (2, SEARCH_SAMPLES, 3)
    np.testing.assert_allclose(pairs[1, :, 0], -pairs[0, :, 1], atol=1e-15)
    np.testing.assert_allclose(pairs[1, :, 1], pairs[0, :, 0], atol=1e-15)
    # the campaign's tilt of the same draws, on MuJoCo without navigation
    kit = SimpleNamespace(bounce=SimpleNamespace(model="mujoco"), navigation=None,
                          dispersions=SimpleNamespace(touchdown_tilt=sigma))
    z = np.zeros((REPORT_SAMPLES, 8))
    z[:, 6:8] = tilted.tilt_z
    np.testing.assert_array_equal(pc._tilts(kit, psi, z, None), t)


TILTED_BOX = """\
hopmission: 1
name: tilted-box
gravity: 4.9
terrain: {{type: flat, restitution: 0.6}}
robot: {{launch_angle_deg: 50, shape: box, radius: 0.1}}
bounce: {{model: mujoco, friction: 0.5, max_bounces: 12}}
planner: {{aim: compensate}}
waypoints:
  - [0, 0]
  - {{at: [12, 0], impact_angle_deg: -90}}
dispersions: {{launch_speed: 0.05, touchdown_tilt_deg: {tilt}}}
"""


def _box_objectives(tilt, extra=""):
    """``(mission, hop, objectives)`` of the box's one hop toward (12, 0), aimed there."""
    from hopmission.planner.decide import choose

    m = parse_mission(TILTED_BOX.format(tilt=tilt) + extra)
    start, target = np.zeros(3), np.array([12.0, 0.0, 0.0])
    hop = choose._Hop(m, start, target)
    sites = choose._Sites(hop, target, m.planner.max_landing_slope, m.robot.max_launch_speed)
    obj = choose._Objectives(sites, "hop", choose._robust_model(m, start, None, 1))
    assert sites.at((12.0, 0.0))
    return m, hop, obj


def test_the_robust_objective_of_a_box_on_mujoco_lands_it_tilted(monkeypatch):
    """Each dispersed outcome of the search reaches MuJoCo with its own tilt: a box landing
    vertically face-first stays about where it lands (σ = 0: every tilt zero, the quantile under
    half a metre), tilted by σ 4° it tumbles metres away, and the quantile says so; zero draws
    through the tilted path give the untilted objective. Four outcomes, not 64."""
    pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed")
    from hopmission.planner.decide import choose

    monkeypatch.setattr(choose, "SEARCH_SAMPLES", 4)
    seen = []
    real = choose.settle_many

    def spy(terrain, touchdown, *a, **k):
        seen.append(touchdown.tilt)
        return real(terrain, touchdown, *a, **k)

    monkeypatch.setattr(choose, "settle_many", spy)
    pair = [((12.0, 0.0), -math.pi / 2)]
    _, _, flat = _box_objectives(0)
    (q0, _), = flat.quantiles(pair)
    # σ = 0: the outcomes land face-first (zero tilts: a box on MuJoCo sees its attitude)
    assert seen[0] is None and seen[1].shape == (4, 3) and not np.any(seen[1]) and q0 < 0.5
    _, hop, obj = _box_objectives(4)
    (q4, _), = obj.quantiles(pair)
    assert seen[2] is None  # the nominal outcome lands face-first
    np.testing.assert_array_equal(seen[3], obj.robust.tilts(hop.heading, 4))
    assert np.all(np.linalg.norm(seen[3], axis=1) > 0.0) and q4 > max(1.5, 3.0 * q0)
    obj.robust = dataclasses.replace(obj.robust, tilt_z=np.zeros_like(obj.robust.tilt_z))
    (qz, _), = obj.quantiles(pair)
    assert qz == pytest.approx(q0, abs=1e-9)


@pytest.mark.parametrize("tilt", [4, 0])
def test_flown_robust_outcomes_land_tilted_and_turned_by_their_attitude_knowledge_error(
        monkeypatch, tilt):
    """The flown outcomes (a navigated hop's report and pilot) settle with the drawn tilt
    plus each one's attitude knowledge error at contact, as a campaign run does; the pilot's
    errors turn the search's outcomes too; without a tilt dispersion the error alone turns
    them. Four outcomes."""
    pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed")
    from hopmission.planner.decide import choose
    from hopmission.planner.world import hops

    seen = []
    real = hops.settle_many

    def spy(terrain, touchdown, *a, **k):
        seen.append(np.asarray(touchdown.tilt, float))
        return real(terrain, touchdown, *a, **k)

    monkeypatch.setattr(hops, "settle_many", spy)
    m, hop, obj = _box_objectives(tilt, _nav("accel_noise: 0.02, accel_bias: 0.03, "
                                          "gyro_noise_deg: 0.05, gyro_bias_deg: 0.02", 1.0))
    ask = choose.HopToChoose(np.zeros(3), np.array([12.0, 0.0, 0.0]), index=1)
    flown = choose._flown_outcomes(hop, ask, -math.pi / 2, obj.robust, m.navigation, n=4)
    att = flown.attitude_error
    assert np.all(np.isfinite(flown.settle)) and np.all(np.isfinite(att))
    assert np.all(np.linalg.norm(att, axis=1) > 1e-3)  # a degree's attitude knowledge error
    drawn = obj.robust.tilts(hop.heading, 4)
    assert np.any(drawn) == (tilt > 0)
    np.testing.assert_allclose(seen[-1], drawn + att, rtol=1e-12, atol=1e-15)
    # the pilot's errors (zero where it did not land) go to the search's outcomes
    pad = dataclasses.replace(flown, **{f: np.concatenate([getattr(flown, f),
                                                            np.full((SEARCH_SAMPLES - 4, 3),
                                                                    np.nan)])
                                        for f in ("landing", "landing_velocity", "settle",
                                                  "attitude_error")})
    nav = obj.robust.with_navigation(pad, hop.state.xyz, -math.pi / 2, hop.heading, hop.speed,
                                     hop.g)
    np.testing.assert_array_equal(nav.nav_tilt[:4], att)
    assert np.all(nav.nav_tilt[4:] == 0.0)
    np.testing.assert_allclose(nav.tilts(hop.heading, SEARCH_SAMPLES)[:4], drawn + att,
                               rtol=1e-12, atol=1e-15)
