"""The MuJoCo settle-chain engine: calibration, the stop rule, friction, the scene, the API."""

from __future__ import annotations

import math
import re
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed")

from hopmission.planner.world import mujoco_engine as me  # noqa: E402
from hopmission.planner.world.body import Body  # noqa: E402
from hopmission.planner.world.bounce import (  # noqa: E402
    CAPPED,
    INVALID,
    LEFT,
    SETTLED,
    BounceSettings,
    LandingState,
)
from hopmission.planner.world.terrain import Terrain  # noqa: E402

V = 13.39  # impact speed (m/s)
G = 1.62  # lunar gravity (m/s²)
FLAT = Terrain.flat(0.0, 0.6)
SPHERE = Body()  # a solid sphere of radius 0.1 m


def _objects(r, v, body, friction, rolling_resistance, kw):
    """``(LandingState, BounceSettings, MujocoSettings, label)`` of a call written with the
    tests' keywords (``stop_speed``, ``restitution_shift``, ``attitude``, ``spin``, ``tilt``,
    ``max_time``, ``samples``, ``label``)."""
    landing = {k: kw.pop(k) for k in ("restitution_shift", "attitude", "spin", "tilt")
               if k in kw}
    engine = me.MujocoSettings(**{k: kw.pop(k) for k in ("max_time", "samples") if k in kw})
    s = BounceSettings("mujoco", kw.pop("stop_speed", 1.0), friction=friction,
                       rolling_resistance=rolling_resistance, body=body)
    label = kw.pop("label", "hop")
    assert not kw, kw
    return LandingState(r, v, **landing), s, engine, label


def settle(terrain, r, v, g=G, body=SPHERE, friction=0.5, rolling_resistance=0.0, **kw):
    td, s, engine, label = _objects(r, v, body, friction, rolling_resistance, kw)
    return me.settle_mujoco(terrain, td, g, s, label=label, engine=engine)


def trace(terrain, r, v, g=G, body=SPHERE, friction=0.5, rolling_resistance=0.0, **kw):
    td, s, engine, label = _objects(r, v, body, friction, rolling_resistance, kw)
    return me.trace_mujoco(terrain, td, g, s, label=label, engine=engine)


def oblique(gamma_deg, speed=V):
    a = math.radians(gamma_deg)
    return [speed * math.cos(a), 0.0, speed * math.sin(a)]


# ------------------------------------------------------------------------------ the extra


def test_imports_and_reports_mujoco_available():
    assert me.available() is True
    assert issubclass(me.MujocoMissing, ImportError)


