"""Terrain: construction, queries, exact ballistic contact, input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from hopmission.planner.errors import MissionError
from hopmission.planner.world.terrain import (
    KINDS,
    REASONS,
    Contact,
    FlatTerrain,
    GridTerrain,
    HeightCoding,
    PointsTerrain,
    ProfileTerrain,
    Terrain,
)

G = 4.9


# ----------------------------------------------------------------------------- builders


def random_heightmap(seed, nx=None, ny=None):
    rng = np.random.default_rng(seed)
    nx = nx or int(rng.integers(2, 8))
    ny = ny or int(rng.integers(2, 8))
    dx, dy = rng.uniform(0.5, 2.0, 2)
    z = rng.normal(0.0, 1.0, (ny, nx))
    mu = rng.uniform(0.2, 1.0, (ny, nx))
    return Terrain.heightmap(z, cell_size=(dx, dy), origin=tuple(rng.uniform(-5, 5, 2)),
                             restitution=mu)


def random_points(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 40))
    xy = rng.uniform(-10, 10, (n, 2))
    z = rng.normal(0.0, 1.5, n)
    return Terrain.points(np.c_[xy, z], restitution=rng.uniform(0.3, 1.0, n))


def random_profile(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    s = np.cumsum(rng.uniform(0.3, 4.0, n)) - 5.0
    z = rng.normal(0.0, 2.0, n)
    return Terrain.profile(tuple(rng.uniform(-3, 3, 2)), np.c_[s, z],
                           half_width=float(rng.uniform(1.0, 6.0)),
                           heading=float(rng.uniform(-math.pi, math.pi)),
                           restitution=rng.uniform(0.3, 1.0, n - 1))


BUILDERS = {"heightmap": random_heightmap, "points": random_points, "profile": random_profile}


def sample_xy(terrain, rng, n):
    x0, x1, y0, y1 = terrain.bounds
    pad = 0.2 * max(x1 - x0, y1 - y0)
    return rng.uniform(x0 - pad, x1 + pad, n), rng.uniform(y0 - pad, y1 + pad, n)


def sampled_contact(terrain, r0, v0, g, n=20001):
    """Brute force: sample the arc finely, then bisect the first sign change of z - height.

    Returns ``(t, kind)``: kind "hit" (t = contact time), "exit" (left the terrain first),
    or "none".
    """
    zmin = terrain.z_range[0]
    c = r0[2] - (zmin - 1.0)
    t_end = (v0[2] + math.sqrt(v0[2] ** 2 + 2 * g * c)) / g
    t = np.linspace(0.0, t_end, n)
    x = r0[0] + v0[0] * t
    y = r0[1] + v0[1] * t
    z = r0[2] + v0[2] * t - 0.5 * g * t * t
    f = z - terrain.height(x, y)
    outside = np.isnan(f)
    below = f < 0
    first_below = int(np.argmax(below)) if below.any() else n
    first_out = int(np.argmax(outside)) if outside.any() else n
    if first_out < first_below:
        return t[first_out], "exit"
    if first_below == n:
        return None, "none"
    ground = terrain.ground()
    a, b = t[first_below - 1], t[first_below]

    def fz(tt):
        return (r0[2] + v0[2] * tt - 0.5 * g * tt * tt) - ground(r0[0] + v0[0] * tt,
                                                                 r0[1] + v0[1] * tt)

    for _ in range(200):
        m = 0.5 * (a + b)
        if m in (a, b):
            break
        if fz(m) >= 0:
            a = m
        else:
            b = m
    return 0.5 * (a + b), "hit"


def on_surface(terrain, p):
    return abs(p[2] - float(terrain.height(p[0], p[1])))


# ----------------------------------------------------------------------------- construction


def test_flat_is_one_unbounded_patch():
    t = Terrain.flat(z=2.5, restitution=0.7)
    assert t.kind == "flat" and t.n_patches == 1
    assert t.bounds == (-math.inf, math.inf, -math.inf, math.inf)
    assert t.z_range == (2.5, 2.5)
    np.testing.assert_array_equal(t.normals, [[0.0, 0.0, 1.0]])
    x = np.array([-1e7, 0.0, 3e6])
    assert t.contains(x, 5e6).all()
    np.testing.assert_array_equal(t.height(x, 5e6), 2.5)
    np.testing.assert_array_equal(t.patch_at(x, 0.0), 0)
    assert float(t.restitution_at(1e9, -1e9)) == 0.7
    v, tri, pid = t.mesh((0, 10, 0, 5))
    assert tri.shape == (2, 3) and (pid == 0).all() and v[:, 0].max() == 10


def test_heightmap_layout_diagonal_and_values():
    z = np.array([[0.0, 1.0, 2.0], [3.0, 5.0, 4.0]])  # rows along +y, columns along +x
    t = Terrain.heightmap(z, cell_size=(2.0, 4.0), origin=(10.0, 20.0),
                          coding=HeightCoding(z_scale=0.5))
    assert t.n_patches == 2 * 2 * 1 and t.bounds == (10.0, 14.0, 20.0, 24.0)
    assert t.z_range == (0.0, 2.5)
    # every vertex is on the surface; vertex (i, j) has index j*nx + i
    v = t.vertices
    np.testing.assert_allclose(v[4], [12.0, 24.0, 2.5])
    np.testing.assert_allclose(t.height(v[:, 0], v[:, 1]), v[:, 2], atol=1e-12)
    # cell (0, 0): south-east triangle (0,0),(1,0),(1,1) is patch 0, north-west is patch 1
    np.testing.assert_array_equal(t.triangles[0], [0, 1, 4])
    np.testing.assert_array_equal(t.triangles[1], [0, 4, 3])
    assert int(t.patch_at(11.5, 20.5)) == 0 and int(t.patch_at(10.5, 23.5)) == 1
    assert int(t.patch_at(11.0, 22.0)) == 0  # on the diagonal: south-east triangle
    # south-east triangle: z = z00 + u (z10 - z00) + v (z11 - z10), scaled by 0.5
    u, w = 0.75, 0.25
    assert float(t.height(10 + 2 * u, 20 + 4 * w)) == pytest.approx(0.5 * (u * 1 + w * 4))
    # north-west triangle: z = z00 + v (z01 - z00) + u (z11 - z01)
    u, w = 0.25, 0.75
    assert float(t.height(10 + 2 * u, 20 + 4 * w)) == pytest.approx(0.5 * (w * 3 + u * 2))


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_patches_are_ccw_with_unit_upward_normals(kind):
    t = BUILDERS[kind](7)
    p = t.vertices[t.triangles]
    e1 = p[:, 1] - p[:, 0]
    e2 = p[:, 2] - p[:, 0]
    cr = np.cross(e1, e2)
    assert (cr[:, 2] > 0).all()  # counter-clockwise seen from above
    np.testing.assert_allclose(t.normals, cr / np.linalg.norm(cr, axis=1, keepdims=True),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(t.normals, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(t.slopes, np.arccos(t.normals[:, 2]), atol=1e-7)
    assert t.restitution.shape == (t.n_patches,)
    assert ((t.restitution > 0) & (t.restitution <= 1)).all()
    # every vertex lies on the surface
    np.testing.assert_allclose(t.height(p[..., 0], p[..., 1]), p[..., 2], atol=1e-9)


def test_restitution_is_mean_of_vertices_points_and_heightmap():
    pts = np.array([[0, 0, 0], [4, 0, 1], [0, 3, 2], [4, 3, 0]], float)
    mu = np.array([0.2, 0.4, 0.6, 1.0])
    t = Terrain.points(pts, restitution=mu)
    np.testing.assert_allclose(t.restitution, mu[t.triangles].mean(axis=1))
    z = np.zeros((3, 4))
    mz = np.linspace(0.1, 1.0, 12).reshape(3, 4)
    h = Terrain.heightmap(z, restitution=mz)
    flatmu = mz.ravel()
    np.testing.assert_allclose(h.restitution, flatmu[h.triangles].mean(axis=1), rtol=1e-14)
    # the query at a patch's centroid returns its value
    c = h.vertices[h.triangles].mean(axis=1)
    np.testing.assert_allclose(h.restitution_at(c[:, 0], c[:, 1]), h.restitution)
    np.testing.assert_array_equal(h.patch_at(c[:, 0], c[:, 1]), np.arange(h.n_patches))


def test_profile_geometry_and_per_segment_restitution():
    t = Terrain.profile((30.0, 20.0), [[-5, 0], [10, 0], [20, 5], [30, 5]], half_width=8.0,
                        toward=(50.0, 50.0), restitution=[0.5, 0.6, 0.7])
    assert t.n_patches == 6
    np.testing.assert_allclose(t.restitution, [0.5, 0.5, 0.6, 0.6, 0.7, 0.7])
    e = np.array([20.0, 30.0]) / math.hypot(20, 30)
    left = np.array([-e[1], e[0]])
    for s, w, zexp in [(0.0, 0.0, 0.0), (15.0, 3.0, 2.5), (25.0, -7.9, 5.0), (12.0, 0.0, 1.0)]:
        x, y = np.array([30.0, 20.0]) + s * e + w * left
        assert float(t.height(x, y)) == pytest.approx(zexp, abs=1e-12)
    np.testing.assert_allclose(t.slopes[2:4], math.atan(0.5))
    # normal of the incline points back along -e and up
    n = t.normals[2]
    np.testing.assert_allclose(n[:2] / np.linalg.norm(n[:2]), -e, atol=1e-12)
    x, y = np.array([30.0, 20.0]) + 15 * e + 8.1 * left
    assert not bool(t.contains(x, y)) and np.isnan(t.height(x, y))
    h = Terrain.profile((0, 0), [[0, 0], [1, 1]], heading=math.pi / 2)
    assert float(h.height(0.0, 0.5)) == pytest.approx(0.5)


def test_points_delaunay_and_outside():
    rng = np.random.default_rng(3)
    pts = np.c_[rng.uniform(0, 10, (50, 2)), rng.normal(size=50)]
    t = Terrain.points(pts)
    assert t.bounds == pytest.approx((pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(),
                                      pts[:, 1].max()))
    assert int(t.patch_at(-1.0, 5.0)) == -1 and not bool(t.contains(20.0, 20.0))


# ----------------------------------------------------------------------------- queries


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_queries_broadcast_and_outside_values(kind):
    t = BUILDERS[kind](11)
    rng = np.random.default_rng(5)
    x, y = sample_xy(t, rng, 60)
    x = x.reshape(3, 4, 5)
    y = y.reshape(3, 4, 5)
    h = t.height(x, y)
    k = t.patch_at(x, y)
    inside = t.contains(x, y)
    assert h.shape == k.shape == inside.shape == (3, 4, 5)
    assert t.normal_at(x, y).shape == (3, 4, 5, 3)
    assert inside.any() and (~inside).any()
    assert np.array_equal(np.isnan(h), ~inside) and np.array_equal(k < 0, ~inside)
    assert np.isnan(t.slope_at(x, y)[~inside]).all()
    assert np.isnan(t.normal_at(x, y)[~inside]).all()
    np.testing.assert_array_equal(t.slope_at(x, y)[inside], t.slopes[k[inside]])
    np.testing.assert_array_equal(t.restitution_at(x, y)[inside], t.restitution[k[inside]])
    # broadcasting a column against a row
    hb = t.height(x[0, :, :1], y[0, :1, :])
    assert hb.shape == (4, 5)
    assert np.isnan(t.height(np.nan, 0.0)) and int(t.patch_at(0.0, np.nan)) == -1


@pytest.mark.parametrize("kind", sorted(BUILDERS) + ["flat"])
def test_ground_callable_matches_height(kind):
    t = Terrain.flat(1.25) if kind == "flat" else BUILDERS[kind](13)
    rng = np.random.default_rng(8)
    x, y = sample_xy(t, rng, 400) if kind != "flat" else (rng.normal(size=400),) * 2
    ground = t.ground()
    got = np.array([ground(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    want = t.height(x, y)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got[~np.isnan(got)], want[~np.isnan(want)], atol=1e-12)
    assert isinstance(ground(float(x[0]), float(y[0])), float)


def test_terrain_is_immutable():
    t = random_heightmap(1)
    with pytest.raises(AttributeError):
        t.kind = "flat"
    for arr in (t.vertices, t.triangles, t.normals, t.slopes, t.restitution):
        with pytest.raises(ValueError):
            arr[0] = 0


# ----------------------------------------------------------------------------- exact contact


def check_contact(t, r0, v0, g, c):
    assert isinstance(c, Contact)
    assert c.t > 0
    # on the terrain, at the arc's position, with the arc's velocity
    assert on_surface(t, c.point) < 1e-9
    np.testing.assert_allclose(c.point, r0 + v0 * c.t + 0.5 * np.array([0, 0, -g]) * c.t ** 2,
                               atol=1e-12, rtol=1e-13)
    np.testing.assert_allclose(c.velocity, v0 + np.array([0, 0, -g]) * c.t, rtol=1e-14,
                               atol=1e-14)
    assert t.n_patches > c.patch >= 0
    # the patch holds the point, its plane passes through it
    k = np.array([c.patch])
    assert abs(float(t.plane_heights(k, c.point[:1], c.point[1:2])[0]) - c.point[2]) < 1e-9
    # energy per unit mass; relative to its scale (kinetic + |potential| + g * 1 m)
    e0 = 0.5 * v0 @ v0 + g * r0[2]
    e1 = 0.5 * c.velocity @ c.velocity + g * c.point[2]
    scale = 0.5 * c.velocity @ c.velocity + g * (abs(r0[2]) + abs(c.point[2]) + 1.0)
    assert abs(e1 - e0) <= 1e-12 * scale


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(sorted(BUILDERS)), seed=st.integers(0, 2**31),
       fk=st.floats(0, 1, exclude_max=True), fa=st.floats(0, 1), fb=st.floats(0, 1),
       lift=st.floats(0.01, 4.0), vx=st.floats(-6, 6), vy=st.floats(-6, 6),
       vz=st.floats(-6, 8))
def test_first_contact_matches_fine_sampled_search(kind, seed, fk, fa, fb, lift, vx, vy, vz):
    try:
        t = BUILDERS[kind](seed)
    except MissionError:
        assume(False)
    # start above a point of a random patch (barycentric (1-a-b, a, b), vertices included)
    if fa + fb > 1:
        fa, fb = 1 - fa, 1 - fb
    p = t.vertices[t.triangles[int(fk * t.n_patches)]]
    x, y = (1 - fa - fb) * p[0, :2] + fa * p[1, :2] + fb * p[2, :2]
    h = float(t.height(x, y))
    assume(not math.isnan(h))
    r0 = np.array([x, y, h + lift])
    v0 = np.array([vx, vy, vz])
    c = t.first_contact(r0, v0, G)
    ref = t.first_contact_bruteforce(r0, v0, G)
    ts, what = sampled_contact(t, r0, v0, G)
    event(what)
    if c is None:
        assert ref is None
        assert what != "hit", f"sampled search hit at t={ts}"
        return
    check_contact(t, r0, v0, G, c)
    assert ref is not None
    # the same contact; on an edge shared by two patches either may be named, their planes
    # agreeing there to the rounding of the plane equations (a few nm)
    assert abs(ref.t - c.t) <= 1e-9 or (
        ref.patch != c.patch and np.max(np.abs(ref.point - c.point)) <= 1e-8)
    if what == "hit" and abs(ts - c.t) <= 1e-8:
        return
    # The sampled search disagrees: that is only allowed when the exact contact comes first and
    # is a graze the samples stepped over (the arc is above the terrain at both samples around
    # the contact, so the dip below it lasts less than one sampling step).
    assert ts is None or c.t < ts
    zmin = t.z_range[0]
    t_end = (v0[2] + math.sqrt(v0[2] ** 2 + 2 * G * (r0[2] - zmin + 1.0))) / G
    step = t_end / 20000
    tb = np.array([math.floor(c.t / step), math.floor(c.t / step) + 1]) * step
    zb = r0[2] + v0[2] * tb - 0.5 * G * tb ** 2
    fb = zb - t.height(r0[0] + v0[0] * tb, r0[1] + v0[1] * tb)
    assert np.all(np.isnan(fb) | (fb >= -1e-9))


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_first_contact_many_random_arcs_against_exact_bruteforce(kind):
    rng = np.random.default_rng(21)
    for seed in range(12):
        t = BUILDERS[kind](seed)
        for _ in range(15):
            x, y = sample_xy(t, rng, 1)
            h = float(t.height(x[0], y[0]))
            if math.isnan(h):
                continue
            r0 = np.array([x[0], y[0], h + rng.uniform(0.0, 3.0)])
            v0 = rng.normal(0, 3, 3)
            c = t.first_contact(r0, v0, G)
            ref = t.first_contact_bruteforce(r0, v0, G)
            assert (c is None) == (ref is None)
            if c is not None:
                check_contact(t, r0, v0, G, c)
                assert abs(c.t - ref.t) <= 1e-9


def test_grid_walk_scalar_and_vectorized_paths_agree():
    # short arcs take a scalar DDA, long ones the vectorized cell list: same contacts
    rng = np.random.default_rng(9)
    n_hit = 0
    for seed in range(10):
        t = random_heightmap(seed, nx=12, ny=9)
        for _ in range(20):
            x, y = sample_xy(t, rng, 1)
            h = float(t.height(x[0], y[0]))
            if math.isnan(h):
                continue
            arc = (x[0], y[0], h + rng.uniform(0, 3), *rng.normal(0, 4, 3), G)
            a, ta, ra = t.contact_arc(arc, 0.0, None, None, walk="python")
            b, tb, rb = t.contact_arc(arc, 0.0, None, None, walk="vector")
            assert (a is None) == (b is None)
            if a is None:
                assert (ta, ra) == (tb, rb)
                continue
            n_hit += 1
            assert abs(a.t - b.t) <= 1e-12 * (1 + a.t)
            np.testing.assert_allclose(a.point, b.point, atol=1e-12)
    assert n_hit > 40


def test_profile_walk_scalar_and_vectorized_paths_agree_exactly():
    # bounces take the scalar segment walk, walk="vector" the numpy candidate list: the same
    # floating-point operations, so the very same contacts; also from a patch (start_patch)
    rng = np.random.default_rng(19)
    n_hit = 0
    for seed in range(12):
        t = random_profile(seed)
        for _ in range(50):
            x, y = sample_xy(t, rng, 1)
            k = int(t.patch_at(x[0], y[0]))
            if k < 0:
                continue
            h = float(t.height(x[0], y[0]))
            lift = rng.uniform(0, 3) if rng.uniform() < 0.6 else 0.0
            start = None if lift > 0 else k
            arc = (x[0], y[0], h + lift, *rng.normal(0, 4, 3), G)
            a, ta, ra = t.contact_arc(arc, 0.0, None, start)
            b, tb, rb = t.contact_arc(arc, 0.0, None, start, walk="vector")
            assert (a is None) == (b is None)
            if a is None:
                assert (ta, ra) == (tb, rb)
                continue
            n_hit += 1
            assert (a.t, a.patch) == (b.t, b.patch)
            np.testing.assert_array_equal(a.point, b.point)
    assert n_hit > 50


@pytest.mark.parametrize("kind", [*sorted(BUILDERS), "flat"])
def test_scalar_point_queries_match_the_vectorized_ones(kind):
    rng = np.random.default_rng(5)
    for seed in range(6):
        t = Terrain.flat(z=0.5) if kind == "flat" else BUILDERS[kind](seed)
        if kind == "flat":
            x, y = rng.uniform(-50, 50, 200), rng.uniform(-50, 50, 200)
        else:
            x, y = sample_xy(t, rng, 200)
            # and points on the vertices and edges, where the tie rules matter
            v = t.vertices[:, :2]
            mid = 0.5 * (v[t.triangles[:, 0]] + v[t.triangles[:, 1]])
            x = np.concatenate([x, v[:, 0], mid[:, 0]])
            y = np.concatenate([y, v[:, 1], mid[:, 1]])
        for xi, yi in zip(x.tolist(), y.tolist(), strict=True):
            # one point at a time: Delaunay.find_simplex walks from the previous point's
            # simplex, so on a shared edge a batch may name the other patch
            ki = int(t.patch_at(xi, yi))
            assert t.patch_id(xi, yi) == ki
            if ki >= 0:
                z = float(t.plane_heights(np.array([ki]), np.array([xi]), np.array([yi]))[0])
                assert t.plane_height(ki, xi, yi) == z
    assert Terrain.flat().patch_id(math.nan, 0.0) == -1


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_edge_margins_are_the_scalar_margins_to_the_bit(kind):
    rng = np.random.default_rng(11)
    for seed in range(4):
        t = BUILDERS[kind](seed)
        x, y = sample_xy(t, rng, 300)
        k = t.patch_at(x, y)
        x, y, k = x[k >= 0], y[k >= 0], k[k >= 0]
        many = t.edge_margins(k, x, y)
        one = [t.edge_margin(int(ki), xi, yi)
               for ki, xi, yi in zip(k.tolist(), x.tolist(), y.tolist(), strict=True)]
        assert many.tolist() == one


def test_hull_window_of_survey_points_is_the_half_plane_clip():
    rng = np.random.default_rng(8)
    for seed in range(8):
        t = random_points(seed)
        mx, my, h = t._impl["hull"]
        b = t.bounds
        tol = 1e-8 * max(b[1] - b[0], b[3] - b[2])
        for _ in range(30):
            x0, y0 = rng.uniform(-15, 15, 2)
            vx, vy = rng.normal(0, 3, 2) if rng.uniform() < 0.9 else (0.0, rng.normal())
            lo, hi = t.extent_window(x0, y0, vx, vy)
            md = mx * vx + my * vy
            rem = (h + tol) - (mx * x0 + my * y0)
            if np.any((md == 0) & (rem < 0)):
                assert (lo, hi) == (1.0, 0.0)
                continue
            with np.errstate(divide="ignore"):
                tt = rem / md
            assert hi == (tt[md > 0].min() if np.any(md > 0) else math.inf)
            assert lo == (tt[md < 0].max() if np.any(md < 0) else -math.inf)


def test_flat_contact_closed_form():
    t = Terrain.flat(z=-1.0)
    r0 = np.array([3.0, 4.0, 2.0])
    v0 = np.array([1.0, -2.0, 3.0])
    c = t.first_contact(r0, v0, G)
    tc = (3.0 + math.sqrt(9.0 + 2 * G * 3.0)) / G
    assert c.t == pytest.approx(tc, rel=1e-14)
    assert c.point[2] == pytest.approx(-1.0, abs=1e-12)


def test_arc_from_the_surface_finds_its_relanding_not_its_start():
    # a bounce leaves a tilted heightmap patch and lands back on the same patch
    z = np.array([[0.0, 0.2], [0.1, 0.3]])
    t = Terrain.heightmap(z, cell_size=10.0)
    r0 = np.array([6.0, 2.0, 0.0])
    r0[2] = float(t.height(r0[0], r0[1]))
    k = int(t.patch_at(r0[0], r0[1]))
    n = t.normals[k]
    v0 = 0.5 * n + np.array([0.1, 0.05, 0.0])
    c = t.first_contact(r0, v0, G, exclude_patch=k)
    assert c is not None and c.patch == k
    assert c.t == pytest.approx(2 * (v0 @ n) / (G * n[2]), rel=1e-12)
    check_contact(t, r0, v0, G, c)
    # the same from a survey-point mesh and a profile, through the generic walk
    for ter in (Terrain.points(t.vertices), Terrain.profile((0, 0), [[0, 0], [10, 1]],
                                                            heading=0.3)):
        p = np.array([5.0, 3.0, 0.0])
        p[2] = float(ter.height(p[0], p[1]))
        kk = int(ter.patch_at(p[0], p[1]))
        nn = ter.normals[kk]
        c = ter.first_contact(p, 0.3 * nn, G, exclude_patch=kk)
        assert c.t == pytest.approx(2 * 0.3 / (G * nn[2]), rel=1e-12)


def test_arc_leaving_the_extent_returns_none_and_t_window():
    t = Terrain.heightmap(np.zeros((3, 3)), cell_size=1.0)
    assert t.first_contact([1.0, 1.0, 1.0], [10.0, 0.0, 0.0], G) is None  # flies off
    assert t.first_contact([5.0, 1.0, 1.0], [0.0, 0.0, 0.0], G) is None  # starts outside
    c = t.first_contact([1.0, 1.0, 1.0], [0.1, 0.0, 0.0], G)
    assert c.t == pytest.approx(math.sqrt(2 / G))
    assert t.first_contact([1.0, 1.0, 1.0], [0.1, 0.0, 0.0], G, t_max=0.5) is None
    assert t.first_contact([1.0, 1.0, 1.0], [0.1, 0.0, 0.0], G, t_min=0.7) is None
    # an arc that starts outside and flies in is found where it lands
    c = t.first_contact([-1.0, 1.0, 1.0], [2.0, 0.0, 0.0], G)
    assert c.point[0] == pytest.approx(-1 + 2 * math.sqrt(2 / G))


def test_long_arc_over_large_heightmap_visits_only_line_cells():
    rng = np.random.default_rng(0)
    t = Terrain.heightmap(rng.normal(0, 0.3, (400, 400)), cell_size=0.5)
    r0 = np.array([1.0, 2.0, 30.0])
    v0 = np.array([12.0, 9.0, 6.0])
    c = t.first_contact(r0, v0, G)
    ref = t.first_contact_bruteforce(r0, v0, G)
    check_contact(t, r0, v0, G, c)
    assert abs(c.t - ref.t) < 1e-9 and c.patch == ref.patch


def test_vertical_arc_contact():
    for t in (random_heightmap(3), random_points(3), random_profile(3)):
        x0, x1, y0, y1 = t.bounds
        x, y = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        h = float(t.height(x, y))
        if math.isnan(h):
            continue
        c = t.first_contact([x, y, h + 2.0], [0.0, 0.0, 1.0], G)
        assert c.point[:2].tolist() == [x, y]
        assert c.t == pytest.approx((1 + math.sqrt(1 + 4 * G)) / G, rel=1e-12)


def test_contact_rejects_bad_arguments():
    t = Terrain.flat()
    with pytest.raises(ValueError, match="g:"):
        t.first_contact([0, 0, 1], [0, 0, 0], 0.0)
    with pytest.raises(ValueError, match="r0"):
        t.first_contact([0, np.nan, 1], [0, 0, 0], G)
    with pytest.raises(ValueError, match="v0"):
        t.first_contact([0, 0, 1], [0, 0], G)


# ----------------------------------------------------------------------------- input errors


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: Terrain.points([[0, 0, 0], [1, 1, 0], [2, 2, 1], [3, 3, 5]]),
         r"^terrain\.points: all points are collinear"),
        (lambda: Terrain.points([[0, 0, 0], [1, 0, 0]]), r"^terrain\.points: need at least 3"),
        (lambda: Terrain.points([[0, 0, 0], [1, 0, 0], [0, 1, np.nan]]),
         r"^terrain\.points\[2\]: must be finite"),
        (lambda: Terrain.points([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 3]]),
         r"^terrain\.points\[3\]: same x, y as terrain\.points\[1\]"),
        (lambda: Terrain.points([[0, 0], [1, 0], [0, 1]]), r"^terrain\.points: expected"),
        (lambda: Terrain.points([[0, 0, 0], [1, 0, 0], [0, 1, 0]], restitution=[0.5, 0.5, 0]),
         r"^terrain\.restitution\[2\]: 0\.0 is outside \(0, 1\]"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, 0], [2, 1], [2, 3]], toward=(1, 0)),
         r"^terrain\.stations\[3\]: s = 2 is not greater"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, np.nan]], toward=(1, 0)),
         r"^terrain\.stations\[1\]: must be finite"),
        (lambda: Terrain.profile((0, 0), [[0, 0]], toward=(1, 0)),
         r"^terrain\.stations: need at least 2"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, 0]]), r"^terrain\.toward: give exactly one"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, 0]], toward=(1, 0), heading=0.0),
         r"^terrain\.toward: give exactly one"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, 0]], toward=(0, 0)),
         r"^terrain\.toward: coincides"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, 0]], toward=(1, 0), half_width=0),
         r"^terrain\.half_width"),
        (lambda: Terrain.profile((0, 0), [[0, 0], [1, 0], [2, 0]], toward=(1, 0),
                                 restitution=[0.5]), r"^terrain\.restitution: expected a scalar"),
        (lambda: Terrain.flat(restitution=1.2), r"^terrain\.restitution: 1\.2 is outside"),
        (lambda: Terrain.flat(restitution=0.0), r"^terrain\.restitution: 0\.0 is outside"),
        (lambda: Terrain.flat(restitution=np.nan), r"^terrain\.restitution: nan is outside"),
        (lambda: Terrain.flat(z=np.inf), r"^terrain\.z: must be finite"),
        (lambda: Terrain.heightmap(np.zeros((1, 5))), r"^terrain\.z: the grid must be at least"),
        (lambda: Terrain.heightmap(np.zeros(5)), r"^terrain\.z: expected a 2-D grid"),
        (lambda: Terrain.heightmap(np.array([[0, 1], [2, np.nan]])),
         r"^terrain\.z: non-finite height nan at row 1, column 1"),
        (lambda: Terrain.heightmap(np.zeros((2, 2)), cell_size=-1), r"^terrain\.cell_size"),
        (lambda: Terrain.heightmap(np.zeros((2, 2)), cell_size=(1, 2, 3)),
         r"^terrain\.cell_size"),
        (lambda: Terrain.heightmap(np.zeros((2, 2)), origin=(0, np.nan)), r"^terrain\.origin"),
        (lambda: Terrain.heightmap(np.zeros((2, 2)), coding=HeightCoding(z_scale=0)),
         r"^terrain\.z_scale"),
        (lambda: Terrain.heightmap(np.zeros((2, 2)), coding=HeightCoding(offset=np.inf)),
         r"^terrain\.offset"),
        (lambda: Terrain.heightmap(np.zeros((2, 3)), restitution=np.full((3, 2), 0.5)),
         r"^terrain\.restitution: expected a scalar or an array of shape \(2, 3\)"),
        (lambda: Terrain.heightmap(np.zeros((2, 3)), restitution=[[0.5, 0.5, 0.5],
                                                                  [0.5, 1.5, 0.5]]),
         r"^terrain\.restitution\[1, 1\]: 1\.5 is outside"),
    ],
)
def test_bad_terrain_input_names_the_field(build, match):
    with pytest.raises(MissionError, match=match):
        build()


def test_load_grid_formats(tmp_path):
    z = np.arange(12.0).reshape(3, 4)
    np.save(tmp_path / "a.npy", z)
    np.savez(tmp_path / "b.npz", first=z, second=2 * z)
    np.savetxt(tmp_path / "c.csv", z, delimiter=",")
    np.savetxt(tmp_path / "d.csv", z)  # whitespace separated
    (tmp_path / "e.csv").write_text("# heights\n0, 1\n2, 3\n")
    np.testing.assert_array_equal(Terrain.load_grid(tmp_path / "a.npy"), z)
    np.testing.assert_array_equal(Terrain.load_grid(tmp_path / "b.npz"), z)
    np.testing.assert_array_equal(Terrain.load_grid(tmp_path / "b.npz", key="second"), 2 * z)
    np.testing.assert_array_equal(Terrain.load_grid(tmp_path / "c.csv"), z)
    np.testing.assert_array_equal(Terrain.load_grid(str(tmp_path / "d.csv")), z)
    np.testing.assert_array_equal(Terrain.load_grid(tmp_path / "e.csv"), [[0, 1], [2, 3]])
    t = Terrain.heightmap(Terrain.load_grid(tmp_path / "c.csv"), cell_size=2.0)
    assert t.bounds == (0.0, 6.0, 0.0, 4.0)


def test_load_grid_errors_name_the_file_field(tmp_path):
    with pytest.raises(MissionError, match=r"^terrain\.file: no such file"):
        Terrain.load_grid(tmp_path / "missing.npy")
    (tmp_path / "x.txt").write_text("1 2\n3 4\n")
    with pytest.raises(MissionError, match=r"^terrain\.file: unsupported file type '\.txt'"):
        Terrain.load_grid(tmp_path / "x.txt")
    np.savez(tmp_path / "b.npz", first=np.zeros((2, 2)))
    with pytest.raises(MissionError, match=r"^terrain\.file: .* has no array 'nope' "
                                           r"\(it has: first\)"):
        Terrain.load_grid(tmp_path / "b.npz", key="nope")
    (tmp_path / "bad.csv").write_text("1,2\n3,oops\n")
    with pytest.raises(MissionError, match=r"^terrain\.file: cannot read"):
        Terrain.load_grid(tmp_path / "bad.csv")
    np.save(tmp_path / "nan.npy", np.array([[0.0, np.nan], [1.0, 2.0]]))
    with pytest.raises(MissionError, match=r"^terrain\.file: non-finite value nan at row 0, "
                                           r"column 1"):
        Terrain.load_grid(tmp_path / "nan.npy")
    np.save(tmp_path / "v.npy", np.zeros(4))
    with pytest.raises(MissionError, match=r"^terrain\.file: expected a 2-D grid"):
        Terrain.load_grid(tmp_path / "v.npy")
    (tmp_path / "junk.npy").write_bytes(b"not numpy")
    with pytest.raises(MissionError, match=r"^terrain\.file: cannot read"):
        Terrain.load_grid(tmp_path / "junk.npy")
    with pytest.raises(MissionError, match=r"^terrain\.restitution: no such file"):
        Terrain.load_grid(tmp_path / "mu.npy", field="terrain.restitution")


def test_large_heightmap_builds_vectorized():
    # 300 x 300 points (178,802 patches): shapes and a spot check, no per-patch loop needed
    rng = np.random.default_rng(2)
    z = rng.normal(size=(300, 300))
    t = Terrain.heightmap(z, cell_size=(0.5, 0.25))
    assert t.n_patches == 2 * 299 * 299
    k = 2 * (150 * 299 + 77) + 1
    np.testing.assert_array_equal(t.triangles[k], [150 * 300 + 77, 151 * 300 + 78,
                                                   151 * 300 + 77])


# ----------------------------------------------------------------------------- interface


def test_every_kind_is_a_registered_terrain():
    assert KINDS == {"flat": FlatTerrain, "profile": ProfileTerrain, "points": PointsTerrain,
                     "heightmap": GridTerrain}
    for kind, build in {"flat": lambda s: Terrain.flat(), **BUILDERS}.items():
        t = build(3)
        assert isinstance(t, Terrain) and isinstance(t, KINDS[kind]) and t.kind == kind
    with pytest.raises(TypeError, match="abstract"):
        Terrain(vertices=np.zeros((3, 3)), triangles=[[0, 1, 2]], grad=np.zeros((1, 2)),
                restitution=[0.5], bounds=(0, 1, 0, 1), impl={})


def test_terrain_errors_carry_the_field_as_data():
    with pytest.raises(MissionError, match=r"^terrain\.points\[2\]: must be finite") as exc:
        Terrain.points([[0, 0, 0], [1, 0, 0], [0, 1, np.nan]])
    assert (exc.value.field, exc.value.reason) == ("points[2]",
                                                   "must be finite, got [0.0, 1.0, nan]")
    with pytest.raises(MissionError, match=r"^terrain\.restitution\[1, 1\]") as exc:
        Terrain.heightmap(np.zeros((2, 3)), restitution=[[0.5] * 3, [0.5, 1.5, 0.5]])
    assert exc.value.field == "restitution[1, 1]"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), kind=st.sampled_from(["flat", *BUILDERS]))
def test_hit_arcs_equals_hit_arc_per_arc(seed, kind):
    rng = np.random.default_rng(seed)
    t = Terrain.flat(z=0.3) if kind == "flat" else BUILDERS[kind](seed)
    n = 60
    x0, x1, y0, y1 = t.bounds if kind != "flat" else (-5, 5, -5, 5)
    x = rng.uniform(x0 - 2, x1 + 2, n)
    y = rng.uniform(y0 - 2, y1 + 2, n)
    on = rng.uniform(size=n) < 0.5  # half start on the surface (a bounce), from its patch
    z = np.where(on & t.contains(x, y), np.nan_to_num(t.height(x, y)),
                 rng.uniform(t.z_range[0] - 1, t.z_range[1] + 5, n))
    start = np.where(on, t.patch_at(x, y), -1)
    v = rng.normal(0.0, 4.0, (n, 3))
    h = t.hit_arcs((x, y, z), (v[:, 0], v[:, 1], v[:, 2]), G, start)
    for i in range(n):
        arc = (x[i], y[i], z[i], *v[i].tolist(), G)
        hit, t_end, reason = t.hit_arc(arc, 0.0, None, int(start[i]) if start[i] >= 0 else None)
        if hit is None:
            assert h.patch[i] == -1 and REASONS[h.reason[i]] == reason
            assert h.t_end[i] == pytest.approx(t_end, rel=1e-12, abs=1e-12)
        else:
            event("hit")
            assert (h.t[i], h.patch[i], h.reason[i]) == pytest.approx((hit[0], hit[1], 0),
                                                                      rel=1e-12, abs=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(4, 60))
def test_points_inner_box_is_inside_the_hull_and_changes_no_contact(seed, n):
    """The box the batched contact search uses to skip the hull test lies inside the convex
    hull, and the contacts are the same with and without it."""
    from hopmission.planner.world.terrain.patches import inner_box

    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(0, 50, n), rng.uniform(0, 30, n), rng.normal(0, 1, n)])
    try:
        t = Terrain.points(pts)
    except ValueError:
        return  # a degenerate draw (collinear, duplicate points)
    mx, my, h = t._impl["hull"]
    box = t._impl["inner"]
    if box is not None:
        corners = np.array([[box[0], box[2]], [box[0], box[3]], [box[1], box[2]],
                            [box[1], box[3]]])
        assert np.all(corners[:, :1] * mx + corners[:, 1:] * my <= h + 1e-9)
        assert inner_box(t._impl["hull"], pts[:, :2].mean(axis=0), t.bounds[:4]) == box
    m = 200
    x0, y0 = rng.uniform(-5, 55, m), rng.uniform(-5, 35, m)
    z0 = rng.uniform(2, 6, m)
    ang = rng.uniform(-np.pi, np.pi, m)
    sp = rng.uniform(0.5, 20, m)
    args = ((x0, y0, z0), (sp * np.cos(ang), sp * np.sin(ang), rng.uniform(-3, 6, m)), 3.7)
    with_box = t.hit_arcs(*args)
    t._impl["inner"] = None
    try:
        without = t.hit_arcs(*args)
    finally:
        t._impl["inner"] = box
    for f in ("t", "patch", "t_end", "reason"):
        np.testing.assert_array_equal(getattr(with_box, f), getattr(without, f))
