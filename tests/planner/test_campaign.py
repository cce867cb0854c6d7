"""Dispersion campaigns (hopmission.planner.execute.campaign, ``hopmission montecarlo``)."""

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hopmission.planner.execute.campaign as pc
from hopmission.planner.errors import MissionError
from hopmission.planner.execute.campaign import ellipse_95, replay_run, run_campaign, run_seed
from hopmission.planner.execute.results import HOP_FIGURES, run_success
from hopmission.planner.execute.run import run_mission
from hopmission.planner.expect import THRESHOLDS
from hopmission.planner.io.cli import main
from hopmission.planner.io.pytest_plugin import check_expectations
from hopmission.planner.io.tables import _sig, campaign_table
from hopmission.planner.mission import Expect, parse_mission

MISSION = """\
name: mc-test
gravity: 3.71
terrain: {type: flat, restitution: 0.5}
robot: {launch_angle_deg: 55}
planner: {impact_angle_deg: -65}
bounce: {stop_speed: 1.0}
waypoints:
  - [0, 0]
  - [25, 5]
  - [45, 25]
  - [60, 30]
expect: {max_final_error: 4.0, max_miss: 0.01}
"""
DISP = """\
dispersions:
  launch_angle_deg: 1.5
  launch_heading_deg: 1.0
  launch_speed: 0.15
  restitution: 0.05
  start_position: 0.2
  thrust_scale: 0.05
"""


@pytest.fixture(scope="module")
def mission():
    return parse_mission(MISSION + DISP)


@pytest.fixture(scope="module")
def nominal(mission):
    return run_mission(mission)


@pytest.fixture(scope="module")
def campaign(mission, nominal):
    return pc._run_campaign(mission, 24, seed=5, workers=1, nominal=nominal)


def test_run_seeds_are_distinct_and_replayable():
    seeds = [run_seed(7, i) for i in range(5000)]
    assert len(set(seeds)) == 5000
    assert all(0 <= s < 2**63 for s in seeds)
    assert run_seed(7, 12) == seeds[12] and run_seed(8, 12) != seeds[12]
    # the draws of a run do not depend on the number of hops after them
    a0, a, _ = pc._draws(seeds[3], 5)
    b0, b, _ = pc._draws(seeds[3], 2)
    assert np.array_equal(a0, b0) and np.array_equal(a[:2], b)


def test_zero_dispersions_equal_the_nominal_plan(nominal):
    m = parse_mission(MISSION)
    c = pc._run_campaign(m, 6, seed=1, workers=1, nominal=nominal)
    d = c.table.data
    assert np.all(c.table.hops_done == len(nominal.hops))
    for k, h in enumerate(nominal.hops):
        np.testing.assert_allclose(d["landing"][:, k], np.tile(h.flight.landing_position, (6, 1)),
                                   atol=1e-6)
        np.testing.assert_allclose(d["settle"][:, k], np.tile(h.settle, (6, 1)), atol=1e-6)
        np.testing.assert_allclose(d["control_effort"][:, k], h.flight.control_effort,
                                   rtol=1e-5, atol=1e-6)
    s = c.summary()
    assert s["hops"][0]["settle_ellipse_95"]["semi_major"] < 1e-6


def test_replayed_run_equals_its_row(mission, nominal, campaign):
    t = campaign.table
    for i in (0, 13):
        row = t.row(i)
        rep = replay_run(mission, row["seed"], nominal=nominal).summary()
        assert rep["seed"] == row["seed"]
        assert len(rep["hops"]) == len(row["hops"])
        for a, b in zip(rep["hops"], row["hops"], strict=True):
            for key in ("landing", "settle", "start", "landing_velocity"):
                np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-9)
            for key in ("miss", "drift", "final_error", "control_effort", "flight_time",
                        "launch_time"):
                assert a[key] == pytest.approx(b[key], abs=1e-9)
            assert a["bounces"] == b["bounces"]
            assert a["impact_angle_deg"] == pytest.approx(b["impact_angle_deg"], abs=1e-9)


