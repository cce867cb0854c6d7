"""What a user of the command line sees: each subcommand's own examples, ``--spawn`` when no
viewer can start, the campaign's worst run and replay line, and its progress without a
terminal."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hopmission.planner.execute.campaign import replay_run, run_campaign
from hopmission.planner.io.cli import COMMAND_EXAMPLES, _parser, main
from hopmission.planner.io.record import viewer
from hopmission.planner.mission import load_mission

COMMANDS = ("plan", "inspect", "validate", "montecarlo", "examples")

MISSION = """\
name: ux
gravity: 3.71
terrain: {type: flat, restitution: 0.5}
robot: {launch_angle_deg: 55}
planner: {impact_angle_deg: -65}
waypoints: [[0, 0], [25, 5], [45, 25]]
dispersions: {launch_angle_deg: 2.0, launch_speed: 0.3, restitution: 0.05}
"""


def help_text(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_every_subcommand_has_its_own_examples(capsys):
    texts = {c: help_text(c, capsys) for c in COMMANDS}
    for c, text in texts.items():
        ex = text[text.index("examples:\n"):]
        lines = [ln.strip() for ln in ex.splitlines()[1:] if ln.strip().startswith("hopmission")]
        assert lines, c
        # its examples use the subcommand itself (examples' own list ends with a plan line)
        assert all(ln.startswith(f"hopmission {c}") for ln in lines[:2]), (c, lines)
        assert "exit codes: 0 done, 2 invalid input, 3" in ex
        for other in COMMANDS:
            if other != c:
                assert COMMAND_EXAMPLES[other] not in text
    # every example parses with the real parser
    for c in COMMANDS:
        for ln in COMMAND_EXAMPLES[c].splitlines():
            words = ln.split("#")[0].split(">")[0].split()
            if words[:1] == ["hopmission"]:
                _parser().parse_args(words[1:])


@pytest.fixture
def mission_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "ux.yaml"
    path.write_text(MISSION)
    return path


@pytest.mark.parametrize("env, exe, needle", [
    ({}, "/usr/bin/rerun", "no display (DISPLAY and WAYLAND_DISPLAY are unset)"),
    ({"DISPLAY": ":0"}, None, "no `rerun` executable"),
])
def test_spawn_warns_when_no_viewer_can_start(mission_file, monkeypatch, capsys, env, exe,
                                             needle):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    started = []
    monkeypatch.setattr(viewer, "_viewer_executable", lambda: exe)
    monkeypatch.setattr(viewer.subprocess, "Popen", lambda *a, **k: started.append(a))
    assert main(["plan", str(mission_file), "-q", "--spawn"]) == 0
    out, err = capsys.readouterr()
    assert "mission ux" in out and (mission_file.parent / "ux.rrd").is_file()
    (line,) = err.strip().splitlines()
    assert line.startswith("hopmission plan: warning: --spawn: ") and needle in line
    assert started == []


def test_spawn_starts_the_viewer_with_a_display(mission_file, monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":0")
    started = []
    monkeypatch.setattr(viewer, "_viewer_executable", lambda: "/usr/bin/rerun")
    monkeypatch.setattr(viewer.subprocess, "Popen", lambda *a, **k: started.append(a[0]))
    assert main(["plan", str(mission_file), "-q", "--spawn"]) == 0
    assert capsys.readouterr().err == ""
    assert started and started[0][0] == "/usr/bin/rerun"
    assert main(["plan", str(mission_file), "-q", "--spawn", "--no-record"]) == 0
    assert "nothing to open with --no-record" in capsys.readouterr().err


def test_worst_run_is_the_one_with_the_worst_hop_and_replays(mission_file, capsys):
    assert main(["montecarlo", str(mission_file), "--runs", "40", "--seed", "2", "--workers",
                 "1", "--no-record", "-q"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"worst run (\d+) \(hop (\d) settled ([\d.]+) m from its waypoint, the "
                  r"largest final error of any hop onto a waypoint\); replay it with: "
                  r"hopmission plan "
                  r"(\S+) --seed (\d+)", out)
    assert m, out
    run, hop, err, path, seed = m.groups()
    assert path == str(mission_file)
    mission = load_mission(path)
    c = run_campaign(mission, 40, seed=2, workers=1)
    fe = c.table.data["final_error"]
    assert int(run) == int(np.argmax(fe.max(axis=1)))
    assert (int(hop), float(err)) == (int(np.argmax(fe[int(run)])), pytest.approx(
        fe.max(), abs=1e-3))
    # here the worst hop is not the last one: the run with the worst last hop is another run
    assert int(hop) != fe.shape[1] - 1 and int(np.argmax(fe[:, -1])) != int(run)
    rep = replay_run(mission, int(seed))
    assert rep.hops[int(hop)].final_error == pytest.approx(fe.max(), abs=1e-9)


def test_progress_without_a_terminal_about_every_tenth(mission_file, capsys, monkeypatch):
    """A line per chunk: a tenth of the runs where that is at least CHUNK_MIN runs (lowered
    here, so that 200 runs make tenths), else per CHUNK_MIN runs (200 runs: one line)."""
    import hopmission.planner.execute.campaign as pc

    monkeypatch.setenv("HOPMISSION_PROGRESS_AFTER", "0")  # report at once, however short
    argv = ["montecarlo", str(mission_file), "--runs", "200", "--workers", "1", "--no-record"]
    for low, lines in ((16, None), (pc.CHUNK_MIN, 1)):
        with monkeypatch.context() as mp:
            mp.setattr(pc, "CHUNK_MIN", low)
            assert main(argv) == 0
        err = capsys.readouterr().err.strip().splitlines()
        done = [int(re.match(r"montecarlo: (\d+)/200 runs", ln).group(1)) for ln in err]
        assert done[-1] == 200
        if lines is None:
            assert len(done) >= 9 and max(np.diff([0, *done])) <= 20
        else:
            assert len(done) == lines


@pytest.mark.parametrize("runs, workers, sizes", [
    (200, 1, [200]), (1000, 1, [256, 256, 256, 232]), (5000, 1, [500] * 10),
    (20000, 1, [1024] * 19 + [544]), (200, 2, [100, 100]), (1000, 4, [250] * 4),
    (20, 2, [16, 4]), (3, 1, [3]),
])
def test_campaign_chunks_a_tenth_within_bounds_and_a_share_per_worker(runs, workers, sizes):
    """Chunks: a tenth of the runs within [CHUNK_MIN, CHUNK], at most a worker's share."""
    import hopmission.planner.execute.campaign as pc

    size = pc.chunk_size(runs, workers)
    assert [min(size, runs - a) for a in range(0, runs, size)] == sizes


