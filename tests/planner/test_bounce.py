"""Bounce models and the settle chain (section 2.1; section 5 cases 1, 3, 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from hopmission.guidance.launch import ballistic_launch_speed
from hopmission.planner.errors import InfeasibleHop, MissionError, TerrainExit
from hopmission.planner.world.bounce import (
    MODELS,
    Bounces,
    BounceSettings,
    LandingState,
    bounce_velocity,
    impact_velocity,
    settle,
    settle_many,
)
from hopmission.planner.world.terrain import Terrain

G = 0.5 * 9.8  # section 5: g = eff * g_e, eff = 0.5
MU = 0.6
START = np.array([30.0, 20.0, 0.0])
TARGET_FLAT = np.array([50.0, 50.0, 0.0])
TARGET_SLOPE = np.array([50.0, 50.0, 3.0])
D = math.hypot(20.0, 30.0)  # horizontal hop length
E_HOP = np.array([20.0, 30.0]) / D  # hop direction


def slope_terrain(beta_deg, past=20.0):
    """Section 5.3/5.4 landing site: flat run-up, an incline through the target, flat top.

    The incline rises at ``β`` from its foot (z = 0) through the target (50, 50, 3) and goes on
    ``past`` metres (horizontally) beyond it; the section starts 60 m behind the start.
    """
    tb = math.tan(math.radians(beta_deg))
    foot = D - 3.0 / tb
    top = 3.0 + past * tb
    return Terrain.profile(START[:2], [[-60.0, 0.0], [foot, 0.0], [D + past, top],
                                       [D + past + 80.0, top]],
                           toward=TARGET_FLAT[:2], half_width=80.0, restitution=MU)


def landing(target, gamma_i_deg, gamma_f_deg):
    return target, impact_velocity(START, target, math.radians(gamma_i_deg),
                                   math.radians(gamma_f_deg), G)


def along(vec):
    """Component along the hop direction (m or m/s)."""
    return float(np.dot(vec[:2], E_HOP))


def angle_in_hop_plane(v):
    """Bounce angle measured counter-clockwise from the forward horizontal (deg)."""
    return math.degrees(math.atan2(v[2], along(v)))


def check_chain(terrain, b: Bounces, g, stop=1.0):
    """Invariants every chain must satisfy (the exactness criteria)."""
    K = len(b.impacts)
    assert b.patches.shape == (K,) and b.v_in.shape == b.v_out.shape == (K, 3)
    assert len(b.arcs) == b.bounces == K - 1 and b.times[0] == 0.0
    assert np.all(np.diff(b.times) >= 0)
    mu = terrain.restitution[b.patches]
    speed_in = np.linalg.norm(b.v_in, axis=1)
    speed_out = np.linalg.norm(b.v_out, axis=1)
    # each impact leaves speed = mu x incoming
    np.testing.assert_allclose(speed_out, mu * speed_in, rtol=1e-13)
    # impact points on the terrain within 1e-9 m, on their patch's plane
    h = terrain.height(b.impacts[:, 0], b.impacts[:, 1])
    assert np.max(np.abs(h - b.impacts[:, 2])) < 1e-9
    pz = terrain.plane_heights(b.patches, b.impacts[:, 0], b.impacts[:, 1])
    assert np.max(np.abs(pz - b.impacts[:, 2])) < 1e-9
    # each arc conserves energy to 1e-9 relative; its ends are the impacts
    for k, arc in enumerate(b.arcs):
        e0 = 0.5 * b.v_out[k] @ b.v_out[k] + g * b.impacts[k, 2]
        e1 = 0.5 * b.v_in[k + 1] @ b.v_in[k + 1] + g * b.impacts[k + 1, 2]
        scale = 0.5 * b.v_out[k] @ b.v_out[k] + g * (abs(b.impacts[k, 2])
                                                     + abs(b.impacts[k + 1, 2]) + 1.0)
        assert abs(e1 - e0) <= 1e-9 * scale
        np.testing.assert_allclose(arc[0], b.impacts[k], atol=1e-12)
        np.testing.assert_allclose(arc[-1], b.impacts[k + 1], atol=1e-12)
        dt = b.times[k + 1] - b.times[k]
        np.testing.assert_allclose(b.v_in[k + 1], b.v_out[k] + [0, 0, -g * dt], atol=1e-12)
        # the drawn arc stays on or above the terrain
        ha = terrain.height(arc[:, 0], arc[:, 1])
        assert np.all(arc[:, 2] >= ha - 1e-9)
    # stop rule: flights only from impacts leaving >= stop; settles at the first slower one
    assert np.all(speed_out[:-1] >= stop)
    if b.settled:
        assert speed_out[-1] < stop
    np.testing.assert_array_equal(b.settle, b.impacts[-1])
    np.testing.assert_allclose(b.drift, b.impacts[-1] - b.impacts[0])
    assert b.drift_horizontal == pytest.approx(math.hypot(*b.drift[:2]))


# ----------------------------------------------------------------------------- one impact


@settings(max_examples=300, deadline=None)
@given(v=st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 10)),
       n=st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(0.2, 2)),
       mu=st.floats(0.05, 1.0), model=st.sampled_from(["specular", "seed"]))
def test_bounce_speed_is_mu_times_incoming_and_leaves_the_patch(v, n, mu, model):
    v = np.array(v)
    n = np.array(n)
    n_hat = n / np.linalg.norm(n)
    assume(np.linalg.norm(v) > 1e-3 and v @ n_hat < -1e-6 * np.linalg.norm(v))  # into the patch
    out = bounce_velocity(v, n, mu, model)
    assert np.linalg.norm(out) == pytest.approx(mu * np.linalg.norm(v), rel=1e-13)
    # the bounce leaves the patch (moves away from its plane), including impacts on a rising
    # patch while still climbing (v_z >= 0), which the seed rule reflects specularly
    assert out @ n_hat > -1e-12 * np.linalg.norm(v)
    specular = mu * (v - 2 * (v @ n_hat) * n_hat)
    if model == "specular" or v[2] >= 0:
        np.testing.assert_allclose(out, specular, atol=1e-12 * np.linalg.norm(v))
    # the scalar fast path used by settle() agrees with the vectorized rule
    fast = MODELS[model].one(tuple(v.tolist()), tuple(n_hat.tolist()), mu, None)
    np.testing.assert_allclose(fast, out, atol=1e-12 * np.linalg.norm(v))


@settings(max_examples=200, deadline=None)
@given(v=st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, -0.01)),
       mu=st.floats(0.05, 1.0))
def test_specular_equals_seed_on_level_ground(v, mu):
    v = np.array(v)
    a = bounce_velocity(v, [0, 0, 1], mu, "specular")
    b = bounce_velocity(v, [0, 0, 1], mu, "seed")
    np.testing.assert_allclose(a, b, atol=1e-12 * np.linalg.norm(v))
    np.testing.assert_allclose(a, mu * v * [1, 1, -1], atol=1e-12 * np.linalg.norm(v))


def test_seed_adds_the_slope_to_the_mirrored_angle():
    psi = 0.7
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    side = np.array([-math.sin(psi), math.cos(psi), 0.0])
    for beta_deg in (-25.0, 0.0, 5.0, 15.0, 25.0):
        beta = math.radians(beta_deg)
        n = -math.sin(beta) * d + math.cos(beta) * np.array([0, 0, 1.0])  # rises along d
        for gamma_deg in (-90.0 + 1e-3, -70.0, -50.0, -30.0, -10.0):
            if gamma_deg >= beta_deg:
                continue  # would not reach a patch rising faster than it descends
            g_in = math.radians(gamma_deg)
            v = 10.0 * (math.cos(g_in) * d + math.sin(g_in) * np.array([0, 0, 1.0]))
            out = bounce_velocity(v, n, 0.5, "seed")
            assert abs(out @ side) < 1e-12  # stays in the hop plane
            g_out = math.degrees(math.atan2(out[2], out @ d))
            assert g_out == pytest.approx(-gamma_deg + beta_deg, abs=1e-9)
            spec = bounce_velocity(v, n, 0.5, "specular")
            assert math.degrees(math.atan2(spec[2], spec @ d)) == pytest.approx(
                2 * beta_deg - gamma_deg, abs=1e-9)


def test_seed_angle_beyond_90_reverses_the_heading():
    beta = math.radians(15.0)
    n = np.array([-math.sin(beta), 0.0, math.cos(beta)])  # rises along +x
    g_in = math.radians(-85.0)
    out = bounce_velocity([math.cos(g_in), 0.0, math.sin(g_in)], n, 1.0, "seed")
    assert out[0] < 0  # 85° + 15° = 100°: goes back
    assert math.degrees(math.atan2(out[2], out[0])) == pytest.approx(100.0, abs=1e-9)


def test_seed_vertical_impact_uses_heading_or_fall_line():
    beta = math.radians(20.0)
    psi = 1.1
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    n = -math.sin(beta) * d + math.cos(beta) * np.array([0, 0, 1.0])
    v = np.array([0.0, 0.0, -8.0])
    # the hop heading uphill or downhill along the fall line gives the same bounce:
    up = bounce_velocity(v, n, 0.6, "seed", heading=psi)
    down = bounce_velocity(v, n, 0.6, "seed", heading=psi + math.pi)
    fall = bounce_velocity(v, n, 0.6, "seed")
    np.testing.assert_allclose(up, down, atol=1e-12)
    np.testing.assert_allclose(up, fall, atol=1e-12)
    # 90° + 20° from the uphill direction: downhill, 20° off the vertical
    assert up @ d < 0 and math.degrees(math.atan2(up[2], -(up @ d))) == pytest.approx(70.0)
    # across the fall line the slope along the heading is zero: straight up
    across = bounce_velocity(v, n, 0.6, "seed", heading=psi + math.pi / 2)
    np.testing.assert_allclose(across, [0, 0, 4.8], atol=1e-12)
    # level ground, no heading: straight up
    np.testing.assert_allclose(bounce_velocity(v, [0, 0, 1], 0.6, "seed"), [0, 0, 4.8],
                               atol=1e-12)


def test_specular_leaves_the_hop_plane_on_a_sideways_tilt():
    n = np.array([0.0, -math.sin(0.3), math.cos(0.3)])  # tilted toward -y
    v = np.array([5.0, 0.0, -5.0])
    spec = bounce_velocity(v, n, 0.8, "specular")
    seed = bounce_velocity(v, n, 0.8, "seed")
    assert spec[1] < -0.1
    assert seed[1] == 0.0 and seed[0] > 0  # the seed rule keeps the heading
    np.testing.assert_allclose(seed, 0.8 * v * [1, 1, -1], atol=1e-12)  # β = 0 along x


def test_bounce_velocity_is_vectorized():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(4, 5, 3))
    v[..., 2] = -np.abs(v[..., 2]) - 0.1
    n = np.array([0.1, -0.2, 1.0])
    mu = rng.uniform(0.1, 1.0, (4, 5))
    for model in ("specular", "seed"):
        out = bounce_velocity(v, n, mu, model)
        assert out.shape == (4, 5, 3)
        for idx in np.ndindex(4, 5):
            np.testing.assert_allclose(out[idx], bounce_velocity(v[idx], n, mu[idx], model),
                                       atol=1e-14)
    with pytest.raises(MissionError, match=r"^bounce\.model: unknown model 'elastic'"):
        bounce_velocity(v, n, 0.5, "elastic")
    with pytest.raises(ValueError, match="mu"):
        bounce_velocity(v, n, 1.5)


# ----------------------------------------------------------------------------- settle chain


def test_flat_chain_closed_form_and_models_agree():
    t = Terrain.flat(restitution=MU)
    r, v = landing(TARGET_FLAT, 50.0, -60.0)
    a = settle(t, LandingState(r, v), G, BounceSettings("specular"))
    b = settle(t, LandingState(r, v), G, BounceSettings("seed"))
    check_chain(t, a, G)
    np.testing.assert_allclose(a.impacts, b.impacts, atol=1e-12)
    np.testing.assert_allclose(a.times, b.times, atol=1e-12)
    # flat ground: flight k starts at speed mu^k V with the landing angle; range V'^2 sin 2γ / g
    V = np.linalg.norm(v)
    k = np.arange(1, a.bounces + 1)
    ranges = (MU**k * V) ** 2 * math.sin(2 * math.radians(60.0)) / G
    assert a.drift_horizontal == pytest.approx(ranges.sum(), rel=1e-12)
    assert a.bounces == int(np.sum(MU**k * V >= 1.0)) == 5
    np.testing.assert_allclose(a.drift[:2] / a.drift_horizontal, E_HOP, atol=1e-12)
    assert a.settled and a.model == "specular" and b.model == "seed"
    with pytest.raises(ValueError):  # results are read-only
        a.impacts[0, 0] = 1.0


def test_models_agree_on_a_level_heightmap():
    t = Terrain.heightmap(np.full((40, 50), 2.0), cell_size=2.0, origin=(20.0, 10.0))
    r = np.array([50.0, 50.0, 2.0])
    v = impact_velocity(START, [50, 50, 0], math.radians(50), math.radians(-40), G)
    a = settle(t, LandingState(r, v), G, BounceSettings("specular"))
    b = settle(t, LandingState(r, v), G, BounceSettings("seed"))
    check_chain(t, a, G)
    np.testing.assert_allclose(a.impacts, b.impacts, atol=1e-10)
    np.testing.assert_allclose(a.v_out, b.v_out, atol=1e-10)


def test_stop_speed_and_max_bounces():
    t = Terrain.flat(restitution=0.5)
    v = np.array([3.0, 0.0, -9.0])
    b = settle(t, LandingState([0, 0, 0], v), G, BounceSettings(stop_speed=0.0, max_bounces=7))
    assert b.bounces == 7 and not b.settled and len(b.impacts) == 8
    check_chain(t, b, G, stop=0.0)
    s = settle(t, LandingState([0, 0, 0], v), G, BounceSettings(stop_speed=100.0))
    assert s.bounces == 0 and s.settled and s.drift_horizontal == 0.0
    np.testing.assert_allclose(s.v_out[0], 0.5 * v * [1, 1, -1])
    z = settle(t, LandingState([0, 0, 0], v), G, BounceSettings(max_bounces=0))
    assert z.bounces == 0 and not z.settled
    # threshold: an impact leaving exactly stop_speed still flies
    speed = np.linalg.norm(v)
    e = settle(t, LandingState([0, 0, 0], v), G, BounceSettings(stop_speed=0.5 * speed))
    assert e.bounces == 1 and e.settled


def test_chain_that_leaves_the_terrain_names_the_hop():
    t = Terrain.heightmap(np.zeros((11, 11)), cell_size=1.0)
    with pytest.raises(TerrainExit, match=r"^hop 3: bounce 1 leaves the terrain at "
                                          r"x=10\.000, y=5\.000$"):
        settle(t, LandingState([5.0, 5.0, 0.0], [10.0, 0.0, -10.0]), G, label="hop 3")
    # flights of 1.84 m, 0.66 m, ... from x = 7: the second one crosses x = 10
    with pytest.raises(TerrainExit, match=r"^hop 0: bounce 2 leaves the terrain at x=10\.000"):
        settle(t, LandingState([8.0, 5.0, 0.0], [2.5, 0.0, -5.0]), G, label="hop 0")
    with pytest.raises(TerrainExit, match=r"^h: the landing point x=12\.000, y=5\.000 is outside"):
        settle(t, LandingState([12.0, 5.0, 0.0], [1.0, 0.0, -1.0]), G, label="h")
    assert issubclass(TerrainExit, InfeasibleHop) and issubclass(TerrainExit, ValueError)


def test_settle_rejects_bad_input():
    t = Terrain.flat()
    with pytest.raises(MissionError, match=r"^bounce\.model"):
        settle(t, LandingState([0, 0, 0], [1, 0, -1]), G, BounceSettings("plastic"))
    with pytest.raises(MissionError, match=r"^bounce\.stop_speed"):
        settle(t, LandingState([0, 0, 0], [1, 0, -1]), G, BounceSettings(stop_speed=-1))
    with pytest.raises(MissionError, match=r"^bounce\.max_bounces"):
        settle(t, LandingState([0, 0, 0], [1, 0, -1]), G, BounceSettings(max_bounces=-2))
    with pytest.raises(MissionError, match=r"^bounce\.max_bounces"):
        settle(t, LandingState([0, 0, 0], [1, 0, -1]), G, BounceSettings(max_bounces=2.5))
    with pytest.raises(ValueError, match=r"^hop: r_land is \+0\.5 m from the terrain"):
        settle(t, LandingState([0, 0, 0.5], [1, 0, -1]), G)
    with pytest.raises(ValueError, match=r"^hop: v_land does not point into the terrain"):
        settle(t, LandingState([0, 0, 0], [1, 0, 1]), G)
    with pytest.raises(ValueError, match=r"^g:"):
        settle(t, LandingState([0, 0, 0], [1, 0, -1]), -1.0)
    # a body's attitude and spin are MuJoCo's: the point chains refuse them
    for model in ("specular", "seed", "impulse"):
        with pytest.raises(ValueError, match=r"^attitude, spin, tilt: the '\w+' chain starts"):
            settle(t, LandingState([0, 0, 0], [1, 0, -1], spin=[0, 1, 0]), G, BounceSettings(model))
        with pytest.raises(ValueError, match=r"^attitude, spin, tilt:"):
            settle_many(t, LandingState([[0, 0, 0]], [[1, 0, -1]], attitude=[[1, 0, 0, 0]]), G,
                        BounceSettings(model))
        with pytest.raises(ValueError, match=r"^attitude, spin, tilt:"):
            settle_many(t, LandingState([[0, 0, 0]], [[1, 0, -1]], tilt=[[0.1, 0, 0]]), G,
                        BounceSettings(model))


def test_concave_corner_strikes_the_neighbour_patch():
    # a V-shaped valley along y with 40° walls; a vertical drop exactly onto the valley floor
    # reflects off one wall at 10° elevation straight into the other (rising at 40°)
    x = np.array([-10.0, 0.0, 10.0])
    z = np.tile(np.abs(x) * math.tan(math.radians(40.0)), (5, 1))
    t = Terrain.heightmap(z, cell_size=(10.0, 5.0), origin=(-10.0, -10.0))
    b = settle(t, LandingState([0.0, 0.0, 0.0], [0.0, 0.0, -9.0]), G,
               BounceSettings(stop_speed=2.0))
    check_chain(t, b, G, stop=2.0)
    assert b.times[1] == 0.0 and b.patches[0] != b.patches[1]
    n0, n1 = t.normals[b.patches[0]], t.normals[b.patches[1]]
    assert n0[0] * n1[0] < 0  # the two opposite walls
    # the second reflection sends the robot up out of the valley, above both walls
    assert b.v_out[1] @ n0 > 0 and b.v_out[1] @ n1 > 0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), model=st.sampled_from(["specular", "seed"]),
       kind=st.sampled_from(["heightmap", "points"]),
       gamma_f=st.floats(-89.0, -20.0), psi=st.floats(-math.pi, math.pi),
       speed=st.floats(2.0, 12.0))
def test_chain_invariants_on_random_terrain(seed, model, kind, gamma_f, psi, speed):
    rng = np.random.default_rng(seed)
    if kind == "heightmap":
        t = Terrain.heightmap(rng.normal(0.0, 0.4, (60, 60)), cell_size=1.0,
                              origin=(-30.0, -30.0), restitution=rng.uniform(0.3, 0.8, (60, 60)))
    else:
        xy = np.c_[np.repeat(np.arange(-30.0, 31.0, 2.0), 31), np.tile(np.arange(-30.0, 31.0, 2.0),
                                                                       31)]
        xy += rng.uniform(-0.6, 0.6, xy.shape)
        t = Terrain.points(np.c_[xy, rng.normal(0.0, 0.4, len(xy))],
                           restitution=rng.uniform(0.3, 0.8, len(xy)))
    r = np.array([0.3, -0.2, 0.0])
    r[2] = float(t.height(r[0], r[1]))
    g = math.radians(gamma_f)
    v = speed * np.array([math.cos(g) * math.cos(psi), math.cos(g) * math.sin(psi), math.sin(g)])
    n = t.normal_at(r[0], r[1])
    assume(v @ n < 0)
    try:
        b = settle(t, LandingState(r, v), G, BounceSettings(model))
    except TerrainExit:
        event("left the terrain")
        return
    event(f"{b.bounces} bounces")
    check_chain(t, b, G)


# ----------------------------------------------------------------------------- paper, section 5


def test_impact_velocity_from_energy():
    v = impact_velocity(START, TARGET_SLOPE, math.radians(70), math.radians(-60), G)
    V0 = ballistic_launch_speed(START, TARGET_SLOPE, math.radians(70), G)
    assert np.linalg.norm(v) ** 2 == pytest.approx(V0**2 - 2 * G * 3.0, rel=1e-14)
    assert angle_in_hop_plane(v) == pytest.approx(-60.0)
    np.testing.assert_allclose(v[:2] / np.linalg.norm(v[:2]), E_HOP, atol=1e-12)
    with pytest.raises(InfeasibleHop, match="cannot climb"):
        impact_velocity(START, TARGET_SLOPE, 0.5, -0.5, G, launch_speed=2.0)


@pytest.mark.parametrize("model", ["specular", "seed"])
def test_case1_flat_vertical_landing_settles_in_place_and_complementary_angles_drift_equally(
        model):
    t = Terrain.flat(restitution=MU)
    out = {}
    for gf in (-90.0, -60.0, -30.0):
        r, v = landing(TARGET_FLAT, 50.0, gf)
        b = settle(t, LandingState(r, v), G, BounceSettings(model))
        check_chain(t, b, G)
        out[gf] = b
    assert out[-90.0].drift_horizontal < 1e-12  # the paper: "settled almost at the landing point"
    # physics of the model: on level ground every flight keeps |γ|, so its range
    # V'^2 sin(2γ)/g is the same for γ and 90° - γ: -60° and -30° drift exactly alike
    assert out[-60.0].drift_horizontal == pytest.approx(17.727, abs=1e-3)
    assert out[-30.0].drift_horizontal == pytest.approx(out[-60.0].drift_horizontal, rel=1e-12)
    assert out[-60.0].bounces == out[-30.0].bounces == out[-90.0].bounces == 5
    # ... but the -60° chain flies higher and longer
    assert out[-60.0].times[-1] > 1.7 * out[-30.0].times[-1]


CASE3 = {  # β (deg): (model, bounces, horizontal drift (m), direction along the hop)
    "seed": {5: (4, 18.994, +1), 15: (6, 6.823, +1), 25: (6, 10.564, -1)},
    "specular": {5: (5, 13.605, +1), 15: (6, 14.686, -1), 25: (5, 20.753, -1)},
}


@pytest.mark.parametrize("model", ["specular", "seed"])
@pytest.mark.parametrize("beta", [5, 15, 25])
def test_case3_slopes(model, beta):
    t = slope_terrain(beta)
    r, v = landing(TARGET_SLOPE, 70.0, -60.0)
    assert int(t.patch_at(r[0], r[1])) in (2, 3)  # on the incline
    b = settle(t, LandingState(r, v), G, BounceSettings(model))
    check_chain(t, b, G)
    n_b, drift, sign = CASE3[model][beta]
    assert b.bounces == n_b
    assert b.drift_horizontal == pytest.approx(drift, abs=1e-3)
    assert np.sign(along(b.drift)) == sign
    first = angle_in_hop_plane(b.v_out[0])
    assert first == pytest.approx(60.0 + (beta if model == "seed" else 2 * beta), abs=1e-9)


CASE4 = {  # γ_f (deg): (bounces, horizontal drift (m), direction, first bounce angle (deg))
    "seed": {-90: (5, 21.412, -1, 105.0), -70: (7, 4.567, -1, 85.0),
             -50: (4, 14.765, +1, 65.0), -30: (4, 16.910, +1, 45.0)},
    "specular": {-90: (5, 28.426, -1, 120.0), -70: (5, 20.566, -1, 100.0),
                 -50: (7, 4.794, -1, 80.0), -30: (6, 12.734, +1, 60.0)},
}


@pytest.mark.parametrize("model", ["specular", "seed"])
@pytest.mark.parametrize("gamma_f", [-90, -70, -50, -30])
def test_case4_one_slope_different_impact_angles(model, gamma_f):
    t = slope_terrain(15)
    r, v = landing(TARGET_SLOPE, 70.0, gamma_f)
    b = settle(t, LandingState(r, v), G, BounceSettings(model))
    check_chain(t, b, G)
    n_b, drift, sign, first = CASE4[model][gamma_f]
    assert angle_in_hop_plane(b.v_out[0]) == pytest.approx(first, abs=1e-6)
    assert b.bounces == n_b
    assert b.drift_horizontal == pytest.approx(drift, abs=1e-3)
    assert np.sign(along(b.drift)) == sign
    if gamma_f == -90:
        assert b.settle[2] == pytest.approx(0.0, abs=1e-12)  # rolled back onto the flat run-up


def test_case4_seed_reading_matches_the_paper_text():
    """Section 5.4 under the seed rule: -90° goes back, -70° bounces near-vertically and drifts
    least, -50° and -30° go forward (up the slope)."""
    t = slope_terrain(15)
    drift = {}
    for gf in (-90, -70, -50, -30):
        r, v = landing(TARGET_SLOPE, 70.0, gf)
        b = settle(t, LandingState(r, v), G, BounceSettings("seed"))
        drift[gf] = along(b.drift)
    assert drift[-90] < 0 and drift[-50] > 0 and drift[-30] > 0
    assert abs(drift[-70]) == min(abs(d) for d in drift.values())


@pytest.mark.parametrize("model", ["specular", "seed"])
def test_subnormal_horizontal_velocity_still_gives_a_unit_direction(model):
    # found by hypothesis: vx / hypot(vx, vy) is not a unit vector for subnormal components
    v = np.array([5e-324, 5e-324, -1.0])
    n = np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    out = bounce_velocity(v, n, 1.0, model)
    assert np.linalg.norm(out) == pytest.approx(1.0, rel=1e-13)
    fast = MODELS[model].one(tuple(v.tolist()), tuple(n.tolist()), 1.0, None)
    np.testing.assert_allclose(fast, out, atol=1e-12)


# ----------------------------------------------------------------------------- many at once


def random_terrain(kind, rng):
    """A random terrain of ``kind`` (about 20 m across, rough enough for several bounces)."""
    if kind == "flat":
        return Terrain.flat(z=float(rng.normal()), restitution=float(rng.uniform(0.3, 0.9)))
    if kind == "heightmap":
        nx, ny = rng.integers(2, 25, 2)
        return Terrain.heightmap(rng.normal(0.0, 0.5, (ny, nx)), cell_size=rng.uniform(0.5, 2, 2),
                                 origin=tuple(rng.uniform(-20, 0, 2)),
                                 restitution=rng.uniform(0.3, 0.9, (ny, nx)))
    if kind == "points":
        n = int(rng.integers(4, 200))
        xy = rng.uniform(-15, 15, (n, 2))
        return Terrain.points(np.c_[xy, rng.normal(0.0, 0.5, n)],
                              restitution=rng.uniform(0.3, 0.9, n))
    n = int(rng.integers(2, 30))
    s = np.cumsum(rng.uniform(0.3, 3.0, n)) - 20.0
    return Terrain.profile(tuple(rng.uniform(-3, 3, 2)), np.c_[s, rng.normal(0.0, 1.0, n)],
                           half_width=float(rng.uniform(2.0, 15.0)),
                           heading=float(rng.uniform(-math.pi, math.pi)),
                           restitution=rng.uniform(0.3, 0.9, n - 1))


def random_landings(t, rng, n):
    """Landing states on and around ``t``: mostly valid, some outside, off the surface, or
    not pointing into the terrain (the failure paths)."""
    x0, x1, y0, y1 = t.bounds if math.isfinite(t.bounds[0]) else (-10, 10, -10, 10)
    pad = 0.1 * (x1 - x0)
    x = rng.uniform(x0 - pad, x1 + pad, n)
    y = rng.uniform(y0 - pad, y1 + pad, n)
    z = np.nan_to_num(t.height(x, y)) + np.where(rng.uniform(size=n) < 0.05, 0.3, 0.0)
    gf = rng.uniform(-math.pi / 2, 0.2, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    sp = rng.uniform(0.5, 12.0, n)
    v = sp[:, None] * np.c_[np.cos(gf) * np.cos(psi), np.cos(gf) * np.sin(psi), np.sin(gf)]
    v[rng.uniform(size=n) < 0.05, :2] = 0.0  # vertical landings
    return np.c_[x, y, z], v


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), kind=st.sampled_from(["flat", "heightmap", "points",
                                                          "profile"]),
       model=st.sampled_from(sorted(m for m in MODELS if m != "mujoco")),
       stop=st.floats(0.0, 3.0),
       cap=st.integers(0, 60), shifted=st.booleans())
def test_settle_many_equals_the_scalar_chain_on_every_kind(seed, kind, model, stop, cap,
                                                           shifted):
    rng = np.random.default_rng(seed)
    t = random_terrain(kind, rng)
    r, v = random_landings(t, rng, 40)
    if model == "impulse":  # a roll-out slower than this takes long to end
        stop = max(stop, 0.5)
    s = BounceSettings(model, stop, cap)
    shift = rng.uniform(-0.3, 0.3, len(r)) * (rng.uniform(size=len(r)) < 0.7) if shifted \
        else None
    heading = rng.uniform(-math.pi, math.pi, len(r))
    batch = settle_many(t, LandingState(r, v, heading=heading, restitution_shift=shift), G, s,
                        label="hop 2")
    assert batch.settle.shape == (len(r), 3) and batch.bounces.shape == (len(r),)
    for i in range(len(r)):
        try:
            b = settle(t, LandingState(r[i], v[i], heading=float(heading[i]),
                                    restitution_shift=0.0 if shift is None else float(shift[i])),
                       G, s, label="hop 2")
        except (TerrainExit, ValueError) as exc:
            event(f"fails: {type(exc).__name__}")
            err = batch.error(i)
            assert type(err) is type(exc) and str(err) == str(exc) == batch.reason[i]
            assert not batch.ok[i] and np.isnan(batch.settle[i]).all() and batch.bounces[i] == 0
            continue
        assert batch.ok[i] and batch.reason[i] is None and batch.error(i) is None
        assert batch.bounces[i] == b.bounces
        assert bool(batch.settled[i]) == b.settled
        assert np.max(np.abs(batch.settle[i] - b.settle)) <= 1e-9
        assert np.max(np.abs(batch.landing[i] - b.impacts[0])) <= 1e-9
        assert abs(batch.duration[i] - b.duration) <= 1e-9
        assert batch.drift_horizontal[i] == pytest.approx(b.drift_horizontal, abs=1e-9)
    event(f"{int(batch.ok.sum())} of {len(r)} ok")
    event(f"up to {min(int(batch.bounces[batch.ok].max(initial=0)), 5)}+ bounces")


def test_settle_many_rejects_bad_shapes_and_settings():
    t = Terrain.flat()
    with pytest.raises(ValueError, match=r"^r_land, v_land: expected two arrays of shape"):
        settle_many(t, LandingState(np.zeros((3, 3)), np.zeros((2, 3))), G)
    with pytest.raises(MissionError, match=r"^bounce\.model: unknown model 'elastic'"):
        settle_many(t, LandingState(np.zeros((1, 3)), [[1.0, 0.0, -1.0]]), G,
                    BounceSettings("elastic"))
    with pytest.raises(ValueError, match=r"^g:"):
        settle_many(t, LandingState(np.zeros((1, 3)), [[1.0, 0.0, -1.0]]), 0.0)
    b = settle_many(t, LandingState([[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]], [[1, 0, -1], [1, 0, -1],
                                                               [0, 0, 0]]), G, label="h")
    assert b.status.tolist() == [0, 3, 3]
    assert b.reason[1].startswith("h: r_land must be 3 finite numbers")
    assert b.reason[2] == "h: v_land is zero"


def test_bounce_settings_validate_once_and_accept_a_mission_section():
    s = BounceSettings("seed", 2, 7)
    assert (s.stop_speed, s.max_bounces, s.rule.name) == (2.0, 7, "seed")
    assert BounceSettings.of(s) is s and BounceSettings.of(None) == BounceSettings()

    class Section:
        model, stop_speed, max_bounces = "specular", 0.5, 3

    assert BounceSettings.of(Section()) == BounceSettings("specular", 0.5, 3)
    with pytest.raises(MissionError, match=r"^bounce\.stop_speed: expected a number"):
        BounceSettings(stop_speed="fast")
    with pytest.raises(MissionError, match=r"^bounce\.max_bounces: must be an integer") as exc:
        BounceSettings(max_bounces=-1)
    # the field as data, for the mission layer
    assert (exc.value.field, exc.value.reason) == ("max_bounces", "must be an integer >= 0, got -1")
