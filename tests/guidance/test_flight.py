"""Guided flight acceptance: accuracy, energy, launch errors, zero-effort arc."""

import math

import numpy as np
import pytest
from conftest import GRID, START, grid_id
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from profiles import examples

from hopmission.guidance import (
    Hop,
    InfeasibleHop,
    Launch,
    LawSettings,
    Solver,
    Surface,
    Thruster,
    ballistic_launch_speed,
    fly,
    fly_hop,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.flight import MIN_SURFACE_ANGLE

MISS_TOL = 0.05  # m
ANGLE_TOL = math.radians(0.5)


def check_landing(f, g):
    """The acceptance checks every flown hop must meet."""
    assert f.landed, f.message
    assert f.miss < MISS_TOL, f"miss {f.miss:.4f} m"
    assert abs(f.impact_angle_error) < ANGLE_TOL, (
        f"γ_f error {math.degrees(f.impact_angle_error):.3f}°"
    )
    # energy: thrust is lateral, so V² = V0² − 2 g Δz
    V2 = float(f.landing_velocity @ f.landing_velocity)
    V02 = float(f.v[0] @ f.v[0])
    expected = V02 - 2.0 * g * (f.landing_position[2] - f.r[0, 2])
    assert abs(V2 - expected) / expected < 1e-4
    for name in ("t", "r", "v", "gamma", "psi", "u_v", "u_h", "theta_d", "alpha", "t_go"):
        assert np.all(np.isfinite(getattr(f, name))), name
    for name in ("control_effort", "delta_v", "flight_time", "max_lateral_accel"):
        assert math.isfinite(getattr(f, name)), name


@pytest.mark.parametrize("case", GRID, ids=grid_id)
def test_acceptance_grid_default_time_to_go(case, paper_hop):
    start, aim, gi, gf, g = paper_hop(*case)
    f = fly_hop(Hop(start, aim, gi, gf), Surface(g))
    check_landing(f, g)
    # the histories sample the whole flight and end on the contact
    assert f.t[0] == 0.0 and f.t[-1] == pytest.approx(f.landing_time)
    np.testing.assert_allclose(f.r[-1], f.landing_position)


@pytest.mark.parametrize("error_deg", [-5.0, 5.0])
@pytest.mark.parametrize("case", GRID, ids=grid_id)
def test_launch_angle_error_paper_case_2(case, error_deg, paper_hop):
    """Plan for γ_i, launch at γ_i ± 5°: the guidance still lands with the same accuracy."""
    start, aim, gi, gf, g = paper_hop(*case)
    f = fly_hop(Hop(start, aim, gi, gf), Surface(g),
                launch=Launch(error=(math.radians(error_deg), 0.0, 0.0)))
    check_landing(f, g)
    assert f.gamma[0] == pytest.approx(gi + math.radians(error_deg), abs=1e-12)


@pytest.mark.parametrize("gi", [30, 50, 70])
@pytest.mark.parametrize("rise", [0.0, 3.0])
def test_unguided_impact_angle_costs_no_effort(gi, rise):
    aim = np.array([50.0, 50.0, rise])
    g = 4.9
    gam = math.radians(gi)
    V = ballistic_launch_speed(START, aim, gam, g)
    vx, vz0 = V * math.cos(gam), V * math.sin(gam)
    gamma_b = math.atan2(-math.sqrt(vz0 * vz0 - 2 * g * rise), vx)
    f = fly_hop(Hop(START, aim, gam, gamma_b), Surface(g))
    check_landing(f, g)
    assert f.control_effort < 1e-3


def test_heading_error_corrected_out_of_plane():
    aim = np.array([50.0, 50.0, 0.0])
    f = fly_hop(Hop(START, aim, math.radians(50), math.radians(-60)), Surface(4.9),
                launch=Launch(error=(0.0, math.radians(3.0), 0.02)))
    check_landing(f, 4.9)
    assert np.max(np.abs(f.u_h)) > 0.1  # the horizontal channel did the work


def test_contact_is_located_on_the_ground_not_by_overshoot():
    aim = np.array([50.0, 50.0, 3.0])

    def ground(x, y):  # the plane through start and aim, as fly_hop's default
        s = ((x - 30.0) * 20.0 + (y - 20.0) * 30.0) / (20.0**2 + 30.0**2)
        return 3.0 * s

    f = fly_hop(Hop(START, aim, math.radians(50), math.radians(-70)), Surface(4.9, ground))
    p = f.landing_position
    assert abs(p[2] - ground(p[0], p[1])) < 1e-9


def test_flight_from_an_arbitrary_state():
    """Closed loop from a mid-air state that is not on any plan."""
    aim = np.array([50.0, 50.0, 0.0])
    law = prepare_hop(Hop(START, aim, math.radians(50), math.radians(-80)), 4.9,
                      speed=ballistic_launch_speed(START, aim, math.radians(50), 4.9))
    r0 = np.array([36.0, 29.0, 5.0])
    v0 = np.array([4.0, 5.0, 6.5])
    f = fly(law, r0, v0, Surface(4.9, lambda x, y: 0.0))
    check_landing(f, 4.9)


@pytest.mark.parametrize("mode", ["min_effort", "range"])
@pytest.mark.parametrize("n", [0, 1])
def test_genex_time_to_go_modes_fly_to_the_ground(mode, n):
    """The non-default modes stay selectable and land near the aim (they are measured in bench/)."""
    aim = np.array([50.0, 50.0, 0.0])
    f = fly_hop(Hop(START, aim, math.radians(50), math.radians(-60)), Surface(4.9),
                settings=LawSettings(time_to_go=mode, order=n))
    assert f.landed and f.miss < 0.5
    assert abs(math.degrees(f.impact_angle_error)) < 3.0
    assert np.all(np.isfinite(f.u_v)) and np.all(np.isfinite(f.t_go))


def test_saturation_limits_the_applied_command():
    aim = np.array([50.0, 50.0, 0.0])
    free = fly_hop(Hop(START, aim, math.radians(30), math.radians(-80)), Surface(4.9))
    limit = 0.8 * free.max_lateral_accel
    f = fly_hop(Hop(START, aim, math.radians(30), math.radians(-80)), Surface(4.9),
                thruster=Thruster(max_lateral_accel=limit))
    assert f.max_lateral_accel <= limit * (1 + 1e-9)
    check_landing(f, 4.9)  # the plan respects the limit, so accuracy is kept


def test_saturation_below_what_the_hop_needs_is_infeasible():
    aim = np.array([50.0, 50.0, 0.0])
    with pytest.raises(InfeasibleHop, match="thruster limit"):
        fly_hop(Hop(START, aim, math.radians(30), math.radians(-90)), Surface(4.9),
                thruster=Thruster(max_lateral_accel=0.5))


def test_attitude_correction_recorded_per_step():
    aim = np.array([50.0, 50.0, 0.0])
    lim = (math.radians(-100.0), math.radians(100.0))
    f = fly_hop(Hop(START, aim, math.radians(70), math.radians(-30)), Surface(4.9),
                thruster=Thruster(elevation=lim))
    outside = (f.theta_d > lim[1]) | (f.theta_d < lim[0])
    assert outside.any() and (~outside).any()
    np.testing.assert_allclose(f.alpha[~outside], 0.0)
    np.testing.assert_allclose(np.clip(f.theta_d - f.alpha, *lim), f.theta_d - f.alpha, atol=1e-12)
    # the thruster points normal to the velocity: θ_d − γ = ±90°
    np.testing.assert_allclose(np.abs(f.theta_d - f.gamma), math.pi / 2, atol=1e-12)


hops = st.tuples(
    st.floats(20, 75),  # γ_i (deg)
    st.floats(-90, -20),  # γ_f (deg)
    st.floats(5, 80),  # d (m)
    st.floats(-5, 5),  # Δz (m)
    st.floats(1.6, 9.8),  # g (m/s²)
    st.floats(0, 2 * math.pi),  # heading
)


@settings(
    max_examples=examples(40),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(hops)
def test_random_feasible_hops_land_or_raise_documented_error(hop):
    gi, gf, d, dz, g, psi = hop
    start = np.array([10.0, -20.0, 1.0])
    aim = start + np.array([d * math.cos(psi), d * math.sin(psi), dz])
    ramp = math.atan2(dz, d)  # the default ground is the plane through start and aim
    try:
        f = fly_hop(Hop(start, aim, math.radians(gi), math.radians(gf)), Surface(g))
    except InfeasibleHop as exc:
        # the documented causes: the launch cannot reach the aim, or the ground is in the way
        unreachable = math.tan(math.radians(gi)) <= dz / d
        grazing_in = math.radians(gf) > ramp - MIN_SURFACE_ANGLE
        grazing_out = math.radians(gi) < ramp + MIN_SURFACE_ANGLE
        assert unreachable or grazing_in or grazing_out, str(exc)
        return
    check_landing(f, g)


def test_initial_state_validation():
    aim = np.array([50.0, 50.0, 0.0])
    law = prepare_hop(Hop(START, aim, 0.8, -1.0), 4.9, speed=15.0)
    with pytest.raises(ValueError, match="must be finite"):
        fly(law, [np.nan, 0, 0], [1, 0, 1], Surface(4.9, lambda x, y: 0.0))
    with pytest.raises(ValueError, match="nonzero"):
        fly(law, START, [0, 0, 0], Surface(4.9, lambda x, y: 0.0))
    with pytest.raises(InfeasibleHop, match="below the ground"):
        fly(law, START - [0, 0, 1], launch_velocity(START, aim, 0.8, 15.0),
            Surface(4.9, lambda x, y: 0.0))
    with pytest.raises(ValueError, match="time_to_go must be one of"):
        prepare_hop(Hop(START, aim, 0.8, -1.0), 4.9, speed=15.0,
                    settings=LawSettings(time_to_go="fast"))


@pytest.mark.parametrize("case", [(30, -90, True), (70, -30, False), (50, -70, True)])
def test_default_integrator_agrees_with_solve_ivp(case, paper_hop):
    """The lean Dormand–Prince integrator and scipy's DOP853 land at the same state."""
    start, aim, gi, gf, g = paper_hop(*case)
    V = ballistic_launch_speed(start, aim, gi, g)
    law = prepare_hop(Hop(start, aim, gi, gf), g, speed=V)
    v0 = launch_velocity(start, aim, gi, V)
    dz = aim[2]

    def ground(x, y):
        return dz * ((x - 30.0) * 20.0 + (y - 20.0) * 30.0) / (20.0**2 + 30.0**2)

    a = fly(law, start, v0, Surface(g, ground), solver=Solver(rtol=1e-10, atol=1e-10))
    b = fly(law, start, v0, Surface(g, ground),
            solver=Solver(method="DOP853", rtol=1e-11, atol=1e-11))
    np.testing.assert_allclose(a.landing_position, b.landing_position, atol=1e-6)
    np.testing.assert_allclose(a.landing_velocity, b.landing_velocity, atol=1e-6)
    assert a.landing_time == pytest.approx(b.landing_time, abs=1e-7)
    assert a.control_effort == pytest.approx(b.control_effort, rel=1e-6)
    for f in (a, b):  # both locate the contact on the ground, not past it
        p = f.landing_position
        assert abs(p[2] - ground(p[0], p[1])) < 1e-9
