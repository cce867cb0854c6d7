"""Predictions that hold under the guidance's landing accuracy: the perturbed chains, the
choices they steer, routed sites off the terrain's creases, and every example flown where it
was predicted."""

import math
from pathlib import Path

import numpy as np
import pytest

from hopmission.planner.decide import steady
from hopmission.planner.decide.route import SITE_CLEARANCE, _off_creases
from hopmission.planner.world.bounce import BounceSettings, settle_many
from hopmission.planner.world.terrain import Terrain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "missions").glob("*.yaml")) + sorted(
    (ROOT / "missions" / "examples").glob("*.yaml"))
SETTINGS = BounceSettings(model="specular", stop_speed=0.5, max_bounces=50)


def landing(aim, gamma_deg, heading=0.0, speed=8.0):
    return (tuple(float(v) for v in aim), math.radians(gamma_deg), heading, speed)


def test_perturbations_move_one_component_each_way():
    d = np.array(steady.PERTURBATIONS)
    assert d.shape == (10, 5)
    assert np.all(np.count_nonzero(d, axis=1) == 1)
    for j in range(5):  # each component both ways, by the same amount
        col = d[:, j][d[:, j] != 0]
        assert len(col) == 2 and col.sum() == 0.0


def test_on_a_plane_the_rest_point_barely_moves():
    t = Terrain.flat(restitution=0.6)
    st = steady.steadiness(t, 3.71, SETTINGS, [landing((0, 0, 0), -60.0)], (0.0, 0.0))
    # the nominal error is the chain's drift, as settle_many gives it
    v = 8.0 * np.array([math.cos(math.radians(-60)), 0.0, math.sin(math.radians(-60))])
    b = settle_many(t, [[0.0, 0.0, 0.0]], [v], 3.71, SETTINGS)
    assert st.nominal[0] == pytest.approx(float(np.hypot(*b.settle[0, :2])), abs=1e-12)
    assert st.worst[0] >= st.nominal[0]
    # 0.01° and 0.05 % of an 8 m/s landing move a ~10 m drift by centimetres at most
    assert 0.0 < st.spread[0] < 0.05
    assert st.worst[0] <= st.nominal[0] + st.spread[0] + 1e-12


def test_a_landing_on_a_crease_is_found_unsteady():
    """A landing exactly on the kink between a level and a 20° slope forks: a millimetre to
    one side bounces off the level ground, to the other off the slope."""
    s0 = 20.0
    t = Terrain.profile((0.0, 0.0), [(-50.0, 0.0), (s0, 0.0), (80.0, 60.0 * math.tan(
        math.radians(20.0)))], half_width=40.0, restitution=0.6, heading=0.0)
    on = landing((s0, 0.0, 0.0), -60.0)
    off = landing((s0 - 3.0, 0.0, 0.0), -60.0)
    st = steady.steadiness(t, 3.71, SETTINGS, [on, off], (s0, 0.0))
    assert st.spread[0] > 0.5 > 0.05 > st.spread[1]
    assert st.worst[0] > st.worst[1] - 3.0  # measured from the same point: the fork costs


def test_an_invalid_perturbed_landing_makes_the_candidate_unsteady():
    t = Terrain.heightmap(np.zeros((5, 5)), cell_size=1.0, restitution=0.6)
    # at the map's edge: the landing point moved outward is off the map
    st = steady.steadiness(t, 3.71, SETTINGS, [landing((4.0, 2.0, 0.0), -89.0)], (4.0, 2.0))
    assert math.isinf(st.worst[0]) and math.isinf(st.spread[0])
    assert math.isfinite(st.nominal[0]) or math.isinf(st.nominal[0])


def test_no_candidates():
    st = steady.steadiness(Terrain.flat(), 3.71, SETTINGS, [], (0.0, 0.0))
    assert st.worst.shape == st.spread.shape == (0,)


def test_routed_sites_stay_off_the_creases():
    s0 = 20.0
    t = Terrain.profile((0.0, 0.0), [(-50.0, 0.0), (s0, 0.0), (80.0, 10.0)], half_width=40.0,
                        heading=0.0)
    x = np.array([s0, s0 + 0.5 * SITE_CLEARANCE, s0 + 2.0 * SITE_CLEARANCE, s0 - 1.0, 5.0])
    y = np.zeros_like(x)
    assert _off_creases(t, x, y).tolist() == [False, False, True, True, True]


def test_the_shipped_ridge_route_is_flown_where_predicted(planned):
    """Its routed site used to lie on a crease of the ridge: predicted 1 mm, flown 2.47 m."""
    r = planned(ROOT / "missions" / "examples" / "route-around-ridge.yaml")
    for h in r.hops:
        c = h.choice
        assert h.final_error <= c.predicted_final_error + 0.05, h.index
        assert c.predicted_final_error_spread < 0.05, h.index


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_hop_is_flown_where_predicted(path, planned):
    """Flown final error ≤ predicted + max(5 cm, 10 %) on every hop; navigated hops fly on
    the estimate, whose error the prediction does not hold, and are left out."""
    r = planned(path)
    checked = 0
    for h in r.hops:
        if h.navigation is not None:
            continue
        pred = h.choice.predicted_final_error
        assert h.final_error <= pred + max(0.05, 0.1 * pred), (h.index, pred, h.final_error)
        spread = h.choice.predicted_final_error_spread
        assert math.isnan(spread) or spread >= 0.0
        checked += 1
    assert checked or any(h.navigation is not None for h in r.hops)
