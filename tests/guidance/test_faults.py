"""Faults found in flight off the tested grid, each from its reproduction: the contact search
on a kinked ground, a law hovering at its energy ceiling, the effort of small-effort hops."""

import math

import numpy as np
import pytest

from hopmission.guidance import (
    Hop,
    InfeasibleHop,
    LawSettings,
    Solver,
    Surface,
    Thruster,
    prepare_hop,
)
from hopmission.guidance.batch import Runs
from hopmission.guidance.flight import CONTACT_TOL, STALL_SPEED, fly
from hopmission.guidance.integrate import EVENT, Hooks, StepControl, dopri45, dopri45_batch
from hopmission.guidance.launch import ballistic_launch_speed, launch_velocity
from hopmission.guidance.laws import GenexLaw, Law

G = 4.9
RIM = 10.0  # a wall rising at 80° up to the rim at x = RIM, then flat at z = 0
WALL = math.tan(math.radians(80.0))


def rim_ground(x, y=0.0):
    return min(0.0, WALL * (x - RIM))


def _projectile(t, y):
    return [y[2], y[3], 0.0, -G]


def _projectile_rows(idx, t, Y):
    return np.stack([Y[:, 2], Y[:, 3], np.zeros(len(Y)), np.full(len(Y), -G)], axis=1)


def _over_the_rim(past):
    """``(x0, z0, vx, vz)`` of an arc that passes over the rim and lands ``past`` m beyond it,
    descending at 30°, with the step that straddles the landing starting over the wall."""
    vx = 6.0
    vz_land = -vx * math.tan(math.radians(30.0))
    t = 1.2
    vz0 = vz_land + G * t
    x0 = RIM + past - vx * t
    z0 = -(vz0 * t - 0.5 * G * t * t)
    return [x0, z0, vx, vz0], RIM + past


@pytest.mark.parametrize("past", [0.002, 0.01, 0.05, 0.2])
def test_the_event_past_a_kink_is_located_to_the_tolerance_by_both_drivers(past):
    y0, x_land = _over_the_rim(past)
    res = dopri45(_projectile, (0.0, 5.0), y0,
                  control=StepControl(rtol=1e-6, atol=1e-6, max_step=0.3),
                  hooks=Hooks(event=lambda t, y: y[1] - rim_ground(y[0])))
    assert res.event and res.located and res.message == "a termination event occurred"
    x, z = res.y[-1][0], res.y[-1][1]
    assert abs(z - rim_ground(x)) <= 1e-12 * (1.0 + abs(x))
    assert x == pytest.approx(x_land, abs=1e-9)  # the projectile is exact in DP5
    rows = dopri45_batch(_projectile_rows, np.arange(1), (0.0, 5.0), np.array([y0]),
                         control=StepControl(rtol=1e-6, atol=1e-6, max_step=0.3, max_steps=None),
                         hooks=Hooks(event=lambda Y: Y[:, 1] - np.minimum(0.0,
                                                                          WALL * (Y[:, 0] - RIM))))
    assert rows.status[0] == EVENT
    np.testing.assert_allclose(rows.y[0], res.y[-1], rtol=0.0, atol=1e-12)
    assert rows.t[0] == pytest.approx(res.t[-1], abs=1e-13)


def test_an_event_not_defined_near_its_root_is_reported_not_landed():
    def event(t, y):
        return math.nan if abs(y[1]) < 0.05 else y[1]

    res = dopri45(_projectile, (0.0, 5.0), [0.0, 1.0, 3.0, 2.0], control=StepControl(max_step=0.3),
                  hooks=Hooks(event=event))
    assert res.event and not res.located
    assert res.message.startswith("the termination event was not located in [")


class Coast(Law):
    """No thrust: a ballistic arc (the flight's contact search alone)."""

    heading, gamma_f = 0.0, -math.pi / 4

    def __init__(self, aim):
        self.aim = np.asarray(aim, float)

    def evaluate(self, t, state):
        return 0.0, 0.0, 1.0