def _plan_process(mission, *args, after):
    env = {**os.environ, "HOPMISSION_PROGRESS_AFTER": str(after)}
    return subprocess.run([sys.executable, "-m", "hopmission", "plan", str(mission),
                           "--no-record", "--json", *args], capture_output=True, text=True,
                          env=env, timeout=240)


def test_plan_progress_without_a_terminal_one_line_per_hop(mission_file):
    """Without a terminal, a plan that has taken the threshold prints one line per hop on
    stderr (the threshold set to 0 s here: every hop); stdout stays the JSON alone; -q
    silences it, and so does a plan shorter than the threshold."""
    r = _plan_process(mission_file, after=0)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == len(summary["hops"]) == 2
    for k, ln in enumerate(lines):
        assert re.fullmatch(rf"\[ *\d+\.\d s\] ux: hop {k} toward waypoints\[{k + 1}\]", ln), ln
    quiet = _plan_process(mission_file, "-q", after=0)
    assert quiet.returncode == 0 and quiet.stderr == ""
    assert json.loads(quiet.stdout) == summary
    assert _plan_process(mission_file, after=3600).stderr == ""


def test_plan_workers_is_checked(mission_file, capsys):
    assert main(["plan", str(mission_file), "--no-record", "--workers", "0"]) == 2
    assert "--workers: must be an integer >= 1, got 0" in capsys.readouterr().err


EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "missions").rglob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_mission_runs_a_campaign(path, tmp_path, monkeypatch, capsys,
                                               campaigns_from_plan):
    """A campaign flies one mission: the examples without variants run one; those with (the
    paper's cases, one variant per curve) say so in one line, naming ``--variant`` and their
    labels, and fly the variant asked for; a mission in which nothing is random (no
    dispersions, no navigation) is refused in one line, naming what to add. The nominal mission the
    campaign starts from is the session's plan of the example (the same plan: an example has
    no launch dispersion, so the seed it is flown with does not change it)."""
    monkeypatch.chdir(tmp_path)
    mission = load_mission(path)
    campaigns_from_plan(path, lambda m: not (m.variants or m.navigation is not None
                                             or m.robot.launch_dispersion is not None))
    code = main(["montecarlo", str(path), "--runs", "3", "--workers", "1", "--no-record",
                 "-q", "--json"])
    out, err = capsys.readouterr()
    random = [m for m in (mission, *(v.mission for v in mission.variants))
              if (m.dispersions is not None and not m.dispersions.zero)
              or m.navigation is not None]
    if mission.variants:
        assert code == 2
        assert (f"variants: a campaign flies one mission; this one has {len(mission.variants)} "
                f"variants: pick one with --variant LABEL ({mission.variants[0].label!r}") in err
        label = mission.variants[-1].label
        code = main(["montecarlo", str(path), "--runs", "3", "--workers", "1", "--no-record",
                     "-q", "--json", "--variant", label])
        out, err = capsys.readouterr()
        if random:
            assert code == 0, err
            assert json.loads(out)["runs"] == 3
        else:
            assert code == 2 and "the mission has no dispersions" in err and out == ""
    elif not random:
        assert code == 2 and out == ""
        assert err.count("\n") == 1 and "dispersions: the mission has no dispersions, so " \
            "every run of a campaign would be the same run; add a dispersions: block" in err
    else:
        assert code == 0, err
        s = json.loads(out)
        assert s["runs"] == 3 and len(s["hops"]) >= len(mission.waypoints) - 1


NAV = (Path(__file__).resolve().parents[2] / "missions" / "examples"
       / "navigation-beacon-traverse.yaml")


