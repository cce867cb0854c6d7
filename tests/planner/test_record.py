"""Recordings: `rerun rrd verify`, inspect == plan, read-back contents, atomic
writes, CLI error paths."""

import json
import math
import os
import re
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import hopmission.planner.io.record as record
from hopmission.planner.io import cli
from hopmission.planner.io.inspect import RecordingError, read_summary
from hopmission.planner.io.record import (
    adapter,
    atomic,
    camera,
    charts,
    common,
    layout,
    legend,
    run_slugs,
    scene,
    terrain_mesh,
    viewer,
    write_recording,
)
from hopmission.planner.mission import load_mission
from hopmission.planner.world.terrain import Terrain

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "missions").glob("*.yaml")) + sorted(
    (ROOT / "missions" / "examples").glob("*.yaml")
)
RERUN = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, planned):
    """Every example mission run once and recorded: stem -> (MissionResult, path)."""
    out = tmp_path_factory.mktemp("recordings")
    got = {}
    for p in MISSIONS:
        r = planned(p)
        got[p.stem] = (r, write_recording(r, out / f"{p.stem}.rrd"))
    return got


def test_every_example_mission_is_recorded():
    stems = {p.stem for p in MISSIONS}
    assert {"paper-case-1", "lunar-heightmap-traverse", "route-around-ridge"} <= stems
    assert len(MISSIONS) >= 8


# ----------------------------------------------------------------------------- (1) verify


def test_rerun_rrd_verify_passes_on_every_example_recording(recorded):
    assert RERUN.is_file(), f"no rerun executable next to {sys.executable}"
    paths = [str(p) for _, p in recorded.values()]
    proc = subprocess.run(
        [str(RERUN), "rrd", "verify", *paths], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert f"{len(paths)} files verified without error" in proc.stderr


def test_rerun_rrd_verify_rejects_a_truncated_recording(recorded, tmp_path):
    # the gate above can fail: a recording cut short does not verify
    _, path = recorded["paper-case-1"]
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(path.read_bytes()[:-64])
    proc = subprocess.run([str(RERUN), "rrd", "verify", str(cut)], capture_output=True, text=True)
    assert proc.returncode != 0


# ----------------------------------------------------------------------------- (2) inspect


def assert_same(a, b, path="", tol=1e-9):
    """Numbers equal to ``tol`` (relative, absolute near 0), everything else exactly."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or isinstance(a, str):
        assert a == b, f"{path}: {a!r} != {b!r}"
    elif isinstance(a, int | float) and isinstance(b, int | float):
        if math.isnan(a) or math.isnan(b):
            assert math.isnan(a) and math.isnan(b), f"{path}: {a!r} != {b!r}"
        else:
            assert a == pytest.approx(b, rel=tol, abs=tol), f"{path}: {a!r} != {b!r}"
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: keys differ"
        for k in a:
            assert_same(a[k], b[k], f"{path}.{k}", tol)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]", tol)
    else:  # pragma: no cover
        raise AssertionError(f"{path}: unexpected type {type(a)}")


def test_assert_same_can_fail():
    with pytest.raises(AssertionError):
        assert_same({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 + 1e-6]})
    with pytest.raises(AssertionError):
        assert_same({"a": "x"}, {"a": "y"})
    assert_same({"a": [1.0, None, True]}, {"a": [1.0 + 1e-12, None, True]})


@pytest.mark.parametrize(
    "mission", ["paper-case-1.yaml", "examples/route-around-ridge.yaml"], ids=["variants", "routed"]
)
def test_inspect_json_equals_plan_json(mission, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["plan", str(ROOT / "missions" / mission), "--json", "-q"]) == 0
    plan = json.loads(capsys.readouterr().out)
    (rrd,) = tmp_path.glob("*.rrd")
    assert rrd.name == Path(mission).stem + ".rrd"
    assert cli.main(["inspect", str(rrd), "--json"]) == 0
    inspected = json.loads(capsys.readouterr().out)
    assert plan["hops"], "no hop records"
    plan.pop("recording"), inspected.pop("recording")
    assert_same(inspected, plan)
    if "route" in mission:
        assert any(h["intermediate"] for h in inspected["hops"])
    else:
        assert len(inspected["variants"]) == 3 == len(inspected["hops"])


def test_summary_in_the_recording_is_bit_exact(recorded):
    for r, path in recorded.values():
        assert read_summary(path) == r.summary(recording=str(path))


def test_inspect_table_reads_the_recording_only(recorded, tmp_path, monkeypatch, capsys):
    # the recording alone: no mission file next to it, and simulating would fail loudly
    r, path = recorded["route-around-ridge"]
    alone = tmp_path / "moved.rrd"
    alone.write_bytes(path.read_bytes())
    monkeypatch.chdir(tmp_path)

    def boom(*a, **k):
        raise AssertionError("inspect must not simulate")

    monkeypatch.setattr("hopmission.planner.execute.run.run_mission", boom)
    monkeypatch.setattr("hopmission.planner.mission.load_mission", boom)
    assert cli.main(["inspect", str(alone)]) == 0
    out = capsys.readouterr().out
    assert "route-around-ridge" in out and "route = onto a site inserted by routing" in out
    assert len(out.strip().splitlines()) == 2 + len(r.hops) + 1


# ----------------------------------------------------------------------------- (3) read back


def static_column(store, entity, component):
    chunks = store.stream().filter(content=entity, is_static=True, components=component).to_chunks()
    assert chunks, f"no {component} at {entity}"
    return chunks[-1].to_record_batch().column(component)


def temporal(store, entity, component):
    """(mission_time ns, hop, values list) of a temporal entity, sorted by time."""
    sel = store.stream().filter(content=entity, is_static=False, components=component)
    chunks = sel.to_chunks()
    assert chunks, f"no temporal {component} at {entity}"
    t, k, v = [], [], []
    for ch in chunks:
        rb = ch.to_record_batch()
        t.append(rb.column("mission_time").cast("int64").to_numpy())
        k.append(rb.column("hop").to_numpy())
        v += rb.column(component).to_pylist()
    t, k = np.concatenate(t), np.concatenate(k)
    o = np.argsort(t, kind="stable")
    return t[o], k[o], [v[i] for i in o]


def blueprint_views(path):
    """The layout's views: {view entity: {class, name, origin, and the blueprint
    components logged under it (eye, bounds, ...)}}."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    views = {}
    for ch in reader.stream(store=bp).to_chunks():
        rb = ch.to_record_batch()
        e = ch.entity_path
        if not e.startswith("/view/"):
            continue
        key = "/".join(e.split("/")[:3])
        v = views.setdefault(key, {})
        for col in rb.schema.names:
            if ":" in col:
                v[col] = rb.column(col).to_pylist()[-1]
        if "ViewBlueprint:class_identifier" in rb.schema.names:
            (v["class"],) = v["ViewBlueprint:class_identifier"]
            (v["name"],) = v["ViewBlueprint:display_name"]
            (v["origin"],) = v["ViewBlueprint:space_origin"]
    return views


