"""The plan off the acceptance grid: speed floor at every node, the better of two local optima in
the flight time, the sine basis grown near a stall, against the collocation optimum."""

import math

import numpy as np
import pytest

from bench.collocation import collocation_reference
from hopmission.guidance import Hop, HopToPlan, Launch, PlanSettings, Surface, fly_hop, plan_hop
from hopmission.guidance.launch import hop_geometry
from hopmission.guidance.plan import _make_plan, _solve, _Transcription, plan_hops
from hopmission.guidance.reference import min_effort_reference

START = np.zeros(3)
# random hops (range m, rise m, γ_i °, γ_f °, g m/s², launch speed m/s) of the benchmark's
# distribution (bench/bench_random_hops.py)
SLOW_APEX = (54.666, -3.684, 66.48, -23.85, 8.779, 28.419)
"""The speed floor binds; a fast low arc is a second, worse, local optimum."""
NEAR_STALL = (43.617, -0.338, 70.44, -45.95, 1.912, 11.81)
"""The optimum slows to a fifth of the launch speed: 10 sine terms are 0.7 % short."""

LOOP_OVER_TOP = (39.12631, -4.43226, 74.74489, -27.79105, 7.51474, 26.76142)
"""A steep launch to a shallow arrival: the optimum turns the velocity back over the top
(γ through 180° at the speed floor) and ends at γ_f + 2π; the direct turn costs 13 % more."""


def hop(d, dz, gi, gf, g, V):
    return np.array([d, 0.0, dz]), math.radians(gi), math.radians(gf), g, V


def ground(aim):
    k = float(aim[2]) / float(aim[0])
    return lambda x, y: k * x


def test_binding_speed_floor_holds_at_every_node():
    aim, gi, gf, g, V = hop(*SLOW_APEX)
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    v = p.speed_profile / V
    assert v.min() >= 0.1 * (1.0 - 1e-9)
    assert v.min() <= 0.1 * (1.0 + 1e-6)  # it binds
    assert not p.message.startswith("Newton")
    # the energy relation V² = V0² - 2 g z holds at the nodes, so the height ceiling is met too
    ceiling = (V * V * (1.0 - 0.1**2)) / (2.0 * g)
    assert p.z.max() <= ceiling * (1.0 + 1e-4)


def test_of_two_local_optima_in_the_flight_time_the_better_is_kept():
    aim, gi, gf, g, V = hop(*SLOW_APEX)
    d, dz, _ = hop_geometry(START, aim)
    tr = _Transcription(d, dz, gi, gf, V, g, 10, 0.1, None, 129)
    scale = g * g * tr.T0
    fast = _solve(tr, np.r_[np.zeros(10), 0.4 * tr.tb], "auto", 200)
    slow = _solve(tr, np.r_[np.zeros(10), tr.tb], "auto", 200)
    assert fast.feasible and slow.feasible
    assert fast.p[-1] < 0.5 * slow.p[-1]  # two distinct optima in t_f
    assert fast.J > 1.3 * slow.J
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    assert p.effort <= slow.J * scale * (1.0 + 1e-9)
    # started in the worse basin (a warm start there), the plan still ends in the better one
    tr40 = _Transcription(d, dz, gi, gf, V, g, 40, 0.1, None, 513)
    worse = _make_plan(HopToPlan(START, aim, gi, V, g), gf, 0.0,
                       _solve(tr40, np.r_[np.zeros(40), 0.4 * tr40.tb], "auto", 200))
    assert worse.effort > 1.3 * p.effort and worse.t_f < 0.5 * p.t_f
    again = plan_hop(HopToPlan(START, aim, gi, V, g), gf, warm=worse)
    assert again.effort <= p.effort * (1.0 + 1e-6)
    # the floor binds, so the loop over the top is solved too: here it costs more, and the
    # direct turn is kept
    loop = _solve(_Transcription(d, dz, gi, gf, V, g, 20, 0.1, None, 257, turns=1),
                  np.r_[np.zeros(20), tr.tb], "auto", 200)
    assert loop.feasible and p.effort < loop.J * scale < 1.05 * p.effort
    assert p.turns == 0 and worse.turns == 0


def test_sine_basis_grows_near_a_stall_to_the_collocation_optimum():
    aim, gi, gf, g, V = hop(*NEAR_STALL)
    ref = collocation_reference(START, aim, gi, V, gf, g, min_speed_fraction=0.1)
    assert ref.success
    p10 = plan_hop(HopToPlan(START, aim, gi, V, g), gf, PlanSettings(max_terms=10))
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    assert p10.effort > 1.005 * ref.effort  # 10 terms are short of the optimum
    assert p.coefficients.size > 10
    assert p.effort == pytest.approx(ref.effort, rel=5e-4)
    f = fly_hop(Hop(START, aim, gi, gf), Surface(g, ground(aim)), launch=Launch(speed=V))
    assert 0.999 < f.control_effort / ref.effort < 1.001


@pytest.mark.parametrize("h", [(30.0, 1.5, 40.0, -70.0, 3.71, 17.0),
                               (12.0, -2.0, 60.0, -85.0, 9.81, 11.5)])
def test_easy_hops_keep_ten_terms_and_the_optimum(h):
    """Where 10 terms suffice the larger basis's predicted gain is below 1e-4: the plan keeps
    them, and the flown effort is the floor-constrained collocation optimum's."""
    aim, gi, gf, g, V = hop(*h)
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    ref = collocation_reference(START, aim, gi, V, gf, g, min_speed_fraction=0.1)
    assert ref.success
    assert p.coefficients.size == 10 and p.message.startswith("Newton")
    hi = plan_hop(HopToPlan(START, aim, gi, V, g), gf, PlanSettings(terms=40, max_terms=40))
    assert p.effort == pytest.approx(hi.effort, rel=5e-4)
    f = fly_hop(Hop(START, aim, gi, gf), Surface(g, ground(aim)), launch=Launch(speed=V))
    assert 0.999 < f.control_effort / ref.effort < 1.01


