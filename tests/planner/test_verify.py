"""``hopmission plan --verify mujoco``: each hop's rest point from MuJoCo beside the model's, and
the impulse model against MuJoCo as an oracle on landings of its own."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hopmission.planner.io.cli import main
from hopmission.planner.world import mujoco_engine
from hopmission.planner.world.body import Body
from hopmission.planner.world.bounce import BounceSettings, LandingState, settle_many
from hopmission.planner.world.terrain import Terrain

MISSION = """\
hopmission: 1
name: verify-flat
gravity: 4.9
terrain: {{type: flat, restitution: 0.6}}
robot: {{launch_angle_deg: 50, inertia: locked}}
bounce: {{model: {model}, friction: 0.5}}
planner: {{aim: compensate}}
waypoints:
  - [0, 0]
  - [30, 0]
  - [30, 25]
"""

needs_mujoco = pytest.mark.skipif(not mujoco_engine.available(),
                                  reason="the MuJoCo extra is not installed")


def test_verify_without_the_extra_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    p = tmp_path / "m.yaml"
    p.write_text(MISSION.format(model="impulse"))
    monkeypatch.setattr(mujoco_engine, "available", lambda: False)
    code = main(["plan", str(p), "--no-record", "--verify", "mujoco"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        "hopmission plan: error: --verify mujoco needs the MuJoCo extra: pip install "
        "'hopmission[mujoco]'"]


@needs_mujoco
def test_verify_puts_mujocos_rest_point_beside_the_impulse_models(tmp_path, capsys):
    p = tmp_path / "m.yaml"
    p.write_text(MISSION.format(model="impulse"))
    code = main(["plan", str(p), "--no-record", "--verify", "mujoco", "--json", "-q"])
    out, _ = capsys.readouterr()
    assert code == 0
    s = json.loads(out)
    v = s["verify"]
    assert v["engine"] == "mujoco" and v["model"] == "impulse" and len(v["hops"]) == 2
    for h, hop in zip(v["hops"], s["hops"], strict=True):
        assert h["model_settle"] == pytest.approx(hop["settle"], abs=1e-9)
        assert h["mujoco_status"] == "settled" and h["mujoco_reason"] is None
        # a locked sphere on level ground: the fitted impulse model holds to 0.3 m or 15 %
        assert h["difference"] <= max(0.3, 0.15 * hop["drift"])
    assert v["worst_difference"] == max(h["difference"] for h in v["hops"])
    code = main(["plan", str(p), "--no-record", "--verify", "mujoco", "-q"])
    out, _ = capsys.readouterr()
    table = out[out.index("verify: impulse against MuJoCo"):].splitlines()
    assert table[2].split()[1] == "W1" and table[-1].startswith("worst difference ")


@needs_mujoco
@pytest.mark.parametrize(("inertia", "angles"), [
    (None, [-25.0, -45.0, -65.0, -85.0]),
    # a free sphere's shallow landings roll farther in MuJoCo than in the model (the rolling
    # couple is soft there too): held to this band only from -45° down (docs/bounce.md)
    (0.4, [-45.0, -55.0, -65.0, -85.0]),
])
def test_the_impulse_model_follows_mujoco_on_level_ground(inertia, angles):
    # oblique and steep landings of a sphere, locked or free, friction and rolling resistance
    # alike in both engines: settle points within max(0.3 m, 15 % of MuJoCo's drift)
    t = Terrain.flat(restitution=0.6)
    body = Body(inertia=inertia)
    gam = np.radians(angles)
    psi = np.radians([10.0, 100.0, -150.0, 45.0])
    v = 12.0 * np.c_[np.cos(gam) * np.cos(psi), np.cos(gam) * np.sin(psi), np.sin(gam)]
    r = np.zeros((4, 3))
    s = BounceSettings("impulse", friction=0.5, rolling_resistance=0.6, body=body)
    m = settle_many(t, LandingState(r, v), 4.9, s)
    mj = mujoco_engine.settle_mujoco(t, LandingState(r, v), 4.9, s)  # (its model is not used)
    assert m.settled.all() and mj.settled.all()
    d = np.hypot(*(m.settle[:, :2] - mj.settle[:, :2]).T)
    assert np.all(d <= np.maximum(0.3, 0.15 * mj.drift_horizontal)), (d, mj.drift_horizontal)
    assert np.all(np.abs(m.bounces - mj.bounces) <= 1)
    assert math.isfinite(float(d.max()))


@needs_mujoco
def test_a_mission_plans_with_mujoco_as_its_bounce_model():
    from hopmission.planner.execute.run import run_mission
    from hopmission.planner.mission import parse_mission

    m = parse_mission(MISSION.format(model="mujoco").replace("planner: {aim: compensate}\n", ""))
    r = run_mission(m)
    assert [h.bounces.model for h in r.hops] == ["mujoco", "mujoco"]
    for h in r.hops:  # the least-drift angle of a sliding sphere: steep, no drift to speak of
        assert h.bounces.settled and h.bounces.drift_horizontal < 0.3
        assert h.bounces.bounces >= 2


@needs_mujoco
def test_verify_runs_on_a_shipped_example_with_variants(capsys):
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "missions" / "paper-case-2.yaml"
    code = main(["plan", str(path), "--no-record", "--verify", "mujoco", "--json", "-q"])
    out, _ = capsys.readouterr()
    assert code == 0
    s = json.loads(out)
    hops = s["verify"]["hops"]
    assert [h["hop"] for h in hops] == [f"gamma_i={g}:W1" for g in (30, 50, 70)]
    # the paper's rule has no friction: MuJoCo's sphere stops metres from its rest point
    assert all(h["mujoco_status"] == "settled" and h["difference"] > 1.0 for h in hops)


TILTED = """\
hopmission: 1
name: tilted-cube
gravity: 4.9
terrain: {{type: flat, restitution: 0.6}}
robot: {{launch_angle_deg: 50, shape: box, radius: 0.1}}
bounce: {{model: mujoco, friction: 0.5, max_bounces: 12}}
waypoints:
  - [0, 0]
  - {{at: [12, 0], impact_angle_deg: -90}}
