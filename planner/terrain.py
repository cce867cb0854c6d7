"""Terrain: a triangulated mesh of tilted and level patches with restitution.

Section 2 of Mondal & Upadhyay (2024) models the surface, after Ettlin & Bleuler (2006), as a
triangulation of survey points in which every patch carries its own coefficient of restitution
``μ``, the mean of the values of the survey points under it. :class:`Terrain` builds that mesh for
the four terrain types of the mission file (CONTRACTS §1):

* :meth:`Terrain.flat` -- the unbounded plane ``z = z0``, one patch;
* :meth:`Terrain.profile` -- the paper's vertical polyline (section 2, "a polyline of zero and
  finite slopes") extruded ``±half_width`` sideways, two triangles per segment;
* :meth:`Terrain.points` -- scattered survey points, Delaunay-triangulated
  (:class:`scipy.spatial.Delaunay`);
* :meth:`Terrain.heightmap` -- a regular grid, every cell split into two triangles along the
  diagonal from its south-west to its north-east corner.

Every patch ``k`` is a plane ``z = z_k + A_k (x - x_k) + B_k (y - y_k)`` through its first
vertex ``(x_k, y_k, z_k)``; its unit normal is ``(-A, -B, 1) / sqrt(1 + A² + B²)`` (``n_z > 0``)
and its slope ``atan(hypot(A, B))``.

Queries (:meth:`Terrain.height`, :meth:`Terrain.patch_at`, ...) are vectorized over any
broadcastable ``x, y``. :meth:`Terrain.first_contact` finds the exact first contact of a
ballistic arc ``r(t) = r0 + v0 t + ½ g⃗ t²`` without time stepping: the arc's horizontal projection
is a straight line, so only the patches under that line are visited (a grid walk for heightmaps
and profiles, a Delaunay neighbour walk for survey points) and each needs one quadratic solve.
:meth:`Terrain.ground` returns a fast scalar height function for the guided flight's contact
event.

Conventions: x east, y north, z up, metres, seconds; gravity ``(0, 0, -g)``.
"""

from __future__ import annotations

import bisect
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import MissionError

__all__ = ["Contact", "Terrain"]

_INF = math.inf
# barycentric / cell-fraction tolerance of the inside tests (dimensionless)
_IN_TOL = 1e-10
# the same tolerance on the outer edge of grids and profiles (cell fractions), so that a contact
# accepted by the inside test is also on the terrain for height()/patch_at()
_EDGE = _IN_TOL
# looser tolerance of the extent clipping of the contact search (cell fractions / relative)
_SLAB = 1e-8


@dataclass(frozen=True, eq=False)
class Contact:
    """First contact of a ballistic arc with the terrain.

    Attributes
    ----------
    t : float
        Time of contact after the arc's start (s).
    point : ndarray, shape (3,)
        Contact point (m), on the terrain surface to rounding (``|z - height(x, y)| < 1e-9`` m).
    velocity : ndarray, shape (3,)
        Incoming velocity at contact (m/s).
    patch : int
        Id of the patch hit.
    """

    t: float
    point: np.ndarray
    velocity: np.ndarray
    patch: int


def _readonly(a):
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _fmt_index(idx):
    return ", ".join(str(int(i)) for i in idx)


def _check_restitution(mu, shape, field="terrain.restitution"):
    """Validate a scalar or per-item restitution; return a float array broadcast to ``shape``."""
    try:
        arr = np.asarray(mu, dtype=float)
    except (TypeError, ValueError):
        raise MissionError(f"{field}: expected a number or an array of numbers, "
                           f"got {mu!r}") from None
    if arr.ndim == 0:
        val = float(arr)
        if not (math.isfinite(val) and 0.0 < val <= 1.0):
            raise MissionError(f"{field}: {val!r} is outside (0, 1]")
        return np.full(shape, val)
    if arr.shape != tuple(shape):
        raise MissionError(
            f"{field}: expected a scalar or an array of shape {tuple(shape)}, got shape {arr.shape}"
        )
    bad = ~(np.isfinite(arr) & (arr > 0.0) & (arr <= 1.0))
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise MissionError(f"{field}[{_fmt_index(idx)}]: {float(arr[tuple(idx)])!r} is outside "
                           f"(0, 1]")
    return arr


