"""Pre-launch minimum-effort plan: constraints, exact gradients, optimality against a reference."""

import math

import numpy as np
import pytest
from conftest import START

from hopmission.guidance import (
    Hop,
    HopToPlan,
    InfeasibleHop,
    PlanSettings,
    Surface,
    ballistic_launch_speed,
    fly_hop,
    plan_hop,
)
from hopmission.guidance.plan import _Batch, _Transcription, plan_hops
from hopmission.guidance.reference import min_effort_reference

G = 4.9


def hop(gi, gf, dz):
    aim = np.array([50.0, 50.0, dz])
    V = ballistic_launch_speed(START, aim, math.radians(gi), G)
    return aim, math.radians(gi), V, math.radians(gf)


@pytest.mark.parametrize(("gi", "gf", "dz"), [(30, -90, 0.0), (50, -30, 3.0), (70, -50, 0.0)])
def test_plan_meets_its_end_conditions_and_energy(gi, gf, dz):
    aim, gam_i, V, gam_f = hop(gi, gf, dz)
    p = plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f)
    assert p.success
    np.testing.assert_allclose(p.positions[-1], aim, atol=1e-6)
    np.testing.assert_allclose(p.positions[0], START, atol=1e-12)
    assert p.gamma[0] == pytest.approx(gam_i, abs=1e-12)
    assert p.gamma[-1] == pytest.approx(gam_f, abs=1e-12)
    # V² + 2 g z is the launch energy all along the plan (to quadrature accuracy)
    E = p.speed_profile**2 + 2 * G * p.z
    np.testing.assert_allclose(E, V * V, rtol=1e-4)
    assert np.min(p.speed_profile) >= 0.1 * V - 1e-9
    # the analytic shape agrees with the stored nodes
    gam, gdot, _ = p.angle_at(p.tau)
    np.testing.assert_allclose(gam, p.gamma, atol=1e-12)
    np.testing.assert_allclose(
        p.lateral_accel, p.speed_profile * gdot + G * np.cos(p.gamma), rtol=1e-9, atol=1e-9
    )


def test_exact_gradients_match_finite_differences():
    tr = _Transcription(
        36.0, 3.0, math.radians(40), math.radians(-70), 15.0, 4.9, 10, 0.1, 3.0, 129
    )
    rng = np.random.default_rng(1)
    p = np.r_[0.1 * rng.standard_normal(10), tr.tb * 1.1]
    _, gJ, _, gE, _, gI = tr.evaluate(p)
    eps = 1e-6
    for idx, grad in ((0, gJ), (2, gE), (4, gI)):
        cols = []
        for e in np.eye(p.size):
            hi = np.atleast_1d(tr.evaluate(p + eps * e)[idx])
            lo = np.atleast_1d(tr.evaluate(p - eps * e)[idx])
            cols.append((hi - lo) / (2 * eps))
        fd = np.array(cols).T
        np.testing.assert_allclose(np.atleast_2d(grad), np.atleast_2d(fd), rtol=1e-5, atol=1e-7)


# the non-ballistic hops of the acceptance grid with the largest efforts / hardest shapes
HARD = [
    (30, -90, 0.0),
    (30, -90, 3.0),
    (30, -70, 3.0),
    (50, -90, 0.0),
    (70, -90, 3.0),
    (70, -50, 0.0),
    (70, -30, 0.0),
    (70, -30, 3.0),
]


@pytest.mark.parametrize(("gi", "gf", "dz"), HARD)
def test_flown_effort_is_within_two_percent_of_the_numerical_minimum(gi, gf, dz):
    aim, gam_i, V, gam_f = hop(gi, gf, dz)
    ref = min_effort_reference(HopToPlan(START, aim, gam_i, V, G), gam_f)
    assert ref.success, ref.message
    f = fly_hop(Hop(START, aim, gam_i, gam_f), Surface(G))
    ratio = f.control_effort / ref.effort
    assert 0.98 < ratio < 1.02, f"flown/minimum = {ratio:.4f}"


