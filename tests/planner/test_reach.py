"""Waypoints a plan does not reach: the warning line, its reason, the tolerance it is judged
by, and the JSON summary's ``warnings``."""

import json
import math
from types import SimpleNamespace

import pytest

from hopmission.planner import reach
from hopmission.planner.errors import MissionError
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.cli import main
from hopmission.planner.mission import load_mission, parse_mission

SLOPE = """\
name: slope
gravity: 1.62
terrain:
  type: profile
  origin: [0, 0]
  heading_deg: 0
  half_width: 60
  stations: [[-40, 0], [120, -28.21]]   # falls 10° toward the east
  restitution: 0.6
robot: {launch_angle_deg: 55, launch_speed: ballistic}
bounce: {model: specular, stop_speed: 0.5}
planner: {aim: compensate, impact_angle_deg: -60, tolerance: 1.0e-6, routing: off}
waypoints:
  - [0, 0]
  - {at: [25, 0], label: "down the slope"}
"""


def write(tmp_path, text, name="m.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_an_unreachable_tolerance_is_said_with_its_reason(tmp_path):
    r = run_mission(load_mission(write(tmp_path, SLOPE)))
    (u,) = reach.unreached(r)
    (h,) = r.hops
    assert u.waypoint == 1 and u.hop == 0 and u.tol == 1e-6
    assert u.flown == pytest.approx(h.final_error) and u.flown > 1e-6
    text = u.text()
    assert text.startswith(f"{tmp_path / 'm.yaml'}:15: waypoints[1]: W1 (down the slope) not "
                           "reached: hop 0 rests ")
    best = min(e.error for e in h.choice.search.evaluated if math.isfinite(e.error))
    assert f"every (aim, γ_f) pair the search tried settles ≥ {best:.2f} m away" in text
    assert "the waypoint's patch slopes 10° toward the east" in text
    assert "γ_f is fixed at -60.0°" in text
    assert r.summary()["warnings"] == [text]


def test_the_tolerance_comes_from_the_mission():
    def m(aim, tol=None, expect=None):
        return SimpleNamespace(planner=SimpleNamespace(aim=aim, tolerance=tol),
                               expect=None if expect is None else SimpleNamespace(
                                   max_final_error=expect))
    assert reach.tolerance(m("compensate")) == reach.TOLERANCE == 0.3
    assert reach.tolerance(m("compensate", expect=0.5)) == 0.5
    assert reach.tolerance(m("compensate", 0.1, expect=0.5)) == 0.1
    assert reach.tolerance(m("waypoint")) is None  # asks for no rest point
    assert reach.tolerance(m("waypoint", expect=2.0)) == 2.0


def test_aiming_at_the_waypoint_is_the_reason_when_it_is(tmp_path):
    text = SLOPE.replace("aim: compensate", "aim: waypoint").replace("1.0e-6", "0.5")
    r = run_mission(load_mission(write(tmp_path, text)))
    (u,) = reach.unreached(r)
    d = r.hops[0].choice.predicted_drift
    assert u.reason == (f"planner.aim: waypoint lands on the waypoint and the bounces carry the "
                        f"robot {d:.2f} m (aim: compensate moves the aim to cancel the drift)")


def test_a_flight_off_its_prediction_is_the_reason_when_it_is():
    choice = SimpleNamespace(predicted_final_error=0.01, predicted_final_error_spread=1.25,
                             predicted_drift=3.0, search=None, mode="auto", objective="nominal",
                             gamma_f=-1.0)
    mission = SimpleNamespace(planner=SimpleNamespace(aim="compensate"), terrain=None)
    h = SimpleNamespace(choice=choice, final_error=1.4, navigation=None)
    assert reach._reason(mission, h) == (
        "the flight came to rest farther than predicted: the bounce chain forks under the "
        "guidance's landing accuracy (spread 1.25 m)")
    h = SimpleNamespace(choice=choice, final_error=1.4, navigation=object())
    assert reach._reason(mission, h) == ("the hop flew on its estimated state, which the "
                                         "prediction does not hold")


def test_plan_prints_the_warning_on_stderr_and_in_the_json(tmp_path, capsys):
    p = write(tmp_path, SLOPE)
    assert main(["plan", str(p), "--json", "--no-record", "-q"]) == 0
    out, err = capsys.readouterr()
    s = json.loads(out)
    (w,) = s["warnings"]
    assert err == f"hopmission plan: warning: {w}\n"
    # reached: no warning, an empty list
    assert main(["plan", str(write(tmp_path, SLOPE.replace("1.0e-6", "0.3"), "ok.yaml")),
                 "--json", "--no-record", "-q"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["warnings"] == [] and err == ""


@pytest.mark.parametrize("value", ["0", "-1", "2000", "near"])
def test_a_bad_tolerance_names_its_line(value):
    text = SLOPE.replace("tolerance: 1.0e-6", f"tolerance: {value}")
    with pytest.raises(MissionError, match=r"^<string>:12: planner\.tolerance: "):
        parse_mission(text)
