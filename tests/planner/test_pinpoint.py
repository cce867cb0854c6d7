"""Pinpoint landing: the (aim, γ_f) search against independent references.

* the guarantee: the chosen pair is never predicted worse than aiming at the waypoint with any
  whole-degree γ_f (hypothesis, random heightmaps and profiles);
* a brute-force grid of aims × angles never finds a pair better than the search by more than
  the grid's own resolution allows;
* flown, not predicted: every hop of the shipped pinpoint missions comes to rest within 0.3 m.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from profiles import examples

from hopmission import InfeasibleHop, load_mission
from hopmission.planner.decide.choose import _Hop, choose_impact_angle, predict_chain
from hopmission.planner.decide.pinpoint import TIE_FINAL, search
from hopmission.planner.mission import parse_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
EXAMPLES = examples(15)


def _mission(tmp_path, terrain_yaml, extra=""):
    text = f"""
name: pinpoint-random
gravity: 1.62
terrain:
{terrain_yaml}
robot: {{launch_angle_deg: 55}}
bounce: {{model: specular, stop_speed: 0.5, max_bounces: 50}}
planner:
  impact_angle_deg: auto
  impact_angle_range_deg: [-85, -35]
  aim: compensate
  max_landing_slope_deg: 30
  routing: off
{extra}
waypoints: [[0, 0], [25, 4]]
"""
    return parse_mission(text, base_dir=tmp_path)


def random_terrain(tmp_path, kind, seed):
    rng = np.random.default_rng(seed)
    if kind == "heightmap":
        n = 40
        z = rng.normal(0.0, 1.0, (n, n))
        # smooth by repeated box filtering: rolling ground with slopes of some degrees
        for _ in range(3):
            z = (z + np.roll(z, 1, 0) + np.roll(z, -1, 0) + np.roll(z, 1, 1)
                 + np.roll(z, -1, 1)) / 5
        z *= rng.uniform(1.0, 4.0) / max(np.ptp(z), 1e-9)
        np.save(tmp_path / "z.npy", z)
        mu = float(rng.uniform(0.3, 0.7))
        return (f"  type: heightmap\n  file: z.npy\n  cell_size: 1.5\n  origin: [-15, -25]\n"
                f"  restitution: {mu}")
    s = np.linspace(-20.0, 80.0, 12)
    s[1:-1] += rng.uniform(-3.5, 3.5, 10)  # stations at least 2 m apart
    z = np.cumsum(rng.normal(0.0, 0.6, 12))
    stations = ", ".join(f"[{a:.6f}, {b:.6f}]" for a, b in zip(s, z, strict=True))
    mu = ", ".join(f"{x:.3f}" for x in rng.uniform(0.3, 0.7, 11))
    return (f"  type: profile\n  origin: [0, 0]\n  toward: [1, 0.16]\n  stations: [{stations}]\n"
            f"  half_width: 40\n  restitution: [{mu}]")


@pytest.mark.slow
@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(["heightmap", "profile"]), seed=st.integers(0, 2**31))
def test_choice_is_never_worse_than_any_whole_degree_at_the_waypoint(tmp_path, kind, seed):
    m = _mission(tmp_path, random_terrain(tmp_path, kind, seed))
    start, target = (w.position for w in m.waypoints)
    assume(math.isfinite(target[2]) and math.isfinite(start[2]))
    lo, hi = m.planner.impact_angle_range
    # the reference, computed independently: the scalar chain at the waypoint for every
    # whole degree whose pre-launch plan can be flown (clears the terrain)
    ref = []
    at_waypoint = _Hop(m, start, target)
    if at_waypoint.slope_at_aim > m.planner.max_landing_slope:
        event("waypoint steeper than max_landing_slope: no whole degree is a valid landing")
        ref = [math.inf]
    for d in [] if ref else range(math.ceil(math.degrees(lo)), math.floor(math.degrees(hi)) + 1):
        c = predict_chain(m, start, target, math.radians(d))
        if c is not None and at_waypoint.plan(math.radians(d)) is not None:
            ref.append(math.hypot(*(c.settle[:2] - target[:2])))
    try:
        choice = choose_impact_angle(m, start, target)
    except InfeasibleHop:  # no flyable pair: the hop is refused (counted, not silently passed)
        event("refused")
        return
    event("chosen")
    assert choice.predicted_final_error <= min(ref, default=math.inf) + 1e-9
    # the record is consistent: the prediction at the chosen pair is the chain's
    again = predict_chain(m, start, choice.aim, choice.gamma_f)
    assert math.hypot(*(again.settle[:2] - target[:2])) == pytest.approx(
        choice.predicted_final_error, abs=1e-9)


def test_search_beats_a_brute_force_grid_on_the_rocky_mesa():
    """Mars, the hop onto the rocky mesa cap: the settle map is patchy (bounces on rock).
    A brute-force grid (0.5 m in aim, 2° in γ_f, 5 m around the waypoint) is the reference."""
    m = load_mission(MISSIONS / "mars-points-traverse.yaml")
    m = dataclasses.replace(m, planner=dataclasses.replace(m.planner, objective="nominal"))
    W = np.array([118.0, 89.0, float(m.terrain.height(118.0, 89.0))])
    start = np.array([107.0, 70.0, float(m.terrain.height(107.0, 70.0))])
    choice = choose_impact_angle(m, start, W)
    hop = _Hop(m, start, W)
    best = math.inf
    for dx in np.arange(-5.0, 5.01, 0.5):
        for dy in np.arange(-5.0, 5.01, 0.5):
            a = np.array([W[0] + dx, W[1] + dy, float(m.terrain.height(W[0] + dx, W[1] + dy))])
            hop.set_aim(a)
            if hop.slope_at_aim > m.planner.max_landing_slope:
                continue
            for gd in range(-90, -29, 2):
                e = hop.ends(math.radians(gd), "hop")
                if e is not None:
                    best = min(best, math.hypot(e[1][0] - W[0], e[1][1] - W[1]))
    assert choice.predicted_final_error <= best
    assert choice.predicted_final_error < choice.search.baseline.error / 5


def _field(W, settle):
    """``objective_many`` of a synthetic settle map ``settle(aim, gamma) -> (sx, sy)``."""
    def many(pairs):
        out = []
        for a, g in pairs:
            s = settle(a, g)
            out.append((math.hypot(s[0] - W[0], s[1] - W[1]), s))
        return out
    return many


def test_search_on_a_smooth_map_finds_the_fixed_point():
    """A synthetic drift field s(a) = a + D(γ): the search must land on a = W - D."""
    W = (3.0, -2.0)
    found = search(_field(W, lambda a, g: (a[0] + 1.7 * (1 + 0.1 * g), a[1] + 0.4)),
                   W, -1.2, -0.6)
    assert found.ranked[0].error < 1e-3
    assert found.baseline.error > 1.0
    ties = found.ties()
    assert ties and all(c.error <= found.ranked[0].error + TIE_FINAL for c in ties)


def test_search_on_a_jumpy_map_beats_the_fixed_point_path():
    """A settle map with a jump: aims west of x = 0 slide 3 m further east. The fixed-point
    path from the waypoint oscillates across the jump; the global search still settles on W."""
    W = (0.2, 0.0)

    def settle(a, g):
        return (a[0] + (4.0 if a[0] < 0.0 else 1.0) + 0.3 * (g + 1.0), a[1])

    found = search(_field(W, settle), W, -1.2, -0.6)
    assert found.ranked[0].error < 1e-3
    assert found.ranked[0].aim[0] < 0.0  # only aims west of the jump can settle on W


def test_search_respects_a_fixed_angle():
    found = search(_field((0.0, 0.0), lambda a, g: (a[0] + 2.0, a[1])), (0.0, 0.0), -1.5,
                   -0.5, fixed=-1.0)
    assert {c.gamma_f for c in found.evaluated} == {-1.0}
    assert found.ranked[0].aim == pytest.approx((-2.0, 0.0), abs=2e-3)


@pytest.mark.parametrize("name", ["jacksboro-dem-traverse", "mars-points-traverse"])
def test_every_hop_comes_to_rest_on_its_waypoint(name, planned):
    hops = planned(MISSIONS / f"{name}.yaml").runs[0].hops
    assert len(hops) >= 6
    errors = [h.final_error for h in hops]
    assert max(errors) <= 0.3, errors
    # the bounces carry the robot far: the aim is not the waypoint
    assert max(h.drift for h in hops) > 3.0
    for h in hops:
        assert h.final_error == pytest.approx(h.choice.predicted_final_error, abs=2e-3)
