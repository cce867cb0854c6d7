"""Survey-point terrain: scattered points, Delaunay-triangulated (section 2, after Ettlin &
Bleuler).

The contact search is a Delaunay neighbour walk along the arc's horizontal line: from the
triangle under the line's entry, through the edge the line leaves by, to the neighbour across it.
"""

from __future__ import annotations

import math

import numpy as np

from ...fields import COORD, Key, KindKeys, point, point_list
from .base import Terrain, register_kind
from .checks import SectionFieldError, check_restitution, finite_rows
from .keys import RESTITUTION, restitution_per
from .patches import (
    IN_TOL,
    SLAB,
    clear_interval,
    descend_time,
    descend_times,
    hull_halfplanes,
    inner_box,
    patch_restitution,
    plane_and_edges,
    readonly,
)

__all__ = ["PointsTerrain"]

_INF = math.inf
# the batched walk hands its last few unfinished walks to the scalar walk (cheaper than a numpy
# step over a handful of arcs)
_TAIL = 8


def _from_file(src):
    """A mission file's ``terrain: {type: points, ...}``."""
    pts, mu = src.values["points"], src.values["restitution"]
    terrain = src.make(PointsTerrain.build, np.array(pts, dtype=float), mu)
    return terrain, {"type": "points", "points": pts, "restitution": mu}


def _extent(spec, x, y, box):
    return f"the convex hull of the survey points, within {box}"


