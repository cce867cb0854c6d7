"""Faults the random-hop fuzzing found in the flight and planning numerics, each from its
reproduction: the GENEX laws' last milliseconds, a law that cannot bring the robot to the aim,
slow hops on small bodies, a hop without a planned effort, a pre-launch plan that never
converged."""

import math
import re

import numpy as np
import pytest

from hopmission.guidance import (
    Hop,
    HopToPlan,
    InfeasibleHop,
    Launch,
    LawSettings,
    PlanSettings,
    Surface,
    plan_hop,
    prepare_hop,
)
from hopmission.guidance.batch import LANDED, Runs, fly_batch
from hopmission.guidance.flight import T_MAX_FACTOR, flight_bounds, fly, fly_hop
from hopmission.guidance.genex import predicted_effort
from hopmission.guidance.launch import launch_velocity
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.cli import main
from hopmission.planner.mission import parse_mission

#: (distance (m), g (m/s²), γ_i (°), γ_f (°), order, launch rule): min_effort GENEX hops on
#: flat ground that missed by 2.8 m, 0.33 m and 5.3 m, the thruster unlimited
MIN_EFFORT_MISSES = [
    (171.0, 8.76, 70.0, -77.6, 6, "ballistic"),
    (116.0, 24.2, 45.2, -30.6, 4, "ballistic"),
    (57.1, 5.46, 55.2, -32.7, 6, "seed"),
]


@pytest.mark.parametrize("d, g, gi, gf, n, rule", MIN_EFFORT_MISSES)
def test_min_effort_genex_lands_on_the_aim_through_its_last_milliseconds(d, g, gi, gf, n, rule):
    # the gains at the terminal floor had the zero-effort errors predicted over the floor too
    # (arrive 0.05 s later than it will: metres past the aim at 50 m/s), and the impact-angle
    # term K2 w / T and the min-effort root jumping to seconds as it vanished at the aim
    # turned the last milliseconds into a loop of 10^4 m/s²
    aim = np.array([d, 0.0, 0.0])
    f = fly_hop(Hop(np.zeros(3), aim, math.radians(gi), math.radians(gf)), Surface(g),
                launch=Launch(speed=rule), settings=LawSettings(time_to_go="min_effort", order=n))
    assert f.landed and f.miss < 1e-3
    assert f.max_lateral_accel < 100.0


def test_the_batched_genex_law_coasts_at_the_aim_as_the_scalar_one():
    d, g, gi, gf, n, _ = MIN_EFFORT_MISSES[0]
    aim = np.array([d, 0.0, 0.0])
    law = prepare_hop(Hop(np.zeros(3), aim, math.radians(gi), math.radians(gf)), g, speed=48.28,
                      settings=LawSettings(time_to_go="min_effort", order=n))
    v0 = launch_velocity(np.zeros(3), aim, math.radians(gi), 48.28)
    v1 = launch_velocity(np.zeros(3), aim, math.radians(gi) + 1e-3, 48.28)
    one = [fly(law, np.zeros(3), v, Surface(g, lambda x, y: 0.0)) for v in (v0, v1)]
    b = fly_batch(law, Runs(np.zeros((2, 3)), np.stack([v0, v1])),
                  Surface(g, height=lambda x, y: 0.0 * x))
    assert np.all(b.status == LANDED)
    for i, f in enumerate(one):
        assert np.allclose(b.landing_position[i], f.landing_position, atol=1e-6)
        assert f.miss < 5e-3


RANGE_LOOP = """
name: range-loop
gravity: 100.0
terrain: {type: flat, z: 0.0, restitution: 0.9}
robot: {launch_angle_deg: 89.5, launch_speed: 38.03547741910474}
guidance: {order: 0, time_to_go: range}
bounce: {model: seed, stop_speed: 2.7, max_bounces: 12}
planner: {impact_angle_deg: auto, aim: waypoint, routing: off}
waypoints: [[0.0, 0.0], [0.5143367405996165, -0.10553406400727583]]
"""


