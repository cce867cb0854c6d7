"""The documented range of every number in a mission file, and bounded grid files.

Each case is an input that once crashed the planner (a traceback, exit 1) and is now refused
with one line naming the field and its YAML line (the line marked ``#<``); the edges of every
range are accepted and fly. Grid files: a zip bomb is refused from the ``.npy`` header of its
member without decompressing it, non-real dtypes are refused, random bytes are "not a valid"
file; unquoted dates are text.
"""

from __future__ import annotations

import io
import math
import re
import zipfile

import numpy as np
import pytest
from numpy.lib import format as npy_format

from hopmission.planner.errors import MissionError
from hopmission.planner.io.cli import main
from hopmission.planner.mission import (
    EARTH_FRACTION_RANGE,
    EARTH_GRAVITY,
    GRAVITY_RANGE,
    MAX_COORD,
    MAX_SPEED,
    load_mission,
    parse_mission,
)
from hopmission.planner.world.terrain.loaders import MAX_GRID_ELEMENTS, load_grid

BASE = {
    "name": "name: t\n",
    "gravity": "gravity: 4.9\n",
    "terrain": "terrain: {type: flat}\n",
    "waypoints": "waypoints: [[0, 0], [20, 0]]\n",
}


def doc(extra="", **parts):
    """A valid mission with sections replaced by ``parts`` and ``extra`` appended."""
    return "".join(parts.get(k, v) for k, v in BASE.items()) + extra


def marked(text):
    (line,) = [i for i, ln in enumerate(text.splitlines(), 1) if "#<" in ln]
    return line


def refuse(text, field, fragment, base_dir=None):
    prefix = f"m.yaml:{marked(text)}: {field}: "
    with pytest.raises(MissionError, match=re.escape(prefix)) as info:
        parse_mission(text, source="m.yaml", base_dir=base_dir)
    msg = str(info.value)
    assert msg.startswith(prefix) and "\n" not in msg, msg
    assert re.search(fragment, msg), msg
    return msg


# Every one of these exited 1 (LinAlgError, OverflowError, ZeroDivisionError, NaN to integer,
# non-finite launch velocity) before the ranges existed.
ATTACKS = [
    ("gravity huge", doc(gravity="gravity: 1e308 #<\n"), "gravity", r"\[0.001, 100\], got 1e308"),
    ("gravity tiny", doc(gravity="gravity: 1e-300 #<\n"), "gravity", "got 1e-300"),
    ("gravity subnormal", doc(gravity="gravity: 1e-320 #<\n"), "gravity", "got 1e-320"),
    ("earth fraction huge", doc(gravity="gravity: {earth_fraction: 1e308} #<\n"),
     "gravity.earth_fraction", r"\[0.0001, 10\], got 1e308"),
    ("earth fraction subnormal", doc(gravity="gravity: {earth_fraction: 1e-320} #<\n"),
     "gravity.earth_fraction", "got 1e-320"),
    ("launch speed huge", doc("robot: {launch_speed: 1e300} #<\n"), "robot.launch_speed",
     r"\(0, 1000\], got 1e300"),
    ("lateral accel huge", doc("robot: {max_lateral_accel: 1e300} #<\n"),
     "robot.max_lateral_accel", r"\(0, 1000\], got 1e300"),
    ("max launch speed huge", doc("robot: {max_launch_speed: 1e300} #<\n"),
     "robot.max_launch_speed", "got 1e300"),
    ("waypoint huge", doc(waypoints="waypoints: [[0, 0], [1e300, 0]] #<\n"), "waypoints[1][0]",
     r"\[-1e\+06, 1e\+06\], got 1e300"),
    ("waypoint z huge", doc(waypoints="waypoints: [[0, 0], [20, 0, -1e300]] #<\n"),
     "waypoints[1][2]", "got -1e300"),
    ("flat z huge", doc(terrain="terrain: {type: flat, z: 1e300} #<\n"), "terrain.z",
     "got 1e300"),
    ("profile station huge",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [1e300, 0]] #<\n"),
     "terrain.stations[1][0]", "got 1e300"),
    ("profile origin huge",
     doc(terrain="terrain:\n  type: profile\n  origin: [1e300, 0] #<\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [30, 0]]\n"),
     "terrain.origin[0]", "got 1e300"),
    ("profile width huge",
     doc(terrain="terrain:\n  type: profile\n  origin: [0, 0]\n  heading_deg: 0\n"
                 "  stations: [[0, 0], [30, 0]]\n  half_width: 1e300 #<\n"),
     "terrain.half_width", r"\(0, 1e\+06\], got 1e300"),
    ("points huge",
     doc(terrain="terrain:\n  type: points\n  points:\n  - [0, 0, 0]\n  - [30, 0, 0]\n"
                 "  - [0, 1e300, 0] #<\n"),
     "terrain.points[2][1]", "got 1e300"),
    ("stop speed tiny", doc("bounce: {stop_speed: 1e-300} #<\n"), "bounce.stop_speed",
     r"\[0.001, 1000\], got 1e-300"),
    ("dispersion start huge", doc("dispersions: {start_position: 1e308} #<\n"),
     "dispersions.start_position", r"\[0, 100\], got 1e308"),
    ("dispersion speed huge", doc("dispersions: {launch_speed: 1e308} #<\n"),
     "dispersions.launch_speed", r"\[0, 100\], got 1e308"),
    ("dispersion angle huge", doc("dispersions: {launch_angle_deg: 1e308} #<\n"),
     "dispersions.launch_angle_deg", r"\[0, 30\], got 1e308"),
    ("variant gravity huge", doc("variants:\n  - {label: a, gravity: 1e308} #<\n"),
     "variants[0].gravity", "got 1e308"),
]


