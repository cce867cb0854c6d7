"""The 3-D scene: the terrain's mesh and shading, each hop's arcs and points, the robot over
mission time and the scale arrows.

The relief is shaded into the vertex colours (:func:`_shade`) because Rerun's lighting alone
leaves a gentle terrain flat; a hop flown along an earlier variant's arc is drawn dashed so
both stay visible; the robot is one entity per run, so that between hops it rests where it
settled instead of leaving a frozen copy at the end of every hop.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from .adapter import arrow_colours, to_ns
from .camera import eye_position, traverse_points, view_fill
from .common import (
    AIM,
    CHOSEN,
    HOP_TIMELINE,
    ROBOT,
    THRUST,
    TIMELINE,
    VELOCITY,
    lighter,
    nice,
    restitution_colours,
)

MAX_MESH_PATCHES = 200_000
"""Terrains with more patches are drawn decimated (see :func:`terrain_mesh`)."""
ARROW_FRACTION = 0.08
"""The largest velocity (thrust) arrow is about this fraction of the scene's size; the scale
is rounded to 1, 2 or 5 × 10^k (s for velocity, s² for thrust) and written in the hop table."""
LIGHT = np.array([-1.0, 1.0, math.sqrt(2.0)]) / 2.0
"""Unit vector towards the light of the terrain's shaded relief: from the north-west, 45° up."""
SHADE_RANGE = (0.35, 1.3)
"""Lambertian shading factor of a patch, ``n·L / L_z`` clipped to this range: a level patch
keeps its μ colour (factor 1), so the colour bar reads true on level ground."""
_SITE = {"via": "via site", "route": "routed site"}
"""Label of the landing point of a hop onto an intermediate site, by its kind (a correction
lands on its waypoint, whose label is there)."""


def _shade(colours, normals, vertical_exaggeration=1.0):
    """Shaded relief: ``colours`` (uint8 RGB rows) times the Lambertian factor of ``normals``
    (unit rows, same length) under :data:`LIGHT`, the normals taken with the heights
    stretched by ``vertical_exaggeration``; see :data:`SHADE_RANGE`."""
    n = np.asarray(normals, dtype=float)
    n = n * np.where(n[:, 2:3] < 0.0, -1.0, 1.0)  # the upward side is lit, whatever the winding
    if vertical_exaggeration != 1.0:
        # a normal (nx, ny, nz) of a surface stretched by k along z becomes (k nx, k ny, nz)
        n = n * [vertical_exaggeration, vertical_exaggeration, 1.0]
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    f = np.clip(n @ LIGHT / LIGHT[2], *SHADE_RANGE)
    return np.clip(np.round(np.asarray(colours, float) * f[:, None]), 0, 255).astype(np.uint8)


