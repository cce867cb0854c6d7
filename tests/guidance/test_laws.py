"""The law protocol and registry: a new law is its module and one registry entry, and the
flight, the batch, prepare_hop and the mission schema all take it from there."""

import math

import numpy as np
import pytest
from conftest import G_PAPER, RISE_AIM, START

from hopmission.guidance import (
    GenexLaw,
    Hop,
    LawSettings,
    PlannedLaw,
    Surface,
    ballistic_launch_speed,
    fly,
    launch_velocity,
    prepare_hop,
)
from hopmission.guidance.batch import LANDED, Runs, fly_batch
from hopmission.guidance.flight import TIME_TO_GO_MODES
from hopmission.guidance.laws import REGISTRY, BatchedLaw, Law

GI, GF = math.radians(50.0), math.radians(-60.0)


def _ground(x, y):
    return 0.0 * x


class _Coast(Law):
    """No thrust: the ballistic arc (a law with a closed-form flight to check against)."""

    def __init__(self, aim, gamma_f, heading):
        self.aim, self.gamma_f, self.heading = np.asarray(aim, float), gamma_f, heading

    def evaluate(self, t, state):
        return 0.0, 0.0, 1.0


class _BatchedCoast(BatchedLaw):
    def __call__(self, idx, t, state):
        return np.zeros(idx.size), np.zeros(idx.size), np.ones(idx.size)


class _CoastBatched(_Coast):
    def batched(self, n):
        return _BatchedCoast()


def _prepare_coast(hop, g, **_):
    start, aim = hop.start, hop.aim
    return _CoastBatched(aim, hop.gamma_f, math.atan2(aim[1] - start[1], aim[0] - start[0]))


def test_the_registry_names_the_laws_of_prepare_hop():
    assert tuple(REGISTRY) == TIME_TO_GO_MODES == ("planned", "min_effort", "range")
    V = ballistic_launch_speed(START, RISE_AIM, GI, G_PAPER)
    laws = {name: prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V,
                              settings=LawSettings(time_to_go=name))
            for name in REGISTRY}
    assert isinstance(laws["planned"], PlannedLaw)
    assert laws["min_effort"].time_to_go == "min_effort" and laws["range"].time_to_go == "range"
    assert isinstance(laws["range"], GenexLaw)
    for law in laws.values():  # the protocol's attributes
        np.testing.assert_array_equal(law.aim, RISE_AIM)
        assert law.gamma_f == pytest.approx(GF)
        assert law.heading == pytest.approx(math.atan2(30.0, 20.0))
    with pytest.raises(ValueError, match="time_to_go must be one of .*'planned'"):
        prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V,
                    settings=LawSettings(time_to_go="bogus"))


def test_a_plan_made_beforehand_is_followed_as_it_is():
    V = ballistic_launch_speed(START, RISE_AIM, GI, G_PAPER)
    law = prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V)
    again = prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V, plan=law.plan)
    assert again.plan is law.plan
    assert prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V,
                       settings=LawSettings(time_to_go="range"), plan=law.plan).plan is None


def test_a_registered_law_is_flown_alone_and_batched(monkeypatch):
    monkeypatch.setitem(REGISTRY, "coast", _prepare_coast)
    aim = np.array([50.0, 50.0, 0.0])
    V = ballistic_launch_speed(START, aim, GI, G_PAPER)
    law = prepare_hop(Hop(START, aim, GI, GF), G_PAPER, speed=V,
                      settings=LawSettings(time_to_go="coast"))
    v0 = launch_velocity(START, aim, GI, V)
    f = fly(law, START, v0, Surface(G_PAPER, _ground))
    # no thrust on the exact ballistic launch: it lands on the aim
    assert f.landed and f.miss < 1e-9 and f.control_effort == 0.0
    assert f.flight_time == pytest.approx(2 * V * math.sin(GI) / G_PAPER, rel=1e-12)
    v0s = np.array([v0, launch_velocity(START, aim, GI + 0.05, V)])
    bf = fly_batch(law, Runs(np.tile(START, (2, 1)), v0s), Surface(G_PAPER, height=_ground))
    assert not bf.scalar.any() and np.all(bf.status == LANDED)
    np.testing.assert_allclose(bf.landing_position[0], f.landing_position, atol=1e-9)
    # without a batched form the runs are flown one by one, to the same landings
    plain = _Coast(law.aim, law.gamma_f, law.heading)
    bs = fly_batch(plain, Runs(np.tile(START, (2, 1)), v0s), Surface(G_PAPER, height=_ground))
    assert bs.scalar.all()
    np.testing.assert_allclose(bs.landing_position, bf.landing_position, atol=1e-9)