def chart_samples(store, entity):
    """The samples drawn by a 2-D candidate chart, (n, 2) sorted by x: the vertices of its
    strips in the hop's colour (not the frame, ticks or chosen line), a dot counting once."""
    strips = static_column(store, entity, "LineStrips2D:strips")[0].as_py()
    colours = static_column(store, entity, "LineStrips2D:colors")[0].as_py()
    frame = {adapter.packed_rgba(common.AXIS), adapter.packed_rgba(common.CHOSEN)}
    out = []
    for s, c in zip(strips, colours, strict=True):
        s = np.asarray(s, float)
        if c in frame:
            continue
        dot = len(s) == 2 and np.linalg.norm(s[1] - s[0]) < 1.01 * charts._DOT
        out.append(s[:1] if dot else s)
    P = np.concatenate(out) if out else np.zeros((0, 2))
    return P[np.argsort(P[:, 0], kind="stable")]


def points(cell):
    """(N, 3) floats from a list of xyz: a Python list or an arrow fixed-size-list array."""
    if hasattr(cell, "flatten"):
        cell = cell.flatten().to_numpy(zero_copy_only=False)
    return np.asarray(cell, dtype=float).reshape(-1, 3)


@pytest.mark.parametrize(
    "stem", ["lunar-heightmap-traverse", "route-around-ridge", "paper-case-1", "paper-case-3"]
)
def test_recording_reads_back(recorded, stem):
    r, path = recorded[stem]
    reader = RrdReader(path)
    (entry,) = reader.recordings()
    assert entry.application_id == "hopmission"
    (bp,) = reader.blueprints()
    assert bp.application_id == "hopmission"
    store = reader.store(store=entry)
    entities = set(store.schema().entity_paths())

    # blueprint: every view of the layout is in the file
    listed = [v for v in blueprint_views(path).values() if v.get("class")]
    views = {v["name"]: v["class"] for v in listed}
    kinds = sorted(v["class"] for v in listed)
    alpha = common.has_alpha(r)
    assert kinds.count("3D") == 1 and kinds.count("TimeSeries") == 4 + alpha
    assert kinds.count("TextLog") == 1 and kinds.count("Dataframe") == 1
    assert kinds.count("BarChart") == 0
    # two candidate charts a hop (variants overlaid: a hop index), the pinpoint map where the
    # aim is searched (two variants' at most), the legend
    groups = charts.candidate_groups(r)
    searched = sum(min(2, sum(h.choice.search is not None for _, h, _ in e))
                   for _, _, e in groups)
    assert kinds.count("2D") == 2 * len(groups) + searched + 1
    assert len(groups) == (len(r.hops) if len(r.runs) == 1
                           else len({h.index for h in r.hops}))
    assert "γ (°); pale: its γ_f target" in views and "Legend" in views
    # every candidate view's origin is logged
    for v in listed:
        if v["origin"].startswith("/candidates/"):
            assert v["origin"] in entities, v["origin"]

    # properties
    props = static_column(store, "/__properties/mission", "source_sha256")
    assert props.to_pylist() == [[r.mission.source_sha256]]
    assert static_column(store, "/__properties/mission", "name").to_pylist() == [[r.mission.name]]
    assert static_column(store, "/__properties/mission", "seed").to_pylist() == [[r.seed]]
    version = static_column(store, "/__properties/mission", "package_version").to_pylist()[0][0]
    assert version and version != "unknown"

    # terrain: one colour per drawn vertex, three vertices per patch (flat: a square)
    t = r.mission.terrain
    V = points(static_column(store, "/world/terrain", "Mesh3D:vertex_positions")[0].values)
    C = static_column(store, "/world/terrain", "Mesh3D:vertex_colors")[0]
    assert len(V) == (6 if t.kind == "flat" else 3 * t.n_patches) == len(C)
    if t.kind != "flat":
        assert V[:, 0].min() == pytest.approx(t.bounds[0], abs=1e-3)
        assert V[:, 1].max() == pytest.approx(t.bounds[3], abs=1e-3)
    if np.ptp(t.restitution) > 0:
        assert len(set(C.values.to_pylist())) > 1, "restitution does not show in the colours"

    wp = points(static_column(store, "/world/waypoints", "Points3D:positions")[0].values)
    assert np.allclose(wp, [w.position for w in r.mission.waypoints], atol=1e-4)
    labels = static_column(store, "/world/waypoints", "Points3D:labels")[0].as_py()
    assert labels == [f"W{i}" for i in range(len(r.mission.waypoints))]

    n_events = 0
    for run, slug in zip(r.runs, run_slugs(r), strict=True):
        for h in run.hops:
            base = f"/world/{slug}/hop_{h.index}"
            f, b = h.flight, h.bounces
            strips = static_column(store, f"{base}/flight", "LineStrips3D:strips")[0].as_py()
            flight_colour = static_column(store, f"{base}/flight", "LineStrips3D:colors")
            tol = 1e-3 * (1 + np.abs(f.r).max())
            if len(strips) == 1:
                assert np.allclose(points(strips[0]), f.r, atol=tol)
            else:  # dashed: a variant flying along the first variant's arc
                assert run is not r.runs[0]
                P = np.concatenate([points(p) for p in strips])
                assert scene._distance_to_polyline(P, f.r).max() < tol
                first = next(g for g in r.runs[0].hops if g.index == h.index)
                assert scene._overlaps(f.r, first.flight.r, 1.0)
            if b.bounces:
                strips = static_column(store, f"{base}/bounces", "LineStrips3D:strips")[0].as_py()
                assert len(strips) == b.bounces
                for s, arc in zip(strips, b.arcs, strict=True):
                    assert np.allclose(points(s), arc, atol=1e-3 * (1 + np.abs(arc).max()))
            else:
                assert f"{base}/bounces" not in entities
            for what in ("landing", "settle", "drift", "aim"):
                assert f"{base}/{what}" in entities
            settle = points(static_column(store, f"{base}/settle", "Points3D:positions")[0].values)
            assert np.allclose(settle[0], b.settle, atol=1e-3)

            # time series: one row per flight sample, on mission time (rounded ns) and hop
            tt, kk, vals = temporal(store, f"/plots/gamma/{slug}/hop_{h.index}", "Scalars:scalars")
            assert len(tt) == len(f.t)
            assert np.array_equal(tt, np.round((h.launch_time + f.t - f.t[0]) * 1e9).astype(int))
            assert np.all(kk == h.index)
            assert np.allclose([v[0] for v in vals], np.degrees(f.gamma), rtol=0, atol=1e-9)
            # the γ_f target is the entity's second line, constant over the hop
            assert [v[1] for v in vals] == pytest.approx([math.degrees(h.choice.gamma_f)] * len(tt))
            _, _, uu = temporal(store, f"/plots/thrust/{slug}/hop_{h.index}", "Scalars:scalars")
            assert np.allclose(np.array(uu), np.column_stack([f.u_v, f.u_h]), rtol=0, atol=1e-12)
            for q in ("speed", "alpha", "t_go"):
                e = f"/plots/{q}/{slug}/hop_{h.index}"
                if q == "alpha" and not alpha:
                    assert e not in entities
                    continue
                assert len(temporal(store, e, "Scalars:scalars")[0]) == len(f.t), e
            names = static_column(store, f"/plots/gamma/{slug}/hop_{h.index}", "SeriesLines:names")
            tag = ("" if run.label is None else f"{run.label} ") + f"hop {h.index}"
            assert names.to_pylist() == [[tag, f"{tag}: γ_f target"]]
            cols = static_column(store, f"/plots/thrust/{slug}/hop_{h.index}", "SeriesLines:colors")
            (uv, uh), (line,) = cols.to_pylist()[0], flight_colour.to_pylist()[0]
            assert uv == line != uh  # u_v in the hop's colour (as its flown arc), u_h paler

            if len(r.runs) > 1:
                continue  # variants overlaid on one chart: see the variants' test
            drift = f"/candidates/{slug}/hop_{h.index}/drift"
            assert drift in entities and f"{drift}/marks" in entities
            g, d = charts._curve(h.choice.scan_gamma, h.choice.scan_drift)
            chart = chart_samples(store, drift)
            # the drawn curve is the scan, mapped affinely into the chart's box
            assert len(chart) == len(d)
            assert np.allclose(np.polyval(np.polyfit(g, chart[:, 0], 1), g), chart[:, 0])
            assert np.allclose(np.polyval(np.polyfit(d, -chart[:, 1], 1), d), -chart[:, 1])
            marks = static_column(store, f"{drift}/marks", "Points2D:labels")[0].as_py()
            g0 = math.degrees(h.choice.gamma_f)
            assert "chosen" in marks and "γ_f (°)" in marks
            assert f"chosen γ_f {g0:.1f}°: {h.choice.predicted_drift:.3g} m" in marks

        # the robot: flight samples + bounce-arc samples + the settled sample, per hop
        expected = sum(len(h.flight.t) + sum(map(len, h.bounces.arcs)) + 1 for h in run.hops)
        tt, kk, pos = temporal(store, f"/world/{slug}/robot", "Points3D:positions")
        assert len(tt) == expected
        assert np.all(np.diff(tt) >= 0)
        last = run.hops[-1]
        assert np.allclose(points(pos[-1])[0], last.settle, atol=1e-3)
        assert tt[-1] == round(last.settle_time * 1e9)
        assert len(temporal(store, f"/world/{slug}/robot/velocity", "Arrows3D:vectors")[0]) == (
            expected
        )
        tt, _, texts = temporal(store, f"/log/{slug}", "TextLog:text")
        assert len(tt) == len(run.events)
        n_events += len(tt)
        kinds = {e.kind for e in run.events}
        assert {"launch", "landing", "settle"} <= kinds
        assert all(any(k + ":" in s[0] for s in texts) for k in kinds)
    assert n_events == sum(len(run.events) for run in r.runs)
    summary = json.loads(static_column(store, "/summary", "TextDocument:text")[0][0].as_py())
    assert summary == r.summary(recording=str(path))
    table = static_column(store, "/hop_table", "TextDocument:text")[0][0].as_py()
    assert table.count("\n|") >= 1 + len(r.hops)


