"""The one hop pipeline: launch rules, flights and settle chains of many rows."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from hopmission.guidance import Hop, LawSettings, Thruster, ballistic_launch_speed, prepare_hop
from hopmission.guidance.batch import LANDED
from hopmission.planner.decide.robust import map_raise
from hopmission.planner.mission import Dispersions, GuidanceConfig
from hopmission.planner.world.bounce import BounceSettings, LandingState, settle
from hopmission.planner.world.hops import (
    MIN_SPEED_SHARE,
    MIN_THRUST_SCALE,
    HopToFly,
    LaunchErrors,
    Launches,
    Vehicle,
    World,
    fly_rows,
    launch_speeds,
    launch_velocities,
    settle_landed,
)
from hopmission.planner.world.terrain import Terrain

ROOT = Path(__file__).resolve().parents[2]
G = 1.62
GI = math.radians(55.0)
START = np.array([0.0, 0.0, 0.0])
AIM = np.array([20.0, 5.0, 0.0])


def test_heading_is_taken_from_the_believed_start():
    true = np.tile(START, (3, 1))
    believed = true + np.array([[0.0, 0.0, 0.0], [0.0, 4.0, 0.0], [-3.0, 0.0, 0.0]])
    v = launch_velocities(believed, AIM, GI, 7.0, LaunchErrors.none(3))
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 7.0, rtol=1e-15)
    psi = np.arctan2(v[:, 1], v[:, 0])
    want = np.arctan2(AIM[1] - believed[:, 1], AIM[0] - believed[:, 0])
    np.testing.assert_allclose(psi, want, atol=1e-15)
    assert abs(psi[1] - psi[0]) > 0.1  # not the heading from the true start
    np.testing.assert_allclose(np.arcsin(v[:, 2] / 7.0), GI, atol=1e-15)


def test_errors_add_to_elevation_heading_and_speed():
    e = LaunchErrors(angle=np.array([0.01]), heading=np.array([-0.02]), speed=np.array([0.3]))
    v = launch_velocities(START[None], AIM, GI, 7.0, e)[0]
    assert np.linalg.norm(v) == pytest.approx(7.3, rel=1e-14)
    assert math.asin(v[2] / 7.3) == pytest.approx(GI + 0.01, abs=1e-14)
    assert math.atan2(v[1], v[0]) == pytest.approx(math.atan2(5.0, 20.0) - 0.02, abs=1e-14)


def test_speed_and_thrust_floors():
    assert launch_speeds(7.0, -100.0) == pytest.approx(MIN_SPEED_SHARE * 7.0)
    np.testing.assert_allclose(launch_speeds(np.array([[7.0], [2.0]]), np.array([0.5, -50.0])),
                               [[7.5, 0.07], [2.5, 0.02]])
    d = Dispersions(launch_angle=0.01, launch_heading=0.02, launch_speed=0.1, thrust_scale=0.5)
    z = np.array([1.0, -3.0])
    e = LaunchErrors.drawn(d, z, z, z, z)
    np.testing.assert_allclose(e.angle, [0.01, -0.03])
    np.testing.assert_allclose(e.heading, [0.02, -0.06])
    np.testing.assert_allclose(e.speed, [0.1, -0.3])
    np.testing.assert_allclose(e.thrust, [1.5, MIN_THRUST_SCALE])
    np.testing.assert_array_equal(e.take(np.array([1])).thrust, [MIN_THRUST_SCALE])


def _law():
    V = ballistic_launch_speed(START, AIM, GI, G)
    return HopToFly(START, AIM, math.radians(-60.0), V).law(Vehicle(GI), GuidanceConfig(), G), V


def test_the_law_of_a_hop_to_fly_is_the_prepared_one():
    V = ballistic_launch_speed(START, AIM, GI, G)
    gf = math.radians(-60.0)
    law = HopToFly(START, AIM, gf, V).law(Vehicle(GI, max_lateral_accel=2.0),
                                          GuidanceConfig(order=1), G)
    ref = prepare_hop(Hop(START, AIM, GI, gf), G, speed=V, settings=LawSettings(order=1),
                      thruster=Thruster(2.0))
    assert type(law) is type(ref) and law.gamma_f == gf and law.heading == ref.heading
    np.testing.assert_array_equal(law.aim, AIM)
    v0 = launch_velocities(START[None], AIM, GI, V, LaunchErrors.none(1))
    world = World(Terrain.flat(), G, BounceSettings.of(None))
    a = fly_rows(law, Launches(START[None], v0), world, Vehicle(GI, max_lateral_accel=2.0))
    b = fly_rows(ref, Launches(START[None], v0), world, Vehicle(GI, max_lateral_accel=2.0))
    np.testing.assert_array_equal(a.landing_position, b.landing_position)


def test_rows_fly_land_and_settle_as_the_single_chain():
    terrain = Terrain.flat(restitution=0.5)
    law, V = _law()
    world = World(terrain, G, BounceSettings.of(None))
    n = 4
    start = np.tile(START, (n, 1))
    e = LaunchErrors(angle=np.zeros(n), heading=np.array([0.0, 0.01, -0.01, 0.0]),
                     speed=np.array([0.0, 0.05, -0.05, -10 * V]))
    v0 = launch_velocities(start, AIM, GI, V, e)
    bf = fly_rows(law, Launches(start, v0), world, Vehicle(GI))
    assert bf.status[0] == LANDED
    np.testing.assert_allclose(bf.landing_position[0, :2], AIM[:2], atol=1e-3)
    got = settle_landed(world, bf, heading=float(law.heading), label="hop 0")
    assert set(got.rows.tolist()) <= set(range(n)) and 0 in got.rows
    for m, i in enumerate(got.rows.tolist()):
        one = settle(terrain, LandingState(bf.landing_position[i], bf.landing_velocity[i],
                                        heading=float(law.heading)), G, world.bounce)
        np.testing.assert_allclose(got.settle[m], one.settle, atol=1e-9)


def test_the_map_error_lowers_the_chain_and_raises_its_rest():
    terrain = Terrain.flat(restitution=0.5)
    law, V = _law()
    world = World(terrain, G, BounceSettings.of(None))
    start = START[None]
    v0 = launch_velocities(start, AIM, GI, V, LaunchErrors.none(1))

    lift = map_raise(start, AIM, np.zeros(1), np.full(1, 0.3))  # 0.3 m from halfway on
    bf = fly_rows(law, Launches(start, v0, lift=lift), world, Vehicle(GI))
    assert bf.landing_position[0, 2] == pytest.approx(0.3, abs=1e-9)  # met the raised ground
    got = settle_landed(world, bf, heading=float(law.heading), label="hop 0", lift=lift)
    np.testing.assert_allclose(got.raise_, [0.3])
    assert got.settle[0, 2] == pytest.approx(0.3, abs=1e-12)


def test_the_launch_rules_are_written_once():
    """The speed floor, the thrust floor and the heading rule live in planner/world/hops.py only."""
    pattern = re.compile(r"0\.01 \* speed|1\.0 \+ [\w.]*thrust_scale|arctan2\(aim")
    found = [p.name for p in (ROOT / "planner").glob("*.py")
             if p.name != "hops.py" and pattern.search(p.read_text())]
    assert found == []


def test_a_recorded_batch_has_every_chain_traced_as_settle_traces_it():
    """Flown with ``record``, the rows keep their histories and their chains: each chain is the
    one :func:`settle` records on its landing, raised back by the map's error; the batch's
    settle points are the untraced chains' to rounding, and a failing chain keeps its message."""
    terrain = Terrain.heightmap(np.zeros((4, 5)), cell_size=10.0, origin=(-5.0, -15.0),
                                restitution=0.6)
    law, V = _law()
    world = World(terrain, G, BounceSettings.of(None))
    n = 3
    start = np.tile(START, (n, 1))
    e = LaunchErrors(angle=np.zeros(n), heading=np.array([0.0, 0.02, 0.0]),
                     speed=np.array([0.0, 0.1, 0.4 * V]))  # the last one bounces off the map
    v0 = launch_velocities(start, AIM, GI, V, e)
    lift = map_raise(start, AIM, np.zeros(n), np.full(n, 0.2))
    plain = fly_rows(law, Launches(start, v0, lift=lift), world, Vehicle(GI))
    bf = fly_rows(law, Launches(start, v0, lift=lift), world, Vehicle(GI), record=True)
    assert bf.flights is not None and plain.flights is None
    np.testing.assert_array_equal(bf.landing_position, plain.landing_position)
    traced = settle_landed(world, bf, heading=float(law.heading), label="hop 3", lift=lift)
    untraced = settle_landed(world, plain, heading=float(law.heading), label="hop 3", lift=lift)
    assert plain.status.tolist() == [LANDED] * n and untraced.records is None
    assert traced.chains.status.tolist() == untraced.chains.status.tolist()
    assert traced.chains.reason == untraced.chains.reason
    assert re.match(r"hop 3: bounce \d+ leaves the terrain", traced.chains.reason[2])
    assert traced.records[2] is None and traced.chains.error(2) is not None
    np.testing.assert_allclose(traced.settle[:2], untraced.settle[:2], atol=1e-9)
    for m in range(2):
        r = bf.landing_position[m] - (0.0, 0.0, 0.2)
        one = settle(terrain, LandingState(r, bf.landing_velocity[m], heading=float(law.heading)),
                     G, world.bounce, label="hop 3").raised(0.2)
        got = traced.records[m]
        np.testing.assert_array_equal(got.impacts, one.impacts)
        np.testing.assert_array_equal(got.settle, traced.settle[m])
        assert got.bounces == one.bounces >= 1 and len(got.arcs) == got.bounces
        assert got.impacts[0, 2] == pytest.approx(0.2, abs=1e-9)  # on the true (raised) ground


