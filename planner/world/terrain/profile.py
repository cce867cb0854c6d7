"""Profile terrain: the paper's vertical section (a polyline) extruded sideways.

Section 2: the hop takes place in a vertical plane in which the surface is a polyline of zero
and finite slopes; here it is extruded ``±half_width`` to either side, two triangles (one plane)
per segment. The contact search visits the segments crossed by the arc's horizontal line.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from ...fields import (
    COORD,
    DEG,
    MAX_COORD,
    Key,
    KindKeys,
    fmt,
    node_line,
    num,
    point,
    point_list,
    with_schema,
)
from .base import Terrain, register_kind
from .checks import (
    SectionFieldError,
    check_restitution,
    finite_number,
    finite_positive,
    finite_rows,
    finite_vector,
)
from .keys import RESTITUTION, restitution_per
from .patches import (
    EDGE,
    IN_TOL,
    SLAB,
    clear_interval,
    descend_times,
    first_tie,
    readonly,
    slab,
    slabs,
)

__all__ = ["ProfileTerrain"]

_INF = math.inf


def _increasing(ctx, node, path, row, before):
    if before and not row[0] > before[-1][0]:
        ctx.fail(path, node_line(node), f"s must increase along the section, got s = "
                                        f"{fmt(row[0])} after {fmt(before[-1][0])}")


def _exactly_one(got: str) -> str:
    return f"give exactly one of toward: [x, y] or heading_deg: number (got {got})"


def _direction(read):
    """``read`` for ``toward`` or ``heading_deg``, refusing both before either is read."""

    def guarded(ctx, node, path, src):
        if src.node("toward") is not None and src.node("heading_deg") is not None:
            src.fail(None, _exactly_one("both"))
        return read(ctx, node, path)

    guarded.uses_values = True
    return with_schema(guarded, read.json_schema, read.doc_type, read.doc_allowed)


def _from_file(src):
    """A mission file's ``terrain: {type: profile, ...}``."""
    v = src.values
    origin, toward, heading_deg = v["origin"], v["toward"], v["heading_deg"]
    if toward is None and heading_deg is None:
        src.fail(None, _exactly_one("neither"))
    spec: dict = {"type": "profile"}
    if toward is not None:
        if math.hypot(toward[0] - origin[0], toward[1] - origin[1]) < 1e-9:
            src.fail("toward", "must differ from origin (it gives the direction of the "
                               f"section), got [{fmt(toward[0])}, {fmt(toward[1])}]",
                     line=node_line(src.node("toward")))
        spec["toward"] = toward
    else:
        spec["heading_deg"] = heading_deg
    stations, half, mu = v["stations"], v["half_width"], v["restitution"]
    spec.update(origin=origin, stations=[list(s) for s in stations], half_width=half,
                restitution=mu)
    terrain = src.make(ProfileTerrain.build, origin, np.array(stations, dtype=float), half, mu,
                       toward=toward, heading=None if heading_deg is None else heading_deg * DEG)
    return terrain, spec


def _extent(spec, x, y, box):
    ox, oy = spec["origin"]
    if "toward" in spec:
        h = math.atan2(spec["toward"][1] - oy, spec["toward"][0] - ox)
    else:
        h = spec["heading_deg"] * DEG
    s = (x - ox) * math.cos(h) + (y - oy) * math.sin(h)
    w = -(x - ox) * math.sin(h) + (y - oy) * math.cos(h)
    st = spec["stations"]
    return (f"it is at s = {s:.3f} m along the section and {w:.3f} m off it; the profile "
            f"covers s in [{fmt(st[0][0])}, {fmt(st[-1][0])}] and ±{fmt(spec['half_width'])} m")