def test_routed_recording_logs_the_routing_decision(recorded):
    r, path = recorded["route-around-ridge"]
    store = RrdReader(path).store()
    _, _, texts = temporal(store, "/log/mission", "TextLog:text")
    assert any(s[0].startswith("route:") and "routed through" in s[0] for s in texts)
    levels = temporal(store, "/log/mission", "TextLog:level")[2]
    assert ["WARN"] in levels


def test_large_heightmap_is_decimated_with_bounds_kept():
    ny, nx = 330, 320  # 2 * 329 * 319 = 209,902 patches > 200k
    z = np.sin(np.arange(nx)[None, :] / 17.0) + np.cos(np.arange(ny)[:, None] / 11.0)
    mu = np.where(np.arange(nx)[None, :] < nx // 2, 0.3, 0.8) * np.ones((ny, 1))
    t = Terrain.heightmap(z, cell_size=0.5, origin=(10.0, -5.0), restitution=mu)
    assert t.n_patches > record.MAX_MESH_PATCHES
    m = terrain_mesh(t)
    n_drawn = len(m["vertex_positions"]) // 3
    assert m["decimation"] >= 2 and n_drawn <= record.MAX_MESH_PATCHES
    V = m["vertex_positions"]
    assert (V[:, 0].min(), V[:, 0].max(), V[:, 1].min(), V[:, 1].max()) == pytest.approx(t.bounds)
    assert len(m["vertex_colors"]) == len(V)
    assert len({tuple(c) for c in m["vertex_colors"]}) > 2  # both halves and the blend between
    small = terrain_mesh(Terrain.heightmap(z[:20, :20], restitution=0.6))
    assert small["decimation"] == 1 and len(small["vertex_positions"]) == 3 * 2 * 19 * 19


# ----------------------------------------------------------------------------- (4) atomicity


def test_failed_write_leaves_existing_output_untouched(recorded, tmp_path, monkeypatch):
    r, _ = recorded["paper-case-1"]
    out = tmp_path / "out.rrd"
    write_recording(r, out)
    before = out.read_bytes()

    def fail(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(scene, "log_robot", fail)  # after the terrain, hops and series
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_recording(r, out)
    assert out.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["out.rrd"]
    # a first write that fails leaves nothing at all
    with pytest.raises(RuntimeError):
        write_recording(r, tmp_path / "new.rrd")
    assert sorted(os.listdir(tmp_path)) == ["out.rrd"]
    assert read_summary(out) == r.summary(recording=str(out))


def test_failed_write_through_the_cli_leaves_output_untouched(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    mission = str(ROOT / "missions" / "paper-case-1.yaml")
    assert cli.main(["plan", mission, "-q"]) == 0
    out = tmp_path / "paper-case-1.rrd"
    before = out.read_bytes()
    capsys.readouterr()

    def fail(*a, **k):
        raise RuntimeError("interrupted mid-write")

    monkeypatch.setattr(charts, "log_candidates", fail)
    code = cli.main(["plan", mission, "-q"])
    err = capsys.readouterr().err
    assert code != 0 and "interrupted mid-write" in err and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["paper-case-1.rrd"]


# ----------------------------------------------------------------------------- (5) plan errors

BAD_MISSION = """\
name: bad
gravity: -1.62
terrain: {type: flat}
waypoints:
  - [0, 0]
  - [10, 0]
"""

UNFLYABLE = """\
name: too-far
gravity: 1.62
terrain: {type: flat}
robot: {launch_angle_deg: 45, max_launch_speed: 1.0}
planner: {routing: "off"}
waypoints:
  - [0, 0]
  - [60, 0]
"""


@pytest.mark.parametrize(
    ("text", "code", "needle"),
    [(BAD_MISSION, 2, "gravity"), (UNFLYABLE, 3, "hop 0")],
    ids=["invalid", "unflyable"],
)
def test_plan_error_prints_one_line_and_writes_nothing(
    text, code, needle, tmp_path, monkeypatch, capsys
):
    work = tmp_path / "work"
    work.mkdir()
    mission = tmp_path / "m.yaml"
    mission.write_text(text)
    monkeypatch.chdir(work)
    assert cli.main(["plan", str(mission), "--json"]) == code
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in cap.err
    assert os.listdir(work) == []
    # with an explicit output too
    assert cli.main(["plan", str(mission), "-o", str(work / "x.rrd")]) == code
    assert os.listdir(work) == []


# ----------------------------------------------------------------------------- (6) bad files


def hopmission_without_summary(path):
    rec = rr.RecordingStream("hopmission", recording_id=uuid.uuid4())
    rec.save(path)
    rec.log("/world/x", rr.Points3D([[0.0, 0.0, 0.0]]), static=True)
    rec.disconnect()


def foreign(path):
    rec = rr.RecordingStream("someone-else", recording_id=uuid.uuid4())
    rec.save(path)
    rec.log("/summary", rr.TextDocument('{"hops": []}'), static=True)
    rec.disconnect()


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (None, "no such file"),
        (lambda p, good: p.write_bytes(b"not a recording\n" * 20), "not an RRD"),
        (lambda p, good: p.write_bytes(b""), "not an RRD"),
        (lambda p, good: p.write_bytes(good[: len(good) // 2]), "truncated"),
        (lambda p, good: p.write_bytes(good[:-16]), "truncated"),
        (lambda p, good: foreign(p), "not a hopmission recording"),
        (lambda p, good: hopmission_without_summary(p), "no /summary"),
    ],
    ids=["missing", "junk", "empty", "cut-in-half", "no-footer", "foreign", "no-summary"],
)
def test_inspect_bad_files_exit_2_with_one_line(make, needle, recorded, tmp_path, capsys):
    _, good = recorded["paper-case-1"]
    p = tmp_path / "x.rrd"
    if make is not None:
        make(p, good.read_bytes())
    with pytest.raises(RecordingError, match=needle):
        read_summary(p)
    assert cli.main(["inspect", str(p), "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and needle in lines[0]


# ----------------------------------------------------------------------------- viewer


def test_spawn_viewer_needs_an_executable(recorded, monkeypatch):
    _, path = recorded["paper-case-1"]
    monkeypatch.setattr(viewer, "_viewer_executable", lambda: None)
    with pytest.raises(RecordingError, match="no `rerun` executable"):
        record.spawn_viewer(path)


def test_spawn_viewer_starts_a_detached_rerun_on_the_file(recorded, monkeypatch):
    _, path = recorded["paper-case-1"]
    seen = {}

    class FakePopen:
        def __init__(self, args, **kw):
            seen["args"], seen["kw"] = args, kw

    monkeypatch.setattr(viewer.subprocess, "Popen", FakePopen)
    record.spawn_viewer(path)
    assert seen["args"] == [str(RERUN), str(path)]
    assert seen["kw"].get("start_new_session") or os.name == "nt"
    with pytest.raises(RecordingError, match="no such recording"):
        record.spawn_viewer(path.with_name("absent.rrd"))


# ----------------------------------------------------------------------------- fast paths


@pytest.mark.parametrize("values", [[1.5], [0.0, -2.0, 3.25], np.linspace(-90.0, -10.0, 85)])
def test_fast_tensor_is_what_rerun_builds(values):
    from rerun.components import TensorDataBatch

    ref = TensorDataBatch(np.asarray(values, dtype=np.float64)).as_arrow_array()
    got = adapter.tensor_array(values)
    assert got.type == ref.type and got.equals(ref)


def test_fast_bar_chart_is_what_rerun_builds():
    v, x, w = [0.5, 1.0, 2.0], [-80.0, -60.0, -40.0], [20.0, 20.0, 20.0]
    ref = rr.BarChart(v, abscissa=x, widths=w, color=[230, 20, 20])
    got = adapter.bar_chart(v, x, w, [230, 20, 20])
    a = {b.component_descriptor(): b.as_arrow_array() for b in ref.as_component_batches()}
    b = {b.component_descriptor(): b.as_arrow_array() for b in got.as_component_batches()}
    assert a.keys() == b.keys() and all(a[k].equals(b[k]) for k in a)
    assert adapter.packed_rgba([1, 2, 3]) == 0x010203FF
    assert adapter.packed_rgba([1, 2, 3, 4]) == 0x01020304


# ----------------------------------------------------------------------------- (6) readability


def labels_of(store, entity, archetype="Points2D"):
    return static_column(store, entity, f"{archetype}:labels")[0].as_py()


@pytest.mark.parametrize("stem", ["lunar-heightmap-traverse", "paper-case-4"])
def test_legend_names_the_colour_scale_the_hops_and_the_waypoints(recorded, stem):
    r, path = recorded[stem]
    store = RrdReader(path).store()
    mu = np.asarray(r.mission.terrain.restitution, float)
    lo, hi = float(mu.min()), float(mu.max())
    labels = labels_of(store, "/legend/entries")
    if hi > lo:
        assert {f"{lo:.3g}", f"{hi:.3g}"} <= set(labels)
        # the bar runs from the low-μ colour to the high-μ colour
        bar = static_column(store, "/legend/restitution", "LineStrips2D:colors")[0].as_py()
        ends = common.restitution_colours([lo, hi], lo, hi)
        unpack = [[(c >> s) & 255 for s in (24, 16, 8)] for c in (bar[0], bar[-1])]
        assert np.abs(np.array(unpack) - ends).max() <= 30
    else:
        assert f"μ = {lo:.3g} everywhere" in labels
    names = legend.hop_names(r)
    assert len(names) == sum(len(run.hops) for run in r.runs) == len(set(names))
    assert set(names) <= set(labels)
    for k, w in enumerate(r.mission.waypoints):
        assert (f"W{k}: {w.label}" in labels) == bool(w.label)
    # every hop's flown arc has the colour its legend swatch has
    colours = static_column(store, "/legend/entries", "Points2D:colors")[0].as_py()
    swatch = dict(zip(labels, colours, strict=True))
    i = 0
    for run, slug in zip(r.runs, run_slugs(r), strict=True):
        for h in run.hops:
            arc = static_column(store, f"/world/{slug}/hop_{h.index}/flight", "LineStrips3D:colors")
            assert arc.to_pylist()[0] == [swatch[names[i]]]
            i += 1


def test_waypoint_labels_are_short_unique_and_one_scheme(recorded):
    for r, path in recorded.values():
        store = RrdReader(path).store()
        labels = labels_of(store, "/world/waypoints", "Points3D")
        assert labels == [f"W{i}" for i in range(len(r.mission.waypoints))]
        assert len(set(labels)) == len(labels)


def test_shading_darkens_and_lightens_slopes_as_lambert_says():
    # a plane z = a x: its normal (-a, 0, 1)/√(1+a²) faces west for a > 0, towards the light
    # from the north-west; a level patch keeps its colour
    a = 0.5
    xs = np.arange(8.0)
    for slope, k in ((a, 1.0), (-a, 1.0), (a, 3.0), (0.0, 1.0)):
        z = slope * xs[None, :] * np.ones((6, 1))
        mu = np.linspace(0.2, 0.9, 8)[None, :] * np.ones((6, 1))
        t = Terrain.heightmap(z, cell_size=1.0, restitution=mu)
        flat = terrain_mesh(t, shade=False)["vertex_colors"].astype(float)
        lit = terrain_mesh(t, vertical_exaggeration=k)["vertex_colors"].astype(float)
        s = k * slope
        factor = (s + math.sqrt(2.0)) / (2.0 * math.sqrt(1.0 + s * s)) / (math.sqrt(2.0) / 2.0)
        want = np.clip(np.round(flat * np.clip(factor, *scene.SHADE_RANGE)), 0, 255)
        assert np.abs(lit - want).max() <= 1.0, (slope, k)
        if slope == 0.0:
            assert np.array_equal(lit, flat)
        else:
            assert (lit.mean() > flat.mean()) == (slope > 0)


def test_shaded_recording_differs_from_unshaded_where_the_slope_varies(recorded):
    r, path = recorded["lunar-heightmap-traverse"]
    store = RrdReader(path).store()
    got = np.array(static_column(store, "/world/terrain", "Mesh3D:vertex_colors")[0].as_py())
    flat = terrain_mesh(r.mission.terrain, shade=False)
    want = np.array([adapter.packed_rgba(c) for c in flat["vertex_colors"]])
    V = flat["vertex_positions"].reshape(-1, 3, 3).astype(float)
    n = np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0])
    level = np.abs(n[:, 2]) / np.linalg.norm(n, axis=1) > 1 - 1e-9
    same = (got == want).reshape(-1, 3).all(axis=1)
    assert same[level].all()  # level patches show the μ colour of the colour bar
    assert (~same[~level]).mean() > 0.5  # most sloped patches are shaded


def project(position, target, points, fov_y_deg=55.0, aspect=1.45):
    """Normalised image coordinates (x, y in [-1, 1] on screen) of points seen by a
    pin-hole camera at ``position`` looking at ``target``, z up."""
    f = np.subtract(target, position)
    f /= np.linalg.norm(f)
    right = np.cross(f, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    q = np.asarray(points, float) - position
    z = q @ f
    assert np.all(z > 0), "a point behind the camera"
    t = math.tan(math.radians(fov_y_deg) / 2)
    return np.column_stack([q @ right / (z * t * aspect), q @ up / (z * t)])


@pytest.mark.parametrize("stem", ["lunar-heightmap-traverse", "paper-case-4", "route-around-ridge",
                                  "mars-points-traverse"])
@pytest.mark.parametrize("k", [1.0, 3.0])
def test_the_camera_frames_every_hop_and_the_traverse_fills_the_view(recorded, stem, k,
                                                                      tmp_path):
    r, path = recorded[stem]
    if k != 1.0:
        path = write_recording(r, tmp_path / "x.rrd", vertical_exaggeration=k)
    (view,) = [v for v in blueprint_views(path).values() if v.get("class") == "3D"]
    position = np.array(view["EyeControls3D:position"][0])
    target = np.array(view["EyeControls3D:look_target"][0])
    arcs = [np.concatenate([h.flight.r, *h.bounces.arcs]) for run in r.runs for h in run.hops]
    uv = project(position, target, np.concatenate(arcs) * [1, 1, k])
    assert np.abs(uv).max() <= 1.0  # every hop's arc is in the view
    span = uv.max(axis=0) - uv.min(axis=0)
    assert span.max() >= 2 * 0.6  # and the arcs fill ≥ 60 % of its width or height


def test_vertical_exaggeration_stretches_the_scene_not_the_data(recorded, tmp_path):
    r, _ = recorded["lunar-heightmap-traverse"]
    path = write_recording(r, tmp_path / "x.rrd", vertical_exaggeration=3.0)
    store = RrdReader(path).store()
    for child in ("terrain", "waypoints", "scale", "mission"):
        scale = static_column(store, f"/world/{child}", "Transform3D:scale").to_pylist()
        assert scale == [[[1.0, 1.0, 3.0]]]
    (strip,) = static_column(store, "/world/mission/hop_0/flight", "LineStrips3D:strips")[0].as_py()
    assert np.allclose(points(strip), r.hops[0].flight.r, atol=1e-3)  # metres, unscaled
    with pytest.raises(ValueError, match="vertical_exaggeration must be a positive number"):
        write_recording(r, tmp_path / "y.rrd", vertical_exaggeration=0.0)
    assert not (tmp_path / "y.rrd").exists()


@pytest.mark.parametrize("value", ["0", "-2", "nan"])
def test_cli_rejects_a_bad_vertical_exaggeration(value, tmp_path, capsys):
    out = tmp_path / "o.rrd"
    mission = str(ROOT / "missions" / "paper-case-1.yaml")
    assert cli.main(["plan", mission, "-o", str(out), "--vertical-exaggeration", value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith(f"--vertical-exaggeration: must be a number > 0, "
                                             f"got {float(value):g}")
    assert not out.exists()


def test_every_plot_line_is_named_and_no_plot_has_a_legend(recorded):
    for _r, path in recorded.values():
        store = RrdReader(path).store()
        for e in store.schema().entity_paths():
            if not e.startswith("/plots/"):
                continue
            names = static_column(store, e, "SeriesLines:names")[0].as_py()
            _, _, vals = temporal(store, e, "Scalars:scalars")
            assert len(names) == len(vals[0]) and all(names), e
        # no legend inside a plot (it would cover the first hop and list eight at most):
        # the Legend view names every hop
        ts = [v for v in blueprint_views(path).values() if v.get("class") == "TimeSeries"]
        for v in ts:
            assert v["PlotLegend:visible"] == [False], v["name"]


def test_alpha_is_recorded_only_when_it_is_not_identically_zero(recorded):
    seen = set()
    for stem, (r, path) in recorded.items():
        store = RrdReader(path).store()
        logged = any(e.startswith("/plots/alpha/") for e in store.schema().entity_paths())
        nonzero = any(np.any(h.flight.alpha != 0) for h in r.hops)
        assert logged == nonzero, stem
        names = [v["name"] for v in blueprint_views(path).values() if v.get("class")]
        assert ("attitude correction α (°)" in names) == nonzero
        seen.add(nonzero)
    assert seen == {True, False}  # profile-ridge-traverse limits the thruster's elevation


def test_variants_overlay_on_one_chart_each_named_in_its_colour(recorded):
    """Paper case 4: the four fixed γ_f of the variants on one drift and one effort chart."""
    r, path = recorded["paper-case-4"]
    store = RrdReader(path).store()
    ((base, _, entries),) = charts.candidate_groups(r)
    assert base == "/candidates/all_variants/hop_0" and len(entries) == len(r.runs) == 4
    colours = [c for (c,) in common.hop_colours(r)]
    for chart, what in (("effort", "predicted_effort"), ("drift", "predicted_drift")):
        labels = labels_of(store, f"{base}/{chart}/marks")
        cols = static_column(store, f"{base}/{chart}/marks", "Points2D:colors")[0].as_py()
        for run, c in zip(r.runs, colours, strict=True):
            (h,) = run.hops
            g0 = math.degrees(h.choice.gamma_f)
            v = getattr(h.choice, what)
            fixed = " (fixed)" if chart == "effort" else ""
            unit = "m²/s³" if chart == "effort" else "m"
            text = f"{run.label}: γ_f {g0:.1f}°{fixed}, {v:.3g} {unit}"
            assert text in labels
            assert cols[labels.index(text)] == adapter.packed_rgba(c)  # in the variant's colour
        # the abscissa is the drift scan's γ_f range, labelled
        ticks = [m for m in labels if re.fullmatch(r"−?\d+", m)]
        assert len(ticks) >= 3
    # the four γ_f are four points of the effort chart (one per variant), not one
    strips = static_column(store, f"{base}/effort", "LineStrips2D:strips")[0].as_py()
    dots = {round(s[0][0], 6) for s in strips if len(s) == 2
            and np.linalg.norm(np.subtract(s[1], s[0])) < 1.01 * charts._DOT}
    assert len(dots) == 4


def test_a_fixed_gamma_f_is_named_so_on_a_single_run(tmp_path):
    m = load_mission(ROOT / "missions" / "paper-case-4.yaml")
    from hopmission.planner.execute.run import run_mission

    (v,) = [v for v in m.variants if v.label == "gamma_f=-50"]
    r = run_mission(v.mission)
    path = write_recording(r, tmp_path / "one.rrd")
    store = RrdReader(path).store()
    ((base, title, _),) = charts.candidate_groups(r)
    (h,) = r.hops
    g0 = math.degrees(h.choice.gamma_f)
    marks = labels_of(store, f"{base}/effort/marks")
    assert f"γ_f fixed by the mission {g0:.1f}°: {h.choice.predicted_effort:.3g} m²/s³" in marks
    assert len(chart_samples(store, f"{base}/effort")) == 0  # no curve to draw


@pytest.fixture(scope="module")
def campaign_recording(tmp_path_factory, planned):
    from hopmission.planner.execute.campaign import run_campaign

    path = ROOT / "missions" / "mars-points-traverse.yaml"
    c = run_campaign(load_mission(path), 24, seed=1, workers=1, nominal=planned(path))
    path = tmp_path_factory.mktemp("mc") / "mc.rrd"
    return c, write_recording(c.nominal, path, campaign=c)


@pytest.mark.slow
def test_campaign_views_are_framed_on_each_hops_clouds(campaign_recording):
    c, path = campaign_recording
    views = [v for v in blueprint_views(path).values() if v.get("class") == "2D"]
    store = RrdReader(path).store()
    for h in c.nominal.hops:
        # the hop's view in the grid and the one in its own tab
        mine = [v for v in views if v["origin"] == f"/campaign/scatter/hop_{h.index}"]
        assert len(mine) == 2
        (b,) = mine[0]["VisualBounds2D:range"]
        assert all(v["VisualBounds2D:range"] == [b] for v in mine)
        cloud = np.concatenate([
            points2(static_column(store, f"/campaign/scatter/hop_{h.index}/{w}",
                                  "Points2D:positions")[0].values) for w in ("settle", "landing")])
        lo, hi = cloud.min(axis=0), cloud.max(axis=0)
        assert b["x_range"][0] <= lo[0] and hi[0] <= b["x_range"][1]
        assert b["y_range"][0] <= lo[1] and hi[1] <= b["y_range"][1]
        width = max(b["x_range"][1] - b["x_range"][0], b["y_range"][1] - b["y_range"][0])
        assert max(hi - lo) >= 0.5 * width  # the cloud fills the view, not a dot in it
        radius = static_column(store, f"/campaign/scatter/hop_{h.index}/settle",
                               "Points2D:radii")[0].as_py()[0]
        assert radius >= 0.005 * width  # ~1 px of a 200-px view at least
    # one small view per hop in the grid (named "hop k"), beside the per-hop tabs
    names = [v["name"] for v in blueprint_views(path).values() if v.get("class")]
    assert sum(n.startswith("hop ") and len(n) <= 6 for n in names) == len(c.nominal.hops)
    # each cloud view has its axes and a labelled scale bar; the charts of the distributions
    for h in c.nominal.hops:
        (scale,) = labels_of(store, f"/campaign/scatter/hop_{h.index}/axes/labels")
        assert re.fullmatch(r"\d+(\.\d+)? c?m", scale), scale
    assert {v["origin"] for v in views} >= {"/campaign/cdf/waypoints", "/campaign/success"}


def points2(cell):
    return np.asarray(cell.flatten().to_numpy(zero_copy_only=False), float).reshape(-1, 2)


def test_fast_strips2d_is_what_rerun_builds():
    strips = [np.array([[0.0, 1.0], [2.0, -3.5]]), np.array([[1.0, 1.0], [2.0, 2.0], [4.0, 0.5]])]
    ref = rr.components.LineStrip2DBatch(strips).as_arrow_array()
    assert adapter.strips2d(strips).equals(ref)


def test_fast_builders_give_way_to_rerun_where_they_differ():
    # on this Rerun the direct builders are used; one that builds something else is not
    assert adapter._tensor_builder is adapter._fast_tensor
    assert adapter._strips2d_builder is adapter._fast_strips2d
    fast, slow = (lambda p: pa.array([1])), (lambda p: pa.array([2]))
    assert adapter._checked(fast, slow, None) is slow
    assert adapter._checked(lambda p: 1 / 0, slow, None) is slow


def test_apart_keeps_the_pieces_of_a_path_away_from_another():
    x = np.linspace(0.0, 10.0, 101)
    Q = np.column_stack([x[::10], np.zeros(11), np.zeros(11)])  # sparse vertices, a line
    bump = np.where((x > 4.0) & (x < 6.0), 1.0, 0.02)  # 2 cm off, except 1 m off in (4, 6)
    P = np.column_stack([x, bump, np.zeros_like(x)])
    (piece,) = scene._apart(P, Q, 0.5)
    assert piece[0, 0] == pytest.approx(4.0) and piece[-1, 0] == pytest.approx(6.0)
    assert scene._apart(P, Q, 2.0) == []
    # the exact distance to the polyline, not to its vertices: (5, 0.3) is 0.3 m from it
    d = scene._distance_to_polyline(np.array([[5.0, 0.3, 0.0], [-1.0, 0.0, 0.0]]), Q)
    assert d == pytest.approx([0.3, 1.0])


def test_the_camera_distance_is_the_closest_that_keeps_the_fill(recorded):
    r, _ = recorded["mars-points-traverse"]
    position, target = camera.eye_position(r)
    P = camera.traverse_points(r)
    assert camera.view_fill(position, target, P) == pytest.approx(camera.CAMERA_FILL, rel=1e-9)
    closer = target + 0.98 * (position - target)
    assert camera.view_fill(closer, target, P) > camera.CAMERA_FILL


@pytest.mark.parametrize("stem", ["jacksboro-dem-traverse", "lunar-heightmap-traverse"])
def test_pinpoint_candidate_map_has_every_candidate_coloured_and_the_choice_named(recorded,
                                                                                  stem):
    r, path = recorded[stem]
    store = RrdReader(path).store()
    (slug,) = run_slugs(r)
    checked = 0
    for h in r.runs[0].hops:
        c = h.choice
        base = f"/candidates/{slug}/hop_{h.index}/pinpoint"
        finite = [e for e in c.search.evaluated if math.isfinite(e.error)]
        pts = static_column(store, f"{base}/map", "Points2D:positions")[0]
        cols = static_column(store, f"{base}/map", "Points2D:colors")[0].as_py()
        assert len(pts) == len(cols) == len(finite) > 0
        # green (low error) to red (high): the best candidate is the greenest point
        reds = np.array([(v >> 24) & 0xFF for v in cols])
        best = min(e.error for e in finite)
        assert reds.min() == reds[-1]  # drawn last, on top, is the least error
        if best <= 0.01:
            assert reds[-1] == 0  # 1 cm or less: pure green
        value = c.predicted_final_error_q if c.objective == "robust" else c.predicted_final_error
        g0 = math.degrees(c.gamma_f)
        assert any(m.startswith(f"chosen {g0:.1f}°") and m.endswith(f"{value:.3g} m")
                   for m in labels_of(store, f"{base}/marks"))
        checked += 1
    assert checked == len(r.runs[0].hops)
    names = [v.get("name", "") for v in blueprint_views(path).values()]
    assert any("pinpoint candidates" in n for n in names)


def test_a_summary_without_waypoints_and_kinds_still_reads_as_a_table():
    """A recording written before hops carried ``waypoint`` and ``kind`` prints its table."""
    from hopmission.planner.io.cli import format_table

    hop = {"index": 0, "variant": None, "intermediate": True, "target": [1.0, 2.0, 0.0],
           "impact_angle_cmd_deg": -60.0, "impact_angle_deg": -60.0, "miss": 0.0,
           "bounces": 1, "drift": 0.1, "final_error": 0.1, "control_effort": 1.0,
           "delta_v": 1.0, "flight_time": 1.0}
    lines = format_table({"mission": "old", "gravity": 1.0, "hops": [hop]}).splitlines()
    assert lines[0] == "mission old  g = 1 m/s²  1 hop"
    assert lines[2].split()[:3] == ["0", "-", "intermediate"]


def test_hop_colours_are_distinct_for_any_number_of_hops():
    for n in (1, 8, 10, 11, 15, 40):
        cols = {tuple(int(v) for v in common.hop_colour(i, n)) for i in range(n)}
        assert len(cols) == n, n
    # the palette's ten while it suffices
    assert np.array_equal(common.hop_colour(3, 10), common._PALETTE[3])


def test_gamma_plot_range_holds_every_flown_angle_and_target(recorded):
    for r, _ in recorded.values():
        lo, hi = layout._gamma_range(r)
        g = np.concatenate([np.degrees(h.flight.gamma) for h in r.hops])
        targets = [math.degrees(h.choice.gamma_f) for h in r.hops]
        assert lo < min(g.min(), *targets) and max(g.max(), *targets) < hi
        assert lo % 10 == 0 and hi % 10 == 0
        assert hi - lo <= np.ptp(np.r_[g, targets]) + 30.0  # fitted, not a fixed ±100°


def test_scale_bar_names_stand_beyond_their_arrows_tips(recorded):
    for _r, path in recorded.values():
        store = RrdReader(path).store()
        o = points(static_column(store, "/world/scale", "Arrows3D:origins")[0].values)
        v = points(static_column(store, "/world/scale", "Arrows3D:vectors")[0].values)
        P = points(static_column(store, "/world/scale/labels", "Points3D:positions")[0].values)
        assert np.allclose(P, o + 1.25 * v, atol=1e-3)
        L = np.linalg.norm(v[0])
        # any two names at least the arrows' length apart (they overlapped at the origin)
        d = np.linalg.norm(P[:, None] - P[None], axis=2)[np.triu_indices(3, 1)]
        assert d.min() >= L


@pytest.mark.slow
def test_campaign_distributions_and_success_curve_are_the_campaigns(campaign_recording):
    c, path = campaign_recording
    store = RrdReader(path).store()
    tol = c.mission.expect.max_final_error
    fe = c.table.data["final_error"]
    for h in c.nominal.hops:
        labels = labels_of(store, f"/campaign/cdf/hop_{h.index}/marks")
        within = 100.0 * np.mean(fe[:, h.index] <= tol)
        assert f"{within:.3g} % ≤ {common.length_label(tol)}" in labels
    # the success curve ends at the campaign's success rate, named
    labels = labels_of(store, "/campaign/success/marks")
    assert f"{100 * c.success.mean():.1f} % after {c.runs} runs" in labels
    wp = charts.waypoint_hops(c)
    assert wp and all(not c.nominal.hops[k].intermediate for k in wp)
    worst = min(wp, key=lambda k: np.mean(fe[:, k] <= tol))
    assert any(m.startswith(f"hop {worst}: ") for m in labels_of(store,
                                                                "/campaign/cdf/waypoints/marks"))


def test_error_scale_labels_its_ends(tmp_path):
    rec = rr.RecordingStream("t", recording_id="x")
    out = tmp_path / "s.rrd"
    rec.save(out)
    charts._log_error_scale(rec, "/s", 0.01, 2.5, "p95")
    rec.disconnect()
    store = RrdReader(out).store()
    assert labels_of(store, "/s/labels") == ["≤ 1 cm", "p95 (log)", "≥ 2.5 m"]
    cols = static_column(store, "/s", "LineStrips2D:colors")[0].as_py()
    reds = [(c >> 24) & 0xFF for c in cols]
    assert reds == sorted(reds) and reds[0] < 20 and reds[-1] > 235  # green to red


def test_only_a_variant_along_an_earlier_arc_is_dashed(recorded):
    """The navigation example's IMU-only arcs lie on the beacon ones (dashed); the paper's
    variants fly apart (solid)."""
    for stem, dashed in (("navigation-beacon-traverse", True), ("paper-case-1", False)):
        r, path = recorded[stem]
        store = RrdReader(path).store()
        slugs = run_slugs(r)
        for run, slug in zip(r.runs[1:], slugs[1:], strict=True):
            for h in run.hops:
                strips = static_column(store, f"/world/{slug}/hop_{h.index}/flight",
                                       "LineStrips3D:strips")[0].as_py()
                assert (len(strips) > 1) == dashed, (stem, slug, h.index)


@pytest.mark.parametrize("value, expected", [(None, atomic.OPEN_TIMEOUT), ("2.5", 2.5),
                                             ("0", atomic.OPEN_TIMEOUT),
                                             ("soon", atomic.OPEN_TIMEOUT),
                                             ("inf", atomic.OPEN_TIMEOUT)])
def test_the_open_timeout_can_be_set_by_the_environment(monkeypatch, value, expected):
    if value is None:
        monkeypatch.delenv("HOPMISSION_OPEN_TIMEOUT", raising=False)
    else:
        monkeypatch.setenv("HOPMISSION_OPEN_TIMEOUT", value)
    assert atomic.open_timeout() == expected