def terrain_mesh(terrain, bounds=None, max_patches=MAX_MESH_PATCHES, *, shade=True,
                 vertical_exaggeration=1.0):
    """What is drawn of the terrain: one colour per patch, from its restitution, shaded.

    Every drawn triangle gets its own three vertices (so a patch has one flat colour and
    its own flat-shading normal). A ``flat`` terrain is the square ``bounds``. A ``heightmap``
    with more than ``max_patches`` patches is drawn on every ``s``-th grid line (``s`` the
    smallest stride that brings it under the limit, the last row and column always kept), each
    coarse triangle coloured by the restitution under its centroid. Other terrains that large
    keep their triangles but share vertices, coloured by the mean μ of the patches around each.

    Parameters
    ----------
    terrain : hopmission.planner.world.terrain.Terrain
    bounds : tuple of float, optional
        ``(xmin, xmax, ymin, ymax)`` of the square drawn for a ``flat`` terrain (m).
    max_patches : int, optional
        Decimation threshold.
    shade : bool, optional
        Multiply the colours by the Lambertian shading of each patch (:func:`_shade`), so the
        relief reads without moving the camera.
    vertical_exaggeration : float, optional
        The heights' stretch in the view: the shading is that of the stretched surface.

    Returns
    -------
    dict
        ``vertex_positions``, ``triangle_indices`` (or None), ``vertex_colors``,
        ``vertex_normals`` (or None), and ``decimation`` (grid stride, 1 when drawn in full),
        ``mu_range`` (lo, hi).
    """
    mu_all = np.asarray(terrain.restitution, dtype=float)
    lo, hi = float(mu_all.min()), float(mu_all.max())
    V, T, patch = terrain.mesh(bounds)
    V = np.asarray(V, dtype=float)
    T = np.asarray(T, dtype=np.int64)
    stride = 1
    if len(T) > max_patches and terrain.kind == "heightmap":
        # vertex (i, j) has index j nx + i (Terrain.heightmap): recover the grid
        nx = int(np.argmax(V[:, 1] != V[0, 1]))
        ny = len(V) // nx
        stride = math.ceil(math.sqrt(len(T) / max_patches))
        while 2 * len(range(0, nx, stride)) * len(range(0, ny, stride)) > max_patches:
            stride += 1
        ii = np.unique(np.r_[np.arange(0, nx, stride), nx - 1])
        jj = np.unique(np.r_[np.arange(0, ny, stride), ny - 1])
        vid = jj[:, None] * nx + ii[None, :]
        v00, v10 = vid[:-1, :-1].ravel(), vid[:-1, 1:].ravel()
        v11, v01 = vid[1:, 1:].ravel(), vid[1:, :-1].ravel()
        T = np.concatenate([np.stack([v00, v10, v11], axis=1), np.stack([v00, v11, v01], axis=1)])
        c = V[T].mean(axis=1)
        mu = np.asarray(terrain.restitution_at(c[:, 0], c[:, 1]), dtype=float)
        mu = np.where(np.isfinite(mu), mu, 0.5 * (lo + hi))
    elif len(T) > max_patches:
        mu_p = mu_all[patch]
        acc = np.bincount(T.ravel(), weights=np.repeat(mu_p, 3), minlength=len(V))
        cnt = np.bincount(T.ravel(), minlength=len(V))
        vmu = acc / np.maximum(cnt, 1)
        colours = restitution_colours(vmu, lo, hi)
        if shade:
            P = V[T]
            fn = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])  # area-weighted face normals
            vn = np.stack([np.bincount(T.ravel(), weights=np.repeat(fn[:, i], 3),
                                       minlength=len(V)) for i in range(3)], axis=1)
            vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
            colours = _shade(colours, vn, vertical_exaggeration)
        return {
            "vertex_positions": V.astype(np.float32),
            "triangle_indices": T.astype(np.uint32),
            "vertex_colors": colours,
            "vertex_normals": None,
            "decimation": 1,
            "mu_range": (lo, hi),
        }
    else:
        mu = mu_all[patch]
    P = V[T]  # (M, 3, 3)
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    colours = restitution_colours(mu, lo, hi)
    if shade:
        colours = _shade(colours, n, vertical_exaggeration)
    return {
        "vertex_positions": P.reshape(-1, 3).astype(np.float32),
        "triangle_indices": None,
        "vertex_colors": np.repeat(colours, 3, axis=0),
        "vertex_normals": np.repeat(n, 3, axis=0).astype(np.float32),
        "decimation": stride,
        "mu_range": (lo, hi),
    }


def _planned_positions(h, mission):
    """The pre-launch planned path of a hop (``h.plan``), or None for the GENEX laws."""
    plan = h.plan
    if plan is None:
        return None
    pos = np.asarray(plan.positions, dtype=float)
    return pos if pos.ndim == 2 and len(pos) >= 2 and np.all(np.isfinite(pos)) else None