@register_kind
class ProfileTerrain(Terrain):
    """The paper's extruded vertical section (:meth:`build`)."""

    kind = "profile"
    mission_keys = KindKeys(
        keys=(
            Key("origin", point(2, "[x, y]", **COORD), required=True,
                doc="m, the point s = 0 of the section"),
            Key("toward", _direction(point(2, "[x, y]", **COORD)), default="—", note="≠ origin",
                doc="m, a point the section runs toward; give exactly one of `toward`, "
                    "`heading_deg`"),
            Key("heading_deg", _direction(num(lo=-360, hi=360)), default="—",
                doc="degrees from +x toward +y"),
            Key("stations", point_list(2, "[s, z]", 2, "a list of at least 2 [s, z] stations",
                                       check=_increasing,
                                       item_what="[s, z] (distance along the section, height)",
                                       **COORD),
                required=True, note="s strictly increasing (may be negative)",
                doc="m along the section, m height; the paper's polyline"),
            Key("half_width", num(lo=0, lo_open=True, hi=MAX_COORD), value=50.0,
                doc="m, lateral extent either side of the section"),
            Key("restitution",
                restitution_per("segment", lambda v: len(v["stations"]) - 1),
                value=RESTITUTION, note="`len(stations) - 1` segments"),
        ),
        build=_from_file, extent=_extent,
        doc="the paper's vertical section (a polyline) extruded sideways")

    @classmethod
    def build(cls, origin, stations, half_width=50.0, restitution=0.6, toward=None,
              heading=None) -> ProfileTerrain:
        """The paper's vertical section (a polyline in the hop plane) extruded sideways.

        Station ``k`` lies at distance ``s_k`` along the section from ``origin``, at height
        ``z_k``; the section is extruded ``±half_width`` to either side. Segment ``k`` (between
        stations ``k`` and ``k+1``) is split into patches ``2k`` (the triangle on the right of
        the diagonal from ``(s_k, -w)`` to ``(s_{k+1}, +w)``, looking along the section) and
        ``2k+1``; both lie in the same plane and share the segment's μ.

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
        ProfileTerrain

        Raises
        ------
        SectionFieldError
            ``stations[k]`` when stations are not increasing or not finite, ``toward`` /
            ``heading``, ``half_width``, ``restitution``, ``origin``.
        """
        o = finite_vector(origin, 2, "origin")
        if (toward is None) == (heading is None):
            raise SectionFieldError("toward", "give exactly one of toward or heading")
        if toward is not None:
            tw = finite_vector(toward, 2, "toward")
            dx, dy = tw - o
            if math.hypot(dx, dy) == 0.0:
                raise SectionFieldError("toward", "coincides with terrain.origin, no direction")
            h = math.atan2(dy, dx)
        else:
            h = finite_number(heading, "heading")
        st = finite_rows(stations, 2, "stations", "[s, z] pairs", 2, "stations")
        ds = np.diff(st[:, 0])
        if (ds <= 0).any():
            k = int(np.argmax(ds <= 0)) + 1
            raise SectionFieldError(
                f"stations[{k}]", f"s = {st[k, 0]:g} is not greater than the previous "
                f"station's s = {st[k - 1, 0]:g} (stations must be strictly increasing)"
            )
        hw = finite_positive(half_width, "half_width")
        nseg = len(st) - 1
        mu_seg = check_restitution(restitution, (nseg,))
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
        plane = np.concatenate([verts[0::2][:-1], grad[0::2]], axis=1)
        impl = {"origin": (float(o[0]), float(o[1])), "e": (ex, ey), "hw": hw,
                "s": readonly(s.copy()), "z": readonly(z.copy()), "m": readonly(m),
                "s_list": s.tolist(), "z_list": z.tolist(), "m_list": m.tolist(),
                "heading": h,
                # plane of segment k (both its patches): first vertex (2k) and gradient
                "seg_plane": [tuple(r) for r in plane.tolist()],
                "seg_plane_arr": readonly(plane)}
        return cls(vertices=verts, triangles=tris, grad=grad, restitution=mu,
                   bounds=(xs.min(), xs.max(), ys.min(), ys.max()), impl=impl)

    # ------------------------------------------------------------------ point queries

    def _sw(self, x, y):
        """Along-section and lateral coordinates ``(s, w)`` of ``(x, y)`` (m)."""
        P = self._impl
        ox, oy = P["origin"]
        ex, ey = P["e"]
        dx = x - ox
        dy = y - oy
        return dx * ex + dy * ey, -dx * ey + dy * ex

    def patch_at(self, x, y):
        x, y = self._xy(x, y)
        fin = np.isfinite(x) & np.isfinite(y)
        P = self._impl
        s, w = self._sw(x, y)
        st = P["s"]
        hw = P["hw"]
        with np.errstate(invalid="ignore"):
            inside = (fin & (s >= st[0] - EDGE * (st[1] - st[0]))
                      & (s <= st[-1] + EDGE * (st[-1] - st[-2]))
                      & (np.abs(w) <= hw * (1 + 2 * EDGE)))
        s = np.where(inside, s, st[0])
        w = np.where(inside, w, 0.0)
        kseg = np.clip(np.searchsorted(st, s, side="right") - 1, 0, len(st) - 2)
        sf = (s - st[kseg]) / (st[kseg + 1] - st[kseg])
        wf = (w + hw) / (2.0 * hw)
        k = 2 * kseg + (wf > sf)
        return np.where(inside, k, -1)

    def patch_id(self, x, y):
        if not (math.isfinite(x) and math.isfinite(y)):
            return -1
        P = self._impl
        st = P["s_list"]
        hw = P["hw"]
        s, w = self._sw(x, y)
        if not (s >= st[0] - EDGE * (st[1] - st[0]) and s <= st[-1] + EDGE * (st[-1] - st[-2])
                and abs(w) <= hw * (1 + 2 * EDGE)):
            return -1
        kseg = min(max(bisect.bisect_right(st, s) - 1, 0), len(st) - 2)
        sf = (s - st[kseg]) / (st[kseg + 1] - st[kseg])
        wf = (w + hw) / (2.0 * hw)
        return 2 * kseg + (wf > sf)

    def edge_margin(self, k, x, y):
        P = self._impl
        s, w = self._sw(x, y)
        seg = k // 2
        st = P["s_list"]
        u = (s - st[seg]) / (st[seg + 1] - st[seg])
        v = (w + P["hw"]) / (2.0 * P["hw"])
        if k % 2:
            return min(1.0 - v, u, v - u)
        return min(1.0 - u, u - v, v)

    def edge_margins(self, k, x, y):
        P = self._impl
        s, w = self._sw(x, y)
        seg = k // 2
        st = P["s"]
        u = (s - st[seg]) / (st[seg + 1] - st[seg])
        v = (w + P["hw"]) / (2.0 * P["hw"])
        upper = (k % 2) == 1
        return np.where(upper, np.minimum(np.minimum(1.0 - v, u), v - u),
                        np.minimum(np.minimum(1.0 - u, u - v), v))

    @property
    def feature_size(self):
        return min(float(np.diff(self._impl["s"]).min()), self._impl["hw"])

    def _inside(self, k, x, y):
        tol = IN_TOL
        P = self._impl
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

    def ground(self):
        P = self._impl
        nan = math.nan
        ox, oy = P["origin"]
        ex, ey = P["e"]
        hw = P["hw"]
        sl, zl, ml = P["s_list"], P["z_list"], P["m_list"]
        s_lo = sl[0] - EDGE * (sl[1] - sl[0])
        s_hi = sl[-1] + EDGE * (sl[-1] - sl[-2])
        kmax = len(sl) - 2
        hw_t = hw * (1 + 2 * EDGE)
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

    # ------------------------------------------------------------------ contact search

    def _sw_limits(self):
        P = self._impl
        sl = P["s_list"]
        hw = P["hw"] * (1 + SLAB)
        return sl[0] - SLAB * (sl[1] - sl[0]), sl[-1] + SLAB * (sl[-1] - sl[-2]), hw

    def extent_window(self, x0, y0, vx, vy):
        ex, ey = self._impl["e"]
        s0, w0 = self._sw(x0, y0)
        s_lo, s_hi, hw = self._sw_limits()
        lo, hi = slab(s0, vx * ex + vy * ey, s_lo, s_hi, -_INF, _INF)
        return slab(w0, -vx * ey + vy * ex, -hw, hw, lo, hi)

    def extent_windows(self, x0, y0, vx, vy):
        ex, ey = self._impl["e"]
        s0, w0 = self._sw(x0, y0)
        s_lo, s_hi, hw = self._sw_limits()
        inf = np.full(len(x0), _INF)
        lo, hi = slabs(s0, vx * ex + vy * ey, s_lo, s_hi, -inf, inf)
        return slabs(w0, -vx * ey + vy * ex, -hw, hw, lo, hi)

    def _walk(self, arc, t_min, t_lo, t_hi, start_patch, walk):
        if walk == "vector":
            k, _ = self._cells_profile(arc, t_lo, t_hi)
            return self._best_root(k, arc, t_min, t_hi, start_patch), None
        return self._walk_profile(arc, t_min, t_lo, t_hi, start_patch), None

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
        tol = IN_TOL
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

    def _segments(self, s0, vs, t_a, t_b):
        """Segments crossed between ``t_a`` and ``t_b`` as padded rows ``(seg, valid)``, in
        crossing order."""
        st = self._impl["s"]
        nseg = len(st) - 1
        ka = np.clip(np.searchsorted(st, s0 + vs * t_a, side="right") - 1, 0, nseg - 1)
        kb = np.clip(np.searchsorted(st, s0 + vs * t_b, side="right") - 1, 0, nseg - 1)
        step = np.where(ka <= kb, 1, -1)
        cols = np.arange(int(np.abs(kb - ka).max()) + 1)
        valid = cols[None, :] <= np.abs(kb - ka)[:, None]
        return np.where(valid, ka[:, None] + step[:, None] * cols[None, :], 0), valid

    def _walk_many(self, arcs, t_min, t_lo, t_hi, start_patch):
        """:meth:`_walk_profile` over a batch: the crossed segments of every arc as the columns
        of one padded array, in crossing order (those crossed while the arc is above the
        highest station left out: no contact there)."""
        x0, y0, z0, vx, vy, vz, g = arcs
        P = self._impl
        st = P["s"]
        ex, ey = P["e"]
        ox, oy = P["origin"]
        hw = P["hw"]
        pl = P["seg_plane_arr"]
        n = len(x0)
        s0 = (x0 - ox) * ex + (y0 - oy) * ey
        vs = vx * ex + vy * ey
        t_up, t_dn, split = clear_interval(z0, vz, g, self._top, t_lo, t_hi)
        seg, valid = self._segments(s0, vs, t_lo, np.where(split, t_up, t_hi))
        if split.any():
            seg_b, valid_b = self._segments(s0, vs, np.where(split, t_dn, t_hi), t_hi)
            seg = np.concatenate([seg, seg_b], axis=1)
            valid = np.concatenate([valid, valid_b & split[:, None]], axis=1)
        rx, ry, rz, a, b_ = (pl[seg, q] for q in range(5))
        X0, Y0, Z0 = x0[:, None], y0[:, None], z0[:, None]
        VX, VY, VZ = vx[:, None], vy[:, None], vz[:, None]
        c = (Z0 - rz) - a * (X0 - rx) - b_ * (Y0 - ry)
        c = np.where(np.abs(c) <= self._snap, 0.0, c)
        t = descend_times(c, VZ - a * VX - b_ * VY, g)
        dx = X0 + VX * t - ox
        dy = Y0 + VY * t - oy
        s_a, s_b = st[seg], st[seg + 1]
        sf = (dx * ex + dy * ey - s_a) / (s_b - s_a)
        wf = (-dx * ey + dy * ex + hw) / (2.0 * hw)
        tol = IN_TOL
        tlim = (t_hi * (1 + 1e-12) + 1e-300)[:, None]
        with np.errstate(invalid="ignore"):
            win = valid & (t > t_min) & (t <= tlim)
            sp = start_patch[:, None]
            lower = win & ~((2 * seg == sp) & (t <= 0.0))
            lower &= (wf <= sf + tol) & (sf <= 1 + tol) & (wf >= -tol)
            upper = win & ~((2 * seg + 1 == sp) & (t <= 0.0))
            upper &= (wf >= sf - tol) & (wf <= 1 + tol) & (sf >= -tol)
        tt = np.empty((n, 2 * seg.shape[1]))
        tt[:, 0::2] = np.where(lower, t, _INF)
        tt[:, 1::2] = np.where(upper, t, _INF)
        kk = np.empty((n, 2 * seg.shape[1]), dtype=np.int64)
        kk[:, 0::2] = 2 * seg
        kk[:, 1::2] = 2 * seg + 1
        m, tm = first_tie(tt)
        hit = np.isfinite(tm)
        return (np.where(hit, tm, np.nan), np.where(hit, kk[np.arange(n), m], -1),
                np.full(n, np.nan))