@pytest.mark.parametrize(("text", "field", "fragment"), [a[1:] for a in ATTACKS],
                         ids=[a[0] for a in ATTACKS])
def test_out_of_range_numbers_are_refused_with_field_and_line(text, field, fragment):
    refuse(text, field, fragment)


@pytest.mark.parametrize(("text", "field", "fragment"), [a[1:] for a in ATTACKS[:9]],
                         ids=[a[0] for a in ATTACKS[:9]])
def test_cli_exits_2_with_one_line(tmp_path, capsys, text, field, fragment):
    path = tmp_path / "m.yaml"
    path.write_text(text)
    for argv in (["validate", str(path)], ["plan", str(path), "--json", "--no-record"]):
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert out == ""
        (line,) = err.splitlines()
        assert line.startswith(f"hopmission {argv[0]}: error: {path}:{marked(text)}: {field}: ")
        assert re.search(fragment, line), line


def test_edges_of_the_ranges_are_accepted_and_fly(tmp_path, capsys):
    """Both ends of gravity, and the largest speeds and coordinates, give finite plans."""
    lo, hi = GRAVITY_RANGE
    f_lo, f_hi = EARTH_FRACTION_RANGE
    cases = [(f"gravity: {lo}\n", lo), (f"gravity: {hi}\n", hi),
             (f"gravity: {{earth_fraction: {f_lo}}}\n", f_lo * EARTH_GRAVITY),
             (f"gravity: {{earth_fraction: {f_hi}}}\n", f_hi * EARTH_GRAVITY)]
    for g, expected in cases:
        assert parse_mission(doc(gravity=g)).gravity == expected
        path = tmp_path / "g.yaml"
        path.write_text(doc(gravity=g))
        assert main(["plan", str(path), "--json", "--no-record"]) == 0, capsys.readouterr().err
        capsys.readouterr()
    m = parse_mission(doc(f"robot: {{launch_speed: {MAX_SPEED}, max_lateral_accel: 1000}}\n",
                          waypoints=f"waypoints: [[{-MAX_COORD}, 0], [{MAX_COORD}, 0]]\n",
                          terrain=f"terrain: {{type: flat, z: {MAX_COORD}}}\n"))
    assert m.robot.launch_speed == MAX_SPEED and m.waypoints[1].position[2] == MAX_COORD
    path = tmp_path / "far.yaml"
    path.write_text(doc(waypoints=f"waypoints: [[{-MAX_COORD}, 0], [{MAX_COORD}, 0]]\n"))
    assert main(["plan", str(path), "--json", "--no-record"]) == 0
    capsys.readouterr()