def test_a_loop_over_the_top_reaches_the_collocation_optimum():
    aim, gi, gf, g, V = hop(*LOOP_OVER_TOP)
    ref = collocation_reference(START, aim, gi, V, gf, g, min_speed_fraction=0.1)
    assert ref.success
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    # it loops: backward through γ = π, one turn more than the direct γ_i -> γ_f
    assert p.turns == 1 and p.gamma.max() > math.pi and "looping" in p.message
    assert p.gamma[-1] == pytest.approx(gf + 2 * math.pi, abs=1e-12)
    assert p.gamma[0] == pytest.approx(gi, abs=1e-12)
    # the floor holds at every node and binds at the apex
    v = p.speed_profile / V
    assert v.min() >= 0.1 * (1.0 - 1e-9) and v.min() <= 0.1 * (1.0 + 1e-6)
    assert p.effort <= 1.05 * ref.effort
    assert p.effort == pytest.approx(ref.effort, rel=2e-3)
    f = fly_hop(Hop(START, aim, gi, gf), Surface(g, ground(aim)), launch=Launch(speed=V))
    assert f.control_effort <= 1.05 * ref.effort
    assert f.miss < 1e-3 and abs(f.impact_angle_error) < 1e-3
    # the indirect solution (no floor) from the looping guess: a loop too, a little cheaper
    ind = min_effort_reference(HopToPlan(START, aim, gi, V, g), gf)
    assert ind.success and 0.98 * ref.effort < ind.effort <= ref.effort
    # the direct turn, even on 20 sine terms, stays 13 % above the optimum
    d, dz, _ = hop_geometry(START, aim)
    tr = _Transcription(d, dz, gi, gf, V, g, 20, 0.1, None, 257)
    direct = _solve(tr, np.r_[np.zeros(20), tr.tb], "auto", 200)
    assert direct.feasible and direct.J * g * g * tr.T0 > 1.1 * ref.effort
    # the batched sweep finds the same loop, and a loop's plan warm-starts the loop
    swept = plan_hops(HopToPlan(START, aim, gi, V, g), [gf - 0.02, gf, gf + 0.02])
    assert swept[1].turns == 1
    assert swept[1].effort == pytest.approx(p.effort, rel=1e-6)
    warm = plan_hop(HopToPlan(START, aim, gi, V, g), gf, warm=[swept[0], swept[2]])
    assert warm.effort == pytest.approx(p.effort, rel=1e-6) and warm.turns == 1


@pytest.mark.parametrize("h", [(57.30979, 3.88032, 68.3817, -38.06587, 2.5709, 17.0356),
                               (28.57397, 2.46509, 22.20072, -85.27927, 5.19085, 16.41202)])
def test_worst_random_hops_reach_the_collocation_optimum(h):
    """The worst ratios of the benchmark's seeds 2026 and 11: the floor binds on the direct
    turn, whose loop over the top costs more, so the direct turn is kept, within 1.05 (here
    0.2 %) of the floor-constrained collocation optimum."""
    aim, gi, gf, g, V = hop(*h)
    ref = collocation_reference(START, aim, gi, V, gf, g, min_speed_fraction=0.1)
    assert ref.success
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    assert p.turns == 0 and not p.message.startswith("Newton")
    assert p.speed_profile.min() >= 0.1 * V * (1.0 - 1e-9)
    assert p.effort == pytest.approx(ref.effort, rel=5e-3)
    f = fly_hop(Hop(START, aim, gi, gf), Surface(g, ground(aim)), launch=Launch(speed=V))
    assert f.control_effort <= 1.05 * ref.effort


def test_a_loop_is_not_sought_where_newton_answers():
    """A short steep hop whose direct optimum is far from the floor: a loop over the top costs
    less, but the common case keeps Newton's direct turn (its plan and its cost unchanged)."""
    aim, gi, gf, g, V = hop(11.09467, 4.06392, 34.80844, -68.55126, 2.6903, 9.09125)
    p = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    assert p.message.startswith("Newton") and p.turns == 0
    assert p.speed_profile.min() > 0.5 * V  # far from the floor
    d, dz, _ = hop_geometry(START, aim)
    tr = _Transcription(d, dz, gi, gf, V, g, 10, 0.1, None, 129, turns=1)
    loop = _solve(tr, np.r_[np.zeros(10), tr.tb], "auto", 200)
    assert loop.feasible and loop.J * g * g * tr.T0 < 0.5 * p.effort


def test_an_evaluation_budget_bounds_the_slsqp_work_of_the_plans_inside_it():
    from hopmission.guidance.errors import InfeasibleHop
    from hopmission.guidance.plan import _BUDGET, evaluation_budget

    aim, gi, gf, g, V = hop(*SLOW_APEX)  # the floor binds: SLSQP is needed
    free = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    with evaluation_budget(100000):
        same = plan_hop(HopToPlan(START, aim, gi, V, g), gf)
        spent = 100000 - _BUDGET.get()[0]
    assert same.effort == free.effort and 0 < spent < 100000
    with evaluation_budget(0), pytest.raises(InfeasibleHop, match="budget"):
        plan_hop(HopToPlan(START, aim, gi, V, g), gf)
    easy = hop(*NEAR_STALL)  # Newton answers: nothing is spent
    with evaluation_budget(0):
        easy_hop = HopToPlan(START, easy[0], easy[1], easy[4], easy[3])
        assert math.isfinite(plan_hop(easy_hop, easy[2]).effort)
    assert _BUDGET.get() is None  # the budget ends with its block
