"""The impulse bounce model: one impact against rigid-body theory, the roll-out against closed
forms, and the chain's invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hopmission.planner.errors import MissionError
from hopmission.planner.mission import parse_mission
from hopmission.planner.world.body import Body
from hopmission.planner.world.bounce import BounceSettings, LandingState, settle, settle_many
from hopmission.planner.world.contact import ContactLaw, RollStart, impulse, roll_out
from hopmission.planner.world.terrain import Terrain

G = 4.9
V = 13.39  # the paper's impact speed (section 5)


def law(friction=0.5, inertia=0.4, et=0.0, crr=0.0):
    return ContactLaw(friction, crr, 0.0 if inertia is None else 1.0 / inertia, et)


def hit(v, w=(0.0, 0.0, 0.0), n=(0.0, 0.0, 1.0), e=0.6, c=None):
    vo, wo = impulse(tuple(np.array(v, float)), tuple(np.array(w, float)), n, e, c or law())
    return np.array([float(a) for a in vo]), np.array([float(a) for a in wo])


def test_a_slipping_impact_loses_coulombs_share_and_a_sticking_one_its_slip():
    # locked rotation, γ = -20°: slip (f (1 + e) |v_n| < v_t)
    g20 = math.radians(-20.0)
    v = (V * math.cos(g20), 0.0, V * math.sin(g20))
    vo, wo = hit(v, c=law(inertia=None))
    assert vo[0] == pytest.approx(v[0] - 0.5 * 1.6 * abs(v[2]), rel=1e-12)
    assert vo[2] == pytest.approx(-0.6 * v[2], rel=1e-12) and np.all(wo == 0.0)
    # γ = -60°: stick; the slip becomes -e_t times itself
    g60 = math.radians(-60.0)
    v = (V * math.cos(g60), 0.0, V * math.sin(g60))
    for et in (0.0, -0.33, 0.2):
        vo, _ = hit(v, c=law(inertia=None, et=et))
        assert vo[0] == pytest.approx(-et * v[0], abs=1e-12)
    # a free solid sphere sticks and keeps 5/7 of its speed, rolling (slip 0) as it leaves
    vo, wo = hit(v, c=law(inertia=0.4))
    assert vo[0] == pytest.approx(5.0 / 7.0 * v[0], rel=1e-12)
    slip = vo - np.cross(wo, (0.0, 0.0, 1.0))
    assert abs(slip[0]) < 1e-12 and abs(slip[1]) < 1e-12


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-20, 20), vy=st.floats(-20, 20), vz=st.floats(-20, -0.01),
       wx=st.floats(-10, 10), wy=st.floats(-10, 10), wz=st.floats(-10, 10),
       tilt=st.floats(0.0, 0.6), az=st.floats(-math.pi, math.pi), e=st.floats(0.0, 1.0),
       f=st.floats(0.0, 2.0), k=st.one_of(st.none(), st.floats(0.05, 2.0)),
       et=st.floats(-1.0, 1.0))
def test_an_impact_conserves_angular_momentum_about_the_contact_and_never_gains_energy(
        vx, vy, vz, wx, wy, wz, tilt, az, e, f, k, et):
    n = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)])
    v = np.array([vx, vy, vz])
    if v @ n >= -1e-3:
        v = v - (v @ n + 1.0) * n  # make it strike the patch
    w = np.array([wx, wy, wz]) if k is not None else np.zeros(3)
    vo, wo = hit(v, w, tuple(n), e, law(f, k, et))
    # the normal part is restituted exactly
    assert vo @ n == pytest.approx(-e * (v @ n), abs=1e-9 * (1 + np.abs(v).max()))
    kk = 0.0 if k is None else k
    energy = 0.5 * (v @ v) + 0.5 * kk * (w @ w)
    after = 0.5 * (vo @ vo) + 0.5 * kk * (wo @ wo)
    assert after <= energy * (1 + 1e-12) + 1e-12
    if k is not None:  # friction and the normal force act through the contact point
        lc = np.cross(n, v) + k * w
        lo = np.cross(n, vo) + k * wo
        assert np.allclose(lc, lo, atol=1e-9 * (1 + np.abs(lc).max()))
    if f == 0.0:  # frictionless: the tangential velocity and the spin are kept
        tv, to = v - (v @ n) * n, vo - (vo @ n) * n
        assert np.allclose(tv, to, atol=1e-12) and np.allclose(w, wo, atol=1e-12)


def _rolling(crr, k, f=0.5):
    """A sphere's deceleration rolling on level ground: c_rr g √(1 - r²) / (1 + k), the
    couple's limit shared with the friction that holds the rolling, r = c_rr / (f (1 + k))."""
    r = crr / (f * (1.0 + k))
    return crr * G * math.sqrt(1.0 - r * r) / (1.0 + k)