def test_aim_above_the_reachable_height_is_infeasible():
    with pytest.raises(InfeasibleHop, match="cannot climb"):
        plan_hop(HopToPlan(START, [40.0, 20.0, 30.0], math.radians(80), 10.0, 9.8),
                 math.radians(-60))


def test_exact_lagrangian_hessian_matches_finite_differences():
    tr = _Transcription(
        36.0, 3.0, math.radians(40), math.radians(-70), 15.0, 4.9, 10, 0.1, 3.0, 129
    )
    rng = np.random.default_rng(2)
    p = np.r_[0.1 * rng.standard_normal(10), tr.tb * 1.1]
    lam = np.array([0.7, -1.3])
    H = tr.evaluate(p, lam)[6]

    def grad(q):
        _, gJ, _, gE, _, _ = tr.evaluate(q)
        return gJ + lam @ gE

    eps = 1e-6
    fd = np.array([(grad(p + eps * e) - grad(p - eps * e)) / (2 * eps) for e in np.eye(p.size)]).T
    np.testing.assert_allclose(H, fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(H, H.T, atol=1e-12)
    # the adjoint of the cumulative trapezoid
    u, f = rng.standard_normal(129), rng.standard_normal(129)
    assert np.dot(u, tr.cum(f)) == pytest.approx(np.dot(tr.cum_adjoint(u), f), rel=1e-12)


@pytest.mark.parametrize(("gi", "gf", "dz"), [(30, -90, 0.0), (50, -30, 3.0), (70, -50, 0.0),
                                              (50, -50, 0.0), (70, -90, 3.0)])
def test_newton_and_slsqp_find_the_same_optimum(gi, gf, dz):
    aim, gam_i, V, gam_f = hop(gi, gf, dz)
    a = plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f)
    b = plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f, PlanSettings(method="slsqp"))
    assert a.message.startswith("Newton") and a.iterations <= 10
    assert a.effort == pytest.approx(b.effort, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(a.positions[-1], aim, atol=1e-9)
    np.testing.assert_allclose(a.lateral_accel, b.lateral_accel,
                               atol=2e-3 * np.max(np.abs(b.lateral_accel)) + 1e-4)


def test_stalling_optimum_under_the_speed_floor_is_left_to_slsqp():
    # (70°, -30°, 3 m rise): the unconstrained optimum nearly stalls at the apex (HARD above)
    # on 10 sine terms (its sharper shapes on more terms clear the floor)
    aim, gam_i, V, gam_f = hop(70, -30, 3.0)
    a = plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f, PlanSettings(max_terms=10))
    b = plan_hop(HopToPlan(START, aim, gam_i, V, G),
                 gam_f, PlanSettings(max_terms=10, method="slsqp"))
    assert not a.message.startswith("Newton")
    assert a.effort == pytest.approx(b.effort, rel=1e-9)
    assert np.min(a.speed_profile) >= 0.1 * V * (1 - 1e-9)  # the floor at every node


def test_warm_started_sweep_gives_the_cold_optimum_in_fewer_iterations():
    aim, gam_i, V, _ = hop(50, -60, 2.0)
    prev = None
    warm_its = cold_its = 0
    for gf in np.radians(np.linspace(-90, -30, 15)).tolist():
        cold = plan_hop(HopToPlan(START, aim, gam_i, V, G), gf, PlanSettings(method="slsqp"))
        warm = plan_hop(HopToPlan(START, aim, gam_i, V, G), gf, warm=prev)
        assert warm.effort == pytest.approx(cold.effort, rel=1e-6, abs=1e-9)
        assert warm.gamma[-1] == pytest.approx(gf, abs=1e-12)
        np.testing.assert_allclose(warm.positions[-1], aim, atol=1e-9)
        if prev is not None:
            warm_its += warm.iterations
            cold_its += cold.iterations
        prev = warm
    assert warm_its < 0.5 * cold_its
    # a warm start from another hop (other units) is only a starting point
    other = plan_hop(HopToPlan(START, [20.0, 80.0, -1.0], gam_i, 14.0, G), math.radians(-45))
    p = plan_hop(HopToPlan(START, aim, gam_i, V, G), math.radians(-45), warm=other)
    q = plan_hop(HopToPlan(START, aim, gam_i, V, G),
                 math.radians(-45), PlanSettings(method="slsqp"))
    assert p.effort == pytest.approx(q.effort, rel=1e-6)