def test_montecarlo_variant_all_flies_each_variant_in_turn(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    labels = [v.label for v in load_mission(NAV).variants]
    assert len(labels) == 2
    code = main(["montecarlo", str(NAV), "--runs", "3", "--workers", "1", "-q",
                 "--variant", "all"])
    out, err = capsys.readouterr()
    assert code == 0, err
    # one table each, in the mission's order, each replay line naming its variant
    firsts = [ln for ln in out.splitlines() if ln.startswith("campaign ")]
    assert len(firsts) == 2
    for label, first in zip(labels, firsts, strict=True):
        assert f"navigation-beacon-traverse-{label}-montecarlo.rrd" in first
        assert (tmp_path / f"navigation-beacon-traverse-{label}-montecarlo.rrd").is_file()
        assert f"--variant {label} --seed " in out
    code = main(["montecarlo", str(NAV), "--runs", "3", "--workers", "1", "-q", "--json",
                 "--no-record", "--variant", "all"])
    out, err = capsys.readouterr()
    assert code == 0, err
    s = json.loads(out)
    assert [v["variant"] for v in s["variants"]] == labels
    assert all(v["runs"] == 3 for v in s["variants"])


@pytest.mark.parametrize("argv, match", [
    (["--variant", "all", "-o", "x.rrd"],
     r"^hopmission montecarlo: error: --output: with --variant all"),
    (["--variant", "nope"], r"no variant labelled 'nope'; its variants are 'beacon', 'imu-only'"),
])
def test_montecarlo_variant_refusals(argv, match, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(["montecarlo", str(NAV), "--runs", "3", "-q", *argv])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1
    assert re.search(match, err), err
    assert not list(tmp_path.iterdir())  # nothing written


def test_variant_all_on_a_mission_without_variants_is_refused(mission_file, capsys):
    code = main(["montecarlo", str(mission_file), "--runs", "3", "-q", "--variant", "all"])
    _, err = capsys.readouterr()
    assert code == 2 and err.endswith("ux.yaml has no variants\n") and "--variant all: " in err


def test_plan_variant_flies_one_variant_and_replays_its_campaign_runs(tmp_path, monkeypatch,
                                                                      capsys):
    monkeypatch.chdir(tmp_path)
    code = main(["plan", str(NAV), "--variant", "imu-only", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    s = json.loads(out)
    assert s["variants"] == ["imu-only"] and {h["variant"] for h in s["hops"]} == {"imu-only"}
    assert s["recording"].endswith("navigation-beacon-traverse-imu-only.rrd")
    # a campaign run of that variant, replayed: the same final errors as in the campaign
    code = main(["montecarlo", str(NAV), "--runs", "4", "--workers", "1", "-q", "--json",
                 "--rows", "--no-record", "--variant", "imu-only"])
    out, err = capsys.readouterr()
    assert code == 0, err
    c = json.loads(out)
    w = c["worst_run"]
    assert c["variant"] == "imu-only"
    code = main(["plan", str(NAV), "--variant", "imu-only", "--seed", str(w["seed"]),
                 "--json", "--no-record"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["replay"] is True and r["variant"] == "imu-only"
    assert r["hops"][w["hop"]]["final_error"] == pytest.approx(w["final_error"], abs=1e-9)
    code = main(["plan", str(NAV), "--variant", "nope", "--no-record"])
    _, err = capsys.readouterr()
    assert code == 2 and "no variant labelled 'nope'" in err


# ---- the recording's path, as given ------------------------------------------------------

def _first_line_recording(out):
    m = re.search(r"  recording (\S+)$", out.splitlines()[0])
    assert m, out.splitlines()[0]
    return m.group(1)


@pytest.mark.parametrize("given", [None, "ux.rrd", "sub/x.rrd", "ABS"])
def test_plan_names_the_recording_as_the_user_gave_it(mission_file, capsys, given):
    """The first line of the table, the JSON's ``recording`` and the summary stored in the file
    name the recording the same way: ``-o`` as given (relative stays relative), the default by
    its name in the current folder."""
    folder = mission_file.parent
    (folder / "sub").mkdir()
    if given == "ABS":
        given = str(folder / "sub" / "abs.rrd")
    want = given or "ux.rrd"
    argv = ["plan", str(mission_file), "-q", *(["-o", given] if given else [])]
    assert main(argv) == 0
    assert _first_line_recording(capsys.readouterr().out) == want
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["recording"] == want
    assert (folder / want).is_file()
    assert main(["inspect", want, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["recording"] == want


def test_montecarlo_names_the_recording_as_the_user_gave_it(mission_file, capsys):
    for given, want in ((None, "ux-montecarlo.rrd"), ("mc.rrd", "mc.rrd")):
        assert main(["montecarlo", str(mission_file), "--runs", "4", "--workers", "1", "-q",
                     *(["-o", given] if given else [])]) == 0
        out = capsys.readouterr().out
        assert re.search(r"  recording (\S+)$", out.splitlines()[0]).group(1) == want
        assert (mission_file.parent / want).is_file()


# ---- inspect --campaign on a plan recording ------------------------------------------------

def test_inspect_campaign_of_a_plan_recording_says_what_the_file_is(mission_file, capsys):
    from hopmission.planner.io.inspect import (
        CAMPAIGN_ENTITY,
        NotACampaign,
        RecordingError,
        read_summary,
    )

    assert main(["plan", str(mission_file), "-q", "-o", "p.rrd"]) == 0
    capsys.readouterr()
    with pytest.raises(NotACampaign, match=r"^p\.rrd is a plan recording, not a campaign's"):
        read_summary("p.rrd", CAMPAIGN_ENTITY)
    assert issubclass(NotACampaign, RecordingError)
    for extra in ([], ["--json"]):
        assert main(["inspect", "p.rrd", "--campaign", *extra]) == 2
        out, err = capsys.readouterr()
        assert out == ""
        assert err == ("hopmission inspect: error: p.rrd is a plan recording, not a campaign's: "
                       "drop --campaign (hopmission inspect p.rrd)\n")
    assert main(["inspect", "p.rrd"]) == 0  # what the message says to do works


@pytest.mark.slow
def test_inspect_campaign_of_a_plan_recording_as_a_process(mission_file):
    import subprocess
    import sys

    subprocess.run([sys.executable, "-m", "hopmission", "plan", str(mission_file), "-q", "-o",
                    "p.rrd"], check=True, capture_output=True)
    r = subprocess.run([sys.executable, "-m", "hopmission", "inspect", "p.rrd", "--campaign"],
                       capture_output=True, text=True)
    assert (r.returncode, r.stdout) == (2, "")
    assert re.fullmatch(r"hopmission inspect: error: p\.rrd is a plan recording, not a "
                        r"campaign's: drop --campaign \(hopmission inspect p\.rrd\)\n", r.stderr)
