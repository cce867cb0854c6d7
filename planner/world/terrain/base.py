"""The terrain interface: :class:`Terrain`, the kind-independent queries and contact search.

Every terrain kind (:mod:`.flat`, :mod:`.profile`, :mod:`.points`, :mod:`.grid`) is a subclass of
:class:`Terrain` that supplies the few kind-specific pieces, marked abstract below:

* locating points on patches, vectorized (:meth:`Terrain.patch_at`) and for one point
  (:meth:`Terrain.patch_id`), and how far a point is from its patch's edges
  (:meth:`Terrain.edge_margin`, :meth:`Terrain.edge_margins`);
* the scalar height function of the guided flight (:meth:`Terrain.ground`);
* the horizontal extent crossed by a line (:meth:`Terrain.extent_window`, ``extent_windows``)
  and the walk over the patches under it (``_walk`` for one arc, ``_walk_many`` for a batch).

Shared here: the mesh attributes, heights and per-patch lookups, and the ballistic-arc contact
search (:meth:`Terrain.hit_arc`, :meth:`Terrain.hit_arcs`, :meth:`Terrain.first_contact`): the
search window is the time the arc spends between the terrain's highest and lowest points,
clipped to its horizontal extent, and in it the kind walks the patches under the arc's straight
horizontal projection, solving each patch plane in closed form (:mod:`.patches`).

A new kind is one module with a subclass registered by :func:`register_kind` (the name is
``Terrain.kind``) and one import line in the package's ``__init__``. Its ``mission_keys``
(:class:`~hopmission.planner.fields.KindKeys`) declares how a mission file writes it -- the
keys, their ranges and defaults, and the builder -- from which the mission loader, the JSON
Schema and the documentation's terrain table are derived.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .checks import state3
from .patches import (
    IN_TOL,
    TIE,
    descend_time,
    descend_times,
    inside_triangles,
    plane_normals,
    readonly,
)

__all__ = ["ArcHits", "Contact", "Terrain", "KINDS", "mission_kinds", "register_kind", "REASONS"]

_INF = math.inf

#: Terrain kinds by name (``Terrain.kind``), filled by :func:`register_kind`.
KINDS: dict[str, type] = {}

#: Why a contact search ended without contact, as coded in :attr:`ArcHits.reason`.
REASONS = ("hit", "exit", "bottom", "t_max")
HIT, EXIT, BOTTOM, TMAX = range(4)
"""The codes of :data:`REASONS`."""


def register_kind(cls):
    """Class decorator: register a :class:`Terrain` subclass under its ``kind``."""
    KINDS[cls.kind] = cls
    return cls


def mission_kinds() -> dict:
    """The registered kinds a mission file may name (those with ``mission_keys``), in
    registration order: kind → its :class:`~hopmission.planner.fields.KindKeys`."""
    return {k: cls.mission_keys for k, cls in KINDS.items() if cls.mission_keys is not None}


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


@dataclass(frozen=True, eq=False)
class ArcHits:
    """First contacts of a batch of ballistic arcs (:meth:`Terrain.hit_arcs`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time of contact (s), nan where there is none.
    patch : ndarray of int, shape (N,)
        Patch hit, -1 where there is none.
    t_end : ndarray, shape (N,)
        Where there is no contact: when the search ended (s), e.g. the time the arc left the
        terrain's horizontal extent; nan where there is a contact.
    reason : ndarray of int8, shape (N,)
        Index into :data:`REASONS`: 0 contact, 1 left the extent, 2 dropped below the terrain's
        lowest point, 3 ``t_max``.
    """

    t: np.ndarray
    patch: np.ndarray
    t_end: np.ndarray
    reason: np.ndarray


@dataclass(frozen=True)
class HeightCoding:
    """How the numbers of a grid of heights code the surface (``terrain.z_scale``,
    ``terrain.offset``; an elevation product's no-data points).

    The surface is ``z * z_scale + offset``. The fields are checked where the grid is built
    (:meth:`GridTerrain.build <.grid.GridTerrain.build>`), naming the mission key.

    Attributes
    ----------
    z_scale : float
        Factor applied to the grid's values, > 0.
    offset : float
        Height added after ``z_scale`` (m).
    nodata : bool
        False: every value must be finite. True: non-finite values mark no-data points; a
        cell with one at a corner is outside the map (:mod:`.grid`).
    """

    z_scale: float = 1.0
    offset: float = 0.0
    nodata: bool = False


class Terrain(abc.ABC):
    """Triangulated terrain with per-patch restitution (section 2).

    Build with one of the constructors :meth:`flat`, :meth:`profile`, :meth:`points`,
    :meth:`heightmap` (or the kind's class directly); the object is immutable afterwards (its
    arrays are read-only).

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

    kind = "?"
    #: How a mission file writes this kind (``terrain: {type: <kind>, ...}``):
    #: a :class:`~hopmission.planner.fields.KindKeys`, or None for a kind files do not name.
    mission_keys = None

    # ------------------------------------------------------------------ construction

    def __init__(self, *, vertices, triangles, grad, restitution, bounds, impl):
        set_ = object.__setattr__
        vertices = np.asarray(vertices, dtype=float)
        triangles = np.asarray(triangles, dtype=np.int64)
        grad = np.asarray(grad, dtype=float)
        set_(self, "vertices", readonly(vertices))
        set_(self, "triangles", readonly(triangles))
        set_(self, "restitution", readonly(np.asarray(restitution, dtype=float)))
        set_(self, "normals", readonly(plane_normals(grad)))
        set_(self, "slopes", readonly(np.arctan(np.hypot(grad[:, 0], grad[:, 1]))))
        set_(self, "n_patches", int(len(triangles)))
        set_(self, "bounds", tuple(float(v) for v in bounds))
        zc = vertices[:, 2]
        set_(self, "z_range", (float(zc.min()), float(zc.max())))
        set_(self, "_grad", readonly(grad))
        # each patch plane's reference vertex and gradient, (x, y, z, a, b) rows over the
        # patches: plane_heights gathers five contiguous rows
        set_(self, "_planes", readonly(np.ascontiguousarray(
            np.concatenate([vertices[triangles[:, 0]], grad], axis=1).T)))
        set_(self, "_impl", impl)
        finite = [abs(v) for v in bounds if math.isfinite(v)]
        coord = max([abs(self.z_range[0]), abs(self.z_range[1])] + finite)
        # vertical distance under which a start point counts as on a patch plane (m)
        set_(self, "_snap", 1e-13 * (1.0 + coord))
        # a level safely above the highest point (m): arcs above it cannot touch the terrain
        set_(self, "_top", self.z_range[1] + 1e-6 * (1.0 + abs(self.z_range[1])))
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
        """The unbounded level plane: :meth:`FlatTerrain.build <.flat.FlatTerrain.build>`."""
        return KINDS["flat"].build(z, restitution)

    @classmethod
    def profile(cls, origin, stations, half_width=50.0, restitution=0.6, toward=None,
                heading=None) -> Terrain:
        """The paper's extruded vertical section:
        :meth:`ProfileTerrain.build <.profile.ProfileTerrain.build>`."""
        return KINDS["profile"].build(origin, stations, half_width, restitution, toward=toward,
                                      heading=heading)

    @classmethod
    def points(cls, points, restitution=0.6) -> Terrain:
        """Delaunay-triangulated survey points:
        :meth:`PointsTerrain.build <.points.PointsTerrain.build>`."""
        return KINDS["points"].build(points, restitution)

    @classmethod
    def heightmap(cls, z, cell_size=1.0, origin=(0.0, 0.0), restitution=0.6,
                  coding=None) -> Terrain:
        """A regular grid of heights: :meth:`GridTerrain.build <.grid.GridTerrain.build>`."""
        return KINDS["heightmap"].build(z, cell_size, origin, restitution, coding)

    @staticmethod
    def load_grid(path, key=None, field="terrain.file") -> np.ndarray:
        """Read a 2-D grid from a file: :func:`.loaders.load_grid`."""
        from .loaders import load_grid

        return load_grid(path, key=key, field=field)

    # ------------------------------------------------------------------ kind-specific pieces

    @abc.abstractmethod
    def patch_at(self, x, y) -> np.ndarray:
        """Id of the patch under each ``(x, y)`` (int64, broadcast shape), -1 outside.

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

    @abc.abstractmethod
    def patch_id(self, x: float, y: float) -> int:
        """:meth:`patch_at` of one point, in plain floats (the same tests and tolerances)."""

    @abc.abstractmethod
    def edge_margin(self, k: int, x: float, y: float) -> float:
        """Smallest barycentric coordinate of ``(x, y)`` in patch ``k`` (plain floats); near 0
        on the patch's edges, negative outside it."""

    @abc.abstractmethod
    def edge_margins(self, k, x, y) -> np.ndarray:
        """:meth:`edge_margin` over arrays ``k``, ``x``, ``y`` (valid patch ids)."""

    @property
    @abc.abstractmethod
    def feature_size(self) -> float:
        """Typical patch size (m), the scale of the small steps taken off shared edges."""

    @abc.abstractmethod
    def ground(self) -> Callable[[float, float], float]:
        """A fast scalar height function ``ground(x, y) -> float`` (m), nan outside.

        For the guided flight's ground-contact event (called ~10³ times per hop): plain
        Python floats; agrees with :meth:`height` to rounding.
        """

    @abc.abstractmethod
    def extent_window(self, x0, y0, vx, vy):
        """``(t_in, t_out)``: when the line ``(x0 + vx t, y0 + vy t)`` is over the terrain's
        horizontal extent (s), slightly widened; ``t_in > t_out`` when never."""

    @abc.abstractmethod
    def extent_windows(self, x0, y0, vx, vy):
        """:meth:`extent_window` over arrays (N,): ``(t_in, t_out)`` arrays."""

    @abc.abstractmethod
    def _walk(self, arc, t_min, t_lo, t_hi, start_patch, walk):
        """Walk the patches under the arc's horizontal line in ``[t_lo, t_hi]``.

        Returns ``(hit, t_stop)``: ``hit`` is ``(t, patch)`` of the first contact at
        ``t > t_min`` or None; ``t_stop`` is, without a hit, an earlier time the walk left the
        covered area (or None).
        """

    @abc.abstractmethod
    def _walk_many(self, arcs, t_min, t_lo, t_hi, start_patch):
        """:meth:`_walk` over a batch: ``arcs`` is a tuple of 7 arrays (N,) (``g`` may be a
        float), ``t_lo``, ``t_hi``, ``start_patch`` arrays (N,) (start -1 for none).

        Returns ``(t, patch, t_stop)`` arrays (N,): nan / -1 / nan where there is none.
        """

    def _inside(self, k, x, y):
        """True where ``(x, y)`` lies in patch ``k`` (with a small tolerance)."""
        return inside_triangles(self.vertices, self.triangles, k, x, y, IN_TOL)

    # ------------------------------------------------------------------ point queries

    @staticmethod
    def _xy(x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return np.broadcast_arrays(x, y)

    def plane_heights(self, k, x, y) -> np.ndarray:
        """Height (m) of patch plane ``k`` (valid ids, array) at ``x, y`` (m), broadcast."""
        rx, ry, rz, a, b = self._planes.take(k, axis=1)
        return rz + a * (x - rx) + b * (y - ry)

    def plane_height(self, k: int, x: float, y: float) -> float:
        """:meth:`plane_heights` of one valid patch at one point (plain floats)."""
        rx, ry, rz = self.vertices[self.triangles[k, 0]].tolist()
        a, b = self._grad[k].tolist()
        return rz + a * (x - rx) + b * (y - ry)

    def contains(self, x, y) -> np.ndarray:
        """True where ``(x, y)`` (m) lies on the terrain's covered area (edges included)."""
        return self.patch_at(x, y) >= 0

    def height(self, x, y) -> np.ndarray:
        """Surface height ``z(x, y)`` (m); nan outside the terrain.

        Parameters
        ----------
        x, y : array_like
            Horizontal position (m), broadcast together.
        """
        x, y = self._xy(x, y)
        k = self.patch_at(x, y)
        ok = k >= 0
        out = np.full(x.shape, np.nan)
        out[ok] = self.plane_heights(k[ok], x[ok], y[ok])
        return out

    def _per_patch(self, values, x, y, nan_shape=()):
        k = self.patch_at(x, y)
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
        return self.vertices, self.triangles, np.arange(self.n_patches)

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
        r0, v0 = state3(r0, "r0:"), state3(v0, "v0:")
        g = float(g)
        if not (math.isfinite(g) and g > 0.0):
            raise ValueError(f"g: must be a finite number > 0, got {g!r}")
        t_max = None if t_max is None else float(t_max)
        return self.contact_arc((*r0.tolist(), *v0.tolist(), g), float(t_min), t_max,
                                start_patch)

    def contact_arc(self, arc, t_min=0.0, t_max=None, start_patch=None, walk="auto"):
        """:meth:`hit_arc` with the :class:`Contact` built: ``(contact, None, None)`` or
        ``(None, t_end, reason)``."""
        hit, t_end, reason = self.hit_arc(arc, t_min, t_max, start_patch, walk)
        if hit is None:
            return None, t_end, reason
        return self._make_contact(arc, hit[0], hit[1]), None, None

    def _window(self, z0, vz, g, t_min):
        """Times the arc spends between the terrain's highest and lowest points:
        ``(ta, tb, reason)`` with ``reason`` the end's (``"bottom"``), or None when it starts
        below the lowest point."""
        zmin, zmax = self.z_range
        margin = 1e-9 * (1.0 + abs(zmin) + abs(zmax))
        zt = z0 + vz * t_min - 0.5 * g * t_min * t_min
        vzt = vz - g * t_min
        tb = t_min + descend_time(zt - (zmin - margin), vzt, g)
        if not tb >= t_min:  # starts below the terrain's lowest point (or nan)
            return None
        ta = t_min
        if zt > zmax + margin:
            ta = t_min + descend_time(zt - (zmax + margin), vzt, g)
        return ta, tb

    def hit_arc(self, arc, t_min=0.0, t_max=None, start_patch=None, walk="auto"):
        """First contact of a validated arc, without building a :class:`Contact`.

        The settle chain's inner loop (:func:`hopmission.planner.world.bounce.settle`).

        Parameters
        ----------
        arc : tuple of float
            ``(x0, y0, z0, vx, vy, vz, g)`` (m, m/s, m/s²), finite, ``g > 0``.
        t_min, t_max, start_patch
            As ``t_min``, ``t_max``, ``exclude_patch`` of :meth:`first_contact`.
        walk : {"auto", "python", "vector"}, optional
            The walk used by grids and profiles (the scalar walk, the vectorized candidate list,
            or the faster for the arc's length); the same contact to rounding.

        Returns
        -------
        tuple
            ``((t, patch), None, None)``, or ``(None, t_end, reason)`` with ``reason`` one of
            ``"exit"`` (left the horizontal extent at ``t_end``), ``"bottom"``, ``"t_max"``.
        """
        x0, y0, z0, vx, vy, vz, g = arc
        w = self._window(z0, vz, g, t_min)
        if w is None:
            return None, t_min, "bottom"
        ta, tb = w
        reason = "bottom"
        if t_max is not None and t_max < tb:
            tb = t_max
            reason = "t_max"
        return self._hit_window(arc, t_min, ta, tb, reason, start_patch, walk)

    def _hit_window(self, arc, t_min, ta, tb, reason, start_patch, walk):
        """:meth:`hit_arc` in the height window ``[ta, tb]`` (``reason``: why it closes)."""
        x0, y0, z0, vx, vy, vz, g = arc
        te_in, te_out = self.extent_window(x0, y0, vx, vy)
        t_lo = max(ta, te_in)
        t_hi = min(tb, te_out)
        if te_out <= tb:
            reason = "exit"
            t_end = te_out
        else:
            t_end = tb
        if t_lo > t_hi:
            return None, (max(t_min, te_out) if reason == "exit" else t_end), reason
        c, t_stop = self._walk(arc, t_min, t_lo, t_hi, start_patch, walk)
        if c is None:
            if t_stop is not None and t_stop < t_end:
                return None, t_stop, "exit"
            return None, t_end, reason
        return c, None, None

    def hit_arcs(self, origin, velocity, g, start_patch=None) -> ArcHits:
        """:meth:`hit_arc` for a batch of arcs at once (``t_min = 0``, no ``t_max``).

        Parameters
        ----------
        origin : (ndarray, ndarray, ndarray)
            Start points ``(x0, y0, z0)`` (m), three arrays of shape (N,), finite.
        velocity : (ndarray, ndarray, ndarray)
            Start velocities ``(vx, vy, vz)`` (m/s), three arrays of shape (N,), finite.
        g : float
            Gravity (m/s²), > 0.
        start_patch : ndarray of int, shape (N,), optional
            Patch each arc starts from (-1: none), as ``start_patch`` of :meth:`hit_arc`.

        Returns
        -------
        ArcHits
            The same contacts as :meth:`hit_arc` on each arc, to rounding.
        """
        x0, y0, z0 = origin
        vx, vy, vz = velocity
        n = len(x0)
        sp = np.full(n, -1, dtype=np.int64) if start_patch is None else \
            np.asarray(start_patch, dtype=np.int64)
        zmin, zmax = self.z_range
        margin = 1e-9 * (1.0 + abs(zmin) + abs(zmax))
        tb = descend_times(z0 - (zmin - margin), vz, g)
        below = ~(tb >= 0.0)
        high = z0 > zmax + margin
        ta = np.where(high, descend_times(z0 - (zmax + margin), vz, g), 0.0)
        t = np.full(n, np.nan)
        patch = np.full(n, -1, dtype=np.int64)
        t_end = np.where(below, 0.0, tb)
        reason = np.full(n, BOTTOM, dtype=np.int8)
        ok = (~below).nonzero()[0]
        if ok.size:
            if ok.size == n:
                ok = slice(None)  # views when every arc is searched
            arcs = (x0[ok], y0[ok], z0[ok], vx[ok], vy[ok], vz[ok], g)
            tt, kk, te, rr = self._hit_windows(arcs, ta[ok], tb[ok], sp[ok])
            t[ok], patch[ok], t_end[ok], reason[ok] = tt, kk, te, rr
        return ArcHits(t=t, patch=patch, t_end=t_end, reason=reason)

    def _hit_windows(self, arcs, ta, tb, start_patch):
        """:meth:`_hit_window` over a batch (``t_min = 0``, window end "bottom"):
        ``(t, patch, t_end, reason)`` arrays."""
        x0, y0, z0, vx, vy, vz, g = arcs
        box = self._impl.get("inner") if isinstance(self._impl, dict) else None
        if box is None:
            te_in, te_out = self.extent_windows(x0, y0, vx, vy)
        else:  # a line whose [ta, tb] piece lies in a box inside the extent never leaves it
            n = len(x0)
            inside = np.ones(n, dtype=bool)
            for t in (ta, tb):
                x, y = x0 + vx * t, y0 + vy * t
                inside &= (x > box[0]) & (x < box[1]) & (y > box[2]) & (y < box[3])
            te_in, te_out = np.full(n, -np.inf), np.full(n, np.inf)
            out = (~inside).nonzero()[0]
            if out.size:
                te_in[out], te_out[out] = self.extent_windows(x0[out], y0[out], vx[out],
                                                              vy[out])
        t_lo = np.maximum(ta, te_in)
        t_hi = np.minimum(tb, te_out)
        ex = te_out <= tb
        reason = np.where(ex, EXIT, BOTTOM).astype(np.int8)
        t_end = np.where(ex, te_out, tb)
        empty = t_lo > t_hi
        t_end = np.where(empty & ex, np.maximum(0.0, te_out), t_end)
        n = len(x0)
        t = np.full(n, np.nan)
        patch = np.full(n, -1, dtype=np.int64)
        idx = (~empty).nonzero()[0]
        if idx.size:
            go = slice(None) if idx.size == n else idx  # (a view when every arc is walked)
            sub = tuple(a[go] for a in arcs[:6]) + (g,)
            tt, kk, ts = self._walk_many(sub, 0.0, t_lo[go], t_hi[go], start_patch[go])
            t[go], patch[go] = tt, kk
            stop = (kk < 0) & (ts < t_end[go])  # nan compares False
            gs = idx[stop]
            t_end[gs] = ts[stop]
            reason[gs] = EXIT
        hit = patch >= 0
        reason[hit] = HIT
        t_end[hit] = np.nan
        return t, patch, t_end, reason

    @staticmethod
    def _make_contact(arc, t, patch):
        x0, y0, z0, vx, vy, vz, g = arc
        point = np.array([x0 + vx * t, y0 + vy * t, z0 + vz * t - 0.5 * g * t * t])
        vel = np.array([vx, vy, vz - g * t])
        return Contact(t=float(t), point=point, velocity=vel, patch=int(patch))

    def _roots(self, k, arc):
        """Descending root (s) of the arc's height above each patch plane ``k``; nan if none."""
        x0, y0, z0, vx, vy, vz, g = arc
        rx, ry, rz, a, b_ = self._planes.take(k, axis=1)
        c = (z0 - rz) - a * (x0 - rx) - b_ * (y0 - ry)
        c[np.abs(c) <= self._snap] = 0.0
        return descend_times(c, vz - a * vx - b_ * vy, g)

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
        idx = ok.nonzero()[0]
        tt = t[idx]
        ins = self._inside(k[idx], x0 + vx * tt, y0 + vy * tt)
        if not ins.any():
            return None
        idx = idx[ins]
        tt = tt[ins]
        tbest = tt.min()
        tie = tt <= tbest + TIE * (1.0 + tbest)
        m = int(np.argmax(tie))  # first in crossing order among ties: the approach side
        return float(tt[m]), int(k[idx[m]])

    def _contact_brute(self, arc, t_min, t_hi):
        """Earliest root over every patch: ``(t, patch)`` or None."""
        k = np.arange(self.n_patches)
        x0, y0, z0, vx, vy, vz, g = arc
        t = self._roots(k, arc)
        with np.errstate(invalid="ignore"):
            ok = (t > t_min) & (t <= t_hi)
        idx = ok.nonzero()[0]
        tt = t[idx]
        ins = inside_triangles(self.vertices, self.triangles, idx, x0 + vx * tt, y0 + vy * tt,
                               IN_TOL)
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
        zmin = self.z_range[0]
        c0 = r0[2] - (zmin - 1e-9 * (1 + abs(zmin)))
        tb = descend_time(float(c0), float(v0[2]), float(g))
        if t_max is not None:
            tb = min(tb, float(t_max))
        hit = self._contact_brute(arc, float(t_min), tb)
        return None if hit is None else self._make_contact(arc, hit[0], hit[1])