@pytest.mark.parametrize(("inertia", "crr", "decel"), [
    (None, 0.0, 0.5 * G),  # locked: slides to rest at f g
    (0.4, 0.2, _rolling(0.2, 0.4)),  # a solid sphere
    (2.0 / 3.0, 0.3, _rolling(0.3, 2.0 / 3.0)),  # a shell
])
def test_the_roll_out_on_level_ground_stops_where_constant_deceleration_says(inertia, crr,
                                                                             decel):
    t = Terrain.flat()
    v0, stop = 6.0, 1.0
    c = law(0.5, inertia, 0.0, crr)
    w = np.zeros((1, 3)) if inertia is None else np.array([[0.0, v0, 0.0]])  # rolling: w × n = v
    ro = roll_out(t, RollStart([0.0], [0.0], [[v0, 0.0, 0.0]], w, [0]), G, c, stop)
    want = (v0 ** 2 - stop ** 2) / (2 * decel)
    assert ro.code[0] == 0
    assert ro.point[0, 0] == pytest.approx(want, rel=2e-3)
    assert ro.time[0] == pytest.approx((v0 - stop) / decel, rel=2e-3)
    assert abs(ro.point[0, 1]) < 1e-12


def test_a_locked_body_sliding_down_a_gentle_slope_decelerates_by_f_cos_minus_sin():
    beta = math.radians(10.0)
    t = Terrain.heightmap(np.array([[0.0, -100 * math.tan(beta)]] * 2), cell_size=100.0,
                          origin=(0.0, -50.0))  # one plane falling along +x
    c = law(0.5, None)
    v0 = 5.0
    d = np.array([math.cos(beta), 0.0, -math.sin(beta)])
    p = t.patch_at(np.array([1.0]), np.array([0.0]))
    ro = roll_out(t, RollStart([1.0], [0.0], [v0 * d], np.zeros((1, 3)), p), G, c, 1.0)
    a = G * (0.5 * math.cos(beta) - math.sin(beta))
    run = (v0 ** 2 - 1.0) / (2 * a) * math.cos(beta)
    assert ro.code[0] == 0 and ro.point[0, 0] - 1.0 == pytest.approx(run, rel=3e-3)


def test_a_roll_out_that_leaves_the_map_fails_naming_the_bounce():
    t = Terrain.heightmap(np.zeros((3, 3)), cell_size=5.0)
    s = BounceSettings("impulse", body=Body(inertia=None), friction=0.05)
    g = math.radians(-10.0)
    b = settle_many(t, LandingState([[1.0, 5.0, 0.0]], [[V * math.cos(g), 0.0, V * math.sin(g)]]),
                    G, s, label="hop 3")
    assert b.status.tolist() == [2]
    assert b.reason[0].startswith("hop 3: ") and "leaves the terrain" in b.reason[0]
    assert np.isnan(b.settle[0]).all()


