"""CLI contract: exit codes 0/2/3, one-line errors, nothing written on failure."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hopmission.planner.io import cli
from hopmission.planner.io.cli import main

FLAT = """
name: {name}
gravity: 1.62
terrain: {{type: flat, restitution: 0.5}}
robot: {{launch_angle_deg: {gi}{extra_robot}}}
planner: {{routing: {routing}, impact_angle_deg: {gf}}}
waypoints: {waypoints}
"""


def write(tmp_path, name="hop", gi=50, gf=-70, routing="off", extra_robot="",
          waypoints="[[0, 0], [30, 0]]", text=None):
    p = tmp_path / f"{name}.yaml"
    p.write_text(text if text is not None else FLAT.format(
        name=name, gi=gi, gf=gf, routing=routing, extra_robot=extra_robot, waypoints=waypoints))
    return p


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err, *needles):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hopmission ")
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]


def test_plan_ok_writes_the_recording_and_a_table(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    m = write(tmp_path)
    code, out, err = run(["plan", m], capsys)
    assert code == 0, err
    assert (tmp_path / "hop.rrd").is_file()
    assert "mission hop" in out and "γ_f cmd" in out
    code, out, _ = run(["plan", m, "--json", "--no-record", "--seed", "3"], capsys)
    s = json.loads(out)  # nothing but JSON on stdout
    assert s["recording"] is None and s["seed"] == 3 and len(s["hops"]) == 1
    assert s["hops"][0]["impact_angle_cmd_deg"] == pytest.approx(-70.0)


INFEASIBLE = [
    # the launch angle cannot reach a raised aim on points terrain -> exit 3
    ("steep-rise", """
name: steep-rise
gravity: 3.71
terrain: {type: points, points: [[0, 0, 0], [40, 0, 20], [0, 40, 0], [40, 40, 20]]}
robot: {launch_angle_deg: 20}
planner: {routing: off}
waypoints: [[5, 20], [35, 20]]
""", ["waypoints[1]", "cannot reach the aim", "tan γ_i"]),
    # a launch-speed limit with routing off -> exit 3, says why
    ("too-fast", FLAT.format(name="too-fast", gi=45, gf=-60, routing="off",
                             extra_robot=", max_launch_speed: 3.0",
                             waypoints="[[0, 0], [40, 0]]"),
     ["waypoints[1]", "max_launch_speed", "routing is off"]),
    # a landing patch steeper than max_landing_slope_deg -> exit 3
    ("steep-landing", """
name: steep-landing
gravity: 1.62
terrain: {type: profile, origin: [0, 0], heading_deg: 0,
          stations: [[-10, 0], [20, 0], [30, 10], [60, 10]], half_width: 20}
planner: {max_landing_slope_deg: 30}
waypoints: [[0, 0], [25, 0]]
""", ["waypoints[1]", "steeper than planner.max_landing_slope_deg"]),
]


@pytest.mark.parametrize(("name", "text", "needles"), INFEASIBLE, ids=[c[0] for c in INFEASIBLE])
def test_unflyable_hop_exits_3_with_one_line_and_writes_nothing(name, text, needles, tmp_path,
                                                                monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    m = write(tmp_path, name=name, text=text)
    before = set(tmp_path.iterdir())
    code, out, err = run(["plan", m], capsys)
    assert code == 3, err
    assert out == ""
    assert_one_line_error(err, *needles)
    assert set(tmp_path.iterdir()) == before  # no recording, no temporary file


def test_failed_run_leaves_an_existing_recording_untouched(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out_file = tmp_path / "keep.rrd"
    out_file.write_bytes(b"previous recording")
    m = write(tmp_path, name="too-fast", gi=45, extra_robot=", max_launch_speed: 3.0",
              waypoints="[[0, 0], [40, 0]]")
    code, _, _ = run(["plan", m, "-o", out_file], capsys)
    assert code == 3
    assert out_file.read_bytes() == b"previous recording"


BAD = [
    ("syntax", "name: x\ngravity: [1\n", ["bad.yaml:", "YAML syntax error"]),
    ("unknown key", "name: x\ngravity: 1.6\nterrain: {type: flat}\nwaypoints: [[0, 0], [9, 0]]\n"
     "speed: 3\n", ["bad.yaml:5", "speed"]),
    ("off terrain", "name: x\ngravity: 1.6\nterrain: {type: points, points: [[0, 0, 0], "
     "[10, 0, 0], [0, 10, 0]]}\nwaypoints: [[1, 1], [50, 50]]\n", ["waypoints[1]", "outside"]),
    ("bad angle", "name: x\ngravity: 1.6\nterrain: {type: flat}\nwaypoints:\n  - [0, 0]\n"
     "  - {at: [9, 0], impact_angle_deg: steep}\n",
     ["bad.yaml:6", "waypoints[1].impact_angle_deg"]),
]


@pytest.mark.parametrize(("what", "text", "needles"), BAD, ids=[b[0] for b in BAD])
@pytest.mark.parametrize("command", ["plan", "validate"])
def test_invalid_mission_exits_2_with_one_line_and_writes_nothing(what, text, needles, command,
                                                                  tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    m = tmp_path / "bad.yaml"
    m.write_text(text)
    code, out, err = run([command, m], capsys)
    assert code == 2
    assert out == ""
    assert_one_line_error(err, *needles)
    assert [p.name for p in tmp_path.iterdir()] == ["bad.yaml"]


def test_missing_file_and_bad_output(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["plan", tmp_path / "nope.yaml"], capsys)
    assert code == 2 and out == ""
    assert_one_line_error(err, "nope.yaml")
    m = write(tmp_path)
    code, _, err = run(["plan", m, "-o", tmp_path / "x.txt"], capsys)
    assert code == 2
    assert_one_line_error(err, "--output", ".rrd")
    code, _, err = run(["plan", m, "-o", tmp_path / "no" / "dir" / "x.rrd"], capsys)
    assert code == 2
    assert_one_line_error(err, "does not exist")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hop.yaml"]


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["fly", "x.yaml"])
    assert exc.value.code == 2


def test_help_has_examples(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "hopmission plan missions/paper-case-1.yaml" in out and "exit codes" in out


def test_validate_ok(tmp_path, capsys):
    code, out, _ = run(["validate", Path(__file__).parents[2] / "missions/paper-case-3.yaml"],
                       capsys)
    assert code == 0
    assert out.startswith("ok: paper-case-3: 1 hop(s) over profile terrain")


@pytest.mark.parametrize("preset", [None, "3"])
def test_the_command_line_runs_blas_on_one_thread_unless_told(preset):
    env = {k: v for k, v in os.environ.items() if k not in cli.BLAS_THREADS}
    if preset:
        env["OPENBLAS_NUM_THREADS"] = preset
    code = ("import sys; from hopmission.planner.io import cli; cli.single_threaded_blas(); "
            "import numpy, os; print([os.environ.get(k) for k in cli.BLAS_THREADS])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == str([preset or "1", "1", "1"])
