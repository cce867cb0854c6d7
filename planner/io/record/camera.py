"""Geometry of the initial 3-D camera and of what was flown.

Rerun has no "frame everything" for a scene; the initial camera of the layout is placed here
by projecting the traverse into a view of the default layout's shape, so that the whole of it
is seen at once. Pure numpy: nothing here is logged.
"""

from __future__ import annotations

import math

import numpy as np

CAMERA_FOV_Y_DEG = 55.0
"""The viewer's vertical field of view (°) assumed when the initial 3-D camera is placed."""
CAMERA_FILL = 0.85
"""The initial camera is placed so that the traverse spans this fraction of the 3-D view
(of its width or of its height, whichever binds), for a view of :data:`CAMERA_ASPECT`."""
CAMERA_ASPECT = 1.45
"""Width / height of the 3-D view in the default layout (at a 16:10 window)."""


def mission_extent(result):
    """``(xmin, xmax, ymin, ymax)`` of everything flown, with a margin, as a square."""
    pts = [np.asarray(w.position, float)[None, :2] for w in result.mission.waypoints]
    for run in result.runs:
        pts += [np.asarray(w.position, float)[None, :2] for w in run.mission.waypoints]
        for h in run.hops:
            pts.append(h.flight.r[:, :2])
            pts += [a[:, :2] for a in h.bounces.arcs]
            pts.append(np.asarray(h.aim, float)[None, :2])
    p = np.concatenate(pts)
    lo, hi = p.min(axis=0), p.max(axis=0)
    c = 0.5 * (lo + hi)
    half = 0.5 * float(np.max(hi - lo)) * 1.2 + 5.0
    return (c[0] - half, c[0] + half, c[1] - half, c[1] + half)


def traverse_points(result, step=4):
    """``(N, 3)`` points of everything flown (every ``step``-th flight and bounce sample, each
    arc's ends kept), the waypoints and the aims: what the initial camera frames."""
    pts = [np.asarray(w.position, float)[None, :] for w in result.mission.waypoints]
    for run in result.runs:
        pts += [np.asarray(w.position, float)[None, :] for w in run.mission.waypoints]
        for h in run.hops:
            for arc in (h.flight.r, *h.bounces.arcs):
                a = np.asarray(arc, float)
                pts += [a[::step], a[-1:]]
            pts.append(np.asarray(h.aim, float)[None, :])
    return np.concatenate(pts)


def _camera_frame(position, target):
    """(forward, right, up) unit vectors of a camera at ``position`` looking at ``target``
    with z up."""
    f = np.asarray(target, float) - np.asarray(position, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f)


def view_fill(position, target, points):
    """How much of a :data:`CAMERA_FOV_Y_DEG`, :data:`CAMERA_ASPECT` view the ``points`` span:
    the largest ``|x| / (z tan_h)`` or ``|y| / (z tan_v)`` in camera coordinates (1 = at the
    view's edge; inf when a point is behind the camera)."""
    f, r, u = _camera_frame(position, target)
    q = np.asarray(points, float) - np.asarray(position, float)
    z = q @ f
    if np.any(z <= 0.0):
        return math.inf
    tv = math.tan(math.radians(CAMERA_FOV_Y_DEG) / 2.0)
    x = np.abs(q @ r) / (z * tv * CAMERA_ASPECT)
    return float(max(np.max(x), np.max(np.abs(q @ u) / (z * tv))))


def _viewing_side(result):
    """Horizontal unit vector from the traverse towards the initial camera: across the overall
    direction of travel (from its south or west side), a little behind the start."""
    d = np.array([1.0, 0.0])
    if result.hops:
        travel = np.asarray(result.hops[-1].settle[:2], float) - result.hops[0].start[:2]
        if np.hypot(*travel) > 1e-9:
            d = travel / np.hypot(*travel)
    side = np.array([d[1], -d[0]])
    if side[1] > 0 or (side[1] == 0 and side[0] > 0):
        side = -side  # look from the south (or west) side
    off = 0.8 * side - 0.25 * d
    return off / np.hypot(*off)


def eye_position(result, vertical_exaggeration=1.0):
    """``(position, look target)`` of the initial camera (:func:`.layout.eye_controls`), in
    view coordinates (heights stretched)."""
    P = traverse_points(result) * [1.0, 1.0, vertical_exaggeration]
    lo, hi = P.min(axis=0), P.max(axis=0)
    c = 0.5 * (lo + hi)
    off = _viewing_side(result)
    el = math.radians(35.0)
    e = np.array([off[0] * math.cos(el), off[1] * math.cos(el), math.sin(el)])
    # at distance D along e the camera frame is fixed (forward -e): a point at depth
    # z0 + D, offsets x, y, is inside the fill when z0 + D ≥ |x| / (F tan_h), |y| / (F tan_v)
    f, r, u = _camera_frame(c + e, c)
    q = P - c
    tv = math.tan(math.radians(CAMERA_FOV_Y_DEG) / 2.0) * CAMERA_FILL
    need = np.maximum(np.abs(q @ r) / (tv * CAMERA_ASPECT), np.abs(q @ u) / tv) - q @ f
    return c + max(float(np.max(need)), 1e-3) * e, c


def scene_size(extent):
    x0, x1, y0, y1 = extent
    return max(x1 - x0, y1 - y0, 1.0)
