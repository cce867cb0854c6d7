"""The navigation: section of a mission file and navigated missions end to end."""

import math
import re

import numpy as np
import pytest

from hopmission.guidance.navigation import NavSettings
from hopmission.planner.errors import MissionError
from hopmission.planner.execute.run import run_mission
from hopmission.planner.mission import parse_mission

BASE = """name: nav
seed: 3
gravity: 1.62
terrain: {type: flat, restitution: 0.3}
robot: {launch_angle_deg: 55}
planner: {impact_angle_deg: -65, routing: off}
waypoints:
  - [0, 0]
  - [8, 3]
  - [16, 5]
  - [24, 9]
"""
NAV = """navigation:
  imu: {rate: 40, accel_noise: 0.003, accel_bias: 0.01, gyro_noise_deg: 0.02,
        gyro_bias_deg: 0.005}
  thruster: {attitude_error_deg: 1.0, slew_rate_deg: 180, max_accel: 5}
  beacon: {position: [-2, 0, 1.5], rate: 2, range_noise: 0.05, bearing_noise_deg: 0.2,
           rest_fixes: 20}
  position_sigma: 0.02
  launch_velocity_sigma: 0.01
"""


def test_the_section_is_read_in_si_units():
    m = parse_mission(BASE + NAV)
    n = m.navigation
    assert isinstance(n, NavSettings)
    assert n.imu.rate == 40 and n.imu.accel_bias == 0.01
    assert n.imu.gyro_noise == pytest.approx(math.radians(0.02), rel=1e-15)
    assert n.thruster.slew_rate == pytest.approx(math.pi, rel=1e-15)
    assert n.beacon.position == (-2.0, 0.0, 1.5) and n.beacon.rest_fixes == 20
    assert n.beacon.bearing_noise == pytest.approx(math.radians(0.2), rel=1e-15)
    assert n.altimeter is None
    assert parse_mission(BASE).navigation is None
    assert parse_mission(BASE + "navigation: {}\n").navigation == NavSettings()


@pytest.mark.parametrize("section, field, fragment", [
    ("navigation:\n  imu: {rate: 0}\n", "navigation.imu.rate", "must be a number in"),
    ("navigation:\n  beacon: {rate: 1}\n", "navigation.beacon.position", "is required"),
    ("navigation:\n  thruster: {slew: 1}\n", "navigation.thruster.slew",
     "allowed: attitude_error_deg, slew_rate_deg, max_accel"),
    ("navigation:\n  beacon: {position: [1, 2]}\n", "navigation.beacon.position",
     "a list of 2 items"),
    ("navigation:\n  thruster: {attitude_error_deg: 45}\n",
     "navigation.thruster.attitude_error_deg", r"\[0, 30\]"),
    ("navigation:\n  altimeter: {noise: -1}\n", "navigation.altimeter.noise", "must be"),
])
def test_bad_values_name_the_field_and_line(section, field, fragment):
    text = BASE + section
    line = len(BASE.splitlines()) + len(section.splitlines())
    with pytest.raises(MissionError) as info:
        parse_mission(text, source="m.yaml")
    msg = str(info.value)
    assert msg.startswith(f"m.yaml:{line}: {field}: "), msg
    assert re.search(fragment, msg), msg


@pytest.fixture(scope="module")
def flown():
    return {label: run_mission(parse_mission(BASE + text))
            for label, text in (("beacon", NAV),
                                ("imu-only", NAV + "variants:\n  - {label: x, navigation: "
                                                   "{beacon: null}}\n"))}


def test_each_hop_is_planned_from_the_estimated_start(flown):
    hops = flown["beacon"].hops
    assert len(hops) == 3
    for prev, h in zip(hops, hops[1:], strict=False):
        assert np.array_equal(h.start, prev.settle)  # the truth flies from the settle point
        est = prev.knowledge.position
        assert np.array_equal(h.plan.start, est)  # the plan starts where the robot thinks
        assert np.array_equal(h.navigation.x_est[0, 0:3], est)
        assert 0.0 < np.linalg.norm(est - prev.settle) < 0.2


