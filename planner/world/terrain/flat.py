"""The unbounded level plane ``z = z0``: one patch, covering every ``x, y``."""

from __future__ import annotations

import math

import numpy as np

from ...fields import COORD, Key, KindKeys, num
from .base import BOTTOM, HIT, Terrain, register_kind
from .checks import check_restitution, finite_number
from .keys import RESTITUTION, restitution
from .patches import descend_time, descend_times

__all__ = ["FlatTerrain"]

_INF = math.inf


def _from_file(src):
    """A mission file's ``terrain: {type: flat, ...}``."""
    z, mu = src.values["z"], src.values["restitution"]
    return src.make(FlatTerrain.build, z, mu), {"type": "flat", "z": z, "restitution": mu}


@register_kind
class FlatTerrain(Terrain):
    """The level plane ``z = z0`` (patch 0, everywhere); contact with an arc in closed form."""

    kind = "flat"
    mission_keys = KindKeys(
        keys=(
            Key("z", num(**COORD), value=0.0, doc="m, height of the unbounded plane"),
            Key("restitution", restitution, value=RESTITUTION),
        ),
        build=_from_file, doc="the unbounded level plane z = z")

    @classmethod
    def build(cls, z=0.0, restitution=0.6) -> FlatTerrain:
        """The unbounded level plane ``z = z0``: one patch (id 0), covering every ``x, y``.

        Parameters
        ----------
        z : float, optional
            Height of the plane (m).
        restitution : float, optional
            Coefficient of restitution ``μ`` in (0, 1].

        Returns
        -------
        FlatTerrain
            ``vertices``/``triangles`` hold one large triangle (around ±1 km) for drawing only;
            :meth:`contains` is True everywhere. :meth:`mesh` draws a square of any size.

        Raises
        ------
        SectionFieldError
            ``z``, ``restitution``.
        """
        z0 = finite_number(z, "z")
        mu = check_restitution(restitution, (1,))
        L = 1000.0
        verts = np.array([[-L, -L, z0], [3 * L, -L, z0], [-L, 3 * L, z0]])
        return cls(vertices=verts, triangles=np.array([[0, 1, 2]]), grad=np.zeros((1, 2)),
                   restitution=mu, bounds=(-_INF, _INF, -_INF, _INF), impl={"z": z0})

    def patch_at(self, x, y):
        x, y = self._xy(x, y)
        return np.where(np.isfinite(x) & np.isfinite(y), 0, -1).astype(np.int64)

    def patch_id(self, x, y):
        return 0 if (math.isfinite(x) and math.isfinite(y)) else -1

    def edge_margin(self, k, x, y):
        return 1.0

    def edge_margins(self, k, x, y):
        return np.ones(np.shape(x))

    @property
    def feature_size(self):
        return 1.0

    def plane_height(self, k, x, y):
        return self._impl["z"]

    def height(self, x, y):
        x, y = self._xy(x, y)
        return np.where(np.isfinite(x) & np.isfinite(y), self._impl["z"], np.nan)

    def mesh(self, bounds=None):
        x0, x1, y0, y1 = bounds if bounds is not None else (-100.0, 100.0, -100.0, 100.0)
        z0 = self._impl["z"]
        v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]], dtype=float)
        return v, np.array([[0, 1, 2], [0, 2, 3]]), np.zeros(2, dtype=np.int64)

    def ground(self):
        z0 = self._impl["z"]

        def ground(x, y):
            return z0

        return ground

    def extent_window(self, x0, y0, vx, vy):
        return -_INF, _INF

    def extent_windows(self, x0, y0, vx, vy):
        return np.full(np.shape(x0), -_INF), np.full(np.shape(x0), _INF)

    def _walk(self, arc, t_min, t_lo, t_hi, start_patch, walk):  # pragma: no cover - unused
        hit, _, _ = self._hit_window(arc, t_min, t_lo, t_hi, "bottom", start_patch, walk)
        return hit, None

    def _walk_many(self, arcs, t_min, t_lo, t_hi, start_patch):  # pragma: no cover - unused
        t, k, _, _ = self._hit_windows(arcs, t_lo, t_hi, start_patch)
        return t, k, np.full(len(t), np.nan)

    def _hit_window(self, arc, t_min, ta, tb, reason, start_patch, walk):
        x0, y0, z0, vx, vy, vz, g = arc
        c = z0 - self._impl["z"]
        if abs(c) <= self._snap:
            c = 0.0
        t = descend_time(c, vz, g)
        if t > t_min and t <= tb:
            return (t, 0), None, None
        return None, tb, reason

    def _hit_windows(self, arcs, ta, tb, start_patch):
        x0, y0, z0, vx, vy, vz, g = arcs
        c = z0 - self._impl["z"]
        c = np.where(np.abs(c) <= self._snap, 0.0, c)
        t = descend_times(c, vz, g)
        hit = (t > 0.0) & (t <= tb)
        return (np.where(hit, t, np.nan), np.where(hit, 0, -1).astype(np.int64),
                np.where(hit, np.nan, tb), np.where(hit, HIT, BOTTOM).astype(np.int8))

    def first_contact_bruteforce(self, r0, v0, g, t_min=0.0, t_max=None):
        return self.first_contact(r0, v0, g, t_min, t_max)