def test_just_outside_the_edges_is_refused():
    lo, hi = GRAVITY_RANGE
    refuse(doc(gravity=f"gravity: {lo * 0.999} #<\n"), "gravity", "0.001, 100")
    refuse(doc(gravity=f"gravity: {hi * 1.001} #<\n"), "gravity", "0.001, 100")
    refuse(doc(waypoints=f"waypoints: [[0, 0], [{MAX_COORD * 1.001}, 0]] #<\n"),
           "waypoints[1][0]", "1e\\+06")
    refuse(doc(f"robot: {{launch_speed: {MAX_SPEED * 1.001}}} #<\n"), "robot.launch_speed",
           "1000")


# ---- heightmaps ----------------------------------------------------------------------------

def heightmap(file, extra=""):
    return doc(terrain=f"terrain:\n  type: heightmap\n  file: {file}\n{extra}",
               waypoints="waypoints: [[0.5, 0.5], [2.5, 1.5]]\n")


@pytest.fixture
def site(tmp_path):
    np.save(tmp_path / "z.npy", np.add.outer(np.arange(4.0), np.arange(5.0)))
    return tmp_path


@pytest.mark.parametrize(("extra", "field", "fragment"), [
    ("  cell_size: 1e308 #<\n", "terrain.cell_size", r"\[0.001, 10000\], got 1e308"),
    ("  cell_size: [1, 1e-9] #<\n", "terrain.cell_size[1]", "got 1e-9"),
    ("  z_scale: 1e308 #<\n", "terrain.z_scale", r"\[1e-06, 1000\], got 1e308"),
    ("  z_scale: 1e-300 #<\n", "terrain.z_scale", "got 1e-300"),
    ("  origin: [0, -1e300] #<\n", "terrain.origin[1]", "got -1e300"),
])
def test_heightmap_numbers_in_range(site, extra, field, fragment):
    refuse(heightmap("z.npy", extra), field, fragment, base_dir=site)


def test_heightmap_heights_times_scale_are_bounded(site):
    np.save(site / "tall.npy", np.full((3, 4), 2e6))
    refuse(heightmap("tall.npy #<"), "terrain.file", r"reach 2e\+06 m; .*±1e\+06", base_dir=site)
    np.save(site / "ok.npy", np.full((3, 4), 2e6))
    m = parse_mission(heightmap("ok.npy", "  z_scale: 0.5\n"), base_dir=site)
    assert m.waypoints[0].position[2] == 1e6
    refuse(heightmap("ok.npy", "  z_scale: 1000 #<\n"), "terrain.z_scale", "reach 2e\\+09",
           base_dir=site)


def npz_with_header(path, shape, dtype="<f8", payload=b"", name="z"):
    """An .npz whose member has an .npy header for ``shape`` and ``payload`` as its data."""
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(f"{name}.npy", buf.getvalue() + payload)