def test_dispersions_act_where_they_should(mission, nominal, campaign):
    d = campaign.table.data
    seeds = campaign.table.seeds
    disp = mission.dispersions
    # the first start: nominal + σ z (horizontal), on the terrain
    z0 = np.array([pc._draws(s, 3)[0] for s in seeds])
    np.testing.assert_allclose(d["start"][:, 0, :2] - nominal.hops[0].start[:2],
                               disp.start_position * z0, atol=1e-12)
    # every later hop starts where the previous one settled
    np.testing.assert_array_equal(d["start"][:, 1:], d["settle"][:, :-1])
    # the guidance absorbs the launch errors: landings within millimetres of the aim
    assert np.nanmax(d["miss"]) < 0.01
    assert np.nanmax(np.abs(d["impact_angle_error_deg"])) < 0.2
    # ... and thrust/launch errors change the effort; restitution changes the drift
    assert np.nanstd(d["control_effort"][:, 0]) > 1e-3
    assert np.nanstd(d["drift"][:, 0]) > 1e-3


def test_restitution_dispersion_sets_the_bounce_speed(mission, nominal, campaign):
    seed = int(campaign.table.seeds[4])
    rep = replay_run(mission, seed, nominal=nominal)
    _, Z, _ = pc._draws(seed, len(nominal.hops))
    for k, h in enumerate(rep.hops):
        b = h.bounces
        mu = min(max(0.5 + mission.dispersions.restitution * Z[k, 3], 0.0), 1.0)
        assert np.linalg.norm(b.v_out[0]) == pytest.approx(mu * np.linalg.norm(b.v_in[0]),
                                                          rel=1e-12)


def test_success_agrees_with_the_pytest_plugin(mission, nominal, campaign):
    for i in range(0, 24, 5):
        rep = replay_run(mission, int(campaign.table.seeds[i]), nominal=nominal)
        bad, _ = check_expectations(mission.expect, rep.hops)
        assert campaign.success[i] == (not bad)


@pytest.mark.slow
def test_same_seed_same_json_for_any_workers_and_dask(mission, nominal, monkeypatch):
    base = pc._run_campaign(mission, 20, seed=9, workers=1, nominal=nominal).summary(rows=True)
    monkeypatch.setattr(pc, "CHUNK", 6)  # 4 chunks
    one = pc._run_campaign(mission, 20, seed=9, workers=1, nominal=nominal).summary(rows=True)
    two = pc._run_campaign(mission, 20, seed=9, workers=2, nominal=nominal).summary(rows=True)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = pc._run_campaign(mission, 20, seed=9, scheduler=cluster.scheduler_address,
                            nominal=nominal).summary(rows=True)
    text = json.dumps(base, sort_keys=True)
    assert json.dumps(one, sort_keys=True) == text
    assert json.dumps(two, sort_keys=True) == text
    assert json.dumps(dask, sort_keys=True) == text
    assert base["runs"] == 20 and len(base["rows"]) == 20


def test_summary_statistics(campaign):
    s = campaign.summary()
    assert set(s) >= {"mission", "runs", "seed", "hops", "success_rate"}
    d = campaign.table.data
    for k, h in enumerate(s["hops"]):
        for key in ("miss", "drift", "final_error"):
            x = d[key][:, k]
            x = x[np.isfinite(x)]
            st = h[key]
            assert st["n"] == x.size
            assert st["mean"] == pytest.approx(np.mean(x))
            assert st["p50"] == pytest.approx(np.median(x))
            assert st["p95"] == pytest.approx(np.percentile(x, 95))
            assert st["max"] == pytest.approx(np.max(x))
            assert st["p50"] <= st["p95"] <= st["max"]
        assert set(h["settle_ellipse_95"]) == {"n", "center", "semi_major", "semi_minor",
                                               "angle_deg"}
    ms = s["mission_stats"]
    assert ms["miss"]["n"] == np.count_nonzero(np.isfinite(d["miss"]))
    assert ms["drift"]["max"] == pytest.approx(np.nanmax(d["drift"]))
    done = campaign.table.hops_done == d["miss"].shape[1]
    assert ms["control_effort_per_run"]["mean"] == pytest.approx(
        np.mean(np.sum(d["control_effort"][done], axis=1)))
    assert ms["mission_time"]["max"] == pytest.approx(np.nanmax(d["settle_time"][:, -1]))
    assert 0.0 <= s["success_rate"] <= s["completed_rate"] <= 1.0
    assert s["success_rate"] == pytest.approx(np.mean(campaign.success))