def _distance_to_polyline(P, Q):
    """Distance (m) of each point of ``P`` (n, 3) to the polyline ``Q`` (m, 3)."""
    a, ab = Q[:-1], np.diff(Q, axis=0)  # (m-1, 3) segments
    if len(ab) == 0:
        return np.linalg.norm(P - Q[0], axis=1)
    ap = P[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nmk,mk->nm", ap, ab) / np.maximum(np.einsum("mk,mk->m", ab, ab),
                                                              1e-300), 0.0, 1.0)
    return np.min(np.linalg.norm(ap - t[..., None] * ab, axis=2), axis=1)


def _apart(P, Q, tol):
    """The pieces of polyline ``P`` farther than ``tol`` from polyline ``Q`` (each piece keeps
    one point either side, so it meets ``Q``): where the two lines can be told apart."""
    # the nearest vertex bounds the distance from above (one matrix product): most plans
    # are settled by it without the exact distance to every segment
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    d2 = (P * P).sum(axis=1)[:, None] + (Q * Q).sum(axis=1)[None, :] - 2.0 * P @ Q.T
    if np.max(np.min(d2, axis=1)) <= tol * tol:
        return []
    far = _distance_to_polyline(P, Q) > tol
    keep = far | np.r_[far[1:], False] | np.r_[False, far[:-1]]
    idx = np.flatnonzero(keep)
    return [P[g] for g in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(g) >= 2]


def arrow_scales(result, size):
    """(velocity scale s, thrust scale s²) for the robot's arrows."""
    vmax = max([float(np.max(np.linalg.norm(h.flight.v, axis=1))) for h in result.hops] or [1])
    umax = max([float(np.max(np.hypot(h.flight.u_v, h.flight.u_h))) for h in result.hops] or [1])
    return (
        nice(ARROW_FRACTION * size / max(vmax, 1e-9)),
        nice(ARROW_FRACTION * size / max(umax, 1e-9)),
    )


DASH_FRACTION = 0.012
"""Dash length of a variant's arc drawn dashed (see :func:`log_hop_geometry`), as a fraction
of the scene's size."""


