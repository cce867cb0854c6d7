"""GENEX command (section 3.1): gains, the paper's closed form, gravity compensation, effort."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from hopmission.guidance import (
    LawSettings,
    gains,
    genex_command,
    predicted_effort,
    zero_effort_errors,
)


@pytest.mark.parametrize(("n", "k1", "k2"), [(0, 6, -2), (1, 12, -6), (2, 20, -12), (3, 30, -20)])
def test_gains(n, k1, k2):
    k = gains(n)
    assert (k.k1, k.k2) == (k1, k2)
    assert k.k1 == (n + 2) * (n + 3) and k.k2 == -(n + 1) * (n + 2)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2"])
def test_gains_reject_bad_order(bad):
    with pytest.raises((ValueError, TypeError), match="order n must be an integer|not supported"):
        gains(bad)


def paper_formula(R, V, Rf, Vf, T, n):
    """U = (1/T²)[K1 (R_f − R − V T) + K2 (V_f − V) T], written out as in the paper."""
    K1 = (n + 2) * (n + 3)
    K2 = -(n + 1) * (n + 2)
    return (K1 * (Rf - R - V * T[:, None]) + K2 * (Vf - V) * T[:, None]) / T[:, None] ** 2


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_gravity_free_command_is_the_papers_closed_form(n):
    rng = np.random.default_rng(n)
    R, V, Rf, Vf = (rng.normal(scale=10, size=(50, 3)) for _ in range(4))
    T = rng.uniform(0.1, 8.0, 50)
    u = genex_command((R, V), (Rf, Vf), T, n, g=0.0)
    np.testing.assert_allclose(u, paper_formula(R, V, Rf, Vf, T, n), rtol=1e-12, atol=1e-12)


def test_paper_gains_from_inverse_of_Q():
    """[T 1] Q⁻¹ Tⁿ gives C1 = (n+2)(n+3)/T² and C2 = −(n+1)(n+2)/T (with the correct Q⁻¹)."""
    for n in range(4):
        T = 1.7
        Q = np.array(
            [
                [T ** (n + 3) / (n + 3), T ** (n + 2) / (n + 2)],
                [T ** (n + 2) / (n + 2), T ** (n + 1) / (n + 1)],
            ]
        )
        C = np.array([T, 1.0]) @ np.linalg.inv(Q) * T**n
        k = gains(n)
        np.testing.assert_allclose(C, [k.k1 / T**2, k.k2 / T], rtol=1e-10)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_gravity_compensated_genex_drives_double_integrator_to_target(n):
    """r̈ = g + u with exact T = t_f − t reaches R_f with V_f: the compensation is exact."""
    g = 3.71
    r0, v0 = np.array([0.0, 0.0, 0.0]), np.array([6.0, 1.0, 9.0])
    rf, vf = np.array([30.0, -4.0, 2.0]), np.array([2.0, 0.0, -8.0])
    tf = 4.0

    def rhs(t, y):
        T = max(tf - t, 1e-9)
        u = genex_command((y[:3], y[3:]), (rf, vf), T, n, g)
        return np.concatenate([y[3:], u + [0.0, 0.0, -g]])

    sol = solve_ivp(rhs, (0, tf - 1e-6), np.concatenate([r0, v0]), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(sol.y[:3, -1], rf, atol=1e-4)
    np.testing.assert_allclose(sol.y[3:, -1], vf, atol=1e-3)


@pytest.mark.parametrize("n", [0, 1, 3])
def test_predicted_effort_matches_open_loop_integral(n):
    """½∫|u|² of the open-loop optimum u(s) = sⁿ(a s + b) equals the closed form."""
    g, T = 4.9, 3.3
    r, v = np.array([0.0, 0.0, 0.0]), np.array([8.0, 0.0, 7.0])
    rf, vf = np.array([25.0, 3.0, 1.0]), np.array([1.0, 0.0, -9.0])

    # integrate the closed loop with exact time to go: for GENEX this is the open-loop optimum
    def rhs(t, y):
        u = genex_command((y[:3], y[3:6]), (rf, vf), T - t, n, g)
        return np.concatenate([y[3:6], u + [0.0, 0.0, -g], [0.5 * u @ u]])

    sol = solve_ivp(rhs, (0, T - 1e-7), np.zeros(7) + np.r_[r, v, 0], rtol=1e-11, atol=1e-12)
    J = float(predicted_effort((r, v), (rf, vf), T, n, g))
    assert sol.y[6, -1] == pytest.approx(J, rel=1e-5)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 3), st.floats(0.2, 10.0), st.floats(0.0, 9.8))
def test_vectorized_over_states(n, T, g):
    rng = np.random.default_rng(7)
    R, V, Rf, Vf = (rng.normal(scale=5, size=(4, 6, 3)) for _ in range(4))
    u = genex_command((R, V), (Rf, Vf), np.full((4, 6), T), n, g)
    assert u.shape == (4, 6, 3)
    one = genex_command((R[2, 3], V[2, 3]), (Rf[2, 3], Vf[2, 3]), T, n, g)
    np.testing.assert_allclose(u[2, 3], one, rtol=1e-13)
    zem, zev = zero_effort_errors((R, V), (Rf, Vf), T, g)
    np.testing.assert_allclose(
        zem[..., 2], Rf[..., 2] - R[..., 2] - V[..., 2] * T + 0.5 * g * T * T
    )
    np.testing.assert_allclose(zev[..., 2], Vf[..., 2] - V[..., 2] + g * T)


@pytest.mark.parametrize("mode", ["min_effort", "range"])
@pytest.mark.parametrize("n", [0, 2])
def test_scalar_genex_law_equals_the_vectorized_functions(mode, n):
    """GenexLaw's float fast path is genex_command + lateral_components at one state."""
    from hopmission.guidance import (
        GenexLaw,
        lateral_components,
        min_effort_time_to_go,
        range_over_speed,
    )

    g, aim = 3.71, np.array([40.0, 12.0, 2.0])
    law = GenexLaw(aim, -1.1, 0.3, g, LawSettings(time_to_go=mode, order=n))
    rng = np.random.default_rng(n)
    for _ in range(20):
        r = rng.uniform(-5, 30, 3)
        v = rng.uniform(-3, 9, 3) + [4, 2, 3]
        vf = law.final_velocity(r, v)
        T = (
            range_over_speed(r, v, aim)
            if mode == "range"
            else min_effort_time_to_go(r, v, aim, vf, g, n)
        )
        u = genex_command((r, v), (aim, vf), max(float(T), law.t_floor), n, g)
        uv, uh = lateral_components(u, v, law.heading)
        c = law(0.0, tuple(r), tuple(v))
        assert c.t_go == pytest.approx(float(T), rel=1e-9)
        assert (c.u_v, c.u_h) == pytest.approx((float(uv), float(uh)), rel=1e-9, abs=1e-9)


def test_min_effort_time_to_go_is_the_minimum_of_the_predicted_effort():
    from hopmission.guidance import min_effort_time_to_go

    r, v = np.zeros(3), np.array([10.0, 0.0, 8.0])
    rf, vf = np.array([36.0, 0.0, 0.0]), 13 * np.array([0.5, 0.0, -0.866])
    Ts = np.linspace(0.3, 15, 100001)
    for n in range(3):
        T = float(min_effort_time_to_go(r, v, rf, vf, 4.9, n))
        J = predicted_effort((r, v), (rf, vf), Ts, n, 4.9)
        assert T == pytest.approx(Ts[np.argmin(J)], abs=2e-4)
    # without gravity J only decreases with T: no finite minimum, range/speed is returned
    T0 = float(min_effort_time_to_go(r, v, rf, vf, 0.0))
    assert T0 == pytest.approx(np.linalg.norm(rf - r) / np.linalg.norm(v))