def test_missing_mujoco_raises_with_the_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` now raises ImportError
    assert me.available() is False
    with pytest.raises(me.MujocoMissing) as exc:
        settle(FLAT, [[0.0, 0.0, 0.0]], [[0.0, 0.0, -V]], G)
    assert str(exc.value) == ("bounce.model: mujoco needs the MuJoCo extra: pip install "
                              "'hopmission[mujoco]'")
    with pytest.raises(me.MujocoMissing):
        me.calibrate(0.6, G)


# ------------------------------------------------------------------------------ calibration


@pytest.mark.parametrize("e", [0.6, 0.3])
@pytest.mark.parametrize("g", [4.9, 1.62])
def test_calibration_meets_the_restitution_at_every_speed(e, g):
    c = me.calibrate(e, g)
    assert c.speeds == (1.0, 5.0, 13.39, 20.0)
    assert max(abs(m - e) for m in c.measured) <= 0.01
    assert c.worst_error <= 0.01
    assert c.timestep == me.TIMESTEP and c.timeconst == me.TIMECONST
    assert c.solref == pytest.approx((-1.0 / me.TIMECONST ** 2,
                                      -2.0 * c.dampratio / me.TIMECONST))
    assert me.calibrate(e, g) is c  # cached


def test_calibration_of_a_cube_and_the_limits():
    cube = me.calibrate(0.6, G, Body("box"))
    assert cube.worst_error <= 0.01
    assert me.calibrate(1.0, G).worst_error <= 0.01
    assert me.calibrate(0.0, G).measured[-1] <= 0.01
    with pytest.raises(ValueError, match="restitution"):
        me.calibrate(1.2, G)


# ------------------------------------------------------------------------------ vertical landing


def test_vertical_landing_bounces_in_place_with_the_calibrated_rebounds():
    tr = trace(FLAT, [1.0, 2.0, 0.0], [0.0, 0.0, -V], G, friction=0.5, samples=401)
    assert tr.model == "mujoco" and tr.settled
    # rebound speeds 8.03, 4.82, 2.89, 1.74, 1.04, then 0.62 < 1 m/s: 5 flights (soft
    # contact may differ by one)
    assert abs(tr.bounces - 5) <= 1
    assert np.hypot(*(tr.settle[:2] - [1.0, 2.0])) < 1e-3
    assert tr.settle[2] == pytest.approx(0.0, abs=1e-12)
    apex = tr.arcs[0][:, 2].max()
    assert apex == pytest.approx((0.6 * V) ** 2 / (2 * G), rel=0.01)
    assert np.abs(tr.v_out[:, 2] / -tr.v_in[:, 2] - 0.6).max() < 0.01
    assert tr.impacts[0].tolist() == [1.0, 2.0, 0.0]
    assert tr.times[0] == 0.0 and np.all(np.diff(tr.times) > 0)
    # analytically: flight times 2 e^k V / g
    flights = 2 * V * sum(0.6 ** k for k in range(1, tr.bounces + 1)) / G
    assert tr.duration == pytest.approx(flights, rel=0.01)


def test_vertical_landing_of_a_cube_face_first():
    b = settle(FLAT, [[0.0, 0.0, 0.0]], [[0.0, 0.0, -V]], G, body=Body("box"),
                         friction=0.5)
    assert b.status[0] == SETTLED
    assert abs(int(b.bounces[0]) - 5) <= 1
    assert np.hypot(*b.settle[0, :2]) < 1e-3


# ------------------------------------------------------------------------------ friction


def test_frictionless_oblique_impact_keeps_the_tangential_velocity():
    tr = trace(FLAT, [0.0, 0.0, 0.0], oblique(-60), G, friction=0.0, max_time=9.0)
    assert tr.v_out[0, 0] / tr.v_in[0, 0] == pytest.approx(1.0, abs=0.02)
    assert tr.v_out[0, 2] / -tr.v_in[0, 2] == pytest.approx(0.6, abs=0.01)


def test_locked_body_loses_the_coulomb_slip_impulse():
    # slipping throughout: the tangential speed drops by about mu (1 + e) |v_n| (MuJoCo's
    # soft friction, its default reference: 5 % less at mu = 0.5, gamma = -30 deg). At
    # mu = 0.5, gamma = -60 deg the rigid impulse would stop the slip (mu (1 + e) |v_n| >
    # |v_t|): MuJoCo's soft friction leaves about a third of it.
    locked = Body(inertia=None)
    for mu, gamma in ((0.2, -60), (0.5, -30)):
        tr = trace(FLAT, [0.0, 0.0, 0.0], oblique(gamma), G, friction=mu,
                             body=locked, max_time=1.0)
        vt, vn = tr.v_in[0, 0], -tr.v_in[0, 2]
        loss = vt - tr.v_out[0, 0]
        assert loss == pytest.approx(mu * (1 + 0.6) * vn, rel=0.07)


def test_free_sphere_ends_rolling_at_five_sevenths_of_its_slip():
    # a solid sphere (k = 2/5) that sticks keeps v_t / (1 + k) = 5/7 of its tangential
    # speed (angular momentum about the contact point); the soft friction reaches it over
    # the first impacts (+15 % after the first), and it then rolls
    tr = trace(FLAT, [0.0, 0.0, 0.0], oblique(-30), G, friction=0.5, max_time=20.0)
    vt = tr.v_in[0, 0]
    assert 5 / 7 < tr.v_out[0, 0] / vt < 5 / 7 * 1.2
    assert tr.bounces >= 3
    assert tr.v_out[3, 0] / vt == pytest.approx(5 / 7, rel=0.01)


def test_rolling_resistance_brings_a_rolling_sphere_to_rest():
    b = settle(FLAT, [[0.0, 0.0, 0.0]], [oblique(-60, 4.0)], G, friction=0.5,
                         rolling_resistance=0.5, max_time=20.0)
    assert b.status[0] == SETTLED
    # rolling at about 5/7 of 2 m/s, decelerated at c_rr g / (1 + k), settles below 1 m/s
    assert 0.1 < b.settle[0, 0] < 3.0


# ------------------------------------------------------------------------------ the scene


def test_height_field_cells_are_cut_along_the_grids_diagonal():
    # one raised corner: the two diagonals give different surfaces inside the cell
    z = np.zeros((3, 3))
    z[0, 2] = 1.0  # the south-east corner of cell (1, 0)
    hm = Terrain.heightmap(z, cell_size=1.0, origin=(0.0, 0.0), restitution=0.6)
    scene = me._scene(hm)
    assert scene.kind == "hfield"
    body = Body(radius=0.05)
    model = me._model(scene, body, 0.0, 0.0, G)
    data = mujoco.MjData(model)
    for x, y in ((1.7, 0.4), (1.4, 0.1), (1.2, 0.6)):
        zt = float(hm.height(x, y))
        n = hm.normal_at(x, y)
        data.qpos[:3] = np.array([x, y, zt]) + (body.radius - me.DELTA0) * n
        data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(model, data)
        assert data.sensordata[1] == pytest.approx(-me.DELTA0, abs=1e-6)


def test_terrains_in_one_plane_are_a_plane_and_others_a_height_field():
    slope = Terrain.profile((0.0, 0.0), [[-50.0, 13.4], [50.0, -13.4]], half_width=20.0,
                            heading=0.0)
    assert me._scene(slope).kind == "plane"
    assert me._scene(FLAT).kind == "plane" and not me._scene(FLAT).bounded
    ridge = Terrain.profile((0.0, 0.0), [[-20.0, 0.0], [0.0, 2.0], [20.0, 0.0]],
                            half_width=10.0, heading=0.3)
    sc = me._scene(ridge)
    assert sc.kind == "hfield" and sc.error < 0.05


def test_a_slope_sends_a_vertical_landing_downhill():
    tan15 = math.tan(math.radians(15))
    slope = Terrain.profile((0.0, 0.0), [[-100.0, 100 * tan15], [100.0, -100 * tan15]],
                            half_width=50.0, heading=0.0)
    b = settle(slope, [[0.0, 0.0, 0.0]], [[0.0, 0.0, -V]], G, friction=0.0,
                         max_time=4.0)
    assert b.status[0] == CAPPED
    assert b.settle[0, 0] > 1.0 and abs(b.settle[0, 1]) < 1e-6
    assert b.settle[0, 2] == pytest.approx(float(slope.height(*b.settle[0, :2])), abs=1e-9)


# ------------------------------------------------------------------------------ outcomes


def test_leaving_the_terrain_and_invalid_landings():
    hm = Terrain.heightmap(np.zeros((3, 3)) + np.array([[0, 0, 0], [0, 0.01, 0], [0, 0, 0]]),
                           cell_size=5.0, origin=(0.0, 0.0), restitution=0.6)
    r = [[5.0, 5.0, float(hm.height(5.0, 5.0))], [5.0, 5.0, 1.0], [5.0, 5.0, 0.01],
         [np.nan, 0.0, 0.0], [5.0, 5.0, 0.01], [20.0, 5.0, 0.0]]
    v = [oblique(-45), [0, 0, -1], [0, 0, 1], [0, 0, -1], [0, 0, 0], [0, 0, -1]]
    b = settle(hm, r, v, G, label="hop 2")
    assert b.status.tolist() == [LEFT, INVALID, INVALID, INVALID, INVALID, LEFT]
    assert re.fullmatch(r"hop 2: bounce 1 leaves the terrain at x=10\.000, y=5\.\d{3}",
                        b.reason[0])
    assert b.reason[1].startswith("hop 2: r_land is +0.99 m from the terrain surface")
    assert b.reason[2] == "hop 2: v_land does not point into the terrain at the landing point"
    assert b.reason[3] == "hop 2: r_land must be 3 finite numbers, got [nan, 0.0, 0.0]"
    assert b.reason[4] == "hop 2: v_land is zero"
    assert b.reason[5] == "hop 2: the landing point x=20.000, y=5.000 is outside the terrain"
    assert np.isnan(b.settle[0]).all() and b.bounces[0] == 0 and math.isnan(b.duration[0])
    from hopmission.planner.errors import TerrainExit

    with pytest.raises(TerrainExit, match="bounce 1 leaves the terrain"):
        trace(hm, r[0], v[0], G)
    with pytest.raises(ValueError, match="v_land is zero"):
        trace(hm, r[4], v[4], G)


def test_settle_and_trace_agree_and_a_batch_equals_its_runs():
    rng = np.random.default_rng(3)
    hm = Terrain.heightmap(0.2 * rng.standard_normal((11, 11)), cell_size=2.0,
                           origin=(-10.0, -10.0), restitution=0.6)
    pts = [[0.3, 0.2], [-1.1, 0.7], [2.5, -3.0]]
    r = [[x, y, float(hm.height(x, y))] for x, y in pts]
    v = [oblique(-70, 4.0), oblique(-80, 3.0), [0.5, 0.5, -3.0]]
    kw = dict(friction=0.5, rolling_resistance=0.5, max_time=10.0)
    b = settle(hm, r, v, G, **kw)
    assert set(b.status.tolist()) <= {SETTLED, CAPPED, LEFT}
    for i in range(3):
        one = settle(hm, [r[i]], [v[i]], G, **kw)
        assert one.status[0] == b.status[i]
        assert np.array_equal(one.settle[0], b.settle[i], equal_nan=True)
        assert one.bounces[0] == b.bounces[i]
    i = int(np.flatnonzero(b.status <= CAPPED)[0])
    tr = trace(hm, r[i], v[i], G, **kw)
    assert np.array_equal(tr.settle, b.settle[i])
    assert tr.bounces == b.bounces[i]
    assert tr.duration == b.duration[i]
    assert tr.settled == (b.status[i] == SETTLED)
    assert len(tr.impacts) == len(tr.v_in) == len(tr.v_out) == len(tr.times) == tr.bounces + 1
    assert all(a.shape == (24, 3) for a in tr.arcs)
    assert np.allclose(tr.impacts[:, 2], hm.height(tr.impacts[:, 0], tr.impacts[:, 1]))


def test_the_fallback_loop_gives_the_batch_numbers():
    r = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    v = np.array([oblique(-60, 5.0), oblique(-75, 3.0)])
    args = (FLAT, r, v, G, Body("box"), 0.5, 0.2, 1.0, np.zeros(2), (None, None, None), 10.0,
            "hop", 1)
    a, _ = me._run(*args, engine="batch")
    b, _ = me._run(*args, engine="loop")
    # the same physics; the solver's warm start differs in the last bits
    assert np.allclose(a.settle, b.settle, atol=1e-6) and np.array_equal(a.bounces, b.bounces)
    assert np.allclose(a.duration, b.duration, atol=1e-9)


def test_restitution_shift_attitude_and_spin():
    r = [[0.0, 0.0, 0.0]] * 2
    v = [[0.0, 0.0, -V]] * 2
    b = settle(FLAT, r, v, G, restitution_shift=[0.0, -0.3])
    # e = 0.3: rebounds 4.02, 1.21, then 0.36 < 1 m/s
    assert b.bounces.tolist()[1] == 2 and b.bounces[0] > b.bounces[1]
    # a cube landing on an edge (45 deg about x) and spinning: it tumbles but stays put-ish
    q = [math.cos(math.pi / 8), math.sin(math.pi / 8), 0.0, 0.0]
    c = settle(FLAT, [[0.0, 0.0, 0.0]], [[0.0, 0.0, -3.0]], G, body=Body("box"),
                         attitude=[q], spin=[[0.0, 0.0, 1.0]], max_time=10.0)
    assert c.status[0] == SETTLED and np.hypot(*c.settle[0, :2]) < 0.5
    with pytest.raises(ValueError, match="attitude"):
        settle(FLAT, r, v, G, attitude=[[0, 0, 0, 0]] * 2)


def test_a_tilt_turns_the_default_attitude_and_a_tilted_cube_tumbles_away():
    """``tilt`` turns the face-first attitude by a rotation vector: 45° about x is the edge-on
    quaternion given as ``attitude``; zero is no tilt; a cube landing vertically 20° off
    face-first tumbles metres away, where face-first it stays (to the face-first chain's own
    few centimetres)."""
    r, v = [[0.0, 0.0, 0.0]], [[0.0, 0.0, -V]]
    box = Body("box", inertia=2.0 / 3.0)
    q = [math.cos(math.pi / 8), math.sin(math.pi / 8), 0.0, 0.0]
    edge = settle(FLAT, r, [[0.0, 0.0, -3.0]], G, body=box, attitude=[q], max_time=10.0)
    turned = settle(FLAT, r, [[0.0, 0.0, -3.0]], G, body=box, tilt=[[math.pi / 4, 0.0, 0.0]],
                    max_time=10.0)
    np.testing.assert_allclose(turned.settle, edge.settle, atol=1e-6)
    assert turned.bounces.tolist() == edge.bounces.tolist()
    flat = settle(FLAT, r, v, 4.9, body=box, max_time=40.0)
    zero = settle(FLAT, r, v, 4.9, body=box, tilt=[[0.0, 0.0, 0.0]], max_time=40.0)
    np.testing.assert_allclose(zero.settle, flat.settle, atol=1e-6)
    tilted = settle(FLAT, r, v, 4.9, body=box, tilt=[[0.0, math.radians(20.0), 0.0]],
                    max_time=40.0)
    assert flat.status[0] == SETTLED and np.hypot(*flat.settle[0, :2]) < 0.05
    assert tilted.status[0] == SETTLED and np.hypot(*tilted.settle[0, :2]) > 1.0
    with pytest.raises(ValueError, match="^tilt: must be finite"):
        settle(FLAT, r, v, G, body=box, tilt=[[math.nan, 0.0, 0.0]])


def test_engine_settings_are_checked_and_name_the_field():
    with pytest.raises(ValueError, match="^max_time: must be a finite number > 0"):
        me.MujocoSettings(max_time=0.0)
    with pytest.raises(ValueError, match="^samples: must be >= 2"):
        me.MujocoSettings(samples=1)
    with pytest.raises(ValueError, match="^nthread: must be an integer >= 1"):
        me.MujocoSettings(nthread=0)


# ------------------------------------------------------------------------------ the impulse model


def _plane(beta_deg, azimuth_deg, half=400.0):
    """A plane through the origin falling at ``beta`` toward ``azimuth`` (μ 0.6)."""
    b, a = math.radians(beta_deg), math.radians(azimuth_deg)
    xs = np.array([-half, half])
    X, Y = np.meshgrid(xs, xs)
    Z = -math.tan(b) * (X * math.cos(a) + Y * math.sin(a))
    return Terrain.heightmap(Z, cell_size=2 * half, origin=(-half, -half), restitution=0.6)


@pytest.mark.parametrize(("terrain", "v"), [
    (FLAT, [4.6, -7.2, -3.8]),  # a shallow landing: bounces, then a long roll
    (_plane(7.2, 58.8), [5.26, -1.78, -2.7]),  # across a slope its rolling resistance holds
], ids=["level", "slope"])
def test_the_impulse_model_settles_a_rolling_sphere_where_mujoco_does(terrain, v):
    # friction 0.5 and rolling resistance 0.2 in both, g 4.9, a free solid sphere: the
    # settle points within 5 % of MuJoCo's drift (the model without the shared limit and the
    # slip rebound missed these by 17 % and 24 %), the bounce counts within one
    r = [[0.0, 0.0, float(terrain.height(0.0, 0.0))]]
    mj = settle(terrain, r, [v], 4.9, friction=0.5, rolling_resistance=0.2, max_time=60.0)
    s = BounceSettings("impulse", friction=0.5, rolling_resistance=0.2, body=SPHERE)
    from hopmission.planner.world.bounce import settle_many

    m = settle_many(terrain, LandingState(r, [v]), 4.9, s)
    assert mj.status[0] == SETTLED and m.status[0] == SETTLED
    drift = float(mj.drift_horizontal[0])
    assert drift > 5.0  # a chain that rolls, not one that stays put
    assert np.hypot(*(m.settle[0, :2] - mj.settle[0, :2])) <= 0.05 * drift
    assert abs(int(m.bounces[0]) - int(mj.bounces[0])) <= 1