def _dashes(P, length):
    """Every other piece of ``length`` (m) of the polyline ``P`` (rows of points): a dashed
    line as line strips."""
    P = np.asarray(P, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    out = []
    for a in np.arange(0.0, s[-1], 2.0 * length):
        b = min(a + length, s[-1])
        inside = (s > a) & (s < b)
        piece = np.vstack([[np.interp(a, s, P[:, i]) for i in range(3)], P[inside],
                           [np.interp(b, s, P[:, i]) for i in range(3)]])
        out.append(piece)
    return out


def _overlaps(P, Q, tol):
    """Whether nine tenths of polyline ``P`` lie within ``tol`` of polyline ``Q``."""
    return Q is not None and float(np.quantile(_distance_to_polyline(
        np.asarray(P, float), np.asarray(Q, float)), 0.9)) < tol


def log_hop_geometry(rec, run, slug, h, colour, size, under=None):
    """A hop's arcs and points in the 3-D scene. ``under`` is the flown arc of the same hop
    of an earlier variant: where this hop flies along it (as variants with the same
    choices do), its arc is drawn dashed and wider, so both stay visible."""
    k = h.index
    base = f"/world/{slug}/hop_{k}"
    f, b = h.flight, h.bounces
    w = 0.0025 * size
    c, pale, red = arrow_colours(colour), arrow_colours(lighter(colour)), arrow_colours(CHOSEN)
    name = ("" if run.label is None else f"{run.label} ") + f"hop {k}"
    planned = _planned_positions(h, run.mission)
    # the plan where it leaves the flown arc by more than the arc's width (where the two
    # coincide, two lines would only flicker through each other)
    pieces = [] if planned is None else _apart(planned, np.asarray(f.r, float), 2.0 * w)
    if pieces:
        rec.log(
            f"{base}/planned",
            rr.LineStrips3D(pieces, colors=arrow_colours(lighter(colour, 0.65)), radii=0.5 * w),
            static=True,
        )
    if _overlaps(f.r, under, 2.0 * w):
        rec.log(f"{base}/flight", rr.LineStrips3D(_dashes(f.r, DASH_FRACTION * size), colors=c,
                                                  radii=1.6 * w), static=True)
    else:
        rec.log(f"{base}/flight", rr.LineStrips3D([f.r], colors=c, radii=w), static=True)
    if b.arcs:
        rec.log(
            f"{base}/bounces",
            rr.LineStrips3D(list(b.arcs), colors=pale, radii=0.7 * w),
            static=True,
        )
    if b.rollout is not None and len(b.rollout) > 1:
        rec.log(f"{base}/rollout", rr.LineStrips3D([b.rollout], colors=pale, radii=0.7 * w),
                static=True)
    if len(b.impacts) > 1:
        rec.log(
            f"{base}/impacts",
            rr.Points3D(b.impacts[1:], colors=pale, radii=1.2 * w),
            static=True,
        )
    rec.log(
        f"{base}/aim", rr.Points3D([h.aim], colors=arrow_colours(AIM), radii=1.5 * w), static=True
    )
    rec.log(
        f"{base}/landing",
        rr.Points3D(
            [f.landing_position],
            colors=c,
            radii=2.5 * w,
            labels=([_SITE[h.kind] if run.label is None else f"{name}: {_SITE[h.kind]}"]
                    if h.kind in _SITE else None),
        ),
        static=True,
    )
    rec.log(f"{base}/settle", rr.Points3D([b.settle], colors=red, radii=2.5 * w), static=True)
    rec.log(
        f"{base}/drift",
        rr.Arrows3D(
            origins=[f.landing_position],
            vectors=[b.settle - f.landing_position],
            colors=red,
            radii=0.8 * w,
        ),
        static=True,
    )


def robot_track(run):
    """Samples of the robot over one run: times, positions, velocities, thrust vectors, hop."""
    from hopmission.guidance import hop_frame, hop_geometry

    g = float(run.mission.gravity)
    ts, rs, vs, us, ks = [], [], [], [], []
    for h in run.hops:
        f, b = h.flight, h.bounces
        heading = hop_geometry(h.start, h.aim)[2]
        _, n_v, n_h = hop_frame(f.v, heading)
        ts.append(h.launch_time + (f.t - f.t[0]))
        rs.append(f.r)
        vs.append(f.v)
        us.append(f.u_v[:, None] * n_v + f.u_h[:, None] * n_h)
        ks.append(np.full(len(f.t), h.index))
        for i, arc in enumerate(b.arcs):
            dt = float(b.times[i + 1] - b.times[i])
            tau = np.linspace(0.0, dt, len(arc))
            v = np.repeat(np.asarray(b.v_out[i], float)[None, :], len(arc), axis=0)
            v[:, 2] -= g * tau
            ts.append(h.landing_time + float(b.times[i]) + tau)
            rs.append(arc)
            vs.append(v)
            us.append(np.zeros_like(v))
            ks.append(np.full(len(arc), h.index))
        if b.rollout is not None and len(b.rollout) > 1:  # sliding or rolling on the ground
            tr = np.asarray(b.rollout_times, float)
            ts.append(h.landing_time + float(b.times[-1]) + tr)
            rs.append(b.rollout)
            steady = len(tr) > 2 and bool(np.all(np.diff(tr) > 0))
            vs.append(np.gradient(b.rollout, tr, axis=0) if steady else np.zeros_like(b.rollout))
            us.append(np.zeros_like(b.rollout))
            ks.append(np.full(len(tr), h.index))
        # at rest where it settled
        ts.append(np.array([h.settle_time]))
        rs.append(np.asarray(b.settle, float)[None, :])
        vs.append(np.zeros((1, 3)))
        us.append(np.zeros((1, 3)))
        ks.append(np.array([h.index]))
    return (
        np.concatenate(ts),
        np.concatenate(rs),
        np.concatenate(vs),
        np.concatenate(us),
        np.concatenate(ks).astype(np.int64),
    )


def log_robot(rec, run, slug, size, scales):
    t, r, v, u, k = robot_track(run)
    idx = [rr.TimeColumn(TIMELINE, duration=to_ns(t)), rr.TimeColumn(HOP_TIMELINE, sequence=k)]
    base = f"/world/{slug}/robot"
    rec.log(base, rr.Points3D.from_fields(colors=[ROBOT], radii=0.015 * size), static=True)
    rec.send_columns(base, indexes=idx, columns=rr.Points3D.columns(positions=r))
    rec.log(
        f"{base}/velocity",
        rr.Arrows3D.from_fields(colors=[VELOCITY], radii=0.003 * size),
        static=True,
    )
    rec.send_columns(
        f"{base}/velocity",
        indexes=idx,
        columns=rr.Arrows3D.columns(origins=r, vectors=v * scales[0]),
    )
    rec.log(
        f"{base}/thrust", rr.Arrows3D.from_fields(colors=[THRUST], radii=0.003 * size), static=True
    )
    rec.send_columns(
        f"{base}/thrust", indexes=idx, columns=rr.Arrows3D.columns(origins=r, vectors=u * scales[1])
    )


def log_scale_bar(rec, result, vertical_exaggeration):
    """Three labelled arrows (east, north, up) of one round length at the traverse's
    south-west corner: the scene's axes and scale."""
    P = traverse_points(result)
    lo, hi = P.min(axis=0), P.max(axis=0)
    L = nice(0.2 * float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0)))
    # at the corner of the traverse's box farthest from everything flown (clear of the
    # labels) of those the initial camera sees, on the ground; the arrows point into the box
    k = vertical_exaggeration
    position, target = eye_position(result, k)
    z = result.mission.terrain.height(np.array([lo[0], lo[0], hi[0], hi[0]]),
                                      np.array([lo[1], hi[1], lo[1], hi[1]]))
    z = np.where(np.isfinite(z), z, lo[2])
    corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    corners = np.column_stack([corners, z])
    seen = [c for c in corners if view_fill(position, target, [c * [1, 1, k]]) < 0.95]
    o = max(seen or list(corners),
            key=lambda c: np.min(np.hypot(P[:, 0] - c[0], P[:, 1] - c[1])))
    sx, sy = (1.0 if o[0] == lo[0] else -1.0), (1.0 if o[1] == lo[1] else -1.0)
    up = f"{L:g} m up" + ("" if vertical_exaggeration == 1.0 else f" ×{vertical_exaggeration:g}")
    vectors = np.array([[sx * L, 0, 0], [0, sy * L, 0], [0, 0, L]], float)
    colours = arrow_colours([230, 80, 80], [80, 200, 80], [90, 140, 255])
    rec.log("/world/scale", rr.Arrows3D(origins=[o, o, o], vectors=vectors, colors=colours,
                                        radii=0.012 * L), static=True)
    # the names beyond the tips, not on the arrows: seen from above at an angle, labels at
    # the arrows' common origin overlap
    rec.log("/world/scale/labels", rr.Points3D(
        o + 1.25 * vectors, colors=colours, radii=0.0,
        labels=[f"{L:g} m {'E' if sx > 0 else 'W'}", f"{L:g} m {'N' if sy > 0 else 'S'}", up]),
        static=True)


def ellipse_points(e, n=65):
    """``(n, 2)`` points of a :func:`hopmission.planner.execute.campaign.ellipse_95` ellipse."""
    a, b = e["semi_major"], e["semi_minor"]
    cx, cy = e["center"]
    th = math.radians(e["angle_deg"])
    s = np.linspace(0.0, 2.0 * math.pi, n)
    x, y = a * np.cos(s), b * np.sin(s)
    return np.stack([cx + x * math.cos(th) - y * math.sin(th),
                     cy + x * math.sin(th) + y * math.cos(th)], axis=1)
