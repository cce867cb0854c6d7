"""Navigated flight: thruster realisation, sensors, the EKF and its consistency."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from hopmission.guidance import (
    Hop,
    Solver,
    Surface,
    ballistic_launch_speed,
    fly,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.navigation import (
    AltimeterModel,
    BeaconModel,
    ImuModel,
    Launches,
    NavKnowledge,
    NavOptions,
    NavSettings,
    ThrusterModel,
    fly_navigated,
    fly_navigated_batch,
    fly_navigated_runs,
    initial_knowledge,
    realise_thrust,
    settle_knowledge,
)
from hopmission.guidance.navigation.ekf import N_STATE, POS, Fix, update
from hopmission.guidance.navigation.geometry import rotate, rotation_matrix
from hopmission.guidance.navigation.sensors import altimeter, beacon

G = 4.9
START = np.array([0.0, 0.0, 0.0])
AIM = np.array([12.0, 5.0, 0.0])
BEACON = (-3.0, 2.0, 0.5)


def flat(x, y):
    return 0.0


@pytest.fixture(scope="module")
def hop():
    gi = math.radians(50.0)
    speed = ballistic_launch_speed(START, AIM, gi, G)
    law = prepare_hop(Hop(START, AIM, gi, math.radians(-60.0)), G, speed=speed)
    return law, launch_velocity(START, AIM, gi, speed)


def noisy(beacon_fixes=False, rate=50.0):
    """A robot with every error source of the model switched on."""
    return NavSettings(
        imu=ImuModel(rate=rate, accel_noise=0.02, accel_bias=0.02, accel_bias_walk=0.002,
                     gyro_noise=math.radians(0.1), gyro_bias=math.radians(0.05),
                     gyro_bias_walk=math.radians(0.01)),
        thruster=ThrusterModel(attitude_error=math.radians(2.0), slew_rate=math.radians(90.0),
                               max_accel=5.0),
        beacon=BeaconModel(position=BEACON, rate=5.0, range_noise=0.05,
                           bearing_noise=math.radians(0.2)) if beacon_fixes else None,
        position_sigma=0.05,
        launch_velocity_sigma=0.02,
    )


# ------------------------------------------------------------------ a perfect robot


def test_perfect_sensors_fly_the_truth_loop(hop):
    law, v0 = hop
    perfect = NavSettings(imu=ImuModel(rate=100.0),
                          beacon=BeaconModel(position=BEACON, rate=10.0))
    nav = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(3)), Surface(G, flat),
                        perfect)
    truth = fly_navigated(law, Launches.one(START, v0), Surface(G, flat), None)
    assert nav.flight.landed and truth.flight.landed
    assert nav.nav_error.max() <= 1e-9  # the estimate is the truth
    assert len(nav.innovations) > 20  # fixes were taken and moved nothing (zero covariance)
    assert nav.r.shape == truth.r.shape
    assert np.abs(nav.r - truth.r).max() <= 1e-9
    assert abs(nav.flight.landing_time - truth.flight.landing_time) <= 1e-9
    assert np.abs(nav.alpha[:-1]).max() <= 1e-12  # lateral at every sample (then held)


def test_nav_miss_is_zero_for_a_perfect_robot_and_grows_with_errors(hop):
    law, v0 = hop
    limited = ThrusterModel(slew_rate=math.radians(30.0), max_accel=1.0)
    perfect = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(1)),
                            Surface(G, flat),
                            NavSettings(imu=ImuModel(rate=50.0), thruster=limited),
                            NavOptions(reference=True))
    assert perfect.nav_miss <= 1e-9  # the thruster's limits are in the reference too
    assert perfect.flight.miss > 1e-3  # ... and they do cost accuracy
    tilted = NavSettings(imu=ImuModel(rate=50.0),
                         thruster=ThrusterModel(attitude_error=math.radians(2.0),
                                                slew_rate=limited.slew_rate, max_accel=1.0))
    nav = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(1)), Surface(G, flat),
                        tilted, NavOptions(reference=True))
    assert nav.nav_miss > 1e-2
    assert math.isnan(fly_navigated(law, Launches.one(START, v0, np.random.default_rng(1)),
                                    Surface(G, flat), tilted).nav_miss)


def test_sampled_loop_converges_to_the_continuous_flight(hop):
    law, v0 = hop
    ref = fly(law, START, v0, Surface(G, flat), solver=Solver(rtol=1e-10, atol=1e-10))
    err = []
    for rate in (100.0, 400.0):
        f = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(0)), Surface(G, flat),
                          NavSettings(imu=ImuModel(rate=rate))).flight
        err.append(np.linalg.norm(f.landing_position - ref.landing_position))
    assert err[0] < 1e-4
    assert 2.5 < err[0] / err[1] < 6.0  # first order in the sample length


def test_runs_of_a_batch_fly_their_own_law(hop):
    law, v0 = hop
    dv = np.array([[0.0, 0.0, 0.0], [0.05, -0.03, 0.02], [-0.04, 0.02, -0.05]])
    batch = fly_navigated_batch(law, Launches(np.tile(START, (3, 1)), v0 + dv), Surface(G, flat),
                                None)
    for f, d in zip(batch, dv, strict=True):
        alone = fly_navigated(law, Launches.one(START, v0 + d), Surface(G, flat), None)
        assert f.r.shape == alone.r.shape
        assert np.abs(f.r - alone.r).max() <= 1e-12
        assert f.flight.landing_time == pytest.approx(alone.flight.landing_time, abs=1e-12)


def test_a_seed_fixes_the_flight(hop):
    law, v0 = hop
    a, b = (fly_navigated(law, Launches.one(START, v0, np.random.default_rng(11)), Surface(G, flat),
                          noisy(True))
            for _ in range(2))
    c = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(12)), Surface(G, flat),
                      noisy(True))
    assert np.array_equal(a.x_est, b.x_est) and np.array_equal(a.x, b.x)
    assert not np.array_equal(a.x_est, c.x_est)


# ------------------------------------------------------------------ thruster realisation


def _knowing(delta, settings):
    """Knowledge at START with a given true attitude error and nothing else wrong."""
    k = initial_knowledge(START, settings, np.random.default_rng(0))
    err = np.zeros(9)
    err[3:6] = delta
    return NavKnowledge(np.concatenate([START, np.zeros(12)]), k.covariance, err)


def test_attitude_error_tilts_the_thrust(hop):
    law, v0 = hop
    s = NavSettings(imu=ImuModel(rate=100.0), thruster=ThrusterModel(attitude_error=0.01))
    e_l = np.array([-AIM[1], AIM[0], 0.0]) / np.hypot(AIM[0], AIM[1])  # normal to the hop plane
    tilt = math.radians(1.0)
    nav = fly_navigated(law,
                        Launches.one(START, v0, np.random.default_rng(0), _knowing(tilt * e_l, s)),
                        Surface(G, flat), s)
    u0 = np.linalg.norm(nav.u[0])
    assert u0 > 0.1
    # at launch the estimate is the truth: the thrust is off the velocity normal by the error
    assert abs(abs(nav.alpha[0]) - tilt) < 1e-9
    assert abs(abs(nav.u_t[0]) - u0 * math.sin(tilt)) < 1e-9
    # energy E = V² + 2gz changes over a held sample by exactly 2h V u_t + h²(|u|² - g u_z):
    # the along-track thrust breaks V² = V0² - 2gΔz, here far beyond the sampling's own share
    f = nav.flight
    E = np.sum(f.v * f.v, axis=1) + 2 * G * f.r[:, 2]
    h = np.diff(f.t)
    u = nav.u[:-1]
    along = 2 * h * np.linalg.norm(f.v[:-1], axis=1) * nav.u_t[:-1]
    held = h * h * (np.sum(u * u, axis=1) - G * u[:, 2])
    assert abs(E[-1] - E[0] - np.sum(along + held)) < 1e-9 * max(1.0, E[0])
    assert abs(np.sum(along)) > 5 * abs(np.sum(held))
    # the IMU cannot see the attitude error: the estimate drifts from the truth
    assert nav.nav_error_at_landing > 1e-3


def test_slew_and_thrust_limits(hop):
    law, v0 = hop
    rate, slew, a_max = 100.0, math.radians(20.0), 1.0
    s = NavSettings(imu=ImuModel(rate=rate),
                    thruster=ThrusterModel(slew_rate=slew, max_accel=a_max))
    nav = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(0)), Surface(G, flat), s)
    mag = np.linalg.norm(nav.u, axis=1)
    assert mag.max() <= a_max + 1e-12
    on = mag[:-1] > 1e-6
    d = nav.u[:-1][on] / mag[:-1][on, None]
    both = on[1:] & on[:-1]
    # consecutive thrust directions turn at most slew/rate (the launch sample is aligned)
    cos = np.einsum("ij,ij->i", d[:-1], d[1:])[both[: len(d) - 1]]
    assert np.arccos(np.clip(cos, -1, 1)).max() <= slew / rate + 1e-9


def test_slew_turns_by_the_limit_toward_any_target():
    from hopmission.guidance.navigation.thrust import slew

    axis = np.array([[1.0, 0, 0], [0, 0, 1.0], [1.0, 0, 0], [0.6, 0.8, 0]])
    target = np.array([[-1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0], [0.6, 0.8, 0]])
    out = slew(axis, target, 0.1)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0)
    turned = np.arccos(np.clip(np.sum(out * axis, axis=1), -1, 1))
    assert np.allclose(turned[:3], 0.1) and turned[3] == 0.0  # antiparallel ones too
    assert np.allclose(np.cross(np.cross(axis[2], out[2]), np.cross(axis[2], target[2])), 0.0)


def test_realisation_of_a_zero_command_keeps_a_unit_axis():
    th = ThrusterModel(slew_rate=1.0, max_accel=2.0)
    eye = np.broadcast_to(np.eye(3), (2, 3, 3))
    c = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 4.0]])
    u_b, u, axis = realise_thrust(c, None, eye, np.zeros((2, 3)), 0.01, th)
    assert np.allclose(np.linalg.norm(axis, axis=1), 1.0)
    assert np.array_equal(u_b[0], np.zeros(3)) and np.allclose(u_b[1], [1.2, 0.0, 1.6])
    u_b, _, axis2 = realise_thrust(np.zeros((2, 3)), axis, eye, np.zeros((2, 3)), 0.01, th)
    assert np.array_equal(axis2, axis) and not u_b.any()  # no command: the axis stays


def test_rotation_against_scipy():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(20, 3)) * 0.7
    w[3] = 0.0
    u = rng.normal(size=(20, 3))
    ref = Rotation.from_rotvec(w).apply(u)
    assert np.abs(rotate(w, u) - ref).max() < 1e-14
    assert np.array_equal(rotation_matrix(np.zeros((1, 3)))[0], np.eye(3))


# ------------------------------------------------------------------ sensors and the filter


def test_beacon_and_altimeter_jacobians():
    rng = np.random.default_rng(2)
    r = rng.normal(size=(6, 3)) * 5 + np.array([10.0, 4.0, 3.0])
    z, H, ok = beacon(r, BEACON)
    assert ok.all()
    eps = 1e-6
    for j in range(3):
        dr = np.zeros(3)
        dr[j] = eps
        num = (beacon(r + dr, BEACON)[0] - beacon(r - dr, BEACON)[0]) / (2 * eps)
        assert np.abs(num - H[:, :, j]).max() < 1e-7
    assert np.all(H[:, :, 3:] == 0.0)

    def ramp(x, y):
        return 0.1 * x - 0.3 * y

    za, Ha, oka = altimeter(r, ramp)
    assert oka.all()
    assert np.allclose(za[:, 0], r[:, 2] - (0.1 * r[:, 0] - 0.3 * r[:, 1]), atol=1e-12)
    assert np.allclose(Ha[:, 0, :3], [-0.1, 0.3, 1.0], atol=1e-9)
    assert not altimeter(r[:1], lambda x, y: math.nan)[2][0]


def test_update_matches_the_information_form():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(N_STATE, N_STATE))
    P = (A @ A.T + np.eye(N_STATE))[None]
    H = rng.normal(size=(1, 2, N_STATE))
    Rm = np.diag([0.3, 0.7])
    x = rng.normal(size=(1, N_STATE))
    z = rng.normal(size=(1, 2))
    zp = H[0] @ x[0]
    x_ref = x[0].copy()
    P_ref = np.linalg.inv(np.linalg.inv(P[0]) + H[0].T @ np.linalg.inv(Rm) @ H[0])
    x_ref = x_ref + P_ref @ H[0].T @ np.linalg.inv(Rm) @ (z[0] - zp)
    update(x, P, Fix(z, zp[None], H, Rm), np.array([True]))
    assert np.abs(P[0] - P_ref).max() < 1e-10
    assert np.abs(x[0] - x_ref).max() < 1e-10


def test_angle_innovations_wrap_across_pi():
    P = np.eye(N_STATE)[None] * 0.01
    H = np.zeros((1, 1, N_STATE))
    H[0, 0, 1] = 1.0
    x = np.zeros((1, N_STATE))
    z, zp = np.array([[math.pi - 0.01]]), np.array([[-math.pi + 0.01]])
    nu, S = update(x, P, Fix(z, zp, H, np.array([[0.01]]), angles=(0,)), np.array([True]))
    assert nu[0, 0] == pytest.approx(-0.02, abs=1e-12)  # not 2π - 0.02
    assert x[0, 1] == pytest.approx(-0.01, abs=1e-12)  # half the innovation (equal variances)


@pytest.mark.parametrize("beacon_fixes", [False, True], ids=["imu-only", "imu+beacon"])
def test_filter_is_consistent(hop, beacon_fixes):
    """Average NEES at launch, apex and landing inside the 95 % χ² interval of M runs."""
    law, v0 = hop
    M = 200
    launches = Launches(np.tile(START, (M, 1)), np.tile(v0, (M, 1)), np.random.default_rng(5))
    fs = fly_navigated_batch(law, launches, Surface(G, flat), noisy(beacon_fixes))
    assert all(f.flight.landed for f in fs)
    lo, hi = chi2.ppf([0.025, 0.975], N_STATE * M) / M
    for row in (lambda f: 0, lambda f: f.apex_index, lambda f: -1):
        assert all(f.nees_dof[row(f)] == N_STATE for f in fs)
        mean = np.mean([f.nees[row(f)] for f in fs])
        assert lo < mean < hi
    if beacon_fixes:
        nis = np.array([i.nis for f in fs for i in f.innovations])
        n = len(nis)
        lo3, hi3 = chi2.ppf([0.025, 0.975], 3 * n) / n
        assert lo3 < nis.mean() < hi3


def test_altimeter_fixes_are_consistent_and_bound_the_height(hop):
    law, v0 = hop
    M = 60
    imu = ImuModel(rate=50.0, accel_noise=0.02, accel_bias=0.03)
    runs = {}
    for alt in (None, AltimeterModel(rate=10.0, noise=0.01)):
        launches = Launches(np.tile(START, (M, 1)), np.tile(v0, (M, 1)),
                            np.random.default_rng(13))
        runs[alt is None] = fly_navigated_batch(
            law, launches, Surface(G, flat),
            NavSettings(imu=imu, altimeter=alt, launch_velocity_sigma=0.02))
    nis = np.array([i.nis for f in runs[False] for i in f.innovations])
    assert all(i.kind == "altimeter" for f in runs[False] for i in f.innovations)
    lo, hi = chi2.ppf([0.025, 0.975], len(nis)) / len(nis)
    assert lo < nis.mean() < hi

    def dz(fs):
        return np.percentile([abs(f.x_est[-1, 2] - f.x[-1, 2]) for f in fs], 95)

    assert dz(runs[False]) < 0.3 * dz(runs[True])


def _p95(settings, law, v0, M=40, seed=7):
    """95th percentiles of (navigation error at landing, landing miss) over M runs (m)."""
    launches = Launches(np.tile(START, (M, 1)), np.tile(v0, (M, 1)), np.random.default_rng(seed))
    fs = fly_navigated_batch(law, launches, Surface(G, flat), settings)
    return (float(np.percentile([f.nav_error_at_landing for f in fs], 95)),
            float(np.percentile([f.flight.miss for f in fs], 95)))


def test_errors_act_in_the_right_direction(hop):
    law, v0 = hop
    imu = ImuModel(rate=50.0, accel_noise=0.002)
    small = _p95(NavSettings(imu=imu, thruster=ThrusterModel(attitude_error=math.radians(0.2))),
                 law, v0)
    tilted = ThrusterModel(attitude_error=math.radians(2.0))
    large = _p95(NavSettings(imu=imu, thruster=tilted), law, v0)
    assert large[0] > 3 * small[0] and large[1] > 3 * small[1]
    clean = _p95(NavSettings(imu=imu), law, v0)
    biased = _p95(NavSettings(imu=ImuModel(rate=50.0, accel_noise=0.002, accel_bias=0.05)),
                  law, v0)
    assert biased[0] > 3 * clean[0] and biased[1] > 3 * clean[1]
    fixed = _p95(NavSettings(imu=imu, thruster=tilted,
                             beacon=BeaconModel(position=BEACON, rate=5.0, range_noise=0.02)),
                 law, v0)
    assert fixed[0] < 0.5 * large[0] and fixed[1] < 0.5 * large[1]


def test_knowledge_carries_to_the_next_start(hop):
    law, v0 = hop
    s = noisy()
    nav = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(8)), Surface(G, flat), s)
    settle = nav.flight.landing_position + np.array([0.7, -0.2, 0.0])
    k = settle_knowledge(nav, settle, s, np.random.default_rng(9))
    err = nav.x_est[-1, POS] - nav.x[-1, POS]
    assert np.allclose(k.position - settle, err, atol=1e-12)  # the landing's error, carried
    assert np.all(k.estimate[3:6] == 0.0) and np.all(k.covariance[3:6] == 0.0)
    assert np.array_equal(k.errors, nav.knowledge.errors)
    fixes = NavSettings(imu=s.imu, thruster=s.thruster,
                        beacon=BeaconModel(position=BEACON, range_noise=0.01, rest_fixes=20))
    k2 = settle_knowledge(nav, settle, fixes, np.random.default_rng(9))
    assert np.all(k2.position_sigma < 0.5 * k.position_sigma)
    # the next hop starts from the carried estimate
    nxt = fly_navigated(law, Launches.one(settle, v0, np.random.default_rng(10), k2),
                        Surface(G, flat), s)
    assert np.array_equal(nxt.x_est[0, POS], k2.position)


# ------------------------------------------------------------------ bad arguments


@pytest.mark.parametrize("make, match", [
    (lambda: ImuModel(rate=0.0), r"imu\.rate must be a finite number > 0"),
    (lambda: ImuModel(accel_noise=-1.0), r"imu\.accel_noise must be a finite number >= 0"),
    (lambda: ThrusterModel(slew_rate=0.0), r"thruster\.slew_rate"),
    (lambda: BeaconModel(position=(1.0, 2.0)), r"beacon\.position must be three"),
    (lambda: BeaconModel(rest_fixes=-1), r"beacon\.rest_fixes"),
    (lambda: NavSettings(position_sigma=math.nan), r"navigation\.position_sigma"),
])
def test_settings_name_the_bad_field(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_driver_refuses_bad_arguments(hop):
    law, v0 = hop
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        fly_navigated(law, Launches.one(START, v0, None), Surface(G, flat), NavSettings())
    with pytest.raises(TypeError, match="nav_settings must be a NavSettings"):
        fly_navigated(law, Launches.one(START, v0, np.random.default_rng(0)), Surface(G, flat),
                      {"imu": 1})
    with pytest.raises(ValueError, match="v0 must be nonzero"):
        fly_navigated(law, Launches.one(START, np.zeros(3)), Surface(G, flat), None)
    with pytest.raises(ValueError, match="below the ground"):
        fly_navigated(law, Launches.one(START - [0, 0, 1], v0), Surface(G, flat), None)


# ------------------------------------------------------------------ the batched form


def _gens(*seeds):
    return [np.random.default_rng(s) for s in seeds]


def test_the_lean_batch_is_the_flight_with_histories(hop):
    law, v0 = hop
    M = 6
    dv = np.random.default_rng(0).normal(0.0, 0.03, (M, 3))
    R, V = np.tile(START, (M, 1)), v0 + dv
    nb = fly_navigated_runs(law, Launches(R, V, _gens(*range(M))), Surface(G, flat), noisy(True),
                            NavOptions(reference=True))
    fs = fly_navigated_batch(law, Launches(R, V, _gens(*range(M))), Surface(G, flat), noisy(True),
                             NavOptions(reference=True))
    for i, f in enumerate(fs):
        assert np.array_equal(nb.landing_position[i], f.flight.landing_position)
        assert nb.landing_time[i] == f.flight.landing_time
        assert np.array_equal(nb.estimate[i], f.x_est[-1])
        assert np.array_equal(nb.covariance[i], f.covariance)
        assert nb.nav_error_at_landing[i] == pytest.approx(f.nav_error_at_landing, rel=1e-14)
        assert nb.nav_miss[i] == pytest.approx(f.nav_miss, rel=1e-14)
        assert f.nav_miss > 0.0
        rows = (0, f.apex_index, -1)
        np.testing.assert_allclose(nb.nees[i], f.nees[list(rows)], rtol=1e-12)
        assert nb.control_effort[i] == pytest.approx(f.flight.control_effort, rel=1e-12)
        assert nb.delta_v[i] == pytest.approx(f.flight.delta_v, rel=1e-12)
        assert nb.max_lateral_accel[i] == pytest.approx(f.flight.max_lateral_accel, rel=1e-12)


def test_a_run_does_not_depend_on_the_others_of_its_batch(hop):
    law, v0 = hop
    dv = np.random.default_rng(1).normal(0.0, 0.03, (5, 3))
    all5 = fly_navigated_runs(law,
                              Launches(np.tile(START, (5, 1)), v0 + dv, _gens(10, 11, 12, 13, 14)),
                              Surface(G, flat), noisy(True), NavOptions(reference=True))
    two = fly_navigated_runs(law, Launches(np.tile(START, (2, 1)), v0 + dv[[1, 3]], _gens(11, 13)),
                             Surface(G, flat), noisy(True), NavOptions(reference=True))
    for a, b in ((1, 0), (3, 1)):
        assert np.array_equal(all5.landing_position[a], two.landing_position[b])
        assert np.array_equal(all5.reference_landing[a], two.reference_landing[b])
        assert np.array_equal(all5.covariance[a], two.covariance[b])


def test_batched_perfect_sensors_fly_the_truth_and_the_reference_is_the_truth_loop(hop):
    law, v0 = hop
    M = 4
    V = v0 + np.random.default_rng(2).normal(0.0, 0.05, (M, 3))
    R = np.tile(START, (M, 1))
    perfect = NavSettings(imu=ImuModel(rate=100.0), beacon=BeaconModel(position=BEACON,
                                                                       rate=10.0))
    nb = fly_navigated_runs(law, Launches(R, V, _gens(*range(M))), Surface(G, flat), perfect,
                            NavOptions(reference=True))
    truth = fly_navigated_runs(law, Launches(R, V), Surface(G, flat), perfect,
                               NavOptions(truth=True))
    assert nb.landed.all() and truth.landed.all()
    assert np.abs(nb.landing_position - truth.landing_position).max() <= 1e-9
    assert np.abs(nb.landing_time - truth.landing_time).max() <= 1e-9
    assert nb.nav_error_at_landing.max() <= 1e-9
    assert np.array_equal(nb.reference_landing, truth.landing_position)
    # with errors the reference rows are still the truth loop, bit for bit
    noisy_nb = fly_navigated_runs(law, Launches(R, V, _gens(*range(M))), Surface(G, flat),
                                  noisy(True), NavOptions(reference=True))
    ref = fly_navigated_runs(law, Launches(R, V), Surface(G, flat), noisy(True),
                             NavOptions(truth=True))
    assert np.array_equal(noisy_nb.reference_landing, ref.landing_position)
    assert noisy_nb.nav_miss.min() > 1e-3


def test_contact_inside_a_sample_matches_brent():
    from scipy.optimize import brentq

    from hopmission.guidance.navigation.flight import _contact
    from hopmission.guidance.navigation.geometry import hold_step

    rng = np.random.default_rng(4)
    n, dt = 50, 0.02

    def height(x, y):
        return 0.3 * np.sin(0.7 * x) * np.cos(0.4 * y)

    xy = rng.uniform(-5, 5, (n, 2))
    r = np.column_stack([xy, height(xy[:, 0], xy[:, 1]) + rng.uniform(0.001, 0.05, n)])
    v = np.column_stack([rng.uniform(-3, 3, (n, 2)), rng.uniform(-6.0, -3.0, n)])
    u = rng.normal(0.0, 1.0, (n, 3))

    def gap(tau, i):
        rr, _ = hold_step(r[i:i + 1], v[i:i + 1], u[i:i + 1], G, tau)
        return rr[0, 2] - height(rr[:, 0], rr[:, 1])[0]

    f0 = np.array([gap(0.0, i) for i in range(n)])
    f1 = np.array([gap(dt, i) for i in range(n)])
    ok = (f0 > 0) & (f1 < 0)
    assert ok.sum() > 20
    tau = _contact(r[ok], v[ok], u[ok], G, lambda j, x, y: height(x, y), dt, f0[ok], f1[ok])
    ref = [brentq(gap, 0.0, dt, args=(i,), xtol=1e-15) for i in np.flatnonzero(ok)]
    np.testing.assert_allclose(tau, ref, rtol=0, atol=2e-13)


def test_the_preallocated_prediction_is_the_plain_product():
    from hopmission.guidance.navigation.ekf import ImuStep, PredictWork, predict, process_noise
    from hopmission.guidance.navigation.geometry import rotation_matrix

    rng = np.random.default_rng(6)
    M, dt = 7, 0.02
    x = rng.normal(0.0, 0.1, (M, N_STATE))
    A = rng.normal(size=(M, N_STATE, N_STATE))
    P = A @ A.transpose(0, 2, 1)
    f = rng.normal(size=(M, 3))
    imu = noisy().imu
    Q = process_noise(imu, dt)
    work = PredictWork(M, dt)
    xa, Pa, a = predict(x, P, ImuStep(f, dt, Q), G, work=work)
    xb, Pb, b = predict(x, P, ImuStep(f, np.full(M, dt), process_noise(imu, np.full(M, dt))),
                        G)
    np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Pa, Pb, rtol=1e-13, atol=1e-15)
    # an independent Jacobian: finite differences of the mean step
    R = rotation_matrix(x[:, 9:12])
    assert np.allclose(a, np.einsum("mij,mj->mi", R, f - x[:, 6:9]), atol=1e-15)
    def jacobian(x0):
        J = np.empty((N_STATE, N_STATE))
        h = 1e-6
        for j in range(N_STATE):
            e = np.zeros(N_STATE)
            e[j] = h
            xp, _, _ = predict(x0 + e, P[:1], ImuStep(f[:1], dt, Q), G)
            xm, _, _ = predict(x0 - e, P[:1], ImuStep(f[:1], dt, Q), G)
            J[:, j] = (xp[0] - xm[0]) / (2 * h)
        return J

    # the Jacobian of the mean step by finite differences (the attitude columns are the
    # small-rotation ones, exact where the estimated attitude error is zero)
    other = np.r_[0:9, 12:15]
    np.testing.assert_allclose(work.F[0][:, other], jacobian(x[:1])[:, other], rtol=0,
                               atol=1e-8)
    x0 = x[:1].copy()
    x0[:, 9:12] = 0.0
    w0 = PredictWork(1, dt)
    predict(x0, P[:1], ImuStep(f[:1], dt, Q), G, work=w0)
    np.testing.assert_allclose(w0.F[0], jacobian(x0), rtol=0, atol=1e-8)
    # a second call writes the other array: the first result survives
    Pa0 = Pa.copy()
    predict(xa, Pa, ImuStep(f, dt, Q), G, work=work)
    assert np.array_equal(Pa, Pa0)


@pytest.mark.parametrize("beacon_fixes", [False, True], ids=["imu-only", "imu+beacon"])
def test_a_500_run_campaign_is_consistent(beacon_fixes):
    """Average NEES at launch, apex and landing inside the 95 % χ² interval of 500 runs,
    over a whole campaign (dispersed launches, a thrust scale error, the reference rows)."""
    from hopmission.planner.execute.campaign import run_campaign
    from hopmission.planner.mission import parse_mission

    beacon = ("  beacon: {position: [-3, 2, 0.5], rate: 5, range_noise: 0.05, "
              "bearing_noise_deg: 0.2}\n") if beacon_fixes else ""
    m = parse_mission(
        "name: consistency\ngravity: 4.9\nterrain: {type: flat, restitution: 0.3}\n"
        "robot: {launch_angle_deg: 50}\nplanner: {impact_angle_deg: -60, routing: off}\n"
        "dispersions: {launch_angle_deg: 0.5, launch_speed: 0.05, thrust_scale: 0.03}\n"
        "waypoints: [[0, 0], [12, 5]]\nnavigation:\n"
        "  imu: {rate: 50, accel_noise: 0.02, accel_bias: 0.02, accel_bias_walk: 0.002,\n"
        "        gyro_noise_deg: 0.1, gyro_bias_deg: 0.05, gyro_bias_walk_deg: 0.01}\n"
        "  thruster: {attitude_error_deg: 2, slew_rate_deg: 90, max_accel: 5}\n" + beacon
        + "  position_sigma: 0.05\n  launch_velocity_sigma: 0.02\n")
    runs = 500
    c = run_campaign(m, runs, seed=11, workers=1)
    assert c.table.hops_done.min() == 1
    lo, hi = chi2.ppf([0.025, 0.975], N_STATE * runs) / runs
    mean = c.summary()["hops"][0]["nees_mean"]
    d = c.table.data
    for where in ("launch", "apex", "landing"):
        assert mean[where] == pytest.approx(d[f"nees_{where}"][:, 0].mean(), rel=1e-12)
        assert lo < mean[where] < hi, (where, mean[where], lo, hi)


def test_guidance_rate_holds_the_command_between_its_samples(hop):
    """``guidance_rate``: the law is evaluated every ``period`` IMU samples and its command
    held; at the IMU rate it is the flight of ``None`` exactly; a slower loop still lands
    near the aim."""
    import dataclasses

    law, v0 = hop
    s = noisy(beacon_fixes=True)
    base = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(4)), Surface(G, flat),
                         s)
    same = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(4)), Surface(G, flat),
                         dataclasses.replace(s, guidance_rate=50.0))
    np.testing.assert_array_equal(same.r, base.r)
    slow = dataclasses.replace(s, guidance_rate=10.0)
    assert slow.guidance_period == 5
    f = fly_navigated(law, Launches.one(START, v0, np.random.default_rng(4)), Surface(G, flat),
                      slow)
    u = f.u_cmd[: 5 * ((len(f.u_cmd) - 1) // 5)].reshape(-1, 5, 3)
    np.testing.assert_array_equal(u, np.repeat(u[:, :1], 5, axis=1))  # held over 5 samples
    assert not np.array_equal(u[:, 0], np.roll(u[:, 0], 1, axis=0))  # and re-evaluated
    assert np.linalg.norm(f.flight.landing_position[:2] - AIM[:2]) < 0.3
    with pytest.raises(ValueError, match=r"navigation\.guidance_rate must be a finite number > 0"):
        NavSettings(guidance_rate=0.0)


def test_the_covariance_window_is_the_product_of_its_samples():
    """A window of n samples against n one-sample predictions: the same covariance (to
    rounding) without the error states' walks; with them, within a small part of the
    window's own process noise (their in-window coupling through the thrust, left out, of
    relative order ``(|â| n Δt)² σ_g² / σ_a²``); a subset of rows is the same as all."""
    from hopmission.guidance.navigation.ekf import (
        CovarianceWindow,
        ImuStep,
        predict,
        process_noise,
        propagate_mean,
    )

    rng = np.random.default_rng(8)
    M, dt, n = 5, 0.02, 9
    walks = noisy().imu
    for imu in (ImuModel(rate=50.0, accel_noise=0.02), walks):
        x = rng.normal(0.0, 0.05, (M, N_STATE))
        A = rng.normal(size=(M, N_STATE, N_STATE))
        P0 = A @ A.transpose(0, 2, 1) * 1e-3
        window, xs, Ps = CovarianceWindow(M, dt, imu), x.copy(), P0.copy()
        for _ in range(n):
            f = rng.normal(0.0, 3.0, (M, 3))
            xn, a, R = propagate_mean(xs, f, G, dt)
            window.add(R, a)
            xp, Ps, _ = predict(xs, Ps, ImuStep(f, dt, process_noise(imu, dt)), G)
            assert np.array_equal(xp, xn)
            xs = xn
        Pw = window.covariance(P0)
        scale = np.abs(Ps).max()
        err = np.abs(Pw - Ps).max()
        if imu is walks:
            noise = np.abs(process_noise(imu, dt, n)).max()
            bound = n * n * dt * dt * 25.0 * imu.gyro_noise**2 / imu.accel_noise**2
            assert 1e-13 * scale < err < bound * noise  # left out, and small
        else:
            assert err < 1e-13 * scale
        np.testing.assert_allclose(window.covariance(P0, np.array([3, 1])), Pw[[3, 1]],
                                   rtol=0, atol=1e-14 * scale)
        window.reset()
        assert np.array_equal(window.covariance(Ps), Ps)


def test_the_process_noise_of_n_samples_sums_the_carried_noise():
    """``process_noise(imu, dt, n)`` against the brute-force sum ``Σ Φ₀ᵐ Q Φ₀ᵐᵀ`` of the
    transition without the thrust and attitude terms."""
    from hopmission.guidance.navigation.ekf import WindowSums, process_noise, transition

    imu, dt = noisy().imu, 0.02
    Q = process_noise(imu, dt)
    F0 = transition(dt, WindowSums(1, np.zeros((1, 3, 3)), np.zeros((1, 3))))[0]
    for n in (1, 2, 7):
        ref, Fm = np.zeros_like(Q), np.eye(N_STATE)
        for _ in range(n):
            ref += Fm @ Q @ Fm.T
            Fm = F0 @ Fm
        np.testing.assert_allclose(process_noise(imu, dt, n), ref, rtol=1e-12, atol=1e-22)
        np.testing.assert_allclose(process_noise(imu, np.full(2, dt), n)[1], ref, rtol=1e-12,
                                   atol=1e-22)


def test_the_covariance_steps_leave_the_filter_as_at_every_sample(hop, monkeypatch):
    """The flight with the covariance stepped every few samples against the filter stepped
    at every IMU sample (``COVARIANCE_RATE`` at the IMU rate): the same flights and NEES to
    far below their spread, and both consistent."""
    from hopmission.guidance.navigation import ekf

    law, v0 = hop
    M = 100
    R, V = np.tile(START, (M, 1)), np.tile(v0, (M, 1))
    s = noisy(beacon_fixes=True)
    assert ekf.covariance_period(s.imu.rate) > 5
    runs = {}
    for key, rate in (("window", ekf.COVARIANCE_RATE), ("every", s.imu.rate)):
        monkeypatch.setattr(ekf, "COVARIANCE_RATE", rate)
        runs[key] = fly_navigated_runs(law, Launches(R, V, _gens(*range(M))), Surface(G, flat), s)
    a, b = runs["window"], runs["every"]
    assert ekf.covariance_period(s.imu.rate) == 1
    moved = np.abs(a.landing_position - b.landing_position).max()
    assert 0.0 < moved < 0.01 * np.median(b.nav_error_at_landing)
    assert np.abs(a.covariance - b.covariance).max() < 2e-3 * np.abs(b.covariance).max()
    np.testing.assert_allclose(a.nees, b.nees, rtol=1e-2)
    lo, hi = chi2.ppf([0.025, 0.975], N_STATE * M) / M
    assert np.abs(a.nees.mean(axis=0) - b.nees.mean(axis=0)).max() < 0.05 * (hi - lo)
    for nb in (a, b):
        assert np.all((lo < nb.nees.mean(axis=0)) & (nb.nees.mean(axis=0) < hi))


def test_recorded_covariances_do_not_depend_on_the_batch(hop):
    """The σ and NEES histories of a run flown among many (stepped at each sample) and among
    few (stepped from the window's sums, many samples at once) are the same."""
    from hopmission.guidance.navigation.flight import NEES_BATCH

    law, v0 = hop
    M = NEES_BATCH + 4
    dv = np.random.default_rng(3).normal(0.0, 0.03, (M, 3))
    many = fly_navigated_batch(law, Launches(np.tile(START, (M, 1)), v0 + dv, _gens(*range(M))),
                               Surface(G, flat), noisy(True))
    few = fly_navigated_batch(law, Launches(np.tile(START, (2, 1)), v0 + dv[[5, M - 1]],
                                            _gens(5, M - 1)), Surface(G, flat), noisy(True))
    for a, b in ((many[5], few[0]), (many[M - 1], few[1])):
        assert np.array_equal(a.r, b.r)
        np.testing.assert_allclose(a.sigma, b.sigma, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(a.nees, b.nees, rtol=1e-10)
        assert np.array_equal(a.covariance, b.covariance)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_update_matches_the_information_form_for_every_fix_size(m):
    """Fixes of 1, 2 and 3 values (the 1 and 3 of the altimeter and the beacon take the gain
    from a closed-form inverse) on some runs of a batch, against the information form; the
    runs outside the mask are untouched."""
    rng = np.random.default_rng(10 + m)
    M = 5
    A = rng.normal(size=(M, N_STATE, N_STATE))
    P = A @ A.transpose(0, 2, 1) + np.eye(N_STATE)
    H = rng.normal(size=(M, m, N_STATE))
    Rm = np.diag(rng.uniform(0.01, 1.0, m))
    x = rng.normal(size=(M, N_STATE))
    z = rng.normal(size=(M, m))
    zp = np.einsum("kij,kj->ki", H, x)
    mask = np.array([True, False, True, True, False])
    x0, P0 = x.copy(), P.copy()
    update(x, P, Fix(z, zp, H, Rm), mask)
    for i in range(M):
        if not mask[i]:
            assert np.array_equal(x[i], x0[i]) and np.array_equal(P[i], P0[i])
            continue
        Ri = np.linalg.inv(Rm)
        P_ref = np.linalg.inv(np.linalg.inv(P0[i]) + H[i].T @ Ri @ H[i])
        x_ref = x0[i] + P_ref @ H[i].T @ Ri @ (z[i] - zp[i])
        np.testing.assert_allclose(P[i], P_ref, rtol=0, atol=1e-10 * np.abs(P_ref).max())
        np.testing.assert_allclose(x[i], x_ref, rtol=0, atol=1e-10 * np.abs(x_ref).max())