dispersions: {{launch_speed: 0.0{tilt}}}
"""


def test_a_dispersed_tilt_at_touchdown_needs_mujocos_box(tmp_path):
    from hopmission.planner.errors import MissionError
    from hopmission.planner.mission import parse_mission

    text = TILTED.format(tilt=", touchdown_tilt_deg: 3")
    for old, new in (("model: mujoco", "model: impulse"), ("shape: box", "shape: sphere")):
        with pytest.raises(MissionError, match=r"^<string>:10: dispersions\.touchdown_tilt_deg: "
                                               r"turns the robot's attitude at touchdown, which "
                                               r"only the mujoco bounce model's box has"):
            parse_mission(text.replace(old, new))
    if mujoco_engine.available():
        assert parse_mission(text).dispersions.touchdown_tilt == pytest.approx(math.radians(3))


@needs_mujoco
def test_a_campaign_turns_mujocos_cube_by_its_drawn_tilt_at_touchdown():
    """A vertical landing face-first stays where it lands; tilted by a few degrees (σ 4°, two
    draws per hop from their own stream) the cube tumbles away, each run by its own draws,
    while the launch draws and the flights stay those of the untilted campaign. (The nominal
    plan is made with the impulse model, which settles a vertical landing where it lands too:
    the same hop, planned in a fraction of MuJoCo's time.)"""
    import dataclasses

    from hopmission.planner.execute import campaign as pc
    from hopmission.planner.execute.run import run_mission
    from hopmission.planner.mission import parse_mission

    straight = parse_mission(TILTED.format(tilt=""))
    tilted = parse_mission(TILTED.format(tilt=", touchdown_tilt_deg: 4"))
    nominal = run_mission(dataclasses.replace(
        straight, bounce=dataclasses.replace(straight.bounce, model="impulse")))
    a = pc._run_campaign(straight, 4, seed=3, workers=1, nominal=nominal)
    b = pc._run_campaign(tilted, 4, seed=3, workers=1, nominal=nominal)
    ra, rb = (c.summary(rows=True)["rows"] for c in (a, b))
    for x, y in zip(ra, rb, strict=True):
        hx, hy = x["hops"][0], y["hops"][0]
        assert hx["landing"] == hy["landing"] and hx["launch_velocity"] == hy["launch_velocity"]
        assert hx["drift"] < 0.05  # face-first
    drifts = [r["hops"][0]["drift"] for r in rb]
    assert min(drifts) > 0.3 and len({round(d, 6) for d in drifts}) == 4


def test_verify_turns_a_navigated_hops_body_by_its_attitude_knowledge_error(monkeypatch):
    """Flown on its estimate, a hop meets the ground face-first as the robot believes: MuJoCo
    is given each hop's attitude knowledge error at contact as its tilt."""
    from pathlib import Path

    from hopmission.planner.execute.run import run_mission
    from hopmission.planner.execute.verify import verify_mujoco
    from hopmission.planner.mission import load_mission

    path = Path(__file__).resolve().parents[2] / "missions/examples/navigation-beacon-traverse.yaml"
    result = run_mission(load_mission(path))
    seen = []

    class Seen(Exception):
        pass

    def settle_mujoco(terrain, touchdown, g, settings, label="hop"):
        seen.append(np.asarray(touchdown.tilt, float))
        raise Seen

    monkeypatch.setattr(mujoco_engine, "settle_mujoco", settle_mujoco)
    with pytest.raises(Seen):
        verify_mujoco(result)
    hops = result.runs[0].hops
    want = np.array([h.navigation.knowledge.errors[3:6] for h in hops])
    np.testing.assert_array_equal(seen[0], want)
    assert np.all(np.linalg.norm(want, axis=1) > 0.0)