def test_summary_reports_the_navigation(flown):
    for result in flown.values():
        for h, rec in zip(result.hops, result.summary()["hops"], strict=True):
            assert rec["nav_error_at_landing"] == h.navigation.nav_error_at_landing > 0.0
            assert rec["nav_miss"] == h.navigation.nav_miss > 0.0
            assert rec["miss"] == h.flight.miss


def test_beacon_fixes_keep_the_knowledge(flown):
    def start_errors(result):
        return [float(np.linalg.norm(h.knowledge.position - h.settle)) for h in result.hops]

    beacon, imu = start_errors(flown["beacon"]), start_errors(flown["imu-only"])
    assert max(beacon) < 0.5 * max(imu)
    assert imu[-1] > imu[0]  # without fixes the knowledge degrades from hop to hop


def test_a_navigated_mission_is_a_function_of_its_seed(flown):
    again = run_mission(parse_mission(BASE + NAV))
    assert again.summary() == flown["beacon"].summary()
    other = run_mission(parse_mission(BASE + NAV), seed=4)
    assert other.summary()["hops"][0]["nav_error_at_landing"] != \
        flown["beacon"].summary()["hops"][0]["nav_error_at_landing"]


# ------------------------------------------------------------------ navigated campaigns

DISP = "dispersions: {launch_angle_deg: 0.5, thrust_scale: 0.02, restitution: 0.02}\n"


@pytest.fixture(scope="module")
def nav_campaign():
    from hopmission.planner.execute.campaign import run_campaign

    m = parse_mission(BASE + NAV + DISP)
    return m, run_campaign(m, 24, seed=5, workers=1)


def test_a_campaign_flies_the_navigation(nav_campaign):
    from hopmission.planner.execute.campaign import run_campaign
    from hopmission.planner.io.tables import campaign_table

    m, c = nav_campaign
    s = c.summary()
    assert s["completed_rate"] == 1.0
    d = c.table.data
    for k, h in enumerate(s["hops"]):
        for key in ("nav_error_at_landing", "nav_miss"):
            x = d[key][:, k]
            assert h[key]["n"] == 24
            assert h[key]["p50"] == pytest.approx(np.percentile(x, 50), rel=1e-12)
            assert h[key]["p95"] == pytest.approx(np.percentile(x, 95), rel=1e-12)
            assert h[key]["max"] == x.max() > h[key]["p50"] > 0.0
        assert set(h["nees_mean"]) == {"launch", "apex", "landing"}
    # without the section the same mission flies on the truth: no navigation figures, and
    # every landing differs (the estimate steers the navigated flights)
    plain = run_campaign(parse_mission(BASE + DISP), 24, seed=5, workers=1)
    ps = plain.summary()
    assert "nav_miss" not in ps["hops"][0] and "nav_miss" not in plain.table.data
    assert not np.any(plain.table.data["landing"] == d["landing"])
    head = campaign_table(s)[0]
    assert "nav err p50/p95/max m" in head and "nav miss p50/p95/max m" in head
    assert "nav" not in campaign_table(ps)[0]


def test_a_navigated_run_replays_by_seed_and_does_not_depend_on_its_chunk(nav_campaign):
    from hopmission.planner.execute.campaign import replay_run, run_campaign

    m, c = nav_campaign
    bigger = run_campaign(m, 40, seed=5, workers=1, nominal=c.nominal)  # other chunks
    for i in (0, 17):
        row = c.table.row(i)
        assert bigger.table.row(i) == row
        rep = replay_run(m, row["seed"], nominal=c.nominal).summary()["hops"]
        for a, b in zip(rep, row["hops"], strict=True):
            np.testing.assert_allclose(a["landing"], b["landing"], rtol=0, atol=1e-12)
            np.testing.assert_allclose(a["settle"], b["settle"], rtol=0, atol=1e-12)
            for key in ("nav_error_at_landing", "nav_miss", "control_effort", "miss"):
                assert a[key] == pytest.approx(b[key], abs=1e-12)