def test_zip_bomb_is_refused_from_the_header(site):
    """10 000 x 10 000 bytes of zeros (100 MB) compress to ~100 kB: refused unexpanded."""
    with zipfile.ZipFile(site / "bomb.npz", "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open("z.npy", "w", force_zip64=True) as member:
            npy_format.write_array_header_1_0(
                member, {"descr": "|u1", "fortran_order": False, "shape": (10000, 10000)})
            chunk = bytes(1 << 20)
            for _ in range(100):
                member.write(chunk)
    assert (site / "bomb.npz").stat().st_size < 1 << 20
    msg = refuse(heightmap("bomb.npz #<"), "terrain.file",
                 r"10000 x 10000 = 100000000 values, more than the limit of 4194304",
                 base_dir=site)
    assert "array 'z'" in msg
    # The header alone decides: a member whose data is missing gets the same refusal.
    npz_with_header(site / "empty.npz", (3000, 3000))
    refuse(heightmap("empty.npz #<"), "terrain.file", "9000000 values", base_dir=site)
    # ... while a member within the limit whose data is missing cannot be read.
    npz_with_header(site / "short.npz", (30, 30), payload=b"\0" * 80)
    refuse(heightmap("short.npz #<"), "terrain.file", "cannot read", base_dir=site)


def test_grid_limit_boundary(site):
    side = int(math.isqrt(MAX_GRID_ELEMENTS))
    np.save(site / "edge.npy", np.zeros((2, MAX_GRID_ELEMENTS // 2), dtype=np.int8))
    assert load_grid(site / "edge.npy").shape == (2, MAX_GRID_ELEMENTS // 2)
    np.save(site / "over.npy", np.zeros((side + 1, side), dtype=np.int8))
    with pytest.raises(MissionError, match=r"^terrain\.file: .* more than the limit"):
        load_grid(site / "over.npy")


@pytest.mark.parametrize("dtype", [np.complex128, np.bool_, "datetime64[s]", "timedelta64[s]",
                                   "U3", "S2", [("a", "<f8")]])
def test_non_real_dtypes_are_refused(site, dtype):
    np.save(site / "x.npy", np.zeros((3, 3), dtype=dtype))
    np.savez_compressed(site / "x.npz", h=np.zeros((3, 3), dtype=dtype))
    for f in ("x.npy", "x.npz"):
        refuse(heightmap(f"{f} #<"), "terrain.file", r"dtype .*must hold real numbers",
               base_dir=site)


def test_object_arrays_are_refused_without_unpickling(site):
    np.save(site / "o.npy", np.array([[1, 2], [3, 4]], dtype=object), allow_pickle=True)
    refuse(heightmap("o.npy #<"), "terrain.file", "dtype object", base_dir=site)


@pytest.mark.parametrize("dtype", [np.int16, np.uint8, np.float32, np.float16, ">f8"])
def test_real_dtypes_load_as_numpy_reads_them(site, dtype):
    z = (np.arange(12).reshape(3, 4) * 3).astype(dtype)
    np.save(site / "r.npy", z)
    np.savez_compressed(site / "r.npz", other=z * 0, h=z)
    np.save(site / "f.npy", np.asfortranarray(z))
    for f, key in (("r.npy", None), ("r.npz", "h"), ("f.npy", None)):
        got = load_grid(site / f, key=key)
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, np.asarray(z, dtype=float))
    np.testing.assert_array_equal(load_grid(site / "r.npz"), np.zeros((3, 4)))


def test_random_bytes_are_not_valid_files(site):
    rng = np.random.default_rng(3)
    (site / "r.npz").write_bytes(rng.bytes(4000))
    (site / "r.npy").write_bytes(rng.bytes(4000))
    refuse(heightmap("r.npz #<"), "terrain.file", r"not a valid \.npz file", base_dir=site)
    refuse(heightmap("r.npy #<"), "terrain.file", r"not a valid \.npy file", base_dir=site)
    msg = refuse(heightmap("r.npz #<"), "terrain.file", "npz", base_dir=site)
    assert "pickle" not in msg


def test_csv_grids_ragged_and_empty(site):
    (site / "ragged.csv").write_text("1,2,3\n4,5\n")
    refuse(heightmap("ragged.csv #<"), "terrain.file", "not a grid of numbers", base_dir=site)
    (site / "empty.csv").write_text("# nothing\n")
    refuse(heightmap("empty.csv #<"), "terrain.file", "at least 2 x 2", base_dir=site)


# ---- dates and other YAML 1.1 words --------------------------------------------------------

@pytest.mark.parametrize("word", ["2024-05-01", "2024-05-01 10:30:00",
                                  "2001-12-14t21:59:43.10-05:00", "=", "<<"])
def test_unquoted_dates_are_text(tmp_path, word):
    m = parse_mission(doc(f"description: {word}\n"))
    assert m.description == word
    refuse(doc(gravity=f"gravity: {word} #<\n"), "gravity", f"a number in .*got '{word}'")
    path = tmp_path / "d.yaml"
    path.write_text(doc(f"description: {word}\n"))
    assert load_mission(path).description == word
    assert main(["validate", str(path)]) == 0


def test_explicit_timestamp_tag_names_the_field():
    refuse(doc("description: !!timestamp 2024-05-01 #<\n"), "description",
           "unsupported YAML tag '!!timestamp'")
