"""Heightmap terrain: a regular grid of heights, every cell cut into two triangles.

Cell ``(i, j)`` is cut along its south-west to north-east diagonal; the contact search walks the
cells under the arc's horizontal line in crossing order (a DDA grid walk), for one arc in plain
floats and for a batch of arcs with numpy (one step of every walk at a time).

A grid may have no-data points (an elevation product's holes, built with
``HeightCoding(nodata=True)``). A cell with a no-data corner is not ground: it lies outside the
map exactly as the area beyond the grid's edge does. Points on it are not on the terrain
(``patch_at`` -1, ``height`` nan), the scalar ground is nan there, and an arc whose horizontal
track enters such a cell before it meets the ground leaves the map there (the contact search
ends with ``"exit"``, so a bounce chain raises :class:`~hopmission.planner.errors.TerrainExit`
as at the edge).
"""

from __future__ import annotations

import math

import numpy as np

from .base import HeightCoding, Terrain, register_kind
from .checks import (
    SectionFieldError,
    check_restitution,
    finite_number,
    finite_positive,
    finite_vector,
)
from .heightmap import HEIGHTMAP_KEYS
from .patches import (
    EDGE,
    IN_TOL,
    SLAB,
    TIE,
    clear_interval,
    descend_time,
    descend_times,
    readonly,
    slab,
    slabs,
)

__all__ = ["GridTerrain"]

_INF = math.inf


def _grid_values(z, nodata):
    """``(z, finite)``: the grid as a float array of at least 2 x 2, and where it is finite
    (every point unless ``nodata``)."""
    try:
        zz = np.asarray(z, dtype=float)
    except (TypeError, ValueError):
        raise SectionFieldError("z", "expected a 2-D array of heights") from None
    if zz.ndim != 2:
        raise SectionFieldError("z", f"expected a 2-D grid of heights, got shape {zz.shape}")
    ny, nx = zz.shape
    if ny < 2 or nx < 2:
        raise SectionFieldError("z", f"the grid must be at least 2 x 2, got {ny} x {nx}")
    fin = np.isfinite(zz)
    if not nodata and not fin.all():
        j, i = np.argwhere(~fin)[0]
        raise SectionFieldError("z", f"non-finite height {float(zz[j, i])!r} at row {j}, "
                                     f"column {i}")
    return zz, fin


def _spacing(cell_size, origin):
    """``(dx, dy, origin)`` of a grid, checked (m)."""
    cs = np.atleast_1d(np.asarray(cell_size, dtype=object))
    if cs.shape == (1,):
        cs = np.array([cs[0], cs[0]], dtype=object)
    if cs.shape != (2,):
        raise SectionFieldError("cell_size", f"expected a number or [dx, dy], got "
                                             f"{cell_size!r}")
    dx = finite_positive(cs[0], "cell_size")
    dy = finite_positive(cs[1], "cell_size")
    return dx, dy, finite_vector(origin, 2, "origin")


def _holes(zz, fin, restitution):
    """The no-data points of a grid (non-finite heights or restitutions): ``(z, restitution,
    hole)``, the holes filled (the lowest height, μ 0.5) and ``hole`` the cells with one at a
    corner (None if there is none)."""
    mu_arr = np.asarray(restitution, dtype=float)
    if mu_arr.shape == zz.shape:
        fin = fin & np.isfinite(mu_arr)
    if fin.all():
        return zz, restitution, None
    bad = ~fin
    hole_c = (bad[:-1, :-1] | bad[:-1, 1:] | bad[1:, :-1] | bad[1:, 1:]).ravel()
    if hole_c.all():
        raise SectionFieldError("z", "no cell of the grid has data at its four corners")
    fill = float(zz[fin].min())
    zz = np.where(fin, zz, fill)
    if mu_arr.shape == zz.shape:
        restitution = np.where(fin, mu_arr, 0.5)
    return zz, restitution, readonly(hole_c)


def _grid_mesh(zg, ox, oy, dx, dy):
    """``(vertices, triangles)`` of the grid of heights ``zg`` (:meth:`GridTerrain.build`)."""
    ny, nx = zg.shape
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
    return verts, tris