def test_a_navigated_campaign_is_the_same_on_a_process_pool_and_dask(nav_campaign):
    import json

    import distributed

    from hopmission.planner.execute.campaign import run_campaign

    m, c = nav_campaign
    text = json.dumps(c.summary(rows=True), sort_keys=True)
    pooled = run_campaign(m, 24, seed=5, workers=2, nominal=c.nominal)
    assert json.dumps(pooled.summary(rows=True), sort_keys=True) == text
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = run_campaign(m, 24, seed=5, scheduler=cluster.scheduler_address,
                            nominal=c.nominal)
    assert json.dumps(dask.summary(rows=True), sort_keys=True) == text


def test_plan_seed_replays_a_navigated_campaign_run(nav_campaign, tmp_path, capsys):
    import json

    from hopmission.planner.io.cli import main

    m, c = nav_campaign
    path = tmp_path / "nav.yaml"
    path.write_text(BASE + NAV)  # no dispersions: the seed still names a campaign run
    from hopmission.planner.execute.campaign import run_campaign

    camp = run_campaign(parse_mission(BASE + NAV), 16, seed=2, workers=1)
    row = camp.table.row(3)
    assert main(["plan", str(path), "--json", "--no-record", "--seed", str(row["seed"])]) == 0
    hops = json.loads(capsys.readouterr().out)["hops"]
    assert [h["nav_miss"] for h in hops] == pytest.approx(
        [h["nav_miss"] for h in row["hops"]], abs=1e-12)


def test_a_navigated_campaign_lands_on_the_raised_map():
    from hopmission.planner.execute import campaign as pc

    m = parse_mission(BASE + NAV + "dispersions: {terrain_height: 0.05}\n")
    c = pc.run_campaign(m, 8, seed=2, workers=1)
    assert c.table.hops_done.min() == 3
    z = c.table.data["landing"][:, :, 2]  # flat ground at 0: the landing is on the raise
    for j, seed in enumerate(c.table.seeds.tolist()):
        _, _, zt = pc._draws(seed, 3)
        np.testing.assert_allclose(z[j], 0.05 * zt, rtol=0, atol=1e-9)
    row = c.table.row(5)
    rep = pc.replay_run(m, row["seed"], nominal=c.nominal).summary()["hops"]
    for a, b in zip(rep, row["hops"], strict=True):
        np.testing.assert_allclose(a["landing"], b["landing"], rtol=0, atol=1e-12)
        assert a["nav_miss"] == pytest.approx(b["nav_miss"], abs=1e-12)


def test_a_navigated_hop_too_long_to_fly_sample_by_sample_is_refused_at_once():
    """From the long mission-file fuzz: a 1,000 km hop flown on the estimate would step the
    filter 74,000 times (minutes); it is refused (InfeasibleHop, exit 3) before it is flown."""
    import time

    from hopmission.guidance import InfeasibleHop
    from hopmission.planner.execute.run import MAX_NAVIGATED_SAMPLES

    text = BASE.replace("  - [0, 0]\n", "  - [-1000000, 0]\n") + NAV
    t0 = time.monotonic()
    with pytest.raises(InfeasibleHop, match=r"hop 0 cannot be flown: flown on the estimated "
                                            r"state it would take [\d,]+ IMU samples \(\d+ s at "
                                            r"navigation\.imu\.rate 40 Hz\), more than 25,000"):
        run_mission(parse_mission(text))
    assert time.monotonic() - t0 < 10 and MAX_NAVIGATED_SAMPLES == 25_000
    run_mission(parse_mission(BASE + NAV))  # the short hops fly as before