def _finite_vector(value, n, field):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MissionError(f"{field}: expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise MissionError(f"{field}: expected {n} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MissionError(f"{field}: must be finite, got {arr.tolist()}")
    return arr


def _finite_rows(value, width, field, what, least, noun):
    """A list of rows of ``width`` finite numbers, at least ``least`` of them, as an array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MissionError(f"{field}: expected a list of {what}") from None
    if arr.ndim != 2 or arr.shape[1] != width:
        raise MissionError(f"{field}: expected a list of {what}, got shape {arr.shape}")
    if len(arr) < least:
        raise MissionError(f"{field}: need at least {least} {noun}, got {len(arr)}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise MissionError(f"{field}[{k}]: must be finite, got {arr[k].tolist()}")
    return arr


def _finite_positive(value, field):
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise MissionError(f"{field}: expected a number, got {value!r}") from None
    if not (math.isfinite(val) and val > 0.0):
        raise MissionError(f"{field}: must be a finite number > 0, got {val!r}")
    return val


def _descend_time(c, vz, g):
    """Larger root of ``c + vz t - g t² / 2 = 0`` (s), the descending crossing; nan if none.

    Written without cancellation: ``(vz + √D)/g`` for ``vz > 0``, else ``2c/(√D - vz)``.
    """
    d = vz * vz + 2.0 * g * c
    if d < 0.0:
        return math.nan
    sq = math.sqrt(d)
    if vz > 0.0:
        return (vz + sq) / g
    den = sq - vz
    return 2.0 * c / den if den > 0.0 else 0.0


def _slab(p, v, lo, hi, t0, t1):
    """Clip ``[t0, t1]`` to the times where ``lo <= p + v t <= hi``."""
    if v == 0.0:
        if p < lo or p > hi:
            return 1.0, 0.0
        return t0, t1
    ta = (lo - p) / v
    tb = (hi - p) / v
    if ta > tb:
        ta, tb = tb, ta
    return max(t0, ta), min(t1, tb)


class Terrain:
    """Triangulated terrain with per-patch restitution (section 2).

    Build with one of the constructors :meth:`flat`, :meth:`profile`, :meth:`points`,
    :meth:`heightmap`; the object is immutable afterwards (its arrays are read-only).

    Attributes
    ----------
    kind : str
        ``"flat"``, ``"profile"``, ``"points"`` or ``"heightmap"``.
    vertices : ndarray, shape (V, 3)
        Mesh vertices (m).
    triangles : ndarray of int, shape (M, 3)
        Vertex indices of each patch, counter-clockwise seen from above (upward normals).
        Row ``k`` is patch ``k``.
    restitution : ndarray, shape (M,)
        Coefficient of restitution ``μ`` of each patch, in (0, 1].
    normals : ndarray, shape (M, 3)
        Unit upward normal of each patch (``n_z > 0``).
    slopes : ndarray, shape (M,)
        Inclination of each patch from the horizontal (rad).
    n_patches : int
        Number of patches ``M``.
    bounds : tuple of float
        ``(xmin, xmax, ymin, ymax)`` of the covered area (m); infinite for ``flat``.
    z_range : tuple of float
        ``(zmin, zmax)`` of the surface (m).
    """

    # ------------------------------------------------------------------ construction

    def __init__(self, *, kind, vertices, triangles, grad, restitution, bounds, impl):
        set_ = object.__setattr__
        vertices = np.asarray(vertices, dtype=float)
        triangles = np.asarray(triangles, dtype=np.int64)
        grad = np.asarray(grad, dtype=float)
        a, b = grad[:, 0], grad[:, 1]
        inv = 1.0 / np.sqrt(1.0 + a * a + b * b)
        normals = np.empty((len(grad), 3))
        normals[:, 0] = -a * inv
        normals[:, 1] = -b * inv
        normals[:, 2] = inv
        set_(self, "kind", kind)
        set_(self, "vertices", _readonly(vertices))
        set_(self, "triangles", _readonly(triangles))
        set_(self, "restitution", _readonly(np.asarray(restitution, dtype=float)))
        set_(self, "normals", _readonly(normals))
        set_(self, "slopes", _readonly(np.arctan(np.hypot(a, b))))
        set_(self, "n_patches", int(len(triangles)))
        set_(self, "bounds", tuple(float(v) for v in bounds))
        zc = vertices[:, 2]
        set_(self, "z_range", (float(zc.min()), float(zc.max())))
        set_(self, "_grad", _readonly(grad))
        set_(self, "_impl", impl)
        finite = [abs(v) for v in bounds if math.isfinite(v)]
        coord = max([abs(self.z_range[0]), abs(self.z_range[1])] + finite)
        # vertical distance under which a start point counts as on a patch plane (m)
        set_(self, "_snap", 1e-13 * (1.0 + coord))
        set_(self, "_frozen", True)

    def __setattr__(self, name, value):
        raise AttributeError(f"Terrain is immutable: cannot set {name!r}")

    def __delattr__(self, name):
        raise AttributeError(f"Terrain is immutable: cannot delete {name!r}")

    def __repr__(self):
        b = ", ".join(f"{v:.6g}" for v in self.bounds)
        return (f"Terrain(kind={self.kind!r}, n_patches={self.n_patches}, bounds=({b}), "
                f"z_range=({self.z_range[0]:.6g}, {self.z_range[1]:.6g}))")

    @classmethod
    def flat(cls, z=0.0, restitution=0.6) -> Terrain:
        """The unbounded level plane ``z = z0``: one patch (id 0), covering every ``x, y``.

        Parameters
        ----------
        z : float, optional
            Height of the plane (m).
        restitution : float, optional
            Coefficient of restitution ``μ`` in (0, 1].

        Returns
        -------
        Terrain
            ``vertices``/``triangles`` hold one large triangle (around ±1 km) for drawing only;
            :meth:`contains` is True everywhere. :meth:`mesh` draws a square of any size.
        """
        try:
            z0 = float(z)
        except (TypeError, ValueError):
            raise MissionError(f"terrain.z: expected a number, got {z!r}") from None
        if not math.isfinite(z0):
            raise MissionError(f"terrain.z: must be finite, got {z0!r}")
        mu = _check_restitution(restitution, (1,))
        L = 1000.0
        verts = np.array([[-L, -L, z0], [3 * L, -L, z0], [-L, 3 * L, z0]])
        return cls(kind="flat", vertices=verts, triangles=np.array([[0, 1, 2]]),
                   grad=np.zeros((1, 2)), restitution=mu,
                   bounds=(-_INF, _INF, -_INF, _INF), impl={"z": z0})

    @classmethod
    def profile(cls, origin, stations, half_width=50.0, restitution=0.6, toward=None,
                heading=None) -> Terrain:
        """The paper's vertical section (a polyline in the hop plane) extruded sideways.

        Section 2: the hop takes place in a vertical plane in which the surface is a polyline of
        zero and finite slopes. Station ``k`` lies at distance ``s_k`` along the section from
        ``origin``, at height ``z_k``; the section is extruded ``±half_width`` to either side.
        Segment ``k`` (between stations ``k`` and ``k+1``) is split into patches ``2k`` (the
        triangle on the right of the diagonal from ``(s_k, -w)`` to ``(s_{k+1}, +w)``, looking
        along the section) and ``2k+1``; both lie in the same plane and share the segment's μ.

        Parameters
        ----------
        origin : array_like, shape (2,)
            ``(x, y)`` of the point ``s = 0`` (m).
        stations : array_like, shape (N, 2)
            ``[[s, z], ...]``, distance along the section (m, strictly increasing, may be
            negative) and height (m); ``N >= 2``.
        half_width : float, optional
            Lateral extent either side of the section (m), > 0.
        restitution : float or array_like, shape (N-1,), optional
            μ in (0, 1], one value or one per segment.
        toward : array_like, shape (2,), optional
            A point ``(x, y)`` the section runs toward (m).
        heading : float, optional
            Direction of the section (rad, from +x toward +y). Give exactly one of ``toward``
            and ``heading``.

        Returns
        -------
        Terrain

        Raises
        ------
        MissionError
            ``terrain.stations[k]`` when stations are not increasing or not finite,
            ``terrain.toward``/``terrain.heading``, ``terrain.half_width``,
            ``terrain.restitution``, ``terrain.origin``.
        """
        o = _finite_vector(origin, 2, "terrain.origin")
        if (toward is None) == (heading is None):
            raise MissionError("terrain.toward: give exactly one of toward or heading")
        if toward is not None:
            tw = _finite_vector(toward, 2, "terrain.toward")
            dx, dy = tw - o
            if math.hypot(dx, dy) == 0.0:
                raise MissionError("terrain.toward: coincides with terrain.origin, no direction")
            h = math.atan2(dy, dx)
        else:
            try:
                h = float(heading)
            except (TypeError, ValueError):
                raise MissionError(f"terrain.heading: expected a number, got {heading!r}") from None
            if not math.isfinite(h):
                raise MissionError(f"terrain.heading: must be finite, got {h!r}")
        st = _finite_rows(stations, 2, "terrain.stations", "[s, z] pairs", 2, "stations")
        ds = np.diff(st[:, 0])
        if (ds <= 0).any():
            k = int(np.argmax(ds <= 0)) + 1
            raise MissionError(
                f"terrain.stations[{k}]: s = {st[k, 0]:g} is not greater than the previous "
                f"station's s = {st[k - 1, 0]:g} (stations must be strictly increasing)"
            )
        hw = _finite_positive(half_width, "terrain.half_width")
        nseg = len(st) - 1
        mu_seg = _check_restitution(restitution, (nseg,))
        ex, ey = math.cos(h), math.sin(h)
        s, z = st[:, 0], st[:, 1]
        n = len(st)
        verts = np.empty((2 * n, 3))
        # vertex 2k: (s_k, -hw), 2k+1: (s_k, +hw); the left of the section is (-ey, ex)
        verts[0::2, 0] = o[0] + s * ex + hw * ey
        verts[0::2, 1] = o[1] + s * ey - hw * ex
        verts[1::2, 0] = o[0] + s * ex - hw * ey
        verts[1::2, 1] = o[1] + s * ey + hw * ex
        verts[0::2, 2] = z
        verts[1::2, 2] = z
        k = np.arange(nseg)
        tris = np.empty((2 * nseg, 3), dtype=np.int64)
        tris[0::2] = np.stack([2 * k, 2 * k + 2, 2 * k + 3], axis=1)
        tris[1::2] = np.stack([2 * k, 2 * k + 3, 2 * k + 1], axis=1)
        m = np.diff(z) / ds
        grad = np.repeat(np.stack([m * ex, m * ey], axis=1), 2, axis=0)
        mu = np.repeat(mu_seg, 2)
        xs, ys = verts[:, 0], verts[:, 1]
        impl = {"origin": (float(o[0]), float(o[1])), "e": (ex, ey), "hw": hw,
                "s": _readonly(s.copy()), "z": _readonly(z.copy()), "m": _readonly(m),
                "s_list": s.tolist(), "z_list": z.tolist(), "m_list": m.tolist(),
                "heading": h,
                # plane of segment k (both its patches): first vertex (2k) and gradient
                "seg_plane": [(*verts[2 * j].tolist(), *grad[2 * j].tolist())
                              for j in range(nseg)]}
        return cls(kind="profile", vertices=verts, triangles=tris, grad=grad, restitution=mu,
                   bounds=(xs.min(), xs.max(), ys.min(), ys.max()), impl=impl)

    @classmethod
    def points(cls, points, restitution=0.6) -> Terrain:
        """Scattered survey points, Delaunay-triangulated (section 2, after Ettlin & Bleuler).

        Parameters
        ----------
        points : array_like, shape (P, 3)
            Survey points ``(x, y, z)`` (m); at least 3, not all collinear in ``x, y``, no two
            with the same ``x, y``.
        restitution : float or array_like, shape (P,), optional
            μ in (0, 1]: one value, or one per survey point, in which case a patch's μ is the
            mean of its three vertices' values (section 2).

        Returns
        -------
        Terrain
            Patch ``k`` is the ``k``-th Delaunay simplex (re-oriented counter-clockwise).

        Raises
        ------
        MissionError
            ``terrain.points`` (shape, fewer than 3, collinear), ``terrain.points[i]``
            (non-finite, duplicate), ``terrain.restitution``.
        """
        from scipy.spatial import Delaunay, QhullError

        pts = _finite_rows(points, 3, "terrain.points", "[x, y, z] points", 3, "points")
        xy = pts[:, :2]
        order = np.lexsort((xy[:, 1], xy[:, 0]))
        sx = xy[order]
        dup = np.all(sx[1:] == sx[:-1], axis=1)
        if dup.any():
            a, b = sorted((int(order[np.argmax(dup)]), int(order[np.argmax(dup) + 1])))
            raise MissionError(f"terrain.points[{b}]: same x, y as terrain.points[{a}] "
                               f"({xy[b, 0]:g}, {xy[b, 1]:g})")
        c = xy - xy.mean(axis=0)
        sv = np.linalg.svd(c, compute_uv=False)
        if sv[0] == 0.0 or sv[1] <= 1e-10 * sv[0]:
            raise MissionError("terrain.points: all points are collinear in x, y; a surface "
                               "needs at least 3 points not on one line")
        mu_pt = _check_restitution(restitution, (len(pts),))
        try:
            tri = Delaunay(xy)
        except QhullError as exc:  # pragma: no cover - guarded by the checks above
            raise MissionError(f"terrain.points: triangulation failed: {exc}") from None
        if len(tri.coplanar):
            i = int(tri.coplanar[0, 0])
            raise MissionError(f"terrain.points[{i}]: left out of the triangulation (too close "
                               f"to another point)")
        simp = tri.simplices.astype(np.int64).copy()
        nbr = tri.neighbors.astype(np.int64).copy()
        p0, p1, p2 = xy[simp[:, 0]], xy[simp[:, 1]], xy[simp[:, 2]]
        det = ((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1])
               - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1]))
        flip = det < 0
        simp[flip, 1], simp[flip, 2] = simp[flip, 2].copy(), simp[flip, 1].copy()
        nbr[flip, 1], nbr[flip, 2] = nbr[flip, 2].copy(), nbr[flip, 1].copy()
        scale = max(sv[0], 1.0)
        if (np.abs(det) <= 1e-14 * scale * scale).any():
            raise MissionError("terrain.points: nearly collinear points give a degenerate "
                               "(zero-area) patch")
        grad, edge = _plane_and_edges(pts, simp)
        mu = mu_pt[simp].mean(axis=1)
        hull = _hull_halfplanes(xy, tri.convex_hull)
        impl = {"tri": tri, "nbr": _readonly(nbr), "edge": _readonly(edge), "hull": hull,
                "hull_list": list(zip(*(a.tolist() for a in hull), strict=True)),
                "plane": _readonly(np.concatenate([pts[simp[:, 0]], grad], axis=1)),
                "scale": float(np.sqrt(np.abs(det).mean()))}
        return cls(kind="points", vertices=pts, triangles=simp, grad=grad, restitution=mu,
                   bounds=(xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()),
                   impl=impl)

    @classmethod
    def heightmap(cls, z, cell_size=1.0, origin=(0.0, 0.0), z_scale=1.0,
                  restitution=0.6) -> Terrain:
        """A regular grid of heights, each cell split into two triangles.

        Element ``z[j, i]`` is the height at ``x = ox + i dx``, ``y = oy + j dy`` (rows run
        along +y, columns along +x). Cell ``(i, j)`` (``0 <= i < nx-1``, ``0 <= j < ny-1``,
        ``c = j (nx-1) + i``) is cut along its south-west to north-east diagonal into patch
        ``2c`` (south-east triangle, vertices ``(i,j), (i+1,j), (i+1,j+1)``) and patch ``2c+1``
        (north-west triangle, ``(i,j), (i+1,j+1), (i,j+1)``); points on the diagonal belong to
        ``2c``. Vertex ``(i, j)`` has index ``j nx + i``.

        Parameters
        ----------
        z : array_like, shape (ny, nx)
            Heights (m before ``z_scale``), finite, at least 2 x 2.
        cell_size : float or (float, float), optional
            Grid spacing ``dx`` or ``(dx, dy)`` (m), > 0.
        origin : (float, float), optional
            ``(ox, oy)``, position of element ``[0, 0]`` (m).
        z_scale : float, optional
            Factor applied to ``z``, > 0.
        restitution : float or array_like, shape (ny, nx), optional
            μ in (0, 1], one value or one per grid point; a patch's μ is the mean of its three
            vertices' values (section 2).

        Returns
        -------
        Terrain

        Raises
        ------
        MissionError
            ``terrain.z`` (not 2-D, smaller than 2 x 2, non-finite), ``terrain.cell_size``,
            ``terrain.origin``, ``terrain.z_scale``, ``terrain.restitution``.
        """
        try:
            zz = np.asarray(z, dtype=float)
        except (TypeError, ValueError):
            raise MissionError("terrain.z: expected a 2-D array of heights") from None
        if zz.ndim != 2:
            raise MissionError(f"terrain.z: expected a 2-D grid of heights, got shape {zz.shape}")
        ny, nx = zz.shape
        if ny < 2 or nx < 2:
            raise MissionError(f"terrain.z: the grid must be at least 2 x 2, got {ny} x {nx}")
        fin = np.isfinite(zz)
        if not fin.all():
            j, i = np.argwhere(~fin)[0]
            raise MissionError(f"terrain.z: non-finite height {float(zz[j, i])!r} at row {j}, "
                               f"column {i}")
        cs = np.atleast_1d(np.asarray(cell_size, dtype=object))
        if cs.shape == (1,):
            cs = np.array([cs[0], cs[0]], dtype=object)
        if cs.shape != (2,):
            raise MissionError(f"terrain.cell_size: expected a number or [dx, dy], got "
                               f"{cell_size!r}")
        dx = _finite_positive(cs[0], "terrain.cell_size")
        dy = _finite_positive(cs[1], "terrain.cell_size")
        o = _finite_vector(origin, 2, "terrain.origin")
        zs = _finite_positive(z_scale, "terrain.z_scale")
        mu_pt = _check_restitution(restitution, (ny, nx))
        zg = zz * zs if zs != 1.0 else zz.copy()
        ox, oy = float(o[0]), float(o[1])
        verts = np.empty((ny, nx, 3))
        verts[:, :, 0] = ox + dx * np.arange(nx)[None, :]
        verts[:, :, 1] = oy + dy * np.arange(ny)[:, None]
        verts[:, :, 2] = zg
        verts = verts.reshape(-1, 3)
        vid = np.arange(ny * nx, dtype=np.int64).reshape(ny, nx)
        v00 = vid[:-1, :-1].ravel()
        v10 = vid[:-1, 1:].ravel()
        v11 = vid[1:, 1:].ravel()
        v01 = vid[1:, :-1].ravel()
        nc = v00.size
        tris = np.empty((2 * nc, 3), dtype=np.int64)
        tris[0::2, 0] = v00
        tris[0::2, 1] = v10
        tris[0::2, 2] = v11
        tris[1::2, 0] = v00
        tris[1::2, 1] = v11
        tris[1::2, 2] = v01
        z00 = zg[:-1, :-1].ravel()
        z10 = zg[:-1, 1:].ravel()
        z11 = zg[1:, 1:].ravel()
        z01 = zg[1:, :-1].ravel()
        grad = np.empty((2 * nc, 2))
        grad[0::2, 0] = (z10 - z00) / dx
        grad[0::2, 1] = (z11 - z10) / dy
        grad[1::2, 0] = (z11 - z01) / dx
        grad[1::2, 1] = (z01 - z00) / dy
        if np.ptp(mu_pt) == 0.0:
            mu = np.full(2 * nc, float(mu_pt.flat[0]))
        else:
            m00 = mu_pt[:-1, :-1].ravel()
            m11 = mu_pt[1:, 1:].ravel()
            mu = np.empty(2 * nc)
            mu[0::2] = (m00 + mu_pt[:-1, 1:].ravel() + m11) / 3.0
            mu[1::2] = (m00 + m11 + mu_pt[1:, :-1].ravel()) / 3.0
        zg = _readonly(zg)
        impl = {"ox": ox, "oy": oy, "dx": dx, "dy": dy, "nx": nx, "ny": ny, "z": zg}
        return cls(kind="heightmap", vertices=verts, triangles=tris, grad=grad, restitution=mu,
                   bounds=(ox, ox + (nx - 1) * dx, oy, oy + (ny - 1) * dy), impl=impl)

    @staticmethod
    def load_grid(path, key=None, field="terrain.file") -> np.ndarray:
        """Read a 2-D grid (heights, or per-point restitution) from a file.

        Parameters
        ----------
        path : str or path-like
            ``.npy``, ``.npz`` (the first array, or ``key``) or ``.csv`` (comma or whitespace
            separated, ``#`` comments). Rows run along +y, columns along +x.
        key : str, optional
            Array name inside an ``.npz`` file.
        field : str, optional
            Field named in error messages.

        Returns
        -------
        ndarray, shape (ny, nx)

        Raises
        ------
        MissionError
            ``terrain.file: ...`` (or ``field``) for a missing or unreadable file, an unknown
            extension, a missing key, a grid that is not 2-D or has non-finite values.
        """
        p = os.fspath(path)
        if not os.path.isfile(p):
            raise MissionError(f"{field}: no such file: {p}")
        ext = os.path.splitext(p)[1].lower()
        try:
            if ext == ".npy":
                arr = np.load(p, allow_pickle=False)
            elif ext == ".npz":
                with np.load(p, allow_pickle=False) as data:
                    names = list(data.files)
                    if not names:
                        raise MissionError(f"{field}: {p} holds no arrays")
                    if key is None:
                        arr = data[names[0]]
                    elif key in names:
                        arr = data[key]
                    else:
                        raise MissionError(f"{field}: {p} has no array {key!r} "
                                           f"(it has: {', '.join(names)})")
            elif ext == ".csv":
                with open(p, encoding="utf-8") as fh:
                    text = fh.read()
                body = [ln for ln in text.splitlines() if ln.strip() and
                        not ln.lstrip().startswith("#")]
                delim = "," if any("," in ln for ln in body) else None
                arr = np.loadtxt(p, delimiter=delim, ndmin=2)
            else:
                raise MissionError(f"{field}: unsupported file type {ext or '(none)'!r} for {p}; "
                                   f"use .npy, .npz or .csv")
        except MissionError:
            raise
        except Exception as exc:  # noqa: BLE001 - any reader failure becomes one clear line
            # the reader's message, without what it quotes of the file (which may be any text)
            why = " ".join(re.sub(r"b?'[^']*'|b?\"[^\"]*\"", "…", str(exc)).split())[:160]
            raise MissionError(f"{field}: cannot read {p}: {why or type(exc).__name__}") from None
        try:
            arr = np.asarray(arr, dtype=float)
        except (TypeError, ValueError):
            raise MissionError(f"{field}: {p} does not hold numbers") from None
        if arr.ndim != 2:
            raise MissionError(f"{field}: expected a 2-D grid in {p}, got shape {arr.shape}")
        fin = np.isfinite(arr)
        if not fin.all():
            j, i = np.argwhere(~fin)[0]
            raise MissionError(f"{field}: non-finite value {float(arr[j, i])!r} at row {j}, "
                               f"column {i} of {p}")
        return arr

    # ------------------------------------------------------------------ point queries

    def _xy(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return np.broadcast_arrays(x, y)

    def _locate(self, x, y):
        """Patch id of each point (int64 array of the broadcast shape), -1 outside."""
        x, y = self._xy(x, y)
        kind = self.kind
        fin = np.isfinite(x) & np.isfinite(y)
        if kind == "flat":
            return np.where(fin, 0, -1).astype(np.int64)
        if kind == "heightmap":
            P = self._impl
            gx = (x - P["ox"]) / P["dx"]
            gy = (y - P["oy"]) / P["dy"]
            nx, ny = P["nx"], P["ny"]
            with np.errstate(invalid="ignore"):
                inside = (fin & (gx >= -_EDGE) & (gx <= nx - 1 + _EDGE) & (gy >= -_EDGE)
                          & (gy <= ny - 1 + _EDGE))
            gx = np.where(inside, np.maximum(gx, 0.0), 0.0)
            gy = np.where(inside, np.maximum(gy, 0.0), 0.0)
            i = np.minimum(np.floor(gx).astype(np.int64), nx - 2)
            j = np.minimum(np.floor(gy).astype(np.int64), ny - 2)
            upper = (gy - j) > (gx - i)
            k = 2 * (j * (nx - 1) + i) + upper
            return np.where(inside, k, -1)
        if kind == "profile":
            P = self._impl
            s, w = self._sw(x, y)
            st = P["s"]
            hw = P["hw"]
            with np.errstate(invalid="ignore"):
                inside = (fin & (s >= st[0] - _EDGE * (st[1] - st[0]))
                          & (s <= st[-1] + _EDGE * (st[-1] - st[-2]))
                          & (np.abs(w) <= hw * (1 + 2 * _EDGE)))
            s = np.where(inside, s, st[0])
            w = np.where(inside, w, 0.0)
            kseg = np.clip(np.searchsorted(st, s, side="right") - 1, 0, len(st) - 2)
            sf = (s - st[kseg]) / (st[kseg + 1] - st[kseg])
            wf = (w + hw) / (2.0 * hw)
            k = 2 * kseg + (wf > sf)
            return np.where(inside, k, -1)
        # points
        tri = self._impl["tri"]
        pts = np.stack([np.where(fin, x, 0.0), np.where(fin, y, 0.0)], axis=-1)
        k = tri.find_simplex(pts.reshape(-1, 2), tol=_IN_TOL).reshape(x.shape).astype(np.int64)
        return np.where(fin, k, -1)

    def _sw(self, x, y):
        P = self._impl
        ox, oy = P["origin"]
        ex, ey = P["e"]
        dx = x - ox
        dy = y - oy
        return dx * ex + dy * ey, -dx * ey + dy * ex

    def _plane_z(self, k, x, y):
        """Height of patch plane ``k`` (valid ids) at ``x, y`` (m)."""
        ref = self.vertices[self.triangles[k, 0]]
        g = self._grad[k]
        return ref[..., 2] + g[..., 0] * (x - ref[..., 0]) + g[..., 1] * (y - ref[..., 1])

    def patch_at(self, x, y) -> np.ndarray:
        """Id of the patch under each ``(x, y)`` (int), -1 outside the terrain.

        Parameters
        ----------
        x, y : array_like
            Horizontal position (m), broadcast together.

        Returns
        -------
        ndarray of int64
            Points on a shared edge get one of the patches (heightmap: the south-east triangle
            on a diagonal, the cell to the north-east on grid lines).
        """
        return self._locate(x, y)

    def contains(self, x, y) -> np.ndarray:
        """True where ``(x, y)`` (m) lies on the terrain's covered area (edges included)."""
        return self._locate(x, y) >= 0

    def height(self, x, y) -> np.ndarray:
        """Surface height ``z(x, y)`` (m); nan outside the terrain.

        Parameters
        ----------
        x, y : array_like
            Horizontal position (m), broadcast together.
        """
        x, y = self._xy(x, y)
        k = self._locate(x, y)
        ok = k >= 0
        out = np.full(x.shape, np.nan)
        if self.kind == "flat":
            out[ok] = self._impl["z"]
            return out
        out[ok] = self._plane_z(k[ok], x[ok], y[ok])
        return out

    def _per_patch(self, values, x, y, nan_shape=()):
        k = self._locate(x, y)
        ok = k >= 0
        out = np.full(k.shape + nan_shape, np.nan)
        out[ok] = values[k[ok]]
        return out

    def normal_at(self, x, y) -> np.ndarray:
        """Unit upward normal (..., 3) of the patch under ``(x, y)`` (m); nan outside."""
        return self._per_patch(self.normals, x, y, (3,))

    def slope_at(self, x, y) -> np.ndarray:
        """Inclination (rad) of the patch under ``(x, y)`` (m); nan outside."""
        return self._per_patch(self.slopes, x, y)

    def restitution_at(self, x, y) -> np.ndarray:
        """Coefficient of restitution μ of the patch under ``(x, y)`` (m); nan outside."""
        return self._per_patch(self.restitution, x, y)

    def mesh(self, bounds=None):
        """Vertices and triangles for drawing.

        Parameters
        ----------
        bounds : tuple of float, optional
            ``(xmin, xmax, ymin, ymax)`` (m) of the square drawn for a ``flat`` terrain
            (default ±100 m); ignored for the other kinds.

        Returns
        -------
        vertices : ndarray, shape (V, 3)
        triangles : ndarray, shape (T, 3)
        patch : ndarray, shape (T,)
            Patch id of each drawn triangle.
        """
        if self.kind != "flat":
            return self.vertices, self.triangles, np.arange(self.n_patches)
        x0, x1, y0, y1 = bounds if bounds is not None else (-100.0, 100.0, -100.0, 100.0)
        z0 = self._impl["z"]
        v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]], dtype=float)
        return v, np.array([[0, 1, 2], [0, 2, 3]]), np.zeros(2, dtype=np.int64)

    def _feature_size(self):
        """Typical patch size (m), for relative steps."""
        P = self._impl
        if self.kind == "heightmap":
            return min(P["dx"], P["dy"])
        if self.kind == "profile":
            return min(float(np.diff(P["s"]).min()), P["hw"])
        if self.kind == "points":
            return P["scale"]
        return 1.0

    def _edge_margin(self, k, x, y):
        """Smallest barycentric coordinate of ``(x, y)`` in patch ``k`` (scalar, pure Python)."""
        P = self._impl
        if self.kind == "flat":
            return 1.0
        if self.kind == "points":
            e = P["edge"][k].tolist()
            return min(e[0] * x + e[1] * y + e[2], e[3] * x + e[4] * y + e[5],
                       e[6] * x + e[7] * y + e[8])
        if self.kind == "heightmap":
            nx = P["nx"]
            c = k // 2
            u = (x - P["ox"]) / P["dx"] - c % (nx - 1)
            v = (y - P["oy"]) / P["dy"] - c // (nx - 1)
        else:
            s, w = self._sw(x, y)
            seg = k // 2
            st = P["s_list"]
            u = (s - st[seg]) / (st[seg + 1] - st[seg])
            v = (w + P["hw"]) / (2.0 * P["hw"])
        if k % 2:
            return min(1.0 - v, u, v - u)
        return min(1.0 - u, u - v, v)

    # ------------------------------------------------------------------ scalar ground

    def ground(self) -> Callable[[float, float], float]:
        """A fast scalar height function ``ground(x, y) -> float`` (m), nan outside.

        For the guided flight's ground-contact event (called ~10³ times per hop): pure Python,
        O(1) for ``flat``, ``heightmap`` and ``profile`` (a bisection over the stations); for
        ``points`` a short walk from the last triangle used, then
        :meth:`scipy.spatial.Delaunay.find_simplex`. Agrees with :meth:`height` to rounding.
        """
        P = self._impl
        nan = math.nan
        if self.kind == "flat":
            z0 = P["z"]

            def ground(x, y):
                return z0

            return ground
        if self.kind == "heightmap":
            ox, oy, dx, dy, nx, ny = P["ox"], P["oy"], P["dx"], P["dy"], P["nx"], P["ny"]
            item = P["z"].item
            imax, jmax = nx - 2, ny - 2
            gxmax, gymax = nx - 1 + _EDGE, ny - 1 + _EDGE

            def ground(x, y):
                gx = (x - ox) / dx
                gy = (y - oy) / dy
                if not (-_EDGE <= gx <= gxmax and -_EDGE <= gy <= gymax):
                    return nan
                i = int(gx) if gx > 0.0 else 0
                j = int(gy) if gy > 0.0 else 0
                if i > imax:
                    i = imax
                if j > jmax:
                    j = jmax
                u = gx - i
                v = gy - j
                z00 = item(j, i)
                z11 = item(j + 1, i + 1)
                if v > u:
                    z01 = item(j + 1, i)
                    return z00 + v * (z01 - z00) + u * (z11 - z01)
                z10 = item(j, i + 1)
                return z00 + u * (z10 - z00) + v * (z11 - z10)

            return ground
        if self.kind == "profile":
            ox, oy = P["origin"]
            ex, ey = P["e"]
            hw = P["hw"]
            sl, zl, ml = P["s_list"], P["z_list"], P["m_list"]
            s_lo = sl[0] - _EDGE * (sl[1] - sl[0])
            s_hi = sl[-1] + _EDGE * (sl[-1] - sl[-2])
            kmax = len(sl) - 2
            hw_t = hw * (1 + 2 * _EDGE)
            br = bisect.bisect_right

            def ground(x, y):
                dx = x - ox
                dy = y - oy
                s = dx * ex + dy * ey
                w = -dx * ey + dy * ex
                if not (s_lo <= s <= s_hi and -hw_t <= w <= hw_t):
                    return nan
                k = br(sl, s) - 1
                if k > kmax:
                    k = kmax
                elif k < 0:
                    k = 0
                return zl[k] + ml[k] * (s - sl[k])

            return ground
        # points
        tri = P["tri"]
        edge = P["edge"]
        plane = P["plane"]
        nbr = P["nbr"]
        last = [0]
        tol = -_IN_TOL

        def ground(x, y):
            k = last[0]
            for _ in range(16):
                e = edge[k].tolist()
                l0 = e[0] * x + e[1] * y + e[2]
                l1 = e[3] * x + e[4] * y + e[5]
                l2 = e[6] * x + e[7] * y + e[8]
                if l0 >= tol and l1 >= tol and l2 >= tol:
                    break
                i = 0 if (l0 <= l1 and l0 <= l2) else (1 if l1 <= l2 else 2)
                k = int(nbr[k, i])
                if k < 0:
                    break
            else:
                k = -1
            if k < 0:
                if not (math.isfinite(x) and math.isfinite(y)):
                    return nan
                k = int(tri.find_simplex(np.array([[x, y]], dtype=float), tol=_IN_TOL)[0])
                if k < 0:
                    return nan
            last[0] = k
            rx, ry, rz, a, b = plane[k].tolist()
            return rz + a * (x - rx) + b * (y - ry)

        return ground

    # ------------------------------------------------------------------ ballistic contact

    def first_contact(self, r0, v0, g, t_min=0.0, t_max=None, exclude_patch=None) -> Contact | None:
        """Exact first contact of the ballistic arc ``r(t) = r0 + v0 t + ½ (0, 0, -g) t²``.

        The arc's horizontal projection is the straight line ``r0_xy + v0_xy t``; only the
        patches under that line are visited, in the order the line crosses them (a grid walk
        for heightmaps and profiles, a Delaunay neighbour walk for survey points), and for each
        the height of the arc above the patch plane, ``h(t) = c + b t - g t²/2``, is solved for
        its descending root in closed form (no time stepping). The first root whose point lies
        inside its patch is the contact.

        Only the search window where contact is possible is walked: from when the arc descends
        through ``z_range[1]`` (if it starts above) to ``t_max`` or when it drops below
        ``z_range[0]``, clipped to the terrain's horizontal extent.

        Parameters
        ----------
        r0 : array_like, shape (3,)
            Start point (m), on or above the terrain.
        v0 : array_like, shape (3,)
            Start velocity (m/s).
        g : float
            Gravity (m/s²), > 0, along -z.
        t_min : float, optional
            Only contacts at ``t > t_min`` (s) count. A start point lying on a patch plane
            (within rounding) is taken as exactly on it, so a bounce's own start point is never
            found again while its re-landing on the same patch is.
        t_max : float, optional
            Latest time considered (s). Default: when ``z(t)`` drops below ``z_range[0]``.
        exclude_patch : int, optional
            The patch the arc starts from (a bounce's impact patch): the walk starts there and
            its plane's trivial root ``t = 0`` is discarded; its re-contact root
            ``2 (v0·n̂)/(g n_z)`` is kept. (The patch is not excluded altogether: a bounce can
            land back on the patch it left.)

        Returns
        -------
        Contact or None
            None when the arc leaves the terrain's horizontal extent (or the window closes)
            before touching it.
        """
        c, _, _ = self._contact(r0, v0, g, t_min, t_max, exclude_patch)
        return c

    def _contact(self, r0, v0, g, t_min=0.0, t_max=None, start_patch=None):
        """First contact plus, when there is none, the time the search ended and why.

        Returns ``(contact, t_end, reason)``; ``reason`` is ``"exit"`` (left the horizontal
        extent at ``t_end``), ``"bottom"`` (dropped below ``z_range[0]``) or ``"t_max"``.
        """
        r0 = np.asarray(r0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        if r0.shape != (3,) or not np.all(np.isfinite(r0)):
            raise ValueError(f"r0: expected 3 finite numbers, got {r0.tolist()}")
        if v0.shape != (3,) or not np.all(np.isfinite(v0)):
            raise ValueError(f"v0: expected 3 finite numbers, got {v0.tolist()}")
        g = float(g)
        if not (math.isfinite(g) and g > 0.0):
            raise ValueError(f"g: must be a finite number > 0, got {g!r}")
        t_max = None if t_max is None else float(t_max)
        return self._contact_arc((*r0.tolist(), *v0.tolist(), g), float(t_min), t_max,
                                 start_patch)

    def _contact_arc(self, arc, t_min, t_max, start_patch, walk="auto"):
        """:meth:`_contact` on a validated arc tuple ``(x0, y0, z0, vx, vy, vz, g)``."""
        hit, t_end, reason = self._hit_arc(arc, t_min, t_max, start_patch, walk)
        if hit is None:
            return None, t_end, reason
        return self._make_contact(arc, hit[0], hit[1]), None, None

    def _hit_arc(self, arc, t_min, t_max, start_patch, walk="auto"):
        """:meth:`_contact_arc` without building the :class:`Contact`: ``((t, patch), None,
        None)`` or ``(None, t_end, reason)``. The bounce chain's inner loop."""
        x0, y0, z0, vx, vy, vz, g = arc
        zmin, zmax = self.z_range
        margin = 1e-9 * (1.0 + abs(zmin) + abs(zmax))
        # window end: below the lowest point of the surface, or t_max
        zt = z0 + vz * t_min - 0.5 * g * t_min * t_min
        vzt = vz - g * t_min
        tb = t_min + _descend_time(zt - (zmin - margin), vzt, g)
        reason = "bottom"
        if not tb >= t_min:  # starts below the terrain's lowest point (or nan)
            return None, t_min, reason
        if t_max is not None and t_max < tb:
            tb = t_max
            reason = "t_max"
        ta = t_min
        if zt > zmax + margin:
            ta = t_min + _descend_time(zt - (zmax + margin), vzt, g)
        if self.kind == "flat":
            return self._contact_flat(x0, y0, z0, vx, vy, vz, g, t_min, tb, reason)
        # horizontal extent
        te_in, te_out = self._extent_window(x0, y0, vx, vy)
        t_lo = max(ta, te_in)
        t_hi = min(tb, te_out)
        if te_out <= tb:
            reason = "exit"
            t_end = te_out
        else:
            t_end = tb
        if t_lo > t_hi:
            return None, (max(t_min, te_out) if reason == "exit" else t_end), reason
        if self.kind == "points":
            c, t_stop = self._walk_points(arc, t_min, t_lo, t_hi, start_patch)
            if c is None and t_stop is not None and t_stop < t_end:
                return None, t_stop, "exit"
        elif self.kind == "heightmap":
            P = self._impl
            n_cells = (abs(vx) / P["dx"] + abs(vy) / P["dy"]) * (t_hi - t_lo)
            if walk == "python" or (walk == "auto" and n_cells < 40.0):
                c = self._walk_grid(arc, t_min, t_lo, t_hi, start_patch)
            else:
                k, _ = self._cells_grid(arc, t_lo, t_hi)
                c = self._best_root(k, arc, t_min, t_hi, start_patch)
        elif walk == "vector":
            k, _ = self._cells_profile(arc, t_lo, t_hi)
            c = self._best_root(k, arc, t_min, t_hi, start_patch)
        else:
            c = self._walk_profile(arc, t_min, t_lo, t_hi, start_patch)
        if c is None:
            return None, t_end, reason
        return c, None, None

    # -- helpers

    def _extent_window(self, x0, y0, vx, vy):
        P = self._impl
        lo, hi = -_INF, _INF
        if self.kind == "heightmap":
            b = self.bounds
            tx = _SLAB * P["dx"]
            ty = _SLAB * P["dy"]
            lo, hi = _slab(x0, vx, b[0] - tx, b[1] + tx, lo, hi)
            lo, hi = _slab(y0, vy, b[2] - ty, b[3] + ty, lo, hi)
            return lo, hi
        if self.kind == "profile":
            s0, w0 = self._sw(x0, y0)
            ex, ey = P["e"]
            vs = vx * ex + vy * ey
            vw = -vx * ey + vy * ex
            sl = P["s_list"]
            hw = P["hw"] * (1 + _SLAB)
            lo, hi = _slab(s0, vs, sl[0] - _SLAB * (sl[1] - sl[0]),
                           sl[-1] + _SLAB * (sl[-1] - sl[-2]), lo, hi)
            lo, hi = _slab(w0, vw, -hw, hw, lo, hi)
            return lo, hi
        # points: convex hull half-planes  m·x <= h (a few dozen: plain floats beat numpy)
        b = self.bounds
        tol = _SLAB * max(b[1] - b[0], b[3] - b[2])
        for mx, my, h in P["hull_list"]:
            md = mx * vx + my * vy
            rem = (h + tol) - (mx * x0 + my * y0)
            if md > 0.0:
                t = rem / md
                if t < hi:
                    hi = t
            elif md < 0.0:
                t = rem / md
                if t > lo:
                    lo = t
            elif rem < 0.0:
                return 1.0, 0.0
        return lo, hi

    def _contact_flat(self, x0, y0, z0, vx, vy, vz, g, t_min, tb, reason):
        c = z0 - self._impl["z"]
        if abs(c) <= self._snap:
            c = 0.0
        t = _descend_time(c, vz, g)
        if t > t_min and t <= tb:
            return (t, 0), None, None
        return None, tb, reason

    @staticmethod
    def _make_contact(arc, t, patch):
        x0, y0, z0, vx, vy, vz, g = arc
        point = np.array([x0 + vx * t, y0 + vy * t, z0 + vz * t - 0.5 * g * t * t])
        vel = np.array([vx, vy, vz - g * t])
        return Contact(t=float(t), point=point, velocity=vel, patch=int(patch))

    def _roots(self, k, arc):
        """Descending root (s) of the arc's height above each patch plane ``k``; nan if none."""
        x0, y0, z0, vx, vy, vz, g = arc
        ref = self.vertices[self.triangles[k, 0]]
        gr = self._grad[k]
        a = gr[:, 0]
        b_ = gr[:, 1]
        c = (z0 - ref[:, 2]) - a * (x0 - ref[:, 0]) - b_ * (y0 - ref[:, 1])
        c[np.abs(c) <= self._snap] = 0.0
        b = vz - a * vx - b_ * vy
        d = b * b + 2.0 * g * c
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(d)
            t = np.where(b > 0, (b + sq) / g, 2.0 * c / (sq - b))
        t[(b <= 0) & (c == 0.0)] = 0.0
        return t

    def _inside(self, k, x, y):
        """True where ``(x, y)`` lies in patch ``k`` (with a small tolerance)."""
        tol = _IN_TOL
        P = self._impl
        if self.kind == "heightmap":
            nx = P["nx"]
            cell = k // 2
            i = cell % (nx - 1)
            j = cell // (nx - 1)
            u = (x - P["ox"]) / P["dx"] - i
            v = (y - P["oy"]) / P["dy"] - j
            upper = (k % 2) == 1
            return np.where(upper,
                            (v >= u - tol) & (v <= 1 + tol) & (u >= -tol),
                            (u >= v - tol) & (u <= 1 + tol) & (v >= -tol))
        if self.kind == "profile":
            st = P["s"]
            hw = P["hw"]
            seg = k // 2
            s, w = self._sw(x, y)
            sf = (s - st[seg]) / (st[seg + 1] - st[seg])
            wf = (w + hw) / (2.0 * hw)
            upper = (k % 2) == 1
            return np.where(upper,
                            (wf >= sf - tol) & (wf <= 1 + tol) & (sf >= -tol),
                            (wf <= sf + tol) & (sf <= 1 + tol) & (wf >= -tol))
        return _inside_generic(self.vertices, self.triangles, k, x, y, tol)

    def _best_root(self, k, arc, t_min, t_hi, start_patch):
        """Earliest valid root among candidate patches ``k`` (listed in crossing order)."""
        x0, y0, z0, vx, vy, vz, g = arc
        t = self._roots(k, arc)
        if start_patch is not None:
            t[(k == start_patch) & (t <= 0.0)] = np.nan
        with np.errstate(invalid="ignore"):
            ok = (t > t_min) & (t <= t_hi * (1 + 1e-12) + 1e-300)
        if not ok.any():
            return None
        idx = np.flatnonzero(ok)
        tt = t[idx]
        ins = self._inside(k[idx], x0 + vx * tt, y0 + vy * tt)
        if not ins.any():
            return None
        idx = idx[ins]
        tt = tt[ins]
        tbest = tt.min()
        tie = tt <= tbest + 1e-12 * (1.0 + tbest)
        m = int(np.argmax(tie))  # first in crossing order among ties: the approach side
        return float(tt[m]), int(k[idx[m]])

    def _cells_grid(self, arc, t_lo, t_hi):
        """Patches of the grid cells crossed by the horizontal line in ``[t_lo, t_hi]``."""
        x0, y0, z0, vx, vy, vz, g = arc
        P = self._impl
        nx, ny = P["nx"], P["ny"]
        gx0 = (x0 - P["ox"]) / P["dx"]
        gy0 = (y0 - P["oy"]) / P["dy"]
        gvx = vx / P["dx"]
        gvy = vy / P["dy"]
        parts = [np.array([t_lo, t_hi])]
        for p0, pv in ((gx0, gvx), (gy0, gvy)):
            if pv != 0.0:
                a = p0 + pv * t_lo
                b = p0 + pv * t_hi
                lo, hi = (a, b) if a <= b else (b, a)
                ks = np.arange(math.floor(lo) + 1, math.ceil(hi), dtype=float)
                if ks.size:
                    parts.append((ks - p0) / pv)
        ts = np.sort(np.concatenate(parts)) if len(parts) > 1 else parts[0]
        tm = 0.5 * (ts[:-1] + ts[1:])
        i = np.clip(np.floor(gx0 + gvx * tm).astype(np.int64), 0, nx - 2)
        j = np.clip(np.floor(gy0 + gvy * tm).astype(np.int64), 0, ny - 2)
        cell = j * (nx - 1) + i
        k = np.empty(2 * cell.size, dtype=np.int64)
        k[0::2] = 2 * cell
        k[1::2] = 2 * cell + 1
        return k, ts

    def _walk_grid(self, arc, t_min, t_lo, t_hi, start_patch):
        """Scalar grid walk (DDA) for short arcs: cell by cell in crossing order.

        Same planes, roots and inside tests as the vectorized :meth:`_cells_grid` +
        :meth:`_best_root`; without numpy's per-call overhead it is faster for the few cells
        a bounce crosses.
        """
        x0, y0, z0, vx, vy, vz, g = arc
        P = self._impl
        ox, oy, dx, dy, nx, ny = P["ox"], P["oy"], P["dx"], P["dy"], P["nx"], P["ny"]
        item = P["z"].item
        snap = self._snap
        tol = _IN_TOL
        tlim = t_hi * (1 + 1e-12) + 1e-300
        gx0 = (x0 - ox) / dx
        gy0 = (y0 - oy) / dy
        gvx = vx / dx
        gvy = vy / dy
        i = min(max(math.floor(gx0 + gvx * t_lo), 0), nx - 2)
        j = min(max(math.floor(gy0 + gvy * t_lo), 0), ny - 2)
        si = 1 if gvx > 0 else -1
        sj = 1 if gvy > 0 else -1
        for _ in range(2 * (nx + ny) + 8):
            xi = ox + dx * i
            yj = oy + dy * j
            z00 = item(j, i)
            z10 = item(j, i + 1)
            z01 = item(j + 1, i)
            z11 = item(j + 1, i + 1)
            cell2 = 2 * (j * (nx - 1) + i)
            best_t = _INF
            best_k = -1
            for upper in (0, 1):
                if upper:
                    a = (z11 - z01) / dx
                    b_ = (z01 - z00) / dy
                else:
                    a = (z10 - z00) / dx
                    b_ = (z11 - z10) / dy
                c = (z0 - z00) - a * (x0 - xi) - b_ * (y0 - yj)
                if abs(c) <= snap:
                    c = 0.0
                t = _descend_time(c, vz - a * vx - b_ * vy, g)
                k = cell2 + upper
                if k == start_patch and t <= 0.0:
                    continue
                if not (t > t_min and t <= tlim and t < best_t):
                    continue
                u = (x0 + vx * t - ox) / dx - i
                v = (y0 + vy * t - oy) / dy - j
                if upper:
                    ok = v >= u - tol and v <= 1 + tol and u >= -tol
                else:
                    ok = u >= v - tol and u <= 1 + tol and v >= -tol
                if ok:
                    best_t = t
                    best_k = k
            if best_k >= 0:
                return best_t, best_k
            # next grid line crossed; a step off the grid ends that axis (a line on the outer
            # edge, within the extent tolerance, stays in the boundary cells)
            tx = ((i + (si > 0)) - gx0) / gvx if gvx != 0.0 and 0 <= i + si <= nx - 2 else _INF
            ty = ((j + (sj > 0)) - gy0) / gvy if gvy != 0.0 and 0 <= j + sj <= ny - 2 else _INF
            t_next = tx if tx < ty else ty
            if t_next >= t_hi:
                return None
            if tx <= ty:
                i += si
            if ty <= tx:
                j += sj
        return self._contact_brute(arc, t_min, t_hi)  # pragma: no cover - walk guard

    def _cells_profile(self, arc, t_lo, t_hi):
        """Patches of the profile segments crossed in ``[t_lo, t_hi]``, in crossing order."""
        x0, y0, z0, vx, vy, vz, g = arc
        P = self._impl
        st = P["s"]
        ex, ey = P["e"]
        s0, _ = self._sw(x0, y0)
        vs = vx * ex + vy * ey
        sa = s0 + vs * t_lo
        sb = s0 + vs * t_hi
        nseg = len(st) - 1
        ka, kb = np.clip(np.searchsorted(st, [sa, sb], side="right") - 1, 0, nseg - 1)
        seg = np.arange(ka, kb + 1) if ka <= kb else np.arange(ka, kb - 1, -1)
        k = np.empty(2 * seg.size, dtype=np.int64)
        k[0::2] = 2 * seg
        k[1::2] = 2 * seg + 1
        return k, None

    def _walk_profile(self, arc, t_min, t_lo, t_hi, start_patch):
        """Scalar version of :meth:`_cells_profile` + :meth:`_best_root` (same segments,
        planes, roots, inside tests and tie rule, in plain floats; a bounce crosses a few)."""
        x0, y0, z0, vx, vy, vz, g = arc
        P = self._impl
        st = P["s_list"]
        ex, ey = P["e"]
        ox, oy = P["origin"]
        hw = P["hw"]
        planes = P["seg_plane"]
        snap = self._snap
        tol = _IN_TOL
        s0 = (x0 - ox) * ex + (y0 - oy) * ey
        vs = vx * ex + vy * ey
        nseg = len(st) - 1
        ka = min(max(bisect.bisect_right(st, s0 + vs * t_lo) - 1, 0), nseg - 1)
        kb = min(max(bisect.bisect_right(st, s0 + vs * t_hi) - 1, 0), nseg - 1)
        step = 1 if ka <= kb else -1
        tlim = t_hi * (1 + 1e-12) + 1e-300
        hits = []
        for seg in range(ka, kb + step, step):
            rx, ry, rz, a, b_ = planes[seg]
            c = (z0 - rz) - a * (x0 - rx) - b_ * (y0 - ry)
            if abs(c) <= snap:
                c = 0.0
            b = vz - a * vx - b_ * vy
            d = b * b + 2.0 * g * c
            if d < 0.0:
                continue
            sq = math.sqrt(d)
            if b > 0:
                t = (b + sq) / g
            elif c == 0.0:
                t = 0.0
            else:
                t = 2.0 * c / (sq - b)
            xt = x0 + vx * t
            yt = y0 + vy * t
            dx = xt - ox
            dy = yt - oy
            sf = (dx * ex + dy * ey - st[seg]) / (st[seg + 1] - st[seg])
            wf = (-dx * ey + dy * ex + hw) / (2.0 * hw)
            for k in (2 * seg, 2 * seg + 1):
                if k == start_patch and t <= 0.0:
                    continue
                if not (t > t_min and t <= tlim):
                    continue
                if k & 1:
                    ok = wf >= sf - tol and wf <= 1 + tol and sf >= -tol
                else:
                    ok = wf <= sf + tol and sf <= 1 + tol and wf >= -tol
                if ok:
                    hits.append((t, k))
        if not hits:
            return None
        tbest = min(h[0] for h in hits)
        for t, k in hits:  # first in crossing order among ties: the approach side
            if t <= tbest + 1e-12 * (1.0 + tbest):
                return t, k
        return None  # pragma: no cover

    def _patch_xy(self, x, y):
        """:meth:`patch_at` of one point, in plain floats (the same tests and tolerances)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return -1
        kind = self.kind
        P = self._impl
        if kind == "flat":
            return 0
        if kind == "heightmap":
            nx, ny = P["nx"], P["ny"]
            gx = (x - P["ox"]) / P["dx"]
            gy = (y - P["oy"]) / P["dy"]
            if not (gx >= -_EDGE and gx <= nx - 1 + _EDGE and gy >= -_EDGE
                    and gy <= ny - 1 + _EDGE):
                return -1
            gx = max(gx, 0.0)
            gy = max(gy, 0.0)
            i = min(math.floor(gx), nx - 2)
            j = min(math.floor(gy), ny - 2)
            return 2 * (j * (nx - 1) + i) + ((gy - j) > (gx - i))
        if kind == "profile":
            st = P["s_list"]
            hw = P["hw"]
            s, w = self._sw(x, y)
            if not (s >= st[0] - _EDGE * (st[1] - st[0]) and s <= st[-1] + _EDGE * (st[-1] - st[-2])
                    and abs(w) <= hw * (1 + 2 * _EDGE)):
                return -1
            kseg = min(max(bisect.bisect_right(st, s) - 1, 0), len(st) - 2)
            sf = (s - st[kseg]) / (st[kseg + 1] - st[kseg])
            wf = (w + hw) / (2.0 * hw)
            return 2 * kseg + (wf > sf)
        return int(P["tri"].find_simplex(np.array([[x, y]], dtype=float), tol=_IN_TOL)[0])

    def _plane_z1(self, k, x, y):
        """:meth:`_plane_z` of one valid patch at one point (plain floats)."""
        P = self._impl
        if self.kind == "points":
            rx, ry, rz, a, b = P["plane"][k].tolist()
        else:
            rx, ry, rz = self.vertices[self.triangles[k, 0]].tolist()
            a, b = self._grad[k].tolist()
        return rz + a * (x - rx) + b * (y - ry)

    def _walk_points(self, arc, t_min, t_lo, t_hi, start_patch):
        """Delaunay neighbour walk along the horizontal line from ``t_lo`` to ``t_hi``.

        Returns ``(contact, None)`` or ``(None, t_exit)`` where ``t_exit`` is when the line
        left the hull (None if the window closed first).
        """
        x0, y0, z0, vx, vy, vz, g = arc
        P = self._impl
        edge = P["edge"]
        nbr = P["nbr"]
        plane = P["plane"]
        snap = self._snap
        xs = x0 + vx * t_lo
        ys = y0 + vy * t_lo
        k = -1
        if start_patch is not None and 0 <= start_patch < self.n_patches:
            e = edge[start_patch].tolist()
            if min(e[0] * xs + e[1] * ys + e[2], e[3] * xs + e[4] * ys + e[5],
                   e[6] * xs + e[7] * ys + e[8]) >= -_IN_TOL:
                k = int(start_patch)
        if k < 0:
            tri = P["tri"]
            k = int(tri.find_simplex(np.array([[xs, ys]]), tol=_IN_TOL)[0])
            if k < 0:  # entry point on the hull edge: step slightly inside
                tt = t_lo + 1e-9 * (t_hi - t_lo)
                k = int(tri.find_simplex(np.array([[x0 + vx * tt, y0 + vy * tt]]), tol=_IN_TOL)[0])
                if k < 0:
                    return None, t_lo
        tc = t_lo
        tol = _IN_TOL
        limit = self.n_patches + 16
        for _ in range(limit):
            e = edge[k].tolist()
            # exit time of the line from triangle k: first barycentric coordinate to reach 0
            t_out = _INF
            i_out = -1
            for i in (0, 3, 6):
                beta = e[i] * vx + e[i + 1] * vy
                if beta < 0.0:
                    te = -(e[i] * x0 + e[i + 1] * y0 + e[i + 2]) / beta
                    if te < t_out:
                        t_out = te
                        i_out = i // 3
            # descending root of the arc above the plane of k
            rx, ry, rz, a, b_ = plane[k].tolist()
            c = (z0 - rz) - a * (x0 - rx) - b_ * (y0 - ry)
            if abs(c) <= snap:
                c = 0.0
            b = vz - a * vx - b_ * vy
            t = _descend_time(c, b, g)
            if k == start_patch and t <= 0.0:
                t = math.nan
            if t > t_min and t <= t_hi * (1 + 1e-12) + 1e-300:
                xt = x0 + vx * t
                yt = y0 + vy * t
                if (e[0] * xt + e[1] * yt + e[2] >= -tol and e[3] * xt + e[4] * yt + e[5] >= -tol
                        and e[6] * xt + e[7] * yt + e[8] >= -tol):
                    return (t, k), None
            if t_out >= t_hi:
                return None, None
            nb = int(nbr[k, i_out])
            if nb < 0:
                return None, max(t_out, tc)
            k = nb
            tc = max(tc, t_out)
        # pathological walk (should not happen on a Delaunay mesh): exact brute force
        c = self._contact_brute(arc, t_min, t_hi)
        return c, None

    def _contact_brute(self, arc, t_min, t_hi):
        """Earliest root over every patch: ``(t, patch)`` or None."""
        k = np.arange(self.n_patches)
        x0, y0, z0, vx, vy, vz, g = arc
        t = self._roots(k, arc)
        with np.errstate(invalid="ignore"):
            ok = (t > t_min) & (t <= t_hi)
        idx = np.flatnonzero(ok)
        tt = t[idx]
        ins = _inside_generic(self.vertices, self.triangles, idx, x0 + vx * tt, y0 + vy * tt,
                              _IN_TOL)
        if not ins.any():
            return None
        m = int(np.argmin(np.where(ins, tt, np.inf)))
        return float(tt[m]), int(idx[m])

    def first_contact_bruteforce(self, r0, v0, g, t_min=0.0, t_max=None) -> Contact | None:
        """Reference for :meth:`first_contact`: the quadratic solved on *every* patch.

        Exact but O(M) per call; kept for tests and the benchmark baseline. Arguments as in
        :meth:`first_contact`.
        """
        r0 = np.asarray(r0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        arc = (*r0.tolist(), *v0.tolist(), float(g))
        if self.kind == "flat":
            return self.first_contact(r0, v0, g, t_min, t_max)
        zmin = self.z_range[0]
        c0 = r0[2] - (zmin - 1e-9 * (1 + abs(zmin)))
        tb = _descend_time(float(c0), float(v0[2]), float(g))
        if t_max is not None:
            tb = min(tb, float(t_max))
        hit = self._contact_brute(arc, float(t_min), tb)
        return None if hit is None else self._make_contact(arc, hit[0], hit[1])


def _inside_generic(verts, tris, k, x, y, tol):
    p0 = verts[tris[k, 0]]
    p1 = verts[tris[k, 1]]
    p2 = verts[tris[k, 2]]
    e1x = p1[:, 0] - p0[:, 0]
    e1y = p1[:, 1] - p0[:, 1]
    e2x = p2[:, 0] - p0[:, 0]
    e2y = p2[:, 1] - p0[:, 1]
    det = e1x * e2y - e2x * e1y
    qx = x - p0[:, 0]
    qy = y - p0[:, 1]
    l1 = (qx * e2y - e2x * qy) / det
    l2 = (e1x * qy - qx * e1y) / det
    return (l1 >= -tol) & (l2 >= -tol) & (1.0 - l1 - l2 >= -tol)


def _plane_and_edges(pts, simp):
    """Plane gradients ``(A, B)`` and barycentric edge functions of CCW triangles.

    ``edge[k, 3i:3i+3] = (a, b, c)`` with ``λ_i(x, y) = a x + b y + c`` the barycentric coordinate
    of vertex ``i`` (1 at the vertex, 0 on the opposite edge).
    """
    p = pts[simp]  # (M, 3, 3)
    x0, y0, z0 = p[:, 0, 0], p[:, 0, 1], p[:, 0, 2]
    e1 = p[:, 1] - p[:, 0]
    e2 = p[:, 2] - p[:, 0]
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    A = (e1[:, 2] * e2[:, 1] - e2[:, 2] * e1[:, 1]) / det
    B = (e1[:, 0] * e2[:, 2] - e2[:, 0] * e1[:, 2]) / det
    del x0, y0, z0
    edge = np.empty((len(simp), 9))
    for i in range(3):
        pa = p[:, (i + 1) % 3]
        pb = p[:, (i + 2) % 3]
        a = -(pb[:, 1] - pa[:, 1]) / det
        b = (pb[:, 0] - pa[:, 0]) / det
        edge[:, 3 * i] = a
        edge[:, 3 * i + 1] = b
        edge[:, 3 * i + 2] = -(a * pa[:, 0] + b * pa[:, 1])
    return np.stack([A, B], axis=1), edge


def _hull_halfplanes(xy, hull_edges):
    """Outward half-planes ``mx x + my y <= h`` of the convex hull."""
    a = xy[hull_edges[:, 0]]
    b = xy[hull_edges[:, 1]]
    mx = b[:, 1] - a[:, 1]
    my = -(b[:, 0] - a[:, 0])
    nrm = np.hypot(mx, my)
    mx /= nrm
    my /= nrm
    h = mx * a[:, 0] + my * a[:, 1]
    cen = xy.mean(axis=0)
    flip = mx * cen[0] + my * cen[1] > h
    mx[flip] *= -1
    my[flip] *= -1
    h[flip] *= -1
    return (_readonly(mx), _readonly(my), _readonly(h))
