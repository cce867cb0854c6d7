"""Launch rules, thruster direction / attitude correction (section 4.1), velocity frames."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hopmission.guidance import (
    InfeasibleHop,
    attitude_correction,
    ballistic_launch_speed,
    direction,
    hop_frame,
    lateral_components,
    launch_velocity,
    seed_launch_speed,
    thruster_direction,
    velocity_frame,
)

START = np.array([30.0, 20.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(st.floats(20, 75), st.floats(5, 80), st.floats(-5, 5), st.floats(1.6, 9.8))
def test_ballistic_speed_arc_passes_through_aim(gi_deg, d, dz, g):
    gi = math.radians(gi_deg)
    aim = START + [d * 0.6, d * 0.8, dz]
    if math.tan(gi) <= dz / d:
        with pytest.raises(InfeasibleHop, match="cannot reach the aim"):
            ballistic_launch_speed(START, aim, gi, g)
        return
    V = ballistic_launch_speed(START, aim, gi, g)
    v0 = launch_velocity(START, aim, gi, V)
    t = d / math.hypot(v0[0], v0[1])  # time to cover the horizontal distance
    p = START + v0 * t + 0.5 * np.array([0, 0, -g]) * t * t
    np.testing.assert_allclose(p, aim, atol=1e-9 * max(1.0, d))


def test_ballistic_speed_unreachable_names_the_limit():
    with pytest.raises(InfeasibleHop, match=r"tan γ_i > Δz/d = 0\.5000"):
        ballistic_launch_speed([0, 0, 0], [10, 0, 5], math.radians(26.0), 9.8)
    with pytest.raises(InfeasibleHop, match="same vertical"):
        ballistic_launch_speed([0, 0, 0], [0, 0, 5], math.radians(60.0), 9.8)


def test_seed_formula_equals_ballistic_on_level_ground_and_paper_value():
    aim = np.array([50.0, 50.0, 0.0])
    for gi in (30, 50, 70):
        a = seed_launch_speed(START, aim, math.radians(gi), 4.9)
        b = ballistic_launch_speed(START, aim, math.radians(gi), 4.9)
        assert a == pytest.approx(b, rel=1e-12)
    # the README example: γ_i = 50°, paper case geometry -> 13.39 m/s
    assert seed_launch_speed(START, aim, math.radians(50), 4.9) == pytest.approx(13.39, abs=5e-3)
    # with a rise the seed ignores Δz: the unguided arc falls short
    rise = np.array([50.0, 50.0, 3.0])
    assert seed_launch_speed(START, rise, math.radians(70), 4.9, math.radians(15)) < (
        ballistic_launch_speed(START, rise, math.radians(70), 4.9)
    )


def test_thruster_direction_sides():
    g = np.radians([-30.0, 10.0, 60.0])
    np.testing.assert_allclose(np.degrees(thruster_direction(g, [1.0, 0.0, 2.0])), [60, 100, 150])
    np.testing.assert_allclose(
        np.degrees(thruster_direction(g, [-1.0, -2.0, -0.1])), [-120, -80, -30]
    )


def test_attitude_correction_section_4_1():
    lo, hi = math.radians(-60.0), math.radians(120.0)
    th = np.radians([150.0, 100.0, -30.0, -100.0])
    alpha = np.degrees(attitude_correction(th, lo, hi))
    np.testing.assert_allclose(alpha, [30.0, 0.0, 0.0, -40.0])
    # the paper's negative-case formula α = −(θ_min + |θ_d|) gives the same number
    assert -(math.degrees(lo) + abs(math.degrees(th[3]))) == pytest.approx(alpha[3])
    np.testing.assert_array_equal(attitude_correction(th), np.zeros(4))


@settings(max_examples=50, deadline=None)
@given(st.floats(-89.9, 89.9), st.floats(-180, 180), st.floats(0.1, 50))
def test_hop_frame_equals_velocity_frame_in_the_plane(gamma_deg, psi_deg, speed):
    gam, psi = math.radians(gamma_deg), math.radians(psi_deg)
    v = speed * direction(gam, psi)
    t1, nv1, nh1 = velocity_frame(v)
    t2, nv2, nh2 = hop_frame(v, psi)
    np.testing.assert_allclose(np.stack([t1, nv1, nh1]), np.stack([t2, nv2, nh2]), atol=1e-9)
    M = np.stack([t2, nv2, nh2])
    np.testing.assert_allclose(M @ M.T, np.eye(3), atol=1e-12)


def test_hop_frame_defined_for_vertical_velocity():
    t, nv, nh = hop_frame(np.array([0.0, 0.0, -7.0]), math.radians(40.0))
    np.testing.assert_allclose(
        nv, [math.cos(math.radians(40)), math.sin(math.radians(40)), 0.0], atol=1e-12
    )
    np.testing.assert_allclose(np.cross(nv, t), nh)
    u_v, u_h = lateral_components(3.0 * nv + 2.0 * nh + 5.0 * t, [0, 0, -7.0], math.radians(40))
    assert (u_v, u_h) == pytest.approx((3.0, 2.0))


def test_hop_frame_scalar_takes_the_callers_speed_to_the_bit():
    from hopmission.guidance.frames import hop_frame_scalar

    rng = np.random.default_rng(3)
    vx, vy, vz = rng.normal(0.0, 6.0, (3, 40))
    lx, ly = -math.sin(0.7), math.cos(0.7)
    speed = np.sqrt(vx * vx + vy * vy + vz * vz)
    alone = hop_frame_scalar((vx, vy, vz), (lx, ly), np.sqrt)
    given_speed = hop_frame_scalar((vx, vy, vz), (np.asarray(lx), np.asarray(ly)), np.sqrt, speed)
    for a, b in zip(alone, given_speed, strict=True):
        assert a.tobytes() == b.tobytes()
    # on floats: the speed given is the one used (twice |v| halves n_h = n_v x v / |v|)
    assert hop_frame_scalar((3.0, 4.0, 0.0), (0.0, 1.0)) == pytest.approx(
        (0.0, 0.0, 1.0, -0.8, 0.6, 0.0), abs=1e-15)
    assert hop_frame_scalar((3.0, 4.0, 0.0), (0.0, 1.0), math.sqrt, 10.0) == pytest.approx(
        (0.0, 0.0, 1.0, -0.4, 0.3, 0.0), abs=1e-15)
