"""Heightmaps from GDAL rasters: geotransforms, windows, no-data, map coordinates, units."""

from __future__ import annotations

import builtins
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio", reason="rasterio (extra geo) reads GDAL rasters")
from rasterio.transform import Affine  # noqa: E402

from hopmission.planner.errors import InfeasibleHop, MissionError, TerrainExit  # noqa: E402
from hopmission.planner.execute.run import run_mission  # noqa: E402
from hopmission.planner.mission import parse_mission  # noqa: E402
from hopmission.planner.world.bounce import settle  # noqa: E402

CRS = "EPSG:32616"
E0, N0 = 500000.0, 4000000.0
NY, NX = 50, 70
DX, DY = 2.0, 1.5
HEAD = """hopmission: 1
name: raster-test
gravity: 1.62
planner: {impact_angle_deg: -60, routing: off}
"""


def heights(ny=NY, nx=NX, seed=4):
    """A smooth random grid, rows along +y (m)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:ny, 0:nx]
    return (0.02 * xx + 0.01 * yy + 0.3 * np.sin(xx / 4.0 + rng.uniform())
            + 0.2 * np.cos(yy / 5.0 + rng.uniform()))


def write(path, z_up, transform, crs=CRS, nodata=None, dtype="float64", units=None, **kw):
    """Write ``z_up`` (rows along +y of the local frame) as a one-band raster: the raster's rows
    run against +y when the transform is north-up (det < 0), with it otherwise."""
    t = transform
    flip = t.a * t.e - t.b * t.d < 0
    data = z_up[::-1] if flip else z_up
    with rasterio.open(path, "w", driver="GTiff", width=z_up.shape[1], height=z_up.shape[0],
                       count=1, dtype=dtype, crs=crs, transform=t, nodata=nodata, **kw) as f:
        f.write(data.astype(dtype), 1)
        if units is not None:
            f.set_band_unit(1, units)
    return path


def north_up(e0=E0, n0=N0, dx=DX, dy=DY, ny=NY):
    """Pixel corners: the north-west corner at (e0, n0 + ny dy)."""
    return Affine(dx, 0.0, e0, 0.0, -dy, n0 + ny * dy)


def mission(tmp_path, terrain, waypoints="[[20, 20], [50, 35]]", extra=""):
    return parse_mission(HEAD + f"terrain: {terrain}\nwaypoints: {waypoints}\n" + extra,
                         source=str(tmp_path / "m.yaml"), base_dir=tmp_path)


def npy_mission(tmp_path, z_up, origin=(0, 0), extra_terrain="", **kw):
    np.save(tmp_path / "z.npy", z_up)
    return mission(tmp_path, f"{{type: heightmap, file: z.npy, cell_size: [{DX}, {DY}], "
                             f"origin: [{origin[0]}, {origin[1]}]{extra_terrain}}}", **kw)


def hop_of(m):
    return run_mission(m).runs[0].hops[0]


def assert_same_hop(a, b, tol=1e-9):
    np.testing.assert_allclose(a.figures["landing"], b.figures["landing"], rtol=0, atol=tol)
    np.testing.assert_allclose(a.settle, b.settle, rtol=0, atol=tol)
    np.testing.assert_allclose(a.bounces.impacts, b.bounces.impacts, rtol=0, atol=tol)
    assert a.figures["bounces"] == b.figures["bounces"] >= 2


# ----------------------------------------------------------------------------- geotransforms


def test_north_up_geotiff_is_the_npy_grid_heights_slopes_and_hop(tmp_path):
    z = heights()
    write(tmp_path / "z.tif", z, north_up())
    a = npy_mission(tmp_path, z)
    b = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, window: full}")
    assert a.terrain.bounds == b.terrain.bounds == (0.0, (NX - 1) * DX, 0.0, (NY - 1) * DY)
    np.testing.assert_allclose(b.terrain.vertices, a.terrain.vertices, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.terrain.slopes, a.terrain.slopes, rtol=0, atol=1e-12)
    xy = np.random.default_rng(0).uniform([0, 0], [130, 70], (200, 2))
    np.testing.assert_allclose(b.terrain.height(xy[:, 0], xy[:, 1]),
                               a.terrain.height(xy[:, 0], xy[:, 1]), rtol=0, atol=1e-9)
    assert_same_hop(hop_of(b), hop_of(a))


def test_map_coordinates_give_the_same_hop_and_the_summary_says_where_in_the_map(tmp_path):
    z = heights()
    write(tmp_path / "z.tif", z, north_up())
    a = npy_mission(tmp_path, z)
    # grid point [0, 0] is the centre of the south-west pixel: (E0 + DX/2, N0 + DY/2)
    e, n = E0 + DX / 2, N0 + DY / 2
    b = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: map}",
                waypoints=f"[[{e + 20}, {n + 20}], [{e + 50}, {n + 35}]]")
    np.testing.assert_allclose(b.waypoints[1].position, a.waypoints[1].position, atol=1e-9)
    hb = hop_of(b)
    assert_same_hop(hb, hop_of(a))
    s = json.loads(json.dumps(run_mission(b).summary()))
    assert s["map"]["crs"] == CRS and s["map"]["coordinates"] == "map"
    hop = s["hops"][0]
    assert hop["map"]["target"][:2] == pytest.approx([e + 50, n + 35], abs=1e-9)
    assert hop["map"]["settle"] == pytest.approx(
        [e + hop["settle"][0], n + hop["settle"][1], hop["settle"][2]], abs=1e-9)
    assert "map" not in json.loads(json.dumps(run_mission(npy_mission(tmp_path, z)).summary()))


@pytest.mark.parametrize("angle_deg", [30.0, -115.0])
def test_rotated_geotransform_is_the_grid_in_its_own_frame(tmp_path, angle_deg):
    """Columns along (cos θ, sin θ), rows (north-up style, det < 0): local x along the columns,
    y at +90° from it; the same grid as the .npy, in local and in map coordinates."""
    z = heights()
    th = math.radians(angle_deg)
    c, s = math.cos(th), math.sin(th)
    # pixel-corner origin of raster row 0, column 0 (the local frame's north-west corner)
    t = Affine(DX * c, DY * s, E0, DX * s, -DY * c, N0)
    write(tmp_path / "r.tif", z, t)
    a = npy_mission(tmp_path, z)
    b = mission(tmp_path, "{type: heightmap, file: r.tif, coordinates: local, window: full}")
    np.testing.assert_allclose(b.terrain.vertices, a.terrain.vertices, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.terrain.slopes, a.terrain.slopes, rtol=0, atol=1e-12)
    assert_same_hop(hop_of(b), hop_of(a))
    frame = b.terrain_spec["map"]
    assert frame.x_axis == pytest.approx((c, s), abs=1e-15)
    assert frame.y_axis == pytest.approx((-s, c), abs=1e-15)
    # the map point of local (20, 20) and (50, 35), as waypoints in map coordinates
    wp = [frame.to_map(20.0, 20.0), frame.to_map(50.0, 35.0)]
    # grid point [0, 0] is the centre of the last raster row's first pixel
    p0 = t @ (0.5, NY - 0.5)
    assert frame.p0 == pytest.approx(p0, abs=1e-9)
    cm = mission(tmp_path, "{type: heightmap, file: r.tif, coordinates: map, window: full}",
                 waypoints=f"[[{wp[0][0]!r}, {wp[0][1]!r}], [{wp[1][0]!r}, {wp[1][1]!r}]]")
    np.testing.assert_allclose(cm.waypoints[1].position, a.waypoints[1].position, atol=1e-9)
    assert_same_hop(hop_of(cm), hop_of(a))


def test_south_up_geotransform_keeps_the_rows_in_order(tmp_path):
    z = heights()
    write(tmp_path / "s.tif", z, Affine(DX, 0.0, E0, 0.0, DY, N0))  # row 0 is the south edge
    a = npy_mission(tmp_path, z)
    b = mission(tmp_path, "{type: heightmap, file: s.tif, coordinates: local, window: full}")
    assert b.terrain_spec["map"].y_axis == (0.0, 1.0)
    np.testing.assert_allclose(b.terrain.vertices, a.terrain.vertices, rtol=0, atol=1e-9)
    assert_same_hop(hop_of(b), hop_of(a))


def test_origin_z_scale_offset_and_the_files_vertical_unit(tmp_path):
    z = heights()
    write(tmp_path / "ft.tif", z / 0.3048, north_up(), units="ft")
    a = npy_mission(tmp_path, z, origin=(10, -5), extra_terrain=", z_scale: 2, offset: 3.5")
    b = mission(tmp_path, "{type: heightmap, file: ft.tif, coordinates: local, window: full, "
                          "origin: [10, -5], z_scale: 2, offset: 3.5}",
                waypoints="[[30, 15], [60, 30]]")
    assert a.terrain.z_range[0] == pytest.approx(2 * z.min() + 3.5, abs=1e-12)
    np.testing.assert_allclose(b.terrain.vertices, a.terrain.vertices, rtol=0, atol=1e-9)
    assert b.terrain_spec["vertical_units"] == "ft" and b.terrain_spec["offset"] == 3.5


def test_band_scale_and_offset_of_the_file_are_applied(tmp_path):
    z = heights()
    path = write(tmp_path / "i16.tif", np.round((z + 10.0) / 0.01), north_up(), dtype="int16")
    with rasterio.open(path, "r+") as f:
        f.scales = (0.01,)
        f.offsets = (-10.0,)
    b = mission(tmp_path, "{type: heightmap, file: i16.tif, coordinates: local, window: full}")
    np.testing.assert_allclose(b.terrain.vertices[:, 2], z.ravel(), rtol=0, atol=0.005 + 1e-9)


# ----------------------------------------------------------------------------- windows


def test_window_reads_only_the_area_asked_for_and_keeps_the_grid(tmp_path):
    z = heights()
    write(tmp_path / "z.tif", z, north_up(), tiled=True, blockxsize=16, blockysize=16)
    full = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, window: full}")
    w = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, "
                          "window: [15, 10, 70, 45]}")
    # grid points 7..35 in x (2 m cells: 14..70 m), 6..30 in y (1.5 m: 9..45 m)
    assert w.terrain_spec["window_grid"] == [7, 35, 6, 30]
    assert w.terrain.bounds == (14.0, 70.0, 9.0, 45.0)
    np.testing.assert_allclose(w.terrain.vertices[:, 2], z[6:31, 7:36].ravel(), atol=0)
    assert_same_hop(hop_of(w), hop_of(full))
    # the default window: the waypoints' box widened by max(100 m, 16 cells), clipped
    d = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local}")
    assert d.terrain_spec["window_margin"] == 100.0
    m = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, "
                          "window: {margin: 5}}")
    assert m.terrain_spec["window_grid"] == [7, 28, 10, 27]  # x 15..55 m, y 15..40 m


def test_the_grid_point_limit_applies_to_the_window(tmp_path):
    big = np.zeros((2100, 2100), dtype=np.float32)
    write(tmp_path / "big.tif", big, north_up(dx=1.0, dy=1.0, ny=2100), dtype="float32",
          tiled=True, compress="deflate")
    ok = mission(tmp_path, "{type: heightmap, file: big.tif, coordinates: local}")
    assert ok.terrain.bounds == (0.0, 150.0, 0.0, 135.0)  # 20..50 ± 100 m, clipped at 0
    with pytest.raises(MissionError, match=r"^.*m\.yaml:\d+: terrain\.window: the window covers "
                                           r"2100 x 2100 = 4410000 grid points of big\.tif, "
                                           r"more than the limit"):
        mission(tmp_path, "{type: heightmap, file: big.tif, coordinates: local,\n"
                          "  window: full}")


@pytest.mark.parametrize("step", [2, 3])
@pytest.mark.parametrize("south_up", [False, True])
def test_decimate_reads_one_grid_point_in_n_and_says_so(tmp_path, step, south_up):
    z = heights(ny=90, nx=110)
    t = Affine(DX, 0.0, E0, 0.0, DY, N0) if south_up else north_up(ny=90)
    write(tmp_path / "z.tif", z, t, tiled=True, blockxsize=16, blockysize=16)
    text = ("{type: heightmap, file: z.tif, coordinates: local, window: [11, 9, 201, 120], "
            f"decimate: {step}}}")
    m = mission(tmp_path, text, waypoints="[[60, 40], [120, 80]]")
    i0, i1, j0, j1 = m.terrain_spec["window_grid"]
    assert (i1 - i0) % step == 0 and (j1 - j0) % step == 0
    assert 5 <= i0 < 5 + step and 6 <= j0 < 6 + step and i1 <= 101 and j1 <= 80
    sub = z[j0:j1 + 1:step, i0:i1 + 1:step]
    np.testing.assert_array_equal(m.terrain.vertices[:, 2], sub.ravel())
    np.testing.assert_allclose(m.terrain.vertices[0, :2], [i0 * DX, j0 * DY], atol=1e-12)
    assert m.terrain_spec["cell_size"] == [step * DX, step * DY]
    # the same grid as the .npy of those points, with the decimated cell size
    np.save(tmp_path / "sub.npy", sub)
    a = mission(tmp_path, f"{{type: heightmap, file: sub.npy, cell_size: [{step * DX}, "
                          f"{step * DY}], origin: [{i0 * DX}, {j0 * DY}]}}",
                waypoints="[[60, 40], [120, 80]]")
    np.testing.assert_allclose(m.terrain.slopes, a.terrain.slopes, rtol=0, atol=1e-12)
    assert json.loads(json.dumps(run_mission(m).summary()))["map"]["decimate"] == step
    (tmp_path / "d.yaml").write_text(HEAD + f"terrain: {text}\nwaypoints: [[60, 40], [120, 80]]\n")
    r = subprocess.run([sys.executable, "-m", "hopmission", "validate", "d.yaml"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith(
        f"; read {(j1 - j0) // step + 1} x {(i1 - i0) // step + 1} grid points of z.tif "
        f"({CRS}), one in {step} along each axis (decimate: {step})")


# ----------------------------------------------------------------------------- no-data


def write_plane(tmp_path, hole=None):
    """``p.tif``: a gently rising 120 x 60 m plane, 1 m cells, no-data on the 5 x 5 points
    around ``hole`` (a grid point ``(i, j)``)."""
    ny, nx = 60, 120
    yy, xx = np.mgrid[0:ny, 0:nx]
    z = 0.02 * xx + 0.01 * yy + 0.05 * np.sin(xx / 3.0)
    if hole is not None:
        i, j = hole
        z[j - 2:j + 3, i - 2:i + 3] = -9999.0
    write(tmp_path / "p.tif", z, Affine(1.0, 0, E0, 0, -1.0, N0 + ny), nodata=-9999.0)


def plane_with_hole(tmp_path, hole=None):
    write_plane(tmp_path, hole)
    return mission(tmp_path, "{type: heightmap, file: p.tif, coordinates: local, window: full}",
                   waypoints="[[20, 30], [50, 30]]")


def test_a_no_data_hole_under_a_bounce_ends_the_run_as_leaving_the_map(tmp_path):
    whole = plane_with_hole(tmp_path)
    hop = hop_of(whole)
    first = hop.bounces.impacts[1]  # where the first bounce comes down on the whole map
    assert 55.0 < first[0] < 62.0
    i, j = int(first[0]), int(round(first[1]))
    holed = plane_with_hole(tmp_path, (i, j))
    t = holed.terrain
    assert not t.contains(first[0], first[1]) and math.isnan(float(t.height(*first[:2])))
    assert math.isnan(t.ground()(float(first[0]), float(first[1])))
    # the same landing's chain leaves the map where its track first lies over a no-data cell
    # below the map's highest point: cells with a no-data corner start at x = i - 3, and the
    # first bounce comes down through the highest point's level at x_top
    (x0, _, z0), (vx, _, vz) = hop.bounces.impacts[0], hop.bounces.v_out[0]
    top = t.z_range[1] + 1e-6 * (1.0 + abs(t.z_range[1]))
    t_dn = (vz + math.sqrt(vz * vz + 2 * 1.62 * (z0 - top))) / 1.62
    x_exit = max(i - 3.0, x0 + vx * t_dn)
    assert x_exit > i - 3.0 + 1.0  # (this bounce passes over the hole's edge above the top)
    with pytest.raises(TerrainExit, match=r"^hop 0: bounce 1 leaves the terrain at x=") as info:
        settle(t, hop.figures["landing"], hop.figures["landing_velocity"], 1.62,
               whole.bounce, label="hop 0")
    assert float(str(info.value).split("x=")[1].split(",")[0]) == pytest.approx(x_exit,
                                                                                abs=1e-3)
    # the planner predicts it and refuses the hop, as it does a chain leaving the edge
    with pytest.raises(InfeasibleHop, match=r"waypoints\[1\]: hop 0 cannot be flown directly:"
                                            r".*the bounces leave the terrain"):
        run_mission(holed)


def test_a_waypoint_on_no_data_is_refused_with_its_line(tmp_path):
    write_plane(tmp_path, (50, 30))
    text = (HEAD + "terrain: {type: heightmap, file: p.tif, coordinates: local, window: full}\n"
            "waypoints:\n  - [20, 30]\n  - [50, 30]\n")
    with pytest.raises(MissionError, match=r"^m\.yaml:8: waypoints\[1\]: \(x, y\) = \(50, 30\) "
                                           r"is on a no-data cell of the map"):
        parse_mission(text, source="m.yaml", base_dir=tmp_path)
    (tmp_path / "m.yaml").write_text(text)
    r = subprocess.run([sys.executable, "-m", "hopmission", "validate", "m.yaml"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "m.yaml:8: waypoints[1]:" in lines[0] and "no-data" in lines[0]


# ----------------------------------------------------------------------------- refusals


def test_a_geographic_crs_is_refused_with_one_line(tmp_path):
    write(tmp_path / "geo.tif", heights(), Affine(1e-4, 0, -84.3, 0, -1e-4, 36.5),
          crs="EPSG:4326")
    with pytest.raises(MissionError, match=r"^.*m\.yaml:6: terrain\.file: .*geo\.tif is in a "
                                           r"geographic CRS \(EPSG:4326, degrees\); reproject "
                                           r"it to a projected CRS in metres"):
        mission(tmp_path, "\n  {type: heightmap, file: geo.tif, coordinates: local}")


def test_without_rasterio_a_raster_file_says_what_to_install(tmp_path, monkeypatch):
    write(tmp_path / "z.tif", heights(), north_up())
    real = builtins.__import__

    def no_rasterio(name, *args, **kwargs):
        if name == "rasterio" or name.startswith("rasterio."):
            raise ImportError("No module named 'rasterio'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rasterio)
    with pytest.raises(MissionError) as info:
        mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local}")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "m.yaml") + ":5: terrain.file: ")
    assert msg.endswith("reading a GDAL raster needs rasterio (the extra hopmission[geo]): "
                        "pip install rasterio")


@pytest.mark.parametrize(("terrain", "match"), [
    ("{type: heightmap, file: z.tif}", r":5: terrain\.coordinates: is required with a raster"),
    ("{type: heightmap, file: z.tif, coordinates: local, cell_size: 2}",
     r":5: terrain\.cell_size: not for a raster file"),
    ("{type: heightmap, file: z.npy, window: full}", r":5: terrain\.window: only for a raster"),
    ("{type: heightmap, file: z.npy, coordinates: map}", r":5: terrain\.coordinates: map needs"),
    ("{type: heightmap, file: z.tif, coordinates: local, window: [0, 0, 5]}",
     r":5: terrain\.window: must be \[x_min, y_min, x_max, y_max\]"),
    ("{type: heightmap, file: z.tif, coordinates: map, window: [0, 0, 5, 5]}",
     r":5: terrain\.window: the window misses the raster z\.tif \(its grid points span E in "
     r"\[500001\.00, 500139\.00\]"),
])
def test_bad_raster_keys_get_one_line(tmp_path, terrain, match):
    z = heights()
    np.save(tmp_path / "z.npy", z)
    write(tmp_path / "z.tif", z, north_up())
    with pytest.raises(MissionError, match=match):
        mission(tmp_path, terrain)


# ----------------------------------------------------------------------------- restitution


def test_restitution_raster_on_the_same_grid_is_averaged_per_patch(tmp_path):
    z = heights()
    mu = np.random.default_rng(5).uniform(0.3, 0.9, z.shape)
    write(tmp_path / "z.tif", z, north_up())
    write(tmp_path / "mu.tif", mu, north_up())
    np.save(tmp_path / "mu.npy", mu)
    a = npy_mission(tmp_path, z, extra_terrain=", restitution: mu.npy")
    b = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, window: full, "
                          "restitution: mu.tif}")
    np.testing.assert_allclose(b.terrain.restitution, a.terrain.restitution, rtol=0, atol=1e-15)
    # patch 0: the south-east triangle of cell (0, 0), the mean of its three corners
    assert b.terrain.restitution[0] == pytest.approx((mu[0, 0] + mu[0, 1] + mu[1, 1]) / 3)
    # a window reads the same part of the restitution raster
    w = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, "
                          "window: [15, 10, 70, 45], restitution: mu.tif}")
    k = w.terrain.patch_at(40.0, 30.0)
    assert w.terrain.restitution[k] == pytest.approx(float(b.terrain.restitution_at(40.0, 30.0)))


def test_restitution_raster_on_another_grid_is_resampled_bilinearly(tmp_path):
    z = heights()
    write(tmp_path / "z.tif", z, north_up())
    # a coarser grid (4 m x 3 m cells) over the same area, μ linear in E and N
    ny, nx = NY // 2 + 2, NX // 2 + 2
    jj, ii = np.mgrid[0:ny, 0:nx]
    ce = E0 - 1.0 + 4.0 * (ii + 0.5)
    cn = N0 - 1.5 + 3.0 * (jj + 0.5)
    mu = 0.3 + 0.002 * (ce - E0) + 0.003 * (cn - N0)
    write(tmp_path / "mu.tif", mu, Affine(4.0, 0, E0 - 1.0, 0, -3.0, N0 - 1.5 + 3.0 * ny))
    b = mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, window: full, "
                          "restitution: mu.tif}")
    # inside, bilinear resampling of a linear field is exact: μ at local (x, y), i.e. at
    # E = E0 + 1 + x, N = N0 + 0.75 + y, and a patch's μ is the mean of its corners
    x, y = 61.0, 40.5  # a grid point (2 m x 1.5 m cells)
    k = int(b.terrain.patch_at(x + 0.5, y + 0.25))
    tri = b.terrain.vertices[b.terrain.triangles[k]]
    expect = np.mean(0.3 + 0.002 * (1.0 + tri[:, 0]) + 0.003 * (0.75 + tri[:, 1]))
    assert b.terrain.restitution[k] == pytest.approx(expect, abs=1e-6)
    assert 0.3 < b.terrain.restitution.min() and b.terrain.restitution.max() < 0.8


def test_a_numpy_restitution_grid_with_a_raster_heightmap_is_refused(tmp_path):
    z = heights()
    write(tmp_path / "z.tif", z, north_up())
    np.save(tmp_path / "mu.npy", np.full(z.shape, 0.5))
    with pytest.raises(MissionError, match=r":5: terrain\.restitution: mu\.npy is a numpy grid; "
                                           r"with a raster heightmap the restitution map is a "
                                           r"raster too"):
        mission(tmp_path, "{type: heightmap, file: z.tif, coordinates: local, "
                          "restitution: mu.npy}")


def test_the_recordings_legend_gives_every_waypoint_in_map_coordinates(planned):
    from hopmission.planner.io.record.legend import waypoint_entries as _waypoint_entries

    r = planned(Path(__file__).resolve().parents[2] / "missions" / "examples"
                / "jacksboro-geotiff-traverse.yaml")
    entries = _waypoint_entries(r)
    assert entries[0] == "W0: lander  748000 E  4052000 N  (EPSG:32616)"
    assert entries[2] == "W2: valley floor  748700 E  4052200 N"
    assert len(entries) == len(r.mission.waypoints)  # the unnamed ones too