def test_the_chain_drifts_as_friction_says_and_not_on_a_vertical_landing():
    t = Terrain.flat(restitution=0.6)
    s = BounceSettings("impulse", body=Body(inertia=None), friction=0.5,
                       tangential_restitution=0.0, slip_rebound=0.0)  # a rigid body
    b = settle(t, LandingState((0, 0, 0), (0.0, 0.0, -V)), G, s)
    assert b.drift_horizontal == 0.0 and b.bounces == 5 and b.settled  # as the point models
    # γ_f = -60°, locked, rigid stick: the first impact stops the slide, straight bounces after
    g60 = math.radians(-60.0)
    b = settle(t, LandingState((0, 0, 0), (V * math.cos(g60), 0.0, V * math.sin(g60))), G, s)
    assert b.drift_horizontal < 1e-12
    # γ_f = -30°: slips at the first two impacts, sticks at the third (by hand below)
    g30 = math.radians(-30.0)
    b = settle(t, LandingState((0, 0, 0), (V * math.cos(g30), 0.0, V * math.sin(g30))), G, s)
    vt, vn, x = V * math.cos(g30), -V * math.sin(g30), 0.0
    for _ in range(3):
        vt = max(0.0, vt - 0.5 * 1.6 * vn)
        vn *= 0.6
        if math.hypot(vt, vn) < 1.0 or vt == 0.0:
            break
        x += vt * 2 * vn / G
    assert b.drift_horizontal == pytest.approx(x, rel=1e-9)
    assert b.duration >= b.times[-1]


def test_a_slipping_impact_rebounds_by_the_slip_rebound_times_the_slip():
    kappa = 0.05
    c = ContactLaw(0.5, 0.0, 0.0, 0.0, kappa)  # locked
    # slipping at 6 m/s onto level ground at 2 m/s: the normal speed gains kappa x 6
    vo, _ = hit((6.0, 0.0, -2.0), c=c)
    assert vo[2] == pytest.approx(0.6 * 2.0 + kappa * 6.0, rel=1e-12)
    # the slip is the contact point's: a sphere rolling without slip gains nothing
    c = ContactLaw(0.5, 0.0, 1.0 / 0.4, 0.0, kappa)
    vo, _ = hit((6.0, 0.0, -2.0), w=(0.0, 6.0, 0.0), c=c)  # w × n = (6, 0, 0) = v_t
    assert vo[2] == pytest.approx(1.2, rel=1e-12)
    # a vertical impact, and a plastic one, gain nothing
    assert hit((0.0, 0.0, -2.0), c=c)[0][2] == pytest.approx(1.2, rel=1e-12)
    assert hit((6.0, 0.0, -2.0), e=0.0, c=c)[0][2] == 0.0
    with pytest.raises(MissionError, match="slip_rebound: must be a number in"):
        BounceSettings("impulse", slip_rebound=-0.1)


@pytest.mark.parametrize("gamma", [-20.0, -45.0, -70.0])
def test_friction_and_the_rolling_couple_share_an_elliptic_limit_in_an_impact(gamma):
    # a solid sphere landing without spin, by hand: the impact solved with the whole couple
    # c = c_rr j_n, then again with c √(1 - (j_t / f j_n)²)
    f, crr, k, e, et = 0.5, 0.2, 0.4, 0.6, -0.4
    a = math.radians(gamma)
    vt, vn = 9.0 * math.cos(a), -9.0 * math.sin(a)
    jn, ik = (1 + e) * vn, 1 / k

    def j(couple):  # the friction impulse the couple leaves (the body spun by the rest)
        need = (1 + et) * vt
        return min(need if need <= couple else (need + ik * couple) / (1 + ik), f * jn)

    r = j(crr * jn) / (f * jn)
    want = vt - j(crr * jn * math.sqrt(1 - r * r))
    c = ContactLaw(f, crr, ik, et)
    vo, _ = hit((vt, 0.0, -vn), e=e, c=c)
    assert vo[0] == pytest.approx(want, rel=1e-12)
    # between the impact without rolling resistance and the one with its whole couple
    free, _ = hit((vt, 0.0, -vn), e=e, c=ContactLaw(f, 0.0, ik, et))
    assert vt - j(crr * jn) <= vo[0] <= free[0] + 1e-12