def _grid_planes(zg, mu_pt, dx, dy):
    """``(grad, mu)``: the height gradient and restitution of every triangle of the grid
    ``zg`` with per-point restitutions ``mu_pt`` (a patch's μ the mean of its vertices')."""
    z00 = zg[:-1, :-1].ravel()
    z10 = zg[:-1, 1:].ravel()
    z11 = zg[1:, 1:].ravel()
    z01 = zg[1:, :-1].ravel()
    nc = z00.size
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
    return grad, mu


@register_kind
class GridTerrain(Terrain):
    """A heightmap: a regular grid of heights (:meth:`build`)."""

    kind = "heightmap"
    mission_keys = HEIGHTMAP_KEYS

    @classmethod
    def build(cls, z, cell_size=1.0, origin=(0.0, 0.0), restitution=0.6,
              coding=None) -> GridTerrain:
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
            Heights (m before ``coding.z_scale``), finite, at least 2 x 2.
        cell_size : float or (float, float), optional
            Grid spacing ``dx`` or ``(dx, dy)`` (m), > 0.
        origin : (float, float), optional
            ``(ox, oy)``, position of element ``[0, 0]`` (m).
        restitution : float or array_like, shape (ny, nx), optional
            μ in (0, 1], one value or one per grid point; a patch's μ is the mean of its three
            vertices' values (section 2). With ``coding.nodata``, a non-finite μ marks a
            no-data point as well.
        coding : HeightCoding, optional
            How ``z`` codes the surface: ``z * z_scale + offset`` (m), and whether non-finite
            heights mark no-data points (a cell with one at a corner is outside the map, see
            the module docstring; at least one cell must be whole). Default
            ``HeightCoding()``: ``z`` as it is, every height finite.

        Returns
        -------
        GridTerrain

        Raises
        ------
        SectionFieldError
            ``z`` (not 2-D, smaller than 2 x 2, non-finite), ``cell_size``, ``origin``,
            ``z_scale``, ``offset``, ``restitution``.
        """
        coding = HeightCoding() if coding is None else coding
        nodata = coding.nodata
        zz, fin = _grid_values(z, nodata)
        ny, nx = zz.shape
        dx, dy, o = _spacing(cell_size, origin)
        zs = finite_positive(coding.z_scale, "z_scale")
        off = finite_number(coding.offset, "offset")
        hole = None
        if nodata:
            zz, restitution, hole = _holes(zz, fin, restitution)
        mu_pt = check_restitution(restitution, (ny, nx))
        zg = zz * zs if zs != 1.0 else zz.copy()
        if off != 0.0:
            zg = zg + off
        ox, oy = float(o[0]), float(o[1])
        verts, tris = _grid_mesh(zg, ox, oy, dx, dy)
        grad, mu = _grid_planes(zg, mu_pt, dx, dy)
        zg = readonly(zg)
        impl = {"ox": ox, "oy": oy, "dx": dx, "dy": dy, "nx": nx, "ny": ny, "z": zg,
                "zflat": readonly(zg.ravel()), "hole": hole,
                "hole2": None if hole is None else readonly(hole.reshape(ny - 1, nx - 1))}
        return cls(vertices=verts, triangles=tris, grad=grad, restitution=mu,
                   bounds=(ox, ox + (nx - 1) * dx, oy, oy + (ny - 1) * dy), impl=impl)

    # ------------------------------------------------------------------ point queries

    def patch_at(self, x, y):
        x, y = self._xy(x, y)
        fin = np.isfinite(x) & np.isfinite(y)
        P = self._impl
        gx = (x - P["ox"]) / P["dx"]
        gy = (y - P["oy"]) / P["dy"]
        nx, ny = P["nx"], P["ny"]
        with np.errstate(invalid="ignore"):
            inside = (fin & (gx >= -EDGE) & (gx <= nx - 1 + EDGE) & (gy >= -EDGE)
                      & (gy <= ny - 1 + EDGE))
        gx = np.where(inside, np.maximum(gx, 0.0), 0.0)
        gy = np.where(inside, np.maximum(gy, 0.0), 0.0)
        i = np.minimum(np.floor(gx).astype(np.int64), nx - 2)
        j = np.minimum(np.floor(gy).astype(np.int64), ny - 2)
        upper = (gy - j) > (gx - i)
        c = j * (nx - 1) + i
        if P["hole"] is not None:
            inside = inside & ~P["hole"][c]
        return np.where(inside, 2 * c + upper, -1)

    def patch_id(self, x, y):
        if not (math.isfinite(x) and math.isfinite(y)):
            return -1
        P = self._impl
        nx, ny = P["nx"], P["ny"]
        gx = (x - P["ox"]) / P["dx"]
        gy = (y - P["oy"]) / P["dy"]
        if not (gx >= -EDGE and gx <= nx - 1 + EDGE and gy >= -EDGE and gy <= ny - 1 + EDGE):
            return -1
        gx = max(gx, 0.0)
        gy = max(gy, 0.0)
        i = min(math.floor(gx), nx - 2)
        j = min(math.floor(gy), ny - 2)
        c = j * (nx - 1) + i
        if P["hole"] is not None and P["hole"][c]:
            return -1
        return 2 * c + ((gy - j) > (gx - i))

    def _uv(self, k, x, y):
        """Cell fractions ``(u, v)`` of ``(x, y)`` in the cell of patch ``k``."""
        P = self._impl
        nx = P["nx"]
        c = k // 2
        return (x - P["ox"]) / P["dx"] - c % (nx - 1), (y - P["oy"]) / P["dy"] - c // (nx - 1)

    def edge_margin(self, k, x, y):
        u, v = self._uv(k, x, y)
        if k % 2:
            return min(1.0 - v, u, v - u)
        return min(1.0 - u, u - v, v)

    def edge_margins(self, k, x, y):
        u, v = self._uv(k, x, y)
        upper = (k % 2) == 1
        return np.where(upper, np.minimum(np.minimum(1.0 - v, u), v - u),
                        np.minimum(np.minimum(1.0 - u, u - v), v))

    def mesh(self, bounds=None):
        hole = self._impl["hole"]
        if hole is None:
            return super().mesh(bounds)
        keep = np.flatnonzero(~np.repeat(hole, 2))  # the patches of cells with data
        return self.vertices, self.triangles[keep], keep

    @property
    def no_data(self):
        """Cells with a no-data corner, bool (ny - 1, nx - 1) (rows along +y), or None."""
        return self._impl["hole2"]

    @property
    def feature_size(self):
        return min(self._impl["dx"], self._impl["dy"])

    def _inside(self, k, x, y):
        tol = IN_TOL
        u, v = self._uv(k, x, y)
        upper = (k % 2) == 1
        return np.where(upper,
                        (v >= u - tol) & (v <= 1 + tol) & (u >= -tol),
                        (u >= v - tol) & (u <= 1 + tol) & (v >= -tol))

    def ground(self):
        P = self._impl
        nan = math.nan
        ox, oy, dx, dy, nx, ny = P["ox"], P["oy"], P["dx"], P["dy"], P["nx"], P["ny"]
        item = P["z"].item
        hole = None if P["hole2"] is None else P["hole2"].item
        imax, jmax = nx - 2, ny - 2
        gxmax, gymax = nx - 1 + EDGE, ny - 1 + EDGE

        def ground(x, y):
            gx = (x - ox) / dx
            gy = (y - oy) / dy
            if not (-EDGE <= gx <= gxmax and -EDGE <= gy <= gymax):
                return nan
            i = int(gx) if gx > 0.0 else 0
            j = int(gy) if gy > 0.0 else 0
            if i > imax:
                i = imax
            if j > jmax:
                j = jmax
            if hole is not None and hole(j, i):
                return nan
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

    # ------------------------------------------------------------------ contact search

    def extent_window(self, x0, y0, vx, vy):
        P = self._impl
        b = self.bounds
        tx = SLAB * P["dx"]
        ty = SLAB * P["dy"]
        lo, hi = slab(x0, vx, b[0] - tx, b[1] + tx, -_INF, _INF)
        return slab(y0, vy, b[2] - ty, b[3] + ty, lo, hi)

    def extent_windows(self, x0, y0, vx, vy):
        P = self._impl
        b = self.bounds
        tx = SLAB * P["dx"]
        ty = SLAB * P["dy"]
        inf = np.full(len(x0), _INF)
        lo, hi = slabs(x0, vx, b[0] - tx, b[1] + tx, -inf, inf)
        return slabs(y0, vy, b[2] - ty, b[3] + ty, lo, hi)

    def _walk(self, arc, t_min, t_lo, t_hi, start_patch, walk):
        x0, y0, z0, vx, vy, vz, g = arc
        P = self._impl
        n_cells = (abs(vx) / P["dx"] + abs(vy) / P["dy"]) * (t_hi - t_lo)
        if walk == "python" or (walk == "auto" and n_cells < 40.0):
            return self._walk_grid(arc, t_min, t_lo, t_hi, start_patch)
        k, ts = self._cells_grid(arc, t_lo, t_hi)
        if P["hole"] is None:
            return self._best_root(k, arc, t_min, t_hi, start_patch), None
        # no-data cells: the walk ends where the track enters the first one (below the top)
        t_up, t_dn, split = (v.item() for v in clear_interval(
            np.array([z0]), np.array([vz]), g, self._top, np.array([t_lo]), np.array([t_hi])))
        hole = P["hole"][k[0::2] // 2]
        if split:
            hole &= ~((ts[:-1] >= t_up) & (ts[1:] <= t_dn))
        m = np.flatnonzero(hole)
        if m.size == 0:
            return self._best_root(k, arc, t_min, t_hi, start_patch), None
        te = float(ts[m[0]])
        if split and t_up <= te < t_dn:
            te = t_dn
        hit = self._best_root(k[:2 * m[0]], arc, t_min, te, start_patch) if m[0] else None
        return hit, (None if hit is not None else te)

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
        tlim = t_hi * (1 + 1e-12) + 1e-300
        gx0 = (x0 - ox) / dx
        gy0 = (y0 - oy) / dy
        gvx = vx / dx
        gvy = vy / dy
        i = min(max(math.floor(gx0 + gvx * t_lo), 0), nx - 2)
        j = min(max(math.floor(gy0 + gvy * t_lo), 0), ny - 2)
        si = 1 if gvx > 0 else -1
        sj = 1 if gvy > 0 else -1
        hole = None if P["hole2"] is None else P["hole2"].item
        if hole is not None:
            t_up, t_dn = self._above_top(z0, vz, g, t_lo, t_hi)
        t_cell = t_lo
        for _ in range(2 * (nx + ny) + 8):
            if hole is not None and hole(j, i):
                tx = ((i + (si > 0)) - gx0) / gvx if gvx != 0.0 else _INF
                ty = ((j + (sj > 0)) - gy0) / gvy if gvy != 0.0 else _INF
                t_out = min(tx, ty, t_hi)
                if not (t_cell >= t_up and t_out <= t_dn):  # (False for nan)
                    return None, (t_dn if t_up <= t_cell < t_dn else t_cell)
                best_k = -1  # passed over above the highest point
            else:
                best_t, best_k = self._cell_hit(arc, i, j, (t_min, tlim), start_patch)
            if best_k >= 0:
                return (best_t, best_k), None
            # next grid line crossed; a step off the grid ends that axis (a line on the outer
            # edge, within the extent tolerance, stays in the boundary cells)
            tx = ((i + (si > 0)) - gx0) / gvx if gvx != 0.0 and 0 <= i + si <= nx - 2 else _INF
            ty = ((j + (sj > 0)) - gy0) / gvy if gvy != 0.0 and 0 <= j + sj <= ny - 2 else _INF
            t_next = tx if tx < ty else ty
            if t_next >= t_hi:
                return None, None
            t_cell = t_next
            if tx <= ty:
                i += si
            if ty <= tx:
                j += sj
        return self._contact_brute(arc, t_min, t_hi), None  # pragma: no cover - walk guard

    def _above_top(self, z0, vz, g, t_lo, t_hi):
        """``(t_up, t_dn)``: the interval inside ``(t_lo, t_hi)`` in which an arc is above the
        grid's highest point (as in :func:`.patches.clear_interval`), nan if there is none."""
        c_top = z0 - self._top
        d_top = vz * vz + 2.0 * g * c_top
        t_up = t_dn = math.nan
        if c_top < 0.0 and d_top > 0.0:
            sq = math.sqrt(d_top)
            t_up, t_dn = (vz - sq) / g, (vz + sq) / g
            if not (t_up > t_lo and t_dn < t_hi):
                t_up = t_dn = math.nan
        return t_up, t_dn

    def _cell_hit(self, arc, i, j, window, start_patch):
        """The earliest contact ``(t, patch)`` of ``arc`` with the two triangles of cell
        ``(i, j)`` in ``window = (t_min, t_lim)`` (s, open below), ``(inf, -1)`` if none: the
        planes, roots and inside tests of :meth:`_best_root` on floats."""
        x0, y0, z0, vx, vy, vz, g = arc
        t_min, tlim = window
        P = self._impl
        ox, oy, dx, dy, nx = P["ox"], P["oy"], P["dx"], P["dy"], P["nx"]
        item = P["z"].item
        snap = self._snap
        tol = IN_TOL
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
            t = descend_time(c, vz - a * vx - b_ * vy, g)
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
        return best_t, best_k

    def _walk_many(self, arcs, t_min, t_lo, t_hi, start_patch):
        """:meth:`_cells_grid` + :meth:`_best_root` over a batch: the cells every arc crosses,
        all arcs in one flat candidate list (grouped by arc, each group in crossing order)."""
        x0, y0, z0, vx, vy, vz, g = arcs
        P = self._impl
        n = len(x0)
        rp, pair, ts, ci, cj = self._crossings(arcs, t_lo, t_hi)
        k, rk, t, ok = self._cell_roots(arcs, rp, ci, cj, t_min, t_hi, start_patch)
        t_hole = None
        if P["hole"] is not None:  # no-data cells: each walk ends where it enters the first
            hp = P["hole"][k[0::2] // 2]
            t_hole = np.full(n, _INF)
            np.minimum.at(t_hole, rp[hp], ts[pair[hp]])
            with np.errstate(invalid="ignore"):
                ok &= ~np.repeat(hp, 2) & (t <= t_hole[rk])
        c = ok.nonzero()[0]
        rc, tc = rk[c], t[c]  # the candidates' arcs: their lines gathered for these alone
        c = c[self._inside(k[c], x0[rc] + vx[rc] * tc, y0[rc] + vy[rc] * tc)]
        t_out = np.full(n, np.nan)
        k_out = np.full(n, -1, dtype=np.int64)
        if c.size:
            rc = rk[c]
            tc = t[c]
            first = np.concatenate(([True], rc[1:] != rc[:-1])).nonzero()[0]
            tbest = np.minimum.reduceat(tc, first)
            runs = rc[first]
            tie = tc <= np.repeat(tbest + TIE * (1.0 + tbest), np.diff(np.append(first, c.size)))
            pos = np.where(tie, np.arange(c.size), c.size)
            m = np.minimum.reduceat(pos, first)  # first in crossing order among ties
            t_out[runs] = tc[m]
            k_out[runs] = k[c[m]]
        t_stop = np.full(n, np.nan)
        if t_hole is not None:
            stop = (k_out < 0) & np.isfinite(t_hole)
            t_stop[stop] = t_hole[stop]
        return t_out, k_out, t_stop

    def _crossings(self, arcs, t_lo, t_hi):
        """The cells the arcs' horizontal lines cross in ``[t_lo, t_hi]`` (s), in crossing
        order: ``(rp, pair, ts, ci, cj)``, each cell's arc, its entry among the sorted crossing
        times ``ts`` and its column and row."""
        x0, y0, z0, vx, vy, vz, g = arcs
        P = self._impl
        ox, oy, dx, dy, nx, ny = P["ox"], P["oy"], P["dx"], P["dy"], P["nx"], P["ny"]
        n = len(x0)
        gx0 = (x0 - ox) / dx
        gy0 = (y0 - oy) / dy
        gvx = vx / dx
        gvy = vy / dy
        # no contact while the arc is above the highest point: walk the cells before and after
        # (windows 0 and 1 of each arc; the crossing order is kept)
        t_up, t_dn, split = clear_interval(z0, vz, g, self._top, t_lo, t_hi)
        two = split.nonzero()[0]
        if two.size:
            rid = np.concatenate([np.arange(n), two])
            win = np.concatenate([np.zeros(n, dtype=np.int64), np.ones(two.size, dtype=np.int64)])
            w_lo = np.concatenate([t_lo, t_dn[two]])
            w_hi = np.concatenate([np.where(split, t_up, t_hi), t_hi[two]])
            lines = ((gx0[rid], gvx[rid]), (gy0[rid], gvy[rid]))
        else:  # one window per arc, in the arcs' order (the same arrays, not gathered)
            rid, w_lo, w_hi = np.arange(n), t_lo, t_hi
            lines = ((gx0, gvx), (gy0, gvy))
        # grid lines crossed strictly inside each window, per axis: k0, k0 + 1, ...
        axes = []
        for p0, pv in lines:
            a = p0 + pv * w_lo
            b = p0 + pv * w_hi
            k0 = np.floor(np.minimum(a, b)) + 1.0
            cnt = np.where(pv != 0.0, np.maximum(np.ceil(np.maximum(a, b)) - k0, 0.0), 0.0)
            axes.append((p0, pv, k0, cnt.astype(np.int64)))
        (px, vxg, kx, cx), (py, vyg, ky, cy) = axes
        count = 2 + cx + cy
        w = np.repeat(np.arange(rid.size), count)
        start = np.cumsum(count) - count
        j = np.arange(w.size) - start[w]
        jx = j - 2
        jy = jx - cx[w]
        with np.errstate(invalid="ignore", divide="ignore"):
            ts = np.where(j == 0, w_lo[w], np.where(
                j == 1, w_hi[w], np.where(jy < 0, (kx[w] + jx - px[w]) / vxg[w],
                                          (ky[w] + jy - py[w]) / vyg[w])))
        # crossing order: by arc, window, then time; one float sort key (windows ranked, times
        # as fractions of their window: crossings closer than ~1e-12 of it may swap, which only
        # reorders zero-length cells)
        if two.size:
            rank = np.empty(rid.size)
            rank[np.lexsort((win, rid))] = 2.0 * np.arange(rid.size)
        else:  # the windows are already in order: rank i is 2 i
            rank = 2.0 * np.arange(rid.size)
        span = w_hi - w_lo
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.clip(np.where(span[w] > 0.0, (ts - w_lo[w]) / span[w], np.minimum(j, 1)),
                        0.0, 1.0)
        order = np.argsort(rank[w] + u)
        ts = ts[order]
        w = w[order]
        pair = (w[:-1] == w[1:]).nonzero()[0]  # consecutive times of one window: a cell
        rp = rid[w[pair]] if two.size else w[pair]
        tm = 0.5 * (ts[pair] + ts[pair + 1])
        ci = np.clip(np.floor(gx0[rp] + gvx[rp] * tm).astype(np.int64), 0, nx - 2)
        cj = np.clip(np.floor(gy0[rp] + gvy[rp] * tm).astype(np.int64), 0, ny - 2)
        return rp, pair, ts, ci, cj

    def _cell_roots(self, arcs, rp, ci, cj, t_min, t_hi, start_patch):
        """The roots of the arcs ``rp`` over both triangles of their cells ``(ci, cj)``:
        ``(k, rk, t, ok)``, the patches, their arcs, the descending roots (s) and which lie in
        the arcs' windows (planes from the cells' corner heights, as in :meth:`build`)."""
        x0, y0, z0, vx, vy, vz, g = arcs
        P = self._impl
        ox, oy, dx, dy, nx = P["ox"], P["oy"], P["dx"], P["dy"], P["nx"]
        zf = P["zflat"]
        v00 = cj * nx + ci
        z00 = zf[v00]
        z10 = zf[v00 + 1]
        z01 = zf[v00 + nx]
        z11 = zf[v00 + nx + 1]
        a = np.empty(2 * rp.size)
        b_ = np.empty(2 * rp.size)
        a[0::2] = (z10 - z00) / dx
        b_[0::2] = (z11 - z10) / dy
        a[1::2] = (z11 - z01) / dx
        b_[1::2] = (z01 - z00) / dy
        k = np.empty(2 * rp.size, dtype=np.int64)
        k[0::2] = 2 * (cj * (nx - 1) + ci)
        k[1::2] = k[0::2] + 1
        rk = np.repeat(rp, 2)
        X, Y, VX, VY, VZ = x0[rk], y0[rk], vx[rk], vy[rk], vz[rk]
        c = ((z0[rk] - np.repeat(z00, 2)) - a * (X - np.repeat(ox + dx * ci, 2))
             - b_ * (Y - np.repeat(oy + dy * cj, 2)))
        c[np.abs(c) <= self._snap] = 0.0
        t = descend_times(c, VZ - a * VX - b_ * VY, g)
        with np.errstate(invalid="ignore"):
            t[(k == start_patch[rk]) & (t <= 0.0)] = np.nan
            ok = (t > t_min) & (t <= t_hi[rk] * (1 + 1e-12) + 1e-300)
        return k, rk, t, ok
