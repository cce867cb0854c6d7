"""Independent minimum-effort reference (bench/collocation.py): agreement, convergence, optimality.

The Hermite–Simpson collocation optimum is checked against the indirect solution
(guidance/reference.py), for fourth-order-like convergence under mesh refinement, for the end
conditions it imposes, and the default (planned) flight's effort is bracketed by it.
"""

import math

import numpy as np
import pytest
from conftest import START

from bench.collocation import _hop as hop
from bench.collocation import _Problem, collocation_sequence, ramp
from hopmission.guidance import Hop, HopToPlan, Surface, fly_hop
from hopmission.guidance.reference import min_effort_reference

G = 4.9
HOPS = [(70, -30, 0.0), (30, -90, 3.0), (50, -70, 0.0)]



@pytest.mark.parametrize(("gi", "gf", "dz"), HOPS)
def test_collocation_agrees_with_indirect_converges_and_brackets_the_flight(gi, gf, dz):
    aim, gam_i, V, gam_f = hop(gi, gf, dz)
    seq = collocation_sequence(START, aim, gam_i, V, gam_f, G, meshes=(10, 20, 40, 80))
    assert all(r.success for r in seq)
    J = [r.effort for r in seq]
    steps = np.abs(np.diff(J))
    assert np.all(steps[1:] < steps[:-1])  # |J_N − J_2N| decreasing
    assert steps[-1] < 1e-4 * J[-1]  # N = 40 → 80 changes J by < 1e-4 relative
    best = seq[-1]
    ind = min_effort_reference(HopToPlan(START, aim, gam_i, V, G), gam_f)
    assert ind.success
    assert best.effort == pytest.approx(ind.effort, rel=5e-3)
    assert best.t_f == pytest.approx(ind.t_f, rel=5e-3)
    # the end conditions it imposes: launch state, landing position, impact angle
    np.testing.assert_allclose([best.x[0], best.z[0]], [0.0, 0.0], atol=1e-12)
    assert math.atan2(best.vz[0], best.vx[0]) == pytest.approx(gam_i, abs=1e-12)
    assert math.hypot(best.vx[0], best.vz[0]) == pytest.approx(V, rel=1e-12)
    d = math.hypot(*(aim - START)[:2])
    np.testing.assert_allclose([best.x[-1], best.z[-1]], [d, dz], atol=1e-8)
    assert best.gamma[-1] == pytest.approx(gam_f, abs=1e-8)
    # lateral thrust only: the energy V² + 2 g z is conserved (to the collocation accuracy)
    E = best.vx**2 + best.vz**2 + 2 * G * best.z
    np.testing.assert_allclose(E, V * V, rtol=1e-5)
    # the default flight spends no less than the optimum (up to its landing errors) and
    # not much more
    f = fly_hop(Hop(START, aim, gam_i, gam_f), Surface(G, ramp(dz)))
    assert 0.98 <= f.control_effort / best.effort <= 1.05


def test_vertical_impact_and_jacobians():
    """γ_f = −90°: the impact equality is v_x = 0 with v_z < 0; analytic Jacobian = FD."""
    aim, gam_i, V, gam_f = hop(50, -90, 0.0)
    r = collocation_sequence(START, aim, gam_i, V, gam_f, G, meshes=(10,))[0]
    assert r.success
    assert abs(r.vx[-1]) < 1e-9 and r.vz[-1] < 0.0
    prob = _Problem(5, [0.0, 0.0, 0.8, 0.9], 0.9, 0.1, gam_f)
    rng = np.random.default_rng(3)
    w = 0.3 * rng.standard_normal(prob.n - 4)
    w[2 : 4 * prob.N : 4] += 1.0  # keep v_x away from zero at every node
    w[-1] = 1.3
    _, vals = prob.constraints(prob.full(w))
    C = prob.jacobian(vals).toarray()
    _, gJ = prob.cost(prob.full(w))
    eps = 1e-6
    for i in range(w.size):
        e = np.zeros(w.size)
        e[i] = eps
        hi, lo = prob.full(w + e), prob.full(w - e)
        fd = (prob.constraints(hi, jac=False) - prob.constraints(lo, jac=False)) / (2 * eps)
        np.testing.assert_allclose(C[:, i], fd, atol=1e-8)
        assert gJ[4 + i] == pytest.approx(
            (prob.cost(hi)[0] - prob.cost(lo)[0]) / (2 * eps), abs=1e-8
        )