@pytest.mark.slow
def test_a_hop_the_law_does_not_bring_to_the_aim_is_refused(tmp_path, monkeypatch, capsys):
    # a 0.5 m hop launched nearly straight up at 38 m/s under 100 m/s²: range/speed says
    # 0.014 s to go for a 0.2 s flight, the command loops the robot over and it lands 0.41 m
    # past the aim, exit 0 with a miss the planner's bounce prediction never assumed
    m = parse_mission(RANGE_LOOP)
    with pytest.raises(InfeasibleHop, match=r"waypoints\[1\]: hop 0 cannot be flown: the range "
                                            r"law does not bring the robot to the aim: its "
                                            r"flight lands 0\.\d+ m from it"):
        run_mission(m)
    p = tmp_path / "loop.yaml"
    p.write_text(RANGE_LOOP)
    monkeypatch.chdir(tmp_path)
    assert main(["plan", str(p), "--json", "--no-record"]) == 3
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and "unsaturated" in err


SLOW = """
name: slow
gravity: 0.001
terrain: {type: flat, z: 0.0, restitution: 0.3}
robot: {launch_angle_deg: 45, launch_speed: ballistic}
guidance: {order: 0, time_to_go: min_effort}
bounce: {model: specular, max_bounces: 0}
planner: {impact_angle_deg: -50, aim: waypoint, routing: off}
waypoints: [[0.0, 0.0], [100.0, 0.0]]
"""


def test_a_slow_hop_on_a_small_body_is_given_its_flight_time():
    # 100 m at 0.32 m/s under 1e-3 m/s² takes 7.5 minutes: with the fixed 60 s limit it was
    # refused ("did not meet the ground within 60.0 s"); the limit is 20x the hop's own time
    m = parse_mission(SLOW)
    f = run_mission(m).hops[0].flight
    assert f.landed and f.miss < 0.05
    assert 300.0 < f.flight_time < 600.0
    assert len(f.t) < 2000  # the step grows with the hop: about 500 of them, not 2 250


def test_flight_bounds_scale_with_the_plan():
    start, aim = np.zeros(3), np.array([100.0, 0.0, 0.0])
    law = prepare_hop(Hop(start, aim, math.radians(45), math.radians(-50)), 0.01, speed=1.0)
    t_max, max_step = flight_bounds(law, start, launch_velocity(start, aim, 0.7854, 1.0))
    assert t_max == pytest.approx(T_MAX_FACTOR * law.plan.t_f)
    assert max_step == pytest.approx(law.plan.t_f / 500)
    fast = prepare_hop(Hop(start, np.array([5.0, 0, 0]), 0.7854, -0.8), 9.81, speed=7.0)
    assert flight_bounds(fast, start, launch_velocity(start, aim, 0.7854, 7.0)) == (60.0, 0.2)


NO_PLAN = """
name: no-plan
gravity: 1.62
terrain: {type: flat, z: 0.0, restitution: 0.3}
robot: {launch_angle_deg: 45, launch_speed: ballistic, max_lateral_accel: 0.01}
guidance: {order: 0, time_to_go: range}
bounce: {model: specular, max_bounces: 0}
planner: {impact_angle_deg: -75, aim: waypoint, routing: off}
waypoints: [[0.0, 0.0], [20.0, 0.0]]
"""


def test_a_hop_without_a_plan_reports_the_laws_predicted_effort():
    # a fixed γ_f the thruster limit cannot plan: the GENEX law flies it (saturated), and the
    # predicted effort was the missing plan's nan, written as NaN into the JSON
    m = parse_mission(NO_PLAN)
    res = run_mission(m)
    h = res.hops[0]
    e = res.summary(recording=None)["hops"][0]["predicted_effort"]
    law = prepare_hop(Hop(h.start, h.choice.aim, h.launch_angle, h.choice.gamma_f), m.gravity,
                      speed=h.launch_speed, settings=LawSettings(time_to_go="range"))
    v0 = h.launch_velocity
    T = float(np.linalg.norm(h.choice.aim - h.start) / np.linalg.norm(v0))
    assert e == pytest.approx(float(predicted_effort((h.start, v0), (
        h.choice.aim, law.final_velocity(h.start, v0)), T, 0, m.gravity)), rel=1e-12)
    assert math.isfinite(e) and e > 0.0


