"""Patch-plane maths shared by every meshed terrain kind.

A patch ``k`` is the triangle of a plane ``z = z_k + A_k (x - x_k) + B_k (y - y_k)`` through its
first vertex; its unit normal is ``(-A, -B, 1) / sqrt(1 + A² + B²)`` and its slope
``atan(hypot(A, B))`` (section 2). Along a ballistic arc ``r(t) = r0 + v0 t + ½ (0, 0, -g) t²``
the height above that plane is ``h(t) = c + b t - g t²/2`` with ``c = z0 - z_plane(x0, y0)`` and
``b = v_z - A v_x - B v_y``; the contact is its descending root, solved in closed form here, in
plain floats (:func:`descend_time`, the scalar walks) and over arrays (:func:`descend_times`,
the batched walks and the brute force), with the same cancellation-free formula.

Conventions: x east, y north, z up, metres, seconds.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["IN_TOL", "EDGE", "SLAB", "readonly", "plane_normals", "patch_restitution",
           "descend_time", "descend_times", "slab", "slabs", "plane_and_edges",
           "inside_triangles", "hull_halfplanes", "first_tie", "clear_interval"]

INF = math.inf
#: barycentric / cell-fraction tolerance of the inside tests (dimensionless)
IN_TOL = 1e-10
#: the same tolerance on the outer edge of grids and profiles (cell fractions), so that a
#: contact accepted by the inside test is also on the terrain for ``height()``/``patch_at()``
EDGE = IN_TOL
#: looser tolerance of the extent clipping of the contact search (cell fractions / relative)
SLAB = 1e-8
#: relative time within which two roots tie; the first in crossing order (the approach side) wins
TIE = 1e-12


def readonly(a):
    """``a`` as a contiguous read-only array."""
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def plane_normals(grad):
    """Unit upward normals (M, 3) of planes with gradients ``grad`` (M, 2) = ``(A, B)``."""
    a, b = grad[:, 0], grad[:, 1]
    inv = 1.0 / np.sqrt(1.0 + a * a + b * b)
    normals = np.empty((len(grad), 3))
    normals[:, 0] = -a * inv
    normals[:, 1] = -b * inv
    normals[:, 2] = inv
    return normals


def patch_restitution(mu_vertex, triangles):
    """Restitution of each patch: the mean of its three vertices' values (section 2)."""
    return np.asarray(mu_vertex, dtype=float).reshape(-1)[triangles].mean(axis=1)


def descend_time(c, vz, g):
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


def descend_times(c, vz, g):
    """:func:`descend_time` over arrays ``c``, ``vz`` (broadcast), the same formula."""
    d = vz * vz + 2.0 * g * c
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(d)
        den = sq - vz
        t = np.where(vz > 0.0, (vz + sq) / g, np.where(den > 0.0, 2.0 * c / den, 0.0))
    return np.where(d < 0.0, np.nan, t)


def slab(p, v, lo, hi, t0, t1):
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


def slabs(p, v, lo, hi, t0, t1):
    """:func:`slab` over arrays ``p``, ``v``, ``t0``, ``t1`` (scalar or array ``lo``, ``hi``)."""
    still = v == 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        ta = (lo - p) / v
        tb = (hi - p) / v
    a = np.minimum(ta, tb)
    b = np.maximum(ta, tb)
    out = (p < lo) | (p > hi)
    n0 = np.where(still, np.where(out, 1.0, t0), np.maximum(t0, a))
    n1 = np.where(still, np.where(out, 0.0, t1), np.minimum(t1, b))
    return n0, n1


def plane_and_edges(pts, simp):
    """Plane gradients ``(A, B)`` and barycentric edge functions of CCW triangles.

    ``edge[k, 3i:3i+3] = (a, b, c)`` with ``λ_i(x, y) = a x + b y + c`` the barycentric coordinate
    of vertex ``i`` (1 at the vertex, 0 on the opposite edge).
    """
    p = pts[simp]  # (M, 3, 3)
    e1 = p[:, 1] - p[:, 0]
    e2 = p[:, 2] - p[:, 0]
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    A = (e1[:, 2] * e2[:, 1] - e2[:, 2] * e1[:, 1]) / det
    B = (e1[:, 0] * e2[:, 2] - e2[:, 0] * e1[:, 2]) / det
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


def inside_triangles(verts, tris, k, x, y, tol):
    """True where ``(x, y)`` lies in triangle ``k`` of ``verts[tris]`` (barycentric, ``tol``)."""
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


def hull_halfplanes(xy, hull_edges):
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
    return (readonly(mx), readonly(my), readonly(h))


def inner_box(hull, center, bounds):
    """An axis-aligned box inside the convex hull ``mx x + my y <= h`` (:func:`hull_halfplanes`):
    the bounding box ``bounds`` shrunk about ``center`` (a point inside) until its corners are
    inside; ``(x0, x1, y0, y1)`` (m), or None when it shrinks to nothing. A point strictly in it
    is strictly inside the hull (convexity), so a line segment with both ends in it never
    leaves the hull."""
    mx, my, h = (np.asarray(a, dtype=float) for a in hull)
    cx, cy = float(center[0]), float(center[1])
    corners = np.array([[bounds[0], bounds[2]], [bounds[0], bounds[3]], [bounds[1], bounds[2]],
                        [bounds[1], bounds[3]]]) - (cx, cy)

    def inside(s):
        p = (cx, cy) + s * corners
        return bool(np.all(p[:, :1] * mx + p[:, 1:] * my <= h))

    lo, hi = 0.0, 1.0
    if inside(hi):
        lo = hi
    else:
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if inside(mid) else (lo, mid)
    if lo <= 0.0:
        return None
    x0, y0 = (cx, cy) + lo * corners[0]
    x1, y1 = (cx, cy) + lo * corners[3]
    return (float(x0), float(x1), float(y0), float(y1))


def first_tie(t):
    """Per row of ``t`` (R, C) (roots, ``inf`` where none, columns in crossing order): the
    column of the first root within :data:`TIE` of the row's earliest, and that root.

    The rule of the scalar walks: the earliest root, ties going to the approach side.
    """
    tbest = t.min(axis=1)
    m = np.argmax(t <= (tbest + TIE * (1.0 + tbest))[:, None], axis=1)
    return m, t[np.arange(len(t)), m]


def clear_interval(z0, vz, g, top, t_lo, t_hi):
    """When arcs starting below ``top`` rise above it: ``(t_up, t_down, split)``.

    Between ``t_up`` and ``t_down`` the arc ``z0 + vz t - g t²/2`` is above ``top`` (m), so it
    cannot touch a terrain whose highest point is below ``top``; ``split`` marks the arcs for
    which that interval lies inside their search window ``[t_lo, t_hi]``.
    """
    c = z0 - top
    d = vz * vz + 2.0 * g * c
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(d)
        t_up = (vz - sq) / g
        t_dn = (vz + sq) / g
        split = (c < 0.0) & (d > 0.0) & (t_up > t_lo) & (t_dn < t_hi)
    return t_up, t_dn, split