def test_a_flight_lands_on_the_ground_past_a_kink_and_on_a_tiny_step():
    y0, x_land = _over_the_rim(0.05)
    r0, v0 = [y0[0], 0.0, y0[1]], [y0[2], 0.0, y0[3]]
    f = fly(Coast([x_land, 0.0, 0.0]), r0, v0, Surface(G, rim_ground), solver=Solver(max_step=0.3))
    x, _, z = f.landing_position
    assert f.landed and abs(z - rim_ground(x)) <= CONTACT_TOL
    assert x == pytest.approx(x_land, abs=1e-9)

    # a step of 0.3 µm in the ground (not continuous): the root is bracketed to the last bit
    # of time on the step's face, and the contact is put on the ground
    def stepped(x, y):
        return 3e-7 if x >= x_land else 0.0

    f = fly(Coast([x_land, 0.0, 0.0]), r0, v0, Surface(G, stepped), solver=Solver(max_step=0.3))
    x, y, z = f.landing_position
    assert f.landed and abs(z - stepped(x, y)) <= CONTACT_TOL
    assert f.r[-1, 2] == z


def test_a_flight_into_a_cliff_face_is_not_a_landing():
    # the ground jumps by 1 m 20 cm before the landing point: the arc meets the cliff face
    # 0.12 m up, where no height of the ground is the landing's
    y0, x_land = _over_the_rim(0.05)

    def cliff(x, y):
        return 1.0 if x >= x_land - 0.2 else 0.0

    f = fly(Coast([x_land, 0.0, 0.0]), [y0[0], 0.0, y0[1]], [y0[2], 0.0, y0[3]], Surface(G, cliff),
            solver=Solver(max_step=0.3))
    assert not f.landed
    assert "the ground contact was not located" in f.message