def test_the_mission_schema_takes_the_names_of_the_registry():
    from hopmission.planner.errors import MissionError
    from hopmission.planner.mission import parse_mission

    text = """
name: t
gravity: 4.9
terrain: {type: flat}
guidance: {time_to_go: %s}
waypoints: [[30, 20], [50, 50]]
"""
    for name in REGISTRY:
        assert parse_mission(text % name).guidance.time_to_go == name
    with pytest.raises(MissionError, match="guidance.time_to_go.*min_effort"):
        parse_mission(text % "coast")


def test_planned_path_and_projection_on_one_point():
    V = ballistic_launch_speed(START, RISE_AIM, GI, G_PAPER)
    law = prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V)
    p = law.plan
    for k in (0, 17, 64, p.tau.size - 1):  # the interpolant passes through the nodes
        x, z, v, gam, _ = law.planned(p.tau[k])
        assert (x, z, v) == pytest.approx((p.x[k], p.z[k], p.speed_profile[k]), abs=1e-12)
        assert gam == pytest.approx(p.gamma[k], abs=1e-12)
    # a point off the path projects where the along-path error vanishes
    xi, zeta = 0.5 * p.x[-1], float(np.max(p.z)) + 0.7
    tau, (x, z, _, gam, _) = law.locate(xi, zeta, 0.5)
    assert abs((xi - x) * math.cos(gam) + (zeta - z) * math.sin(gam)) < 1e-6
    assert 0.0 < tau < 1.0


def test_the_batched_plan_is_the_scalar_forms_cubic_to_the_bit():
    V = ballistic_launch_speed(START, RISE_AIM, GI, G_PAPER)
    law = prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V)
    p = law.plan
    h = float(p.tau[1] - p.tau[0])
    mid = 0.5 * (p.tau[1:] + p.tau[:-1])
    tau = np.concatenate([p.tau, mid, np.linspace(0.0, 1.0 + 3.0 * h, 157),
                          [1.0 + 0.5 * h, 1.0 + 2.0 * h, 1.4]])
    got = law.batched(tau.size).planned(tau)

    def scalar(t):  # PlannedLaw.evaluate's cubic, on floats from its own table
        if t >= 1.0 + 2.0 * h:
            return law._straight_on(t)
        q = t * (1.0 / h)
        i = min(int(q), p.tau.size - 2)
        u = q - i
        c = law._segs[i]
        return tuple(c[4 * j] + u * (c[4 * j + 1] + u * (c[4 * j + 2] + u * c[4 * j + 3]))
                     for j in range(5))

    assert got.shape == (5, tau.size)
    for j, t in enumerate(tau.tolist()):
        assert tuple(got[:, j].tolist()) == scalar(t)


def test_the_batched_projection_gives_each_element_its_own_bits_and_angle():
    V = ballistic_launch_speed(START, RISE_AIM, GI, G_PAPER)
    law = prepare_hop(Hop(START, RISE_AIM, GI, GF), G_PAPER, speed=V)
    p = law.plan
    rng = np.random.default_rng(11)
    k = rng.integers(0, p.tau.size, 23)
    # on the path, near it, off it, past the arrival, and far below the apex (beyond the
    # centre of curvature: Newton stalls there, restarts from the nearest node, stalls again)
    xi = np.concatenate([p.x[k], p.x[k] + rng.normal(0.0, 0.3, k.size), [0.5 * p.x[-1]],
                         [p.x[-1] + 3.0], [p.x[np.argmax(p.z)]]])
    zeta = np.concatenate([p.z[k], p.z[k] + rng.normal(0.0, 0.3, k.size),
                           [float(np.max(p.z)) + 40.0], [p.z[-1] - 2.0],
                           [float(np.max(p.z)) - 500.0]])
    tau0 = np.concatenate([p.tau[k], np.clip(p.tau[k] + 0.05, 0.0, 1.5), [0.9], [1.0], [0.5]])
    tau, st = law.batched(xi.size).locate(xi, zeta, tau0)
    assert st.shape == (7, xi.size)
    planned = law.batched(xi.size).planned(tau)
    assert st[:5].tobytes() == planned.tobytes()
    assert st[5].tobytes() == np.cos(st[3]).tobytes()
    assert st[6].tobytes() == np.sin(st[3]).tobytes()
    assert tau[-2] > 1.0  # past the arrival: on the straight extension
    for j in range(xi.size):  # each element as located alone
        t1, s1 = law.batched(1).locate(xi[j:j + 1], zeta[j:j + 1], tau0[j:j + 1])
        assert t1[0] == tau[j]
        assert s1[:, 0].tobytes() == st[:, j].tobytes()


def test_importing_the_guidance_does_not_import_scipy_integrate():
    """solve_ivp is imported by fly() only when asked for (start-up time of the CLI)."""
    import subprocess
    import sys

    code = ("import sys, hopmission.guidance, hopmission.guidance.batch; "
            "print('scipy.integrate' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