def test_ellipse_95_of_a_known_normal():
    rng = np.random.default_rng(0)
    th = math.radians(30)
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    P = rng.standard_normal((200_000, 2)) * [3.0, 1.0] @ R.T + [10.0, -4.0]
    e = ellipse_95(P)
    assert e["center"] == pytest.approx([10.0, -4.0], abs=0.03)
    assert e["semi_major"] == pytest.approx(3.0 * math.sqrt(5.991464547), rel=0.01)
    assert e["semi_minor"] == pytest.approx(1.0 * math.sqrt(5.991464547), rel=0.01)
    assert e["angle_deg"] == pytest.approx(30.0, abs=0.5)
    # 95 % of the points inside
    d = (P - e["center"]) @ R
    inside = (d[:, 0] / e["semi_major"]) ** 2 + (d[:, 1] / e["semi_minor"]) ** 2 <= 1.0
    assert np.mean(inside) == pytest.approx(0.95, abs=0.003)
    assert ellipse_95(P[:1])["semi_major"] is None


def test_failed_runs_are_counted_not_fatal(nominal):
    # a start dispersion of 40 m puts some starts off a small terrain, others too far to reach
    m = parse_mission(MISSION.replace("{type: flat, restitution: 0.5}",
                                      "{type: profile, origin: [-20, 10], toward: [1, 0.2], "
                                      "stations: [[0, 0], [120, 0]], half_width: 60, "
                                      "restitution: 0.5}")
                      + "dispersions: {start_position: 40}\n")
    c = run_campaign(m, 12, seed=2, workers=1)
    s = c.summary()
    off = [f for f in c.table.failure if f]
    assert any("off the terrain" in f for f in off)
    assert all(f.startswith("hop ") for f in off)
    assert s["completed_rate"] == pytest.approx(1 - len(off) / 12)
    assert sum(s["failures"].values()) == len(off)
    # reasons are counted without their coordinates
    assert "hop 0: the dispersed start is off the terrain" in s["failures"]
    assert not any("x=" in k for k in s["failures"])


def test_campaign_errors(mission, nominal):
    with pytest.raises(MissionError, match="--runs: must be an integer >= 1"):
        run_campaign(mission, 0)
    with pytest.raises(MissionError, match="--workers: must be an integer >= 1"):
        pc._run_campaign(mission, 2, workers=0, nominal=nominal)
    with pytest.raises(MissionError, match="--seed: must be an integer >= 0"):
        pc._run_campaign(mission, 2, seed=-1, nominal=nominal)
    v = parse_mission(MISSION + "variants:\n  - {label: a}\n  - {label: b}\n")
    with pytest.raises(MissionError, match="variants: a campaign flies one mission"):
        run_campaign(v, 2)


# ------------------------------------------------------------------------------ CLI


@pytest.fixture
def mission_file(tmp_path):
    p = tmp_path / "mc.yaml"
    p.write_text(MISSION + DISP)
    return p