def test_a_plan_whose_optimiser_cannot_descend_is_refused_within_its_evaluations(monkeypatch):
    # a 118 m hop at 1.1 m/s under 21.8 m/s²: SLSQP's line search could not descend and ran
    # 1 000-2 000 evaluations a plan, 100 plans a hop (a minute)
    import hopmission.guidance.plan as plan_module

    calls = []
    evaluate = plan_module._Transcription.evaluate

    def counted(self, *args, **kwargs):
        calls.append(1)
        return evaluate(self, *args, **kwargs)

    monkeypatch.setattr(plan_module._Transcription, "evaluate", counted)
    with pytest.raises(InfeasibleHop, match=rf"did not converge in {plan_module._MAX_EVALS} "
                                             "evaluations"):
        plan_hop(HopToPlan([0.0, 0.0, 0.0], [58.57250977498998, 102.59114960096977, 0.0],
                           0.3483861838859886, 1.1, 21.841607957781218), -0.7815685221272937,
                 PlanSettings(max_lateral_accel=14.751853725509738))
    assert len(calls) <= plan_module._MAX_EVALS + 10  # SLSQP's and the Newton attempt before


STRUGGLE = """
name: struggle
gravity: 0.001
terrain: {type: flat, z: 6.1563442656274106, restitution: 0.3}
robot: {launch_angle_deg: 14.881591730580263, launch_speed: 58.2641352038152}
guidance: {order: 6, time_to_go: min_effort}
bounce: {model: specular, max_bounces: 0}
planner: {impact_angle_deg: -59.29866309578272, aim: waypoint, routing: off}
waypoints: [[0.0, 0.0], [500.0, 0.13379270449486547]]
"""


@pytest.mark.slow
def test_a_flight_whose_law_drives_the_step_down_gives_up_within_its_step_budget():
    # 58 m/s toward an aim 500 m away under 1e-3 m/s² (the unguided arc goes 1 700 km): the
    # order-6 min-effort command turns the robot at thousands of m/s², the steps fall to
    # 0.3 ms and the flight integrated 37 000 steps (over a minute) before it was stopped; now
    # it gives up as soon as it stops advancing, within its step budget
    from hopmission.guidance.flight import MAX_FLIGHT_STEPS, STALL_WINDOW

    with pytest.raises(InfeasibleHop, match=r"waypoints\[1\]: hop 0 cannot be flown: did not "
                                            r"meet the ground within [0-9.]+ s \(gave up after "
                                            r"(\d+) steps: less than [0-9.e-]+ s advanced over "
                                            rf"the last {STALL_WINDOW}\)") as got:
        run_mission(parse_mission(STRUGGLE))
    steps = int(re.search(r"gave up after (\d+) steps", str(got.value)).group(1))
    assert STALL_WINDOW <= steps <= MAX_FLIGHT_STEPS


@pytest.mark.slow
def test_a_narrow_impact_angle_range_with_approach_hops_plans_in_bounded_time(tmp_path):
    """From the long mission-file fuzz: the Mars traverse cut to three waypoints with
    ``impact_angle_range_deg: [-90, -89.999]`` (its γ_i 60°, GENEX order 1). An approach's flown
    outcomes had a run whose law drove the integrator's step to 1e-8 s (the batched flight had
    no step budget: no answer in 5 minutes), and a via hop without dispersed outcomes then
    crashed the cliff test. It now plans, exit 0, in seconds."""
    import subprocess
    import sys
    import time

    from bench.bench_plan import narrow_mars

    m = narrow_mars(tmp_path)
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "hopmission", "plan", str(m), "--json",
                        "--no-record", "-q"], capture_output=True, text=True, timeout=240)
    assert p.returncode in (0, 3), p.stderr
    assert p.returncode == 0 or p.stderr.count("\n") == 1
    assert time.monotonic() - t0 < 240
