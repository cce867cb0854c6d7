"""Batched flights (hopmission.guidance.batch): agreement with the scalar flight, independence of
runs."""

import math

import numpy as np
import pytest

from hopmission.guidance import (
    GenexLaw,
    Hop,
    LawSettings,
    Solver,
    Surface,
    Thruster,
    ballistic_launch_speed,
    fly,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.batch import BELOW_GROUND, LANDED, LEFT_TERRAIN, Runs, fly_batch
from hopmission.guidance.laws.base import Moves

G = 4.9
START = np.array([30.0, 20.0, 0.0])


def ramp(dz):
    def height(x, y):
        return dz * ((x - 30.0) * 20.0 + (y - 20.0) * 30.0) / (20.0**2 + 30.0**2)

    return height


def launches(gi, aim, V, n, seed, sigma_deg=2.0, sigma_v=0.02):
    rng = np.random.default_rng(seed)
    dg = rng.normal(0.0, math.radians(sigma_deg), n)
    dpsi = rng.normal(0.0, math.radians(sigma_deg), n)
    dv = rng.normal(0.0, sigma_v, n)
    return np.array([launch_velocity(START, aim, gi + a, V * (1 + b), c)
                     for a, b, c in zip(dg, dv, dpsi, strict=True)])


@pytest.mark.parametrize("gi,gf,dz", [(30, -90, 3.0), (50, -70, 0.0), (70, -30, 0.0),
                                      (70, -50, 3.0)])
def test_batch_equals_scalar_flight(gi, gf, dz):
    aim = np.array([50.0, 50.0, dz])
    gi = math.radians(gi)
    V = ballistic_launch_speed(START, aim, gi, G)
    law = prepare_hop(Hop(START, aim, gi, math.radians(gf)), G, speed=V)
    n = 24
    v0 = launches(gi, aim, V, n, seed=int(dz) + 7)
    scale = 1.0 + np.random.default_rng(3).normal(0.0, 0.05, n)
    h = ramp(dz)
    bf = fly_batch(law, Runs(np.tile(START, (n, 1)), v0, thrust_scale=scale), Surface(G, height=h))
    assert np.all(bf.status == LANDED)
    for i in range(n):
        f = fly(law, START, v0[i], Surface(G, h), thruster=Thruster(scale=scale[i]))
        assert f.landed
        np.testing.assert_allclose(bf.landing_position[i], f.landing_position, atol=1e-6)
        np.testing.assert_allclose(bf.landing_velocity[i], f.landing_velocity, atol=1e-6)
        assert bf.landing_time[i] == pytest.approx(f.landing_time, abs=1e-7)
        assert bf.control_effort[i] == pytest.approx(f.control_effort, rel=1e-5, abs=1e-7)
        assert bf.delta_v[i] == pytest.approx(f.delta_v, rel=1e-5, abs=1e-7)
        # the thrust is lateral: V² = V0² - 2 g Δz at contact
        vl, v00 = bf.landing_velocity[i], v0[i]
        dzl = bf.landing_position[i, 2] - START[2]
        assert vl @ vl == pytest.approx(v00 @ v00 - 2 * G * dzl, rel=1e-5)
        # on the ground at contact
        assert bf.landing_position[i, 2] == pytest.approx(
            h(bf.landing_position[i, 0], bf.landing_position[i, 1]), abs=1e-9)


def test_a_run_does_not_depend_on_its_batch():
    aim = np.array([50.0, 50.0, 0.0])
    gi = math.radians(50)
    V = ballistic_launch_speed(START, aim, gi, G)
    law = prepare_hop(Hop(START, aim, gi, math.radians(-60)), G, speed=V)
    v0 = launches(gi, aim, V, 40, seed=11)
    h = ramp(0.0)
    whole = fly_batch(law, Runs(np.tile(START, (40, 1)), v0), Surface(G, height=h))
    for i in (0, 17, 39):
        alone = fly_batch(law, Runs(START[None, :], v0[i:i + 1]), Surface(G, height=h))
        assert np.array_equal(alone.landing_position[0], whole.landing_position[i])
        assert alone.control_effort[0] == whole.control_effort[i]
    part = fly_batch(law, Runs(np.tile(START, (7, 1)), v0[10:17]), Surface(G, height=h))
    assert np.array_equal(part.landing_position, whole.landing_position[10:17])


def test_recorded_histories_match_the_scalar_flight():
    aim = np.array([50.0, 50.0, 3.0])
    gi = math.radians(50)
    V = ballistic_launch_speed(START, aim, gi, G)
    law = prepare_hop(Hop(START, aim, gi, math.radians(-70)), G, speed=V)
    v0 = launches(gi, aim, V, 3, seed=2)
    h = ramp(3.0)
    bf = fly_batch(law, Runs(np.tile(START, (3, 1)), v0), Surface(G, height=h), record=True)
    for i, fb in enumerate(bf.flights):
        f = fly(law, START, v0[i], Surface(G, h))
        assert fb.landed and fb.t.size == f.t.size
        np.testing.assert_allclose(fb.r, f.r, atol=1e-6)
        np.testing.assert_allclose(fb.u_v, f.u_v, atol=1e-5)
        assert fb.miss == pytest.approx(f.miss, abs=1e-6)
        assert fb.max_lateral_accel == pytest.approx(bf.max_lateral_accel[i], rel=1e-12)


def test_statuses_and_scalar_fallback():
    aim = np.array([50.0, 50.0, 0.0])
    gi = math.radians(50)
    V = ballistic_launch_speed(START, aim, gi, G)
    law = prepare_hop(Hop(START, aim, gi, math.radians(-60)), G, speed=V)

    def island(x, y):  # the terrain ends at x = 45
        return np.where(x < 45.0, 0.0, np.nan)

    r0 = np.array([START, START + [0, 0, -1.0]])
    v0 = np.array([launch_velocity(START, aim, gi, V)] * 2)
    bf = fly_batch(law, Runs(r0, v0), Surface(G, height=island))
    assert bf.status.tolist() == [LEFT_TERRAIN, BELOW_GROUND]
    assert not bf.landed.any()
    # launches far off the plan hand over to the GENEX fallback, batched, as the scalar law
    v_bad = np.array([launch_velocity(START, aim, gi + math.radians(a), V * b)
                      for a, b in ((25, 0.8), (-20, 0.7), (10, 1.3))])
    bf = fly_batch(law, Runs(np.tile(START, (3, 1)), v_bad), Surface(G, height=ramp(0.0)))
    assert np.all(bf.status == LANDED) and not bf.scalar.any()
    for i in range(3):
        f = fly(law, START, v_bad[i], Surface(G, ramp(0.0)))
        np.testing.assert_allclose(bf.landing_position[i], f.landing_position, atol=1e-6)
        assert bf.control_effort[i] == pytest.approx(f.control_effort, rel=1e-5)


@pytest.mark.parametrize("mode,n", [("min_effort", 0), ("min_effort", 2), ("range", 1)])
def test_genex_laws_batched_equal_scalar(mode, n):
    aim = np.array([50.0, 50.0, 3.0])
    gi = math.radians(50)
    V = ballistic_launch_speed(START, aim, gi, G)
    glaw = GenexLaw(aim, math.radians(-70), math.atan2(30.0, 20.0), G,
                    LawSettings(time_to_go=mode, order=n))
    v0 = launches(gi, aim, V, 12, seed=5)
    bf = fly_batch(glaw, Runs(np.tile(START, (12, 1)), v0, thrust_scale=0.97),
                   Surface(G, height=ramp(3.0)))
    assert not bf.scalar.any() and bf.landed.all()
    for i in range(12):
        f = fly(glaw, START, v0[i], Surface(G, ramp(3.0)), thruster=Thruster(scale=0.97))
        np.testing.assert_allclose(bf.landing_position[i], f.landing_position, atol=1e-6)
        assert bf.control_effort[i] == pytest.approx(f.control_effort, rel=1e-5)


def test_bad_inputs():
    aim = np.array([50.0, 50.0, 0.0])
    gi = math.radians(50)
    V = ballistic_launch_speed(START, aim, gi, G)
    law = prepare_hop(Hop(START, aim, gi, math.radians(-60)), G, speed=V)
    v0 = launch_velocity(START, aim, gi, V)[None, :]
    with pytest.raises(ValueError, match=r"thrust_scale \(times Thruster.scale\) must be finite"):
        fly_batch(law, Runs(START[None, :], v0, thrust_scale=[0.0]), Surface(G, height=ramp(0.0)))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        fly_batch(law, Runs(START[None, :], np.zeros((2, 3))), Surface(G, height=ramp(0.0)))
    with pytest.raises(ValueError, match="must be nonzero"):
        fly_batch(law, Runs(START[None, :], np.zeros((1, 3))), Surface(G, height=ramp(0.0)))
    with pytest.raises(ValueError, match="Thruster.scale must be a finite number > 0"):
        fly(law, START, v0[0], Surface(G, ramp(0.0)), thruster=Thruster(scale=-1.0))
    # the settings objects: a batch needs the ground on arrays, integrates with dp45 only, and
    # has as many moves as runs; a flight needs a ground
    with pytest.raises(ValueError, match="Surface.height"):
        fly_batch(law, Runs(START[None, :], v0), Surface(G, ramp(0.0)))
    with pytest.raises(ValueError, match="'dp45' only"):
        fly_batch(law, Runs(START[None, :], v0), Surface(G, height=ramp(0.0)),
                  solver=Solver(method="RK45"))
    with pytest.raises(ValueError, match="2 moves for 1 runs"):
        Runs(START[None, :], v0, moves=Moves(np.zeros(2), np.zeros((2, 3))))
    with pytest.raises(ValueError, match="give ground"):
        fly(law, START, v0[0], Surface(G))