def test_one_launch_flies_by_the_scalar_driver_as_the_batch_of_one_would():
    """:func:`fly_one` (the plan's flight) lands where :func:`fly_rows` lands the same launch
    as a batch of one row -- with a thrust error, a moved law and the map raised under it --
    to the two integrators' agreement, and both keep the flight's history."""
    from hopmission.guidance.laws.base import Moves
    from hopmission.planner.world.hops import fly_one

    terrain = Terrain.flat(restitution=0.5)
    law, V = _law()
    world = World(terrain, G, BounceSettings.of(None))
    v0 = launch_velocities(START[None], AIM, GI, V, LaunchErrors(
        np.array([0.01]), np.array([-0.02]), np.array([0.1])))
    lift = map_raise(START[None], AIM, np.zeros(1), np.full(1, 0.25))
    launches = Launches(START[None], v0, thrust=np.array([0.93]), lift=lift,
                        moves=Moves(np.array([0.01]), np.array([[0.4, -0.3, 0.0]])),
                        bounds=(60.0, 0.2))
    one = fly_one(law, launches, world, Vehicle(GI, max_lateral_accel=3.0))
    batch = fly_rows(law, launches, world, Vehicle(GI, max_lateral_accel=3.0), record=True)
    assert one.scalar.tolist() == [True] and batch.scalar.tolist() == [False]
    assert one.status.tolist() == batch.status.tolist() == [LANDED]
    np.testing.assert_allclose(one.landing_position, batch.landing_position, atol=1e-8)
    np.testing.assert_allclose(one.control_effort, batch.control_effort, rtol=1e-6)
    assert one.landing_position[0, 2] == pytest.approx(0.25, abs=1e-9)  # the raised ground
    f, g = one.flights[0], batch.flights[0]
    assert f.t.size >= 10 and abs(f.t.size - g.t.size) <= 2
    np.testing.assert_allclose(f.aim, g.aim)
    got = settle_landed(world, one, heading=float(law.heading), label="hop 0", lift=lift)
    assert got.records is not None and got.records[0].impacts[0, 2] == pytest.approx(0.25)