def test_an_arc_through_a_standstill_at_its_apex_is_not_a_hover():
    # launched straight up at 5 m/s on the Moon: below STALL_SPEED for 2 · 0.1 / 1.62 = 0.12 s
    f = fly(Coast([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0], [1e-4, 0.0, 5.0],
            Surface(1.62, lambda x, y: 0.0))
    assert f.landed and f.flight_time == pytest.approx(2 * 5.0 / 1.62, rel=1e-9)
    assert f.speed.min() < STALL_SPEED


def test_a_min_effort_genex_flight_held_up_at_its_energy_ceiling_is_ended_as_a_hover():
    # onto a 3.24 m step 10 m away, γ_f = -86.9°: GENEX with the min-effort time to go
    # overshoots to x = 44 m and holds the robot up at its energy ceiling (0.075 m/s, the
    # thrust = g) for as long as it is let
    g, top, edge = 9.81, 3.2388499037965435, 10.031252454984239
    aim = np.array([13.448732170032283, 0.0, top])

    def step(x, y):
        return min(top, max(0.0, (x - edge) * top / 0.1))

    law = GenexLaw(aim, math.radians(-86.8723401176242), 0.0, g,
                   LawSettings(time_to_go="min_effort"))
    v0 = launch_velocity(np.zeros(3), aim, math.radians(40.20478757723936), 14.693903976002979)
    f = fly(law, np.zeros(3), v0, Surface(g, step))
    assert not f.landed and "hovers at its energy ceiling" in f.message
    slow = f.t[f.speed >= STALL_SPEED][-1]  # the last state above the stall speed
    assert 1.0 < f.t[-1] - slow < 1.0 + 0.2 + 1e-9  # ended within a step of the hover time
    assert f.speed[-1] < STALL_SPEED and f.r[-1, 0] > 40.0


class _Plan:
    def __init__(self, t_f):
        self.t_f = t_f


class Holder(Law):
    """Thrust normal to the velocity of four times the gravity, always: a robot launched at
    0.35 m/s loops in circles of 2 cm at its energy ceiling, at 0.25-0.43 m/s (above the
    stall fade), and never comes down. ``t_f``: the flight time of its plan (None: no plan)."""

    heading, gamma_f = 0.0, -math.pi / 4

    def __init__(self, aim, a, t_f=None):
        self.aim, self.a = np.asarray(aim, float), float(a)
        self.plan = None if t_f is None else _Plan(t_f)

    def evaluate(self, t, state):
        return self.a, 0.0, 1.0

    def batched(self, n):
        return _HolderRows(self.a)


class _HolderRows:
    def __init__(self, a):
        self.a = a

    def __call__(self, idx, t, state):
        n = len(idx)
        return np.full(n, self.a), np.zeros(n), np.ones(n)

    def cache(self, idx):
        return None

    def restore(self, idx, saved):
        pass


def test_a_planned_flight_held_up_in_a_limit_cycle_is_ended_as_a_hover_once_late():
    from hopmission.guidance.flight import HOVER_LATE, HOVER_SPEED, Solver, hover_time

    g = 1.62
    r0, v0 = [0.0, 0.0, 1.0], [0.35, 0.0, 0.0]
    flat = Surface(g, lambda x, y: 0.0)
    # without a plan only the stall test could end it, and it never does: on to the budget
    free = fly(Holder([5.0, 0.0, 0.0], 4 * g), r0, v0, flat, solver=Solver(t_max=20.0))
    assert not free.landed and "hovers" not in free.message
    assert free.speed[5:].min() > STALL_SPEED and free.speed.max() < HOVER_SPEED
    assert np.ptp(free.r[:, 2]) < 0.05 and free.t[-1] > 19.0
    # with a plan of 2 s: ended as a hover at the first step past the hover time after 1.5 × 2 s
    t_f = 2.0
    f = fly(Holder([5.0, 0.0, 0.0], 4 * g, t_f), r0, v0, flat)
    assert not f.landed and f"below {HOVER_SPEED:g} m/s" in f.message
    late = HOVER_LATE * t_f + hover_time(g, HOVER_SPEED)
    assert late < f.t[-1] <= late + (f.t[-1] - f.t[-2]) + 1e-12


class HoldThenDrop(Holder):
    """:class:`Holder` until ``t_release`` (s), then no thrust: the robot falls from its
    energy ceiling and lands."""

    def __init__(self, aim, a, t_f, t_release):
        super().__init__(aim, a, t_f)
        self.t_release = float(t_release)

    def evaluate(self, t, state):
        return (self.a if t < self.t_release else 0.0), 0.0, 1.0

    def batched(self, n):
        return _HoldThenDropRows(self.a, self.t_release)


class _HoldThenDropRows(_HolderRows):
    def __init__(self, a, t_release):
        super().__init__(a)
        self.t_release = t_release

    def __call__(self, idx, t, state):
        n = len(idx)
        return np.where(t < self.t_release, self.a, 0.0) * np.ones(n), np.zeros(n), np.ones(n)


def test_a_flight_held_slow_from_before_its_late_time_lands_if_released_within_the_hover_time():
    """A short hop held slow near its apex for about a second and then let down (a correction
    hop of the lunar traverse did this) lands: the slow spell counts from 1.5 t_f on, not from
    when it began. Held for longer than the hover time past 1.5 t_f, it hovers."""
    from hopmission.guidance.batch import HOVERING, LANDED, fly_batch
    from hopmission.guidance.flight import HOVER_LATE, HOVER_SPEED, hover_time

    g, t_f = 1.62, 1.0
    late, t_crawl = HOVER_LATE * t_f, hover_time(g, HOVER_SPEED)
    r0, v0 = [0.0, 0.0, 1.0], [0.35, 0.0, 0.0]
    flat = Surface(g, lambda x, y: 0.0)
    soon = HoldThenDrop([5.0, 0.0, 0.0], 4 * g, t_f, late + 0.4 * t_crawl)
    f = fly(soon, r0, v0, flat)
    assert f.landed, f.message
    assert f.speed[f.t < soon.t_release].max() < HOVER_SPEED  # slow from the start, held
    assert f.landing_time > soon.t_release + 0.5  # it fell from about 1 m
    long_law = HoldThenDrop([5.0, 0.0, 0.0], 4 * g, t_f, late + 2.0 * t_crawl)
    held = fly(long_law, r0, v0, flat)
    assert not held.landed and "hovers" in held.message
    runs, ground = Runs(np.array([r0, r0]), np.array([v0, [0.35, 0.0, 0.2]])), Surface(
        g, height=lambda x, y: np.zeros(np.shape(x)))
    b = fly_batch(soon, runs, ground)
    assert b.status.tolist() == [LANDED, LANDED]
    assert b.landing_time[0] == pytest.approx(f.landing_time, abs=1e-9)
    assert fly_batch(long_law, runs, ground).status.tolist() == [HOVERING, HOVERING]


def test_a_lob_slow_past_its_plans_flight_time_still_lands():
    # straight up at 5 m/s on the Moon with a plan of 1 s: below HOVER_SPEED for
    # 2 · 0.5 / 1.62 = 0.62 s at its apex, at 3.1 s (past 1.5 × 1 s), shorter than the hover time
    from hopmission.guidance.flight import HOVER_SPEED

    law = Coast([0.0, 0.0, 0.0])
    law.plan = _Plan(1.0)
    f = fly(law, [0.0, 0.0, 0.0], [1e-4, 0.0, 5.0], Surface(1.62, lambda x, y: 0.0))
    assert f.landed and f.flight_time == pytest.approx(2 * 5.0 / 1.62, rel=1e-9)
    assert f.speed.min() < HOVER_SPEED


def test_a_batched_flight_held_up_in_a_limit_cycle_ends_as_the_scalar_one():
    from hopmission.guidance.batch import HOVERING, LANDED, fly_batch

    g = 1.62
    law = Holder([5.0, 0.0, 0.0], 4 * g, 2.0)
    r0 = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    v0 = np.array([[0.35, 0.0, 0.0], [1.0, 0.0, 3.0], [0.35, 0.0, 0.0]])
    scalar = fly(law, r0[0], v0[0], Surface(g, lambda x, y: 0.0))
    # the middle run's thrust turns it round and round as well, but from 3 m/s: it meets the
    # ground first
    b = fly_batch(law, Runs(r0, v0), Surface(g, height=lambda x, y: np.zeros(np.shape(x))))
    assert b.status.tolist() == [HOVERING, LANDED, HOVERING]
    assert "hovers" in b.message(0)
    for i in (0, 2):
        assert b.landing_time[i] == pytest.approx(scalar.landing_time, abs=1e-9)
        assert np.allclose(b.landing_position[i], scalar.landing_position, atol=1e-9)


def _random_hop(rng):
    """A hop drawn off the acceptance grid: γ_i 20-75°, γ_f -90...-20°, 5-80 m, Δz ±5 m,
    g 1.62-9.81 m/s², launch speed 0.9-1.15× the unguided arc's."""
    g = float(rng.uniform(1.62, 9.81))
    d, dz = float(rng.uniform(5.0, 80.0)), float(rng.uniform(-5.0, 5.0))
    psi = float(rng.uniform(-math.pi, math.pi))
    aim = np.array([d * math.cos(psi), d * math.sin(psi), dz])
    gi = math.radians(rng.uniform(20.0, 75.0))
    gf = math.radians(rng.uniform(-90.0, -20.0))
    return aim, gi, gf, g, float(rng.uniform(0.9, 1.15))


def test_the_reported_effort_is_the_accurate_flights_to_1e_4():
    # the effort integrated on the Dormand-Prince stages at rtol 1e-6 was up to 1.7 % low on
    # small efforts (the stage states' feedback command is noisy), and from the accepted states'
    # commands alone 3e-4 low (the command changes within a step); by Simpson's rule on each
    # step it is the effort of the same flight at rtol 1e-11 to 1e-4
    worst = 0.0
    for seed in (4, 12):  # 30 hops of each
        rng, n = np.random.default_rng(seed), 0
        while n < 30:
            aim, gi, gf, g, k = _random_hop(rng)
            try:
                v = ballistic_launch_speed(np.zeros(3), aim, gi, g)
                law = prepare_hop(Hop(np.zeros(3), aim, gi, gf), g, speed=v * k)
            except InfeasibleHop:
                continue
            v0 = launch_velocity(np.zeros(3), aim, gi, v * k)
            ramp = _plane(aim)
            a = fly(law, np.zeros(3), v0, Surface(g, ramp))
            b = fly(law, np.zeros(3), v0, Surface(g, ramp), solver=Solver(rtol=1e-11, atol=1e-11))
            assert a.landed and b.landed
            worst = max(worst, abs(a.control_effort / b.control_effort - 1.0))
            assert a.delta_v == pytest.approx(b.delta_v, rel=1e-3, abs=1e-9)
            n += 1
    assert worst <= 1e-4


def _plane(aim):
    k = aim[2] / (aim[0] ** 2 + aim[1] ** 2)

    def ground(x, y):
        return k * (x * aim[0] + y * aim[1])

    return ground


def test_a_batched_flight_held_up_at_its_energy_ceiling_is_ended_as_the_scalar_one():
    # the hover above, flown by fly_batch with two ordinary launches beside it: the hovering
    # run ends as a hover at the scalar flight's state, the others land; before, the batch
    # integrated the hover on to t_max = 60 s
    from hopmission.guidance.batch import HOVERING, LANDED, fly_batch

    g, top, edge = 9.81, 3.2388499037965435, 10.031252454984239
    aim = np.array([13.448732170032283, 0.0, top])

    def height(x, y):
        return np.minimum(top, np.maximum(0.0, (np.asarray(x) - edge) * top / 0.1))

    law = GenexLaw(aim, math.radians(-86.8723401176242), 0.0, g,
                   LawSettings(time_to_go="min_effort"))
    v0 = launch_velocity(np.zeros(3), aim, math.radians(40.20478757723936), 14.693903976002979)
    scalar = fly(law, np.zeros(3), v0, Surface(g, lambda x, y: float(height(x, y))))
    assert not scalar.landed and "hovers" in scalar.message
    ok = launch_velocity(np.zeros(3), aim, math.radians(60.0),
                         ballistic_launch_speed(np.zeros(3), aim, math.radians(60.0), g))
    b = fly_batch(law, Runs(np.zeros((3, 3)), np.stack([ok, v0, ok])), Surface(g, height=height))
    assert b.status.tolist() == [LANDED, HOVERING, LANDED]
    assert "hovers" in b.message(1)
    assert b.landing_time[1] == pytest.approx(scalar.landing_time, abs=1e-6)
    assert np.allclose(b.landing_position[1], scalar.landing_position, atol=1e-6)


def test_a_contact_past_a_kink_of_the_command_keeps_the_energy_relation():
    # a saturated range-law hop onto a step 109 m away whose command is cut (the terminal
    # coast) inside the step that meets the ground: the step passed the error test, its part
    # up to the contact did not (error norm 650) and the located landing broke
    # V² = V₀² + 2 g (z₀ - z) by up to 3e-3; the sub-step's error now shortens the steps
    from hopmission.guidance.batch import fly_batch

    g, a_max = 5.050366990171906, 12.760109697280551
    start = np.array([0.0, 0.0, -0.72701161])
    aim = np.array([108.604325, -0.0726027028, 10.0333292])
    law = GenexLaw(aim, math.radians(-60.79), math.atan2(aim[1], aim[0]), g,
                   LawSettings(time_to_go="range", order=0))
    v0 = launch_velocity(start, aim, math.radians(5.0), 25.64258800485387)
    for top in np.linspace(9.0, 10.5, 11).tolist():
        f = fly(law, start, v0, Surface(g, lambda x, y, top=top: top if x > 50.0 else -1.0),
                thruster=Thruster(max_lateral_accel=a_max))
        b = fly_batch(law, Runs(start[None], v0[None]),
                      Surface(g, height=lambda x, y, top=top: np.where(x > 50.0, top, -1.0)),
                      thruster=Thruster(max_lateral_accel=a_max))
        for r, v in ((f.landing_position, f.landing_velocity),
                     (b.landing_position[0], b.landing_velocity[0])):
            e0 = v0 @ v0 + 2 * g * (start[2] - r[2])
            assert abs(v @ v - e0) <= 1e-5 * e0
        assert f.max_lateral_accel == pytest.approx(a_max)
        assert np.allclose(b.landing_position[0], f.landing_position, atol=1e-6)