def test_cli_montecarlo_json_and_replay(mission_file, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["montecarlo", str(mission_file), "--runs", "6", "--seed", "4", "--workers",
                 "1", "--json", "--rows", "-q", "--no-record"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["runs"] == 6 and s["seed"] == 4 and len(s["hops"]) == 3
    row = s["rows"][3]
    assert row["seed"] == run_seed(4, 3)
    assert main(["plan", str(mission_file), "--seed", str(row["seed"]), "--json",
                 "--no-record", "-q"]) == 0
    p = json.loads(capsys.readouterr().out)
    for a, b in zip(p["hops"], row["hops"], strict=True):
        np.testing.assert_allclose(a["settle"], b["settle"], atol=1e-9)
        assert a["final_error"] == pytest.approx(b["final_error"], abs=1e-9)
    assert not list(tmp_path.glob("*.rrd"))


def test_cli_montecarlo_recording(mission_file, tmp_path, capsys):
    out = tmp_path / "mc.rrd"
    assert main(["montecarlo", str(mission_file), "--runs", "5", "--workers", "1", "-q",
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "campaign mc-test: 5 runs" in text and "replay it with: hopmission plan" in text
    assert out.is_file()
    assert main(["inspect", str(out), "--campaign", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["runs"] == 5 and s["recording"] == str(out)
    assert main(["inspect", str(out), "--json"]) == 0  # the nominal hop summary
    assert len(json.loads(capsys.readouterr().out)["hops"]) == 3


@pytest.mark.parametrize("argv,code,message", [
    (["--runs", "0"], 2, "--runs: must be an integer >= 1, got 0"),
    (["--runs", "3", "--workers", "0"], 2, "--workers: must be an integer >= 1"),
    (["--runs", "3", "--seed", "-2"], 2, "--seed: must be an integer >= 0"),
    (["--runs", "3", "--rows"], 2, "--rows: only with --json"),
    (["--runs", "3", "-o", "x.txt"], 2, "must end in .rrd"),
    pytest.param(["--runs", "3", "--scheduler", "tcp://127.0.0.1:9"], 2,
                 "cannot reach the Dask scheduler", marks=pytest.mark.slow),  # waits ~1 s
])
def test_cli_montecarlo_errors(mission_file, tmp_path, capsys, monkeypatch, argv, code, message):
    monkeypatch.chdir(tmp_path)
    # Dask retries a refused port until its connect timeout: 1 s here, not the 10 s default
    # (the same error, from Dask's own timeout, well inside connect_scheduler's own bound)
    monkeypatch.setattr(pc, "CONNECT_TIMEOUT", 1.0)
    assert main(["montecarlo", str(mission_file), "-q"] + argv) == code
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not list(tmp_path.glob("*.rrd"))


def test_cli_montecarlo_refuses_variants(tmp_path, capsys):
    p = tmp_path / "v.yaml"
    p.write_text(MISSION + "variants:\n  - {label: a}\n")
    assert main(["montecarlo", str(p), "--runs", "2", "-q", "--no-record"]) == 2
    assert "variants: a campaign flies one mission" in capsys.readouterr().err


def test_cli_montecarlo_nominal_failure_exits_3(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    # a waypoint beyond the launch-speed limit, with routing off: the nominal plan cannot fly
    p.write_text(MISSION.replace("robot: {launch_angle_deg: 55}",
                                 "robot: {launch_angle_deg: 55, max_launch_speed: 3.0}")
                 .replace("planner: {impact_angle_deg: -65}",
                          "planner: {impact_angle_deg: -65, routing: 'off'}") + DISP)
    assert main(["montecarlo", str(p), "--runs", "2", "-q", "-o", str(tmp_path / "o.rrd")]) == 3
    err = capsys.readouterr().err
    assert "the nominal mission cannot be flown" in err and err.count("\n") == 1
    assert not (tmp_path / "o.rrd").exists()


def test_replayed_run_has_the_campaign_figures_exactly(mission, nominal, campaign):
    # replay and campaign share hop_figures: the same flight gives the same figures, bit for bit
    t = campaign.table
    for i in (0, 7, 13):
        rep = replay_run(mission, int(t.seeds[i]), nominal=nominal)
        assert len(rep.hops) == t.hops_done[i]
        for k, h in enumerate(rep.hops):
            assert set(h.figures) == set(HOP_FIGURES)
            # max_lateral_accel: fly_batch samples |u| only when it records the histories
            for name in set(HOP_FIGURES) - {"max_lateral_accel"}:
                np.testing.assert_array_equal(h.figures[name], t.data[name][i, k], err_msg=name)


def test_success_counts_the_thresholds_of_the_expect_table(mission, nominal, campaign):
    # each threshold alone, against a brute-force check of the table's figures
    t = campaign.table
    for th in THRESHOLDS:
        v = np.abs(t.data[th.column]) if th.absolute else t.data[th.column]
        limit = float(np.nanmedian(v))
        expect = Expect(**{th.key: int(limit) if th.integer else limit})
        brute = [all(np.isnan(x) or x <= getattr(expect, th.key) for x in v[i])
                 and t.hops_done[i] == len(nominal.hops) for i in range(t.runs.size)]
        np.testing.assert_array_equal(run_success(expect, t), brute, err_msg=th.key)


def test_campaign_table_text_and_markdown_show_the_same_figures(campaign):
    s = campaign.summary()
    text = campaign_table(s)
    md = campaign_table(s, markdown=True)
    assert len(text) == 1 + len(s["hops"]) and len(md) == 2 + len(s["hops"])
    for k, (line, mline) in enumerate(zip(text[1:], md[2:], strict=True)):
        cells = line.split()
        m = [c.strip() for c in mline.strip("|").split("|")]
        # hop, waypoint, kind, done, miss, drift, final p50/p95/max (the waypoints here have no
        # labels: one word each); then the predicted quantile in text, measured/predicted in
        # markdown
        assert m[:7] == cells[:7]
        h = s["hops"][k]
        assert cells[1:3] == [f"W{h['waypoint']}", h["kind"]]
        assert cells[6] == "/".join(f"{h['final_error'][q]:.3f}" for q in ("p50", "p95", "max"))
        pred = h["predicted_final_error_q"]
        assert cells[7] == ("-" if pred is None else f"{pred:.3f}")
        assert m[7] == f"{h['final_error_q']:.3f}/" + ("-" if pred is None else f"{pred:.3f}")
        # the settle ellipse's semi-axes to 3 significant digits
        e = h["settle_ellipse_95"]
        assert m[8].replace("×", "x") == " ".join(cells[8:])
        assert float(cells[8]) == pytest.approx(e["semi_major"], rel=5e-3)
        assert float(cells[10]) == pytest.approx(e["semi_minor"], rel=5e-3, abs=1e-12)
        assert m[9].startswith(f"{_sig(h['landing_ellipse_95']['semi_major'])} × ")


def test_terrain_height_dispersion_raises_the_ground_under_each_landing():
    """``dispersions.terrain_height``: each run lands on the map raised by its hop's draw, and
    the next hop starts on that raised ground; the landing moves back along the arc by about
    ``ε / tan|γ_f|`` (the ground met early or late)."""
    sigma = 0.4
    m = parse_mission(MISSION + f"dispersions: {{terrain_height: {sigma}}}\n")
    nom = run_mission(m)
    camp = pc._run_campaign(m, 12, seed=9, workers=1, nominal=nom)
    data = camp.table.data
    gamma = math.radians(-65.0)
    for j, s in enumerate(camp.table.seeds.tolist()):
        _, _, zt = pc._draws(int(s), len(nom.hops))
        eps = sigma * zt
        for k, h in enumerate(nom.hops):
            land, start = data["landing"][j, k], data["start"][j, k]
            # the flat map is at z = 0: the landing is on the raised ground, the settle too
            assert land[2] == pytest.approx(eps[k], abs=1e-7)
            assert data["settle"][j, k, 2] == pytest.approx(eps[k], abs=1e-7)
            assert start[2] == pytest.approx(0.0 if k == 0 else eps[k - 1], abs=1e-7)
            # where the arc met the raised ground: behind the aim by about eps / tan|γ_f|
            u = (h.aim[:2] - start[:2]) / np.linalg.norm(h.aim[:2] - start[:2])
            along = float(np.dot(land[:2] - h.aim[:2], u))
            assert along == pytest.approx(-eps[k] / math.tan(-gamma), rel=0.1, abs=0.01)
    assert np.max(np.abs(data["landing"][:, :, 2])) > 0.3  # the draws did raise the ground
    # without it, the same seeds fly exactly as before (the extra draws come last)
    m0 = parse_mission(MISSION + DISP)
    m1 = parse_mission(MISSION + DISP + "  terrain_height: 0.0\n")
    a = run_campaign(m0, 4, seed=3, workers=1)
    b = run_campaign(m1, 4, seed=3, workers=1)
    assert np.array_equal(a.table.data["settle"], b.table.data["settle"])


def test_terrain_height_dispersion_range():
    with pytest.raises(MissionError, match=r"dispersions.terrain_height.*\[0, 100\]"):
        parse_mission(MISSION + "dispersions: {terrain_height: -1}\n")


def test_success_judges_the_expect_limits_on_hops_onto_a_waypoint_only():
    """A via hop ending 2 m from its site does not fail a run whose waypoint hop meets
    ``max_final_error``; judged on every hop (no hops given), it does."""
    from types import SimpleNamespace

    from hopmission.planner.execute.results import RunTable

    t = RunTable.empty(np.arange(3), np.arange(3), 2)
    t.hops_done[:] = [2, 2, 1]
    t.data["final_error"][:] = [[2.0, 0.1], [2.0, 0.4], [0.1, np.nan]]
    for name in ("miss", "drift", "control_effort", "impact_angle_error_deg", "bounces"):
        t.data[name][:] = 0.0
    expect = Expect(max_final_error=0.3)
    kit = SimpleNamespace(expect=expect, hops=[SimpleNamespace(intermediate=True),
                                               SimpleNamespace(intermediate=False)])
    np.testing.assert_array_equal(run_success(kit, t), [True, False, False])
    np.testing.assert_array_equal(run_success(expect, t), [False, False, False])


def test_a_replayed_run_says_so_and_the_nominal_plan_does_not(mission_file, tmp_path, capsys,
                                                              monkeypatch):
    monkeypatch.chdir(tmp_path)
    seed = run_seed(4, 2)
    assert main(["plan", str(mission_file), "--seed", str(seed), "--no-record"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == (f"a dispersed campaign run replayed (run seed {seed}): its launch "
                        "errors, not the nominal mission")
    assert main(["plan", str(mission_file), "--seed", str(seed), "--no-record", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["replay"] is True
    assert main(["plan", str(mission_file), "--no-record", "--json"]) == 0
    assert "replay" not in json.loads(capsys.readouterr().out)
    assert main(["plan", str(mission_file), "--no-record"]) == 0
    assert "replayed" not in capsys.readouterr().out


@given(st.floats(1e-9, 1e5))
def test_ellipse_axes_read_to_three_significant_digits(v):
    text = _sig(v)
    assert "e" not in text and float(text) == pytest.approx(v, rel=5e-3)
    if v >= 100:
        assert "." not in text  # whole metres
    else:
        assert len(text.replace(".", "").lstrip("0")) == 3  # e.g. 0.000671, 0.128, 2.31


def test_campaign_table_parts_hold_every_column_once(campaign):
    """The recording shows the table in two narrower parts: each cell appears in one of them
    (the hop number in both), in the order of the whole table."""
    s = campaign.summary()

    def rows(lines):
        return [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]

    whole, out, spread = (rows(campaign_table(s, True, p)) for p in (None, "outcome", "spread"))
    head = [c.strip() for c in campaign_table(s, True)[0].strip("|").split("|")]
    out_head = [c.strip() for c in campaign_table(s, True, "outcome")[0].strip("|").split("|")]
    assert out_head[:2] == ["hop", "waypoint"] and "final p50/p95/max m" in out_head
    assert len(out_head) < len(head)
    for w, o, p in zip(whole, out, spread, strict=True):
        assert o[0] == p[0] == w[0]
        assert sorted(o + p[1:]) == sorted(w)


def test_a_cluster_campaign_is_chunked_per_thread_of_the_cluster():
    """On Dask the share per worker is per thread of the cluster (``client.nthreads()``), so a
    cluster larger than this machine gets as many chunks as it has threads to run them."""

    class Client:
        def __init__(self, threads):
            self.threads = threads

        def nthreads(self):
            return self.threads

    assert pc._cluster_threads(Client({"tcp://a": 2, "tcp://b": 3}), 1) == 5
    assert pc._cluster_threads(Client({}), 2) == 2  # no worker yet: the local default
    assert pc._cluster_threads(object(), 4) == 4
    assert pc.chunk_size(1000, pc._cluster_threads(Client({"tcp://a": 8}), 2)) == 125
    assert pc.chunk_size(1000, 2) == 256


@pytest.mark.slow
def test_a_failed_connection_leaves_no_client_for_the_garbage_collector():
    """A client that failed to connect, finalised later by the garbage collector inside
    another client's start, would wait for ever on the lock that every client's loop runner
    shares (and so would every later client or cluster of the process): the failed client is
    collected before the error is raised, so none is left behind."""
    import gc

    distributed = pytest.importorskip("distributed")
    gc.disable()  # nothing but connect_scheduler itself may collect it
    try:
        with pytest.raises(MissionError, match="cannot reach the Dask scheduler"):
            pc.connect_scheduler("tcp://127.0.0.1:9", timeout=1.0)
        left = [o for o in gc.get_objects() if isinstance(o, distributed.Client)]
    finally:
        gc.enable()
    assert left == []