def test_binding_thruster_limit_falls_back_to_slsqp():
    aim, gam_i, V, gam_f = hop(50, -80, 0.0)
    free = plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f)
    limit = 0.8 * free.max_lateral_accel
    a = plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f, PlanSettings(max_lateral_accel=limit))
    b = plan_hop(HopToPlan(START, aim, gam_i, V, G),
                 gam_f, PlanSettings(max_lateral_accel=limit, method="slsqp"))
    assert not a.message.startswith("Newton")
    assert a.effort == pytest.approx(b.effort, rel=1e-9) and a.effort > free.effort
    # a limit that does not bind leaves Newton's answer
    c = plan_hop(HopToPlan(START, aim, gam_i, V, G),
                 gam_f, PlanSettings(max_lateral_accel=1.2 * free.max_lateral_accel))
    assert c.message.startswith("Newton") and c.effort == pytest.approx(free.effort, rel=1e-12)
    with pytest.raises(ValueError, match="method"):
        plan_hop(HopToPlan(START, aim, gam_i, V, G), gam_f, PlanSettings(method="bfgs"))


def test_batched_plans_are_the_single_plans():
    """plan_hops: the batch's sums are the single transcription's, its optima plan_hop's; a
    binding speed floor (the stalling arc) or thruster limit is left to plan_hop alone."""
    gs = np.radians(np.linspace(-90, -30, 9)).tolist()
    trs = [_Transcription(36.0, 3.0, math.radians(40), gf, 15.0, 4.9, 10, 0.1, None, 129)
           for gf in gs]
    rng = np.random.default_rng(3)
    p = np.c_[0.1 * rng.standard_normal((len(gs), 10)), np.full(len(gs), trs[0].tb * 1.1)]
    idx = np.arange(len(gs))
    J, gJ, E, gE, H, lam = _Batch(trs).evaluate(p, idx)
    Jm, ex, ez = _Batch(trs).merit(p, idx)
    for i, tr in enumerate(trs):
        one = tr.evaluate(p[i], inequalities=False, fit=True)
        for a, b in zip((J[i], gJ[i], E[i], gE[i], H[i], lam[i]), (*one[:4], *one[6:]),
                        strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose((Jm[i], ex[i], ez[i]), tr.merit(p[i]), rtol=1e-12,
                                   atol=1e-12)
    for gi, dz, a_max in ((50, 2.0, None), (70, 3.0, None), (50, 0.0, 2.0)):
        aim, gam_i, V, _ = hop(gi, -60, dz)
        batch = plan_hops(HopToPlan(START, aim, gam_i, V, G),
                          gs, PlanSettings(max_lateral_accel=a_max))
        for gf, b in zip(gs, batch, strict=True):
            try:
                one = plan_hop(HopToPlan(START, aim, gam_i, V, G),
                               gf, PlanSettings(max_lateral_accel=a_max))
            except InfeasibleHop as e:
                assert isinstance(b, InfeasibleHop) and str(b) == str(e)
                continue
            assert b.effort == pytest.approx(one.effort, rel=1e-8, abs=1e-10)
            np.testing.assert_allclose(b.positions[-1], aim, atol=1e-9)
            assert b.gamma[-1] == pytest.approx(gf, abs=1e-12)
    # the stalling arc of (70°, -30°, 3 m) on 10 terms goes to SLSQP, in the batch as alone
    aim, gam_i, V, gam_f = hop(70, -30, 3.0)
    b = plan_hops(HopToPlan(START, aim, gam_i, V, G),
                  [gam_f, math.radians(-60)], PlanSettings(max_terms=10))
    assert not b[0].message.startswith("Newton") and b[1].message.startswith("Newton")
    # errors plan_hop raises come back per angle
    out = plan_hops(HopToPlan(START, [40.0, 20.0, 30.0], math.radians(80), 10.0, 9.8), gs[:2])
    assert all(isinstance(e, InfeasibleHop) and "cannot climb" in str(e) for e in out)
