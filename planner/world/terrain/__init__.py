"""Terrain: a triangulated mesh of tilted and level patches with restitution.

Section 2 of Mondal & Upadhyay (2024) models the surface, after Ettlin & Bleuler (2006), as a
triangulation of survey points in which every patch carries its own coefficient of restitution
``μ``, the mean of the values of the survey points under it. :class:`Terrain` is the interface
(:mod:`.base`); one class per terrain type of the mission file builds that mesh:

* :class:`FlatTerrain` (:meth:`Terrain.flat`) -- the unbounded plane ``z = z0``, one patch;
* :class:`ProfileTerrain` (:meth:`Terrain.profile`) -- the paper's vertical polyline (section 2,
  "a polyline of zero and finite slopes") extruded ``±half_width`` sideways, two triangles per
  segment;
* :class:`PointsTerrain` (:meth:`Terrain.points`) -- scattered survey points,
  Delaunay-triangulated (:class:`scipy.spatial.Delaunay`);
* :class:`GridTerrain` (:meth:`Terrain.heightmap`) -- a regular grid, every cell split into two
  triangles along the diagonal from its south-west to its north-east corner; grid files are read
  by :func:`load_grid` (:mod:`.loaders`).

Every patch ``k`` is a plane ``z = z_k + A_k (x - x_k) + B_k (y - y_k)`` through its first
vertex ``(x_k, y_k, z_k)``; its unit normal is ``(-A, -B, 1) / sqrt(1 + A² + B²)`` (``n_z > 0``)
and its slope ``atan(hypot(A, B))`` (:mod:`.patches`).

Queries (:meth:`Terrain.height`, :meth:`Terrain.patch_at`, ...) are vectorized over any
broadcastable ``x, y``. :meth:`Terrain.first_contact` finds the exact first contact of a
ballistic arc ``r(t) = r0 + v0 t + ½ g⃗ t²`` without time stepping: the arc's horizontal projection
is a straight line, so only the patches under that line are visited (a grid walk for heightmaps
and profiles, a Delaunay neighbour walk for survey points) and each needs one quadratic solve;
:meth:`Terrain.hit_arcs` does the same for a batch of arcs with numpy. :meth:`Terrain.ground`
returns a fast scalar height function for the guided flight's contact event.

Conventions: x east, y north, z up, metres, seconds; gravity ``(0, 0, -g)``.
"""

from __future__ import annotations

from .base import KINDS, REASONS, ArcHits, Contact, Terrain, mission_kinds, register_kind
from .checks import SectionFieldError, state3
from .loaders import load_grid

# the kinds register in this order, the order a mission file's messages list them in
# isort: off
from .flat import FlatTerrain
from .profile import ProfileTerrain
from .points import PointsTerrain
from .grid import GridTerrain
# isort: on

__all__ = ["ArcHits", "Contact", "Terrain", "FlatTerrain", "ProfileTerrain", "PointsTerrain",
           "GridTerrain", "KINDS", "REASONS", "mission_kinds", "register_kind", "load_grid",
           "SectionFieldError", "state3"]