def test_impulse_chains_in_a_batch_equal_each_chain_alone_with_a_roll_out():
    t = Terrain.heightmap(np.random.default_rng(3).uniform(0, 1.5, (12, 12)), cell_size=4.0)
    rng = np.random.default_rng(4)
    n = 30
    x, y = rng.uniform(8, 36, n), rng.uniform(8, 36, n)
    r = np.c_[x, y, t.height(x, y)]
    gf = rng.uniform(-1.5, -0.2, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(3, 10, n)[:, None] * np.c_[np.cos(gf) * np.cos(psi),
                                                 np.cos(gf) * np.sin(psi), np.sin(gf)]
    s = BounceSettings("impulse", friction=0.4, rolling_resistance=0.02)
    b = settle_many(t, LandingState(r, v), G, s)
    rolled = 0
    for i in range(n):
        try:
            one = settle(t, LandingState(r[i], v[i]), G, s)
        except ValueError as exc:
            assert str(exc) == b.reason[i]
            continue
        rolled += one.rollout is not None
        assert np.abs(one.settle - b.settle[i]).max() <= 1e-9
        assert one.bounces == b.bounces[i] and one.duration == pytest.approx(b.duration[i])
        if one.rollout is not None:
            assert np.abs(one.rollout[-1] - one.settle).max() == 0.0
            assert np.all(np.diff(one.rollout_times) >= 0)
    assert rolled >= n // 4


def test_mission_keys_of_the_impulse_model_and_their_errors():
    base = ("name: m\ngravity: 4.9\nterrain:\n  type: flat\nwaypoints:\n  - [0, 0]\n"
            "  - [30, 0]\n")
    m = parse_mission(base + "robot:\n  inertia: locked\n  radius: 0.2\nbounce:\n"
                      "  model: impulse\n  friction: 0.7\n  tangential_restitution: 0\n")
    s = m.bounce_settings
    assert (s.model, s.friction, s.tangential_restitution) == ("impulse", 0.7, 0.0)
    assert s.body == Body("sphere", 0.2, None) and s.contact.ik == 0.0
    assert parse_mission(base + "robot:\n  shape: box\n").bounce_settings.body.inertia == \
        pytest.approx(2.0 / 3.0)
    for text, field, why in [
        ("bounce:\n  friction: -1\n", "bounce.friction", "in \\[0, 5\\]"),
        ("bounce:\n  tangential_restitution: 2\n", "bounce.tangential_restitution",
         "in \\[-1, 1\\]"),
        ("robot:\n  inertia: floppy\n", "robot.inertia", "'solid' or 'locked' or a number"),
        ("robot:\n  radius: 0\n", "robot.radius", r"in \(0, 10\], got 0"),
        ("robot:\n  shape: cone\n", "robot.shape", "sphere, box"),
    ]:
        with pytest.raises(MissionError, match=f"{field}: .*{why}"):
            parse_mission(base + text)


def test_bounce_model_mujoco_without_the_extra_is_one_clear_error(monkeypatch):
    from hopmission.planner.world import mujoco_engine

    monkeypatch.setattr(mujoco_engine, "available", lambda: False)
    base = ("name: m\ngravity: 4.9\nterrain:\n  type: flat\nwaypoints:\n  - [0, 0]\n"
            "  - [30, 0]\nbounce:\n  model: mujoco\n")
    with pytest.raises(MissionError, match=r"^<string>:9: bounce\.model: mujoco needs the "
                                           r"MuJoCo extra: pip install 'hopmission\[mujoco\]'$"):
        parse_mission(base)


def test_a_friction_shift_moves_an_impulse_chain_and_no_point_model():
    t = Terrain.flat(restitution=0.6)
    g30 = math.radians(-30.0)
    r = np.zeros((3, 3))
    v = np.tile([V * math.cos(g30), 0.0, V * math.sin(g30)], (3, 1))
    shift = np.array([0.0, 0.2, -0.6])  # the last one clipped to no friction at all
    imp = settle_many(t, LandingState(r, v, friction_shift=shift), G,
                      BounceSettings("impulse", body=Body(inertia=None)))
    d = imp.drift_horizontal
    assert d[1] < d[0] and imp.status[2] == 1  # frictionless: slides until capped
    one = settle(t, LandingState(r[1], v[1], friction_shift=0.2), G,
                 BounceSettings("impulse", body=Body(inertia=None)))
    assert one.settle[0] == pytest.approx(imp.settle[1, 0], abs=1e-9)
    spec = settle_many(t, LandingState(r, v, friction_shift=shift), G, BounceSettings("specular"))
    assert np.all(spec.settle == spec.settle[0])


def test_friction_dispersion_is_drawn_per_outcome_and_per_run():
    from hopmission.planner.decide.robust import RobustModel
    from hopmission.planner.execute import campaign as pc
    from hopmission.planner.mission import Dispersions

    m = RobustModel.for_hop(Dispersions(friction=0.1), 0.95, 3, 1, 0.0)
    assert m.friction_shift.std() == pytest.approx(0.1, rel=0.15)
    assert not np.allclose(m.friction_shift, 0.0)
    assert np.all(RobustModel.for_hop(Dispersions(), 0.95, 3, 1, 0.0).friction_shift == 0.0)
    # a run's friction draws come from their own stream: the other draws are as without them
    _, per_hop, _ = pc._draws(pc.run_seed(7, 3), 4)
    rng = np.random.default_rng(pc.run_seed(7, 3))
    rng.standard_normal(2)
    assert np.array_equal(per_hop[:, :5], rng.standard_normal((4, pc.DRAWS_PER_HOP)))
    assert per_hop.shape == (4, pc.DRAWS_PER_HOP + pc.EXTRA_DRAWS) == (4, 8)
    assert np.all(np.isfinite(per_hop[:, 5:]))
    # ... and so do its tilt draws at touchdown, two per hop
    tilt = np.random.default_rng(np.random.SeedSequence([pc.run_seed(7, 3), pc.TILT_STREAM]))
    assert np.array_equal(per_hop[:, 6:8], tilt.standard_normal((4, 2)))


def test_a_fitted_model_is_scored_over_its_neighbourhood_and_reports_the_guidances_spread():
    from hopmission.planner.decide.steady import NEIGHBOURHOOD, steadiness
    from hopmission.planner.world.hops import World

    t = Terrain.heightmap(np.random.default_rng(8).uniform(0, 2.0, (14, 14)), cell_size=3.0)
    s = BounceSettings("impulse", body=Body(inertia=None))
    landings = []
    for gd in (-80.0, -60.0, -40.0):
        x, y = 18.0, 20.0
        landings.append(((x, y, float(t.height(x, y))), math.radians(gd), 0.4, 9.0))
    narrow = steadiness(World(t, G, s), landings, (21.0, 20.0))
    wide = steadiness(World(t, G, s), landings, (21.0, 20.0), wide=True)
    assert len(NEIGHBOURHOOD) == 6
    assert np.array_equal(narrow.nominal, wide.nominal)
    assert np.array_equal(narrow.spread, wide.spread)
    assert np.all(wide.worst >= narrow.worst) and np.any(wide.worst > narrow.worst)


def test_bounce_velocity_refuses_the_rigid_body_models():
    from hopmission.planner.world.bounce import bounce_velocity

    for name in ("impulse", "mujoco"):
        with pytest.raises(ValueError, match=f"'{name}' is a rigid-body model"):
            bounce_velocity([1.0, 0.0, -1.0], [0.0, 0.0, 1.0], 0.6, name)