@register_kind
class PointsTerrain(Terrain):
    """Delaunay-triangulated survey points (:meth:`build`)."""

    kind = "points"
    mission_keys = KindKeys(
        keys=(
            Key("points", point_list(point(3, "[x, y, z]", **COORD), 3,
                                     "a list of at least 3 [x, y, z] points"),
                required=True, note="not collinear, no two with the same x, y",
                doc="m, survey points, Delaunay-triangulated"),
            Key("restitution", restitution_per("point", lambda v: len(v["points"])),
                value=RESTITUTION, doc="a patch's μ is the mean of its three vertices"),
        ),
        build=_from_file, extent=_extent,
        doc="scattered survey points, Delaunay-triangulated")

    @classmethod
    def build(cls, points, restitution=0.6) -> PointsTerrain:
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
        PointsTerrain
            Patch ``k`` is the ``k``-th Delaunay simplex (re-oriented counter-clockwise).

        Raises
        ------
        SectionFieldError
            ``points`` (shape, fewer than 3, collinear), ``points[i]`` (non-finite, duplicate),
            ``restitution``.
        """
        from scipy.spatial import Delaunay, QhullError

        pts = finite_rows(points, 3, "points", "[x, y, z] points", 3, "points")
        xy = pts[:, :2]
        order = np.lexsort((xy[:, 1], xy[:, 0]))
        sx = xy[order]
        dup = np.all(sx[1:] == sx[:-1], axis=1)
        if dup.any():
            a, b = sorted((int(order[np.argmax(dup)]), int(order[np.argmax(dup) + 1])))
            raise SectionFieldError(f"points[{b}]", f"same x, y as terrain.points[{a}] "
                                                    f"({xy[b, 0]:g}, {xy[b, 1]:g})")
        c = xy - xy.mean(axis=0)
        sv = np.linalg.svd(c, compute_uv=False)
        if sv[0] == 0.0 or sv[1] <= 1e-10 * sv[0]:
            raise SectionFieldError("points", "all points are collinear in x, y; a surface "
                                              "needs at least 3 points not on one line")
        mu_pt = check_restitution(restitution, (len(pts),))
        try:
            tri = Delaunay(xy)
        except QhullError as exc:  # pragma: no cover - guarded by the checks above
            raise SectionFieldError("points", f"triangulation failed: {exc}") from None
        if len(tri.coplanar):
            i = int(tri.coplanar[0, 0])
            raise SectionFieldError(f"points[{i}]", "left out of the triangulation (too close "
                                                    "to another point)")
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
            raise SectionFieldError("points", "nearly collinear points give a degenerate "
                                              "(zero-area) patch")
        grad, edge = plane_and_edges(pts, simp)
        mu = patch_restitution(mu_pt, simp)
        hull = hull_halfplanes(xy, tri.convex_hull)
        box = (xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max())
        impl = {"tri": tri, "nbr": readonly(nbr), "edge": readonly(edge), "hull": hull,
                "hull_list": list(zip(*(a.tolist() for a in hull), strict=True)),
                "inner": inner_box(hull, xy.mean(axis=0), box),
                "plane": readonly(np.concatenate([pts[simp[:, 0]], grad], axis=1)),
                # the same tables a row per coefficient: batches gather contiguous rows
                "edge_t": readonly(np.ascontiguousarray(edge.T)),
                "scale": float(np.sqrt(np.abs(det).mean()))}
        return cls(vertices=pts, triangles=simp, grad=grad, restitution=mu,
                   bounds=box, impl=impl)

    # ------------------------------------------------------------------ point queries

    def _find(self, x, y):
        """Delaunay triangle of each finite point (int64 array), -1 outside.

        :meth:`scipy.spatial.Delaunay.find_simplex` walks from the previous point's triangle,
        so many points are located in a row-by-row order (near one another), then put back.
        """
        pts = np.stack([x, y], axis=-1).reshape(-1, 2)
        tri = self._impl["tri"]
        if len(pts) < 64:
            k = tri.find_simplex(pts, tol=IN_TOL)
        else:
            b = self.bounds
            row = np.floor((pts[:, 1] - b[2]) / (4.0 * self._impl["scale"]))
            snake = np.where(row % 2 == 0, pts[:, 0], -pts[:, 0])
            order = np.lexsort((snake, row))
            k = np.empty(len(pts), dtype=np.int64)
            k[order] = tri.find_simplex(pts[order], tol=IN_TOL)
        return k.reshape(np.shape(x)).astype(np.int64)

    def patch_at(self, x, y):
        x, y = self._xy(x, y)
        fin = np.isfinite(x) & np.isfinite(y)
        k = self._find(np.where(fin, x, 0.0), np.where(fin, y, 0.0))
        return np.where(fin, k, -1)

    def patch_id(self, x, y):
        if not (math.isfinite(x) and math.isfinite(y)):
            return -1
        return int(self._impl["tri"].find_simplex(np.array([[x, y]], dtype=float),
                                                  tol=IN_TOL)[0])

    def plane_height(self, k, x, y):
        rx, ry, rz, a, b = self._impl["plane"][k].tolist()
        return rz + a * (x - rx) + b * (y - ry)

    def edge_margin(self, k, x, y):
        e = self._impl["edge"][k].tolist()
        return min(e[0] * x + e[1] * y + e[2], e[3] * x + e[4] * y + e[5],
                   e[6] * x + e[7] * y + e[8])

    def edge_margins(self, k, x, y):
        e = self._impl["edge_t"].take(k, axis=1)
        return np.minimum(np.minimum(e[0] * x + e[1] * y + e[2], e[3] * x + e[4] * y + e[5]),
                          e[6] * x + e[7] * y + e[8])

    @property
    def feature_size(self):
        return self._impl["scale"]

    def ground(self):
        P = self._impl
        nan = math.nan
        tri = P["tri"]
        edge = P["edge"]
        plane = P["plane"]
        nbr = P["nbr"]
        last = [0]
        tol = -IN_TOL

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
                k = int(tri.find_simplex(np.array([[x, y]], dtype=float), tol=IN_TOL)[0])
                if k < 0:
                    return nan
            last[0] = k
            rx, ry, rz, a, b = plane[k].tolist()
            return rz + a * (x - rx) + b * (y - ry)

        return ground

    # ------------------------------------------------------------------ contact search

    def extent_window(self, x0, y0, vx, vy):
        # convex hull half-planes  m·x <= h (a few dozen: plain floats beat numpy)
        lo, hi = -_INF, _INF
        b = self.bounds
        tol = SLAB * max(b[1] - b[0], b[3] - b[2])
        for mx, my, h in self._impl["hull_list"]:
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

    def extent_windows(self, x0, y0, vx, vy):
        mx, my, h = self._impl["hull"]
        b = self.bounds
        tol = SLAB * max(b[1] - b[0], b[3] - b[2])
        md = vx[:, None] * mx + vy[:, None] * my
        rem = (h + tol) - (x0[:, None] * mx + y0[:, None] * my)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = rem / md
        hi = np.where(md > 0.0, t, _INF).min(axis=1)
        lo = np.where(md < 0.0, t, -_INF).max(axis=1)
        never = ((md == 0.0) & (rem < 0.0)).any(axis=1)
        return np.where(never, 1.0, lo), np.where(never, 0.0, hi)

    def _walk(self, arc, t_min, t_lo, t_hi, start_patch, walk):
        """Delaunay neighbour walk along the horizontal line from ``t_lo`` to ``t_hi``.

        Returns ``(hit, None)`` or ``(None, t_exit)`` where ``t_exit`` is when the line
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
                   e[6] * xs + e[7] * ys + e[8]) >= -IN_TOL:
                k = int(start_patch)
        if k < 0:
            tri = P["tri"]
            k = int(tri.find_simplex(np.array([[xs, ys]]), tol=IN_TOL)[0])
            if k < 0:  # entry point on the hull edge: step slightly inside
                tt = t_lo + 1e-9 * (t_hi - t_lo)
                k = int(tri.find_simplex(np.array([[x0 + vx * tt, y0 + vy * tt]]), tol=IN_TOL)[0])
                if k < 0:
                    return None, t_lo
        tc = t_lo
        tol = IN_TOL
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
            t = descend_time(c, b, g)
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
        return self._contact_brute(arc, t_min, t_hi), None

    def _walk_many(self, arcs, t_min, t_lo, t_hi, start_patch):
        """:meth:`_walk` over a batch: one triangle step of every unfinished walk at a time.

        The time an arc spends above the terrain's highest point is skipped: the walk covers the
        window before it, then starts again (located afresh) in the window after it; an arc that
        is off the hull by then is walked over its whole window instead, to find where it left.
        """
        x0, y0, z0, vx, vy, vz, g = arcs
        t_up, t_dn, split = clear_interval(z0, vz, g, self._top, t_lo, t_hi)
        t, k, ts = self._walk_window(arcs, t_min, t_lo, np.where(split, t_up, t_hi),
                                     start_patch)
        again = np.flatnonzero(split & (k < 0) & np.isnan(ts))
        if again.size:
            sub = tuple(a[again] for a in arcs[:6]) + (g,)
            kb = self._find(sub[0] + sub[3] * t_dn[again], sub[1] + sub[4] * t_dn[again])
            inside = kb >= 0
            j = again[inside]
            if j.size:  # (no root at t <= 0 in this window: the start patch only starts it)
                t[j], k[j], ts[j] = self._walk_window(
                    tuple(a[j] for a in arcs[:6]) + (g,), t_min, t_dn[j], t_hi[j], kb[inside])
            j = again[~inside]
            if j.size:
                t[j], k[j], ts[j] = self._walk_window(
                    tuple(a[j] for a in arcs[:6]) + (g,), t_min, t_lo[j], t_hi[j],
                    start_patch[j])
        return t, k, ts

    def _entry_patches(self, arcs, t_lo, t_hi, sp, t_stop):
        """The patch each walk enters at ``t_lo``: its start patch ``sp`` if it is on it, else
        the one found there (a step inside for an entry on the hull's edge); -1 where there is
        none, ``t_stop`` then set to ``t_lo`` in place."""
        x0, y0, z0, vx, vy, vz, g = arcs
        xs = x0 + vx * t_lo
        ys = y0 + vy * t_lo
        k = np.full(len(x0), -1, dtype=np.int64)
        has = (sp >= 0) & (sp < self.n_patches)
        if has.any():
            h = np.flatnonzero(has)
            on = self.edge_margins(sp[h], xs[h], ys[h]) >= -IN_TOL
            k[h[on]] = sp[h[on]]
        miss = np.flatnonzero(k < 0)
        if miss.size:
            k[miss] = self._find(xs[miss], ys[miss])
            miss = miss[k[miss] < 0]
        if miss.size:  # entry point on the hull edge: step slightly inside
            tt = t_lo[miss] + 1e-9 * (t_hi[miss] - t_lo[miss])
            k[miss] = self._find(x0[miss] + vx[miss] * tt, y0[miss] + vy[miss] * tt)
            out = miss[k[miss] < 0]
            t_stop[out] = t_lo[out]
        return k

    def _walk_window(self, arcs, t_min, t_lo, t_hi, start_patch):
        """The batched neighbour walk over ``[t_lo, t_hi]``: ``(t, patch, t_stop)`` arrays."""
        x0, y0, z0, vx, vy, vz, g = arcs
        P = self._impl
        edge = P["edge_t"]
        nbr = P["nbr"]
        plane = self._planes
        snap = self._snap
        tol = IN_TOL
        n = len(x0)
        t_out_ = np.full(n, np.nan)
        k_out = np.full(n, -1, dtype=np.int64)
        t_stop = np.full(n, np.nan)
        sp = start_patch
        k = self._entry_patches(arcs, t_lo, t_hi, sp, t_stop)
        act = np.flatnonzero(k >= 0)
        tc = t_lo.copy()
        tlim = t_hi * (1 + 1e-12) + 1e-300
        for _ in range(self.n_patches + 16):
            if act.size <= _TAIL:
                break
            ka = k[act]
            e = edge.take(ka, axis=1)
            xa, ya, vxa, vya = x0[act], y0[act], vx[act], vy[act]
            t_ex = np.full(act.size, _INF)
            i_ex = np.full(act.size, -1, dtype=np.int64)
            for i in (0, 1, 2):
                beta = e[3 * i] * vxa + e[3 * i + 1] * vya
                with np.errstate(invalid="ignore", divide="ignore"):
                    te = -(e[3 * i] * xa + e[3 * i + 1] * ya + e[3 * i + 2]) / beta
                better = (beta < 0.0) & (te < t_ex)
                t_ex = np.where(better, te, t_ex)
                i_ex = np.where(better, i, i_ex)
            px, py, pz, a, b_ = plane.take(ka, axis=1)
            c = (z0[act] - pz) - a * (xa - px) - b_ * (ya - py)
            c = np.where(np.abs(c) <= snap, 0.0, c)
            t = descend_times(c, vz[act] - a * vxa - b_ * vya, g)
            with np.errstate(invalid="ignore"):
                t = np.where((ka == sp[act]) & (t <= 0.0), np.nan, t)
                xt = xa + vxa * t
                yt = ya + vya * t
                hit = ((t > t_min) & (t <= tlim[act])
                       & (e[0] * xt + e[1] * yt + e[2] >= -tol)
                       & (e[3] * xt + e[4] * yt + e[5] >= -tol)
                       & (e[6] * xt + e[7] * yt + e[8] >= -tol))
            t_out_[act[hit]] = t[hit]
            k_out[act[hit]] = ka[hit]
            go = ~hit & (t_ex < t_hi[act])
            nb = np.where(go, nbr[ka, np.maximum(i_ex, 0)], -1)
            left = go & (nb < 0)
            t_stop[act[left]] = np.maximum(t_ex[left], tc[act[left]])
            go &= nb >= 0
            k[act[go]] = nb[go]
            tc[act[go]] = np.maximum(tc[act[go]], t_ex[go])
            act = act[go]
        for r in act.tolist():  # the last few walks: the scalar walk, from the start
            arc = tuple(float(q[r]) for q in arcs[:6]) + (float(g),)
            s0 = int(sp[r])
            h, ts = self._walk(arc, t_min, float(t_lo[r]), float(t_hi[r]),
                               s0 if s0 >= 0 else None, "auto")
            if h is not None:
                t_out_[r], k_out[r] = h
            elif ts is not None:
                t_stop[r] = ts
        return t_out_, k_out, t_stop
