"""Rerun recording of a mission run (one ``.rrd`` per run of ``hopmission plan``).

The file carries its own layout (a default blueprint), so ``rerun x.rrd`` opens readable
without clicking, and the exact JSON summary of the run, so ``hopmission inspect`` needs
nothing else. See ``docs/recording.md`` for how to read it.

Entity layout (``<run>`` is the variant label made path-safe, or ``mission``)::

    /world                                  RIGHT_HAND_Z_UP, metres
    /world/terrain                          Mesh3D coloured by restitution μ, shaded (static)
    /world/waypoints                        Points3D labelled W0, W1, ... (static);
                                            /world/<run>/waypoints for a variant whose
                                            waypoints differ
    /world/scale[/labels]                   east, north, up arrows of one round length,
                                            named beyond their tips
    /legend/restitution, /legend/entries    the legend (2-D): μ colour bar, hop colours,
                                            markers, waypoint names
    /world/<run>/hop_<k>/planned            pre-launch minimum-effort path, where it leaves
                                            the flown arc (static)
    /world/<run>/hop_<k>/flight             flown arc (static)
    /world/<run>/hop_<k>/bounces            the bounce arcs, one strip each (static)
    /world/<run>/hop_<k>/impacts            bounce impact points (static)
    /world/<run>/hop_<k>/aim                aim point (static)
    /world/<run>/hop_<k>/landing, settle    landing and settle points (static; intermediate
                                            sites of a routed hop are labelled)
    /world/<run>/hop_<k>/drift              arrow landing → settle (static)
    /world/<run>/robot                      the robot over mission time
    /world/<run>/robot/velocity, thrust     its velocity and thrust vectors over mission time
    /plots/<quantity>/<run>/hop_<k>         time series, one entity per hop (quantity: gamma,
                                            thrust, speed, alpha, t_go); degrees for angles;
                                            alpha only when α is non-zero somewhere.
                                            gamma has two lines (γ, the γ_f target), thrust two
                                            (u_v, u_h): Scalars of two columns
    /log/<run>                              event log (launch, landing, impacts, settle, choice,
                                            routing)
    /hops/<run>                             per-hop figures, one row per hop (``hop`` timeline)
    /hop_table                              the per-hop summary as a markdown table (static)
    /summary                                the exact JSON summary (static TextDocument)
    /campaign/summary, /campaign/statistics a dispersion campaign's JSON summary and its
                                            statistics table (``hopmission montecarlo``)
    /campaign/histograms/hop_<k>/final_error  final-error histogram of the campaign's runs
    /campaign/cdf/hop_<k>, /campaign/cdf/waypoints  final-error CDF (a chart) of a hop, of
                                            every waypoint hop overlaid; tolerance marked
    /campaign/success                       success rate as the runs accumulate (a chart)
    /world/campaign/hop_<k>/settle, landing the campaign's settle and landing points, with
                                            ``settle_ellipse_95``, ``landing_ellipse_95``
    /campaign/scatter/hop_<k>/...           the same relative to the waypoint (2-D, north up),
                                            with ``axes`` (E, N lines and a scale bar)
    /candidates/<run>/hop_<k>/drift[/marks]    predicted drift against γ_f (a line chart in
                                            a 2-D view: LineStrips2D, and labelled Points2D)
    /candidates/<run>/hop_<k>/pinpoint[/marks|/map|/scale]  with aim: compensate, the
                                            pinpoint search's candidates: aim offset along
                                            the hop × γ_f, coloured by predicted final error,
                                            with the colour scale
    /candidates/all_variants/hop_<k>/...    with variants: hop k of every variant overlaid
                                            (drift, effort; pinpoint_<j> per variant)
    /candidates/<run>/hop_<k>/effort[/marks]   predicted effort against γ_f (with a fixed γ_f:
                                            the one flown, named)

Timelines: ``mission_time`` (duration, s; every variant starts at 0, so variants overlay as in
the paper's figures) and ``hop`` (sequence, the hop index within its run). Time series and the
robot are written in bulk with :meth:`rerun.RecordingStream.send_columns`; times are rounded to
whole nanoseconds. Everything that does not change with time is static.

Writing costs per entity (each is at least one chunk, encoded, compressed and listed in the
file's footer), far more than per sample, so lines that share a plot share an entity, and the
bar charts' tensors are built directly as arrow arrays (:func:`_tensor`).

The robot is one entity per run (not per hop): between hops it rests where it settled, and a
per-hop entity would leave a frozen copy of the robot at the end of every earlier hop.

The candidate curves have no time axis. A time-series view always plots against the time
panel's active timeline, so curves logged on a ``gamma_f`` timeline would vanish from view
whenever ``mission_time`` is selected (and the other plots would vanish when it is not); a bar
chart view draws no abscissa labels. They are therefore drawn as line charts in 2-D views
(:func:`_chart`): frame, γ_f ticks and labels, the curve, the chosen γ_f red and named. One
tab per hop (the first :data:`MAX_CANDIDATE_TABS`).

Readability is judged on screenshots of the real viewer (``docs/render.py``): Rerun has no
colour bar, so the legend is a 2-D view; the relief is shaded into the vertex colours
(:func:`_shade`); the initial camera is placed by projecting the traverse (:func:`_eye`).
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import shutil
import subprocess
import sys
import uuid
from importlib import metadata
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn, TextLogColumnKind
from rerun.components import TensorDataBatch

from .inspect import APPLICATION_ID, CAMPAIGN_ENTITY, SUMMARY_ENTITY, RecordingError
from .tables import campaign_table, hop_table

__all__ = [
    "write_recording",
    "blueprint",
    "spawn_viewer",
    "run_slugs",
    "terrain_mesh",
    "RecordingError",
    "TIMELINE",
    "HOP_TIMELINE",
    "MAX_MESH_PATCHES",
]

TIMELINE = "mission_time"
"""Duration timeline of mission time (s)."""
HOP_TIMELINE = "hop"
"""Sequence timeline of the hop index within its run."""
MAX_MESH_PATCHES = 200_000
"""Terrains with more patches are drawn decimated (see :func:`terrain_mesh`)."""
MAX_CANDIDATE_TABS = 32
"""The layout has one γ_f-candidate tab per hop for the first this many hops; the curves of
every hop are in the recording (``/candidates/<run>/hop_<k>``) whatever the layout shows."""
ARROW_FRACTION = 0.08
"""The largest velocity (thrust) arrow is about this fraction of the scene's size; the scale
is rounded to 1, 2 or 5 × 10^k (s for velocity, s² for thrust) and written in the hop table."""
CAMERA_FOV_Y_DEG = 55.0
"""The viewer's vertical field of view (°) assumed when the initial 3-D camera is placed."""
CAMERA_FILL = 0.85
"""The initial camera is placed so that the traverse spans this fraction of the 3-D view
(of its width or of its height, whichever binds), for a view of :data:`CAMERA_ASPECT`."""
CAMERA_ASPECT = 1.45
"""Width / height of the 3-D view in the default layout (at a 16:10 window)."""
LIGHT = np.array([-1.0, 1.0, math.sqrt(2.0)]) / 2.0
"""Unit vector towards the light of the terrain's shaded relief: from the north-west, 45° up."""
SHADE_RANGE = (0.35, 1.3)
"""Lambertian shading factor of a patch, ``n·L / L_z`` clipped to this range: a level patch
keeps its μ colour (factor 1), so the colour bar reads true on level ground."""

_PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    dtype=np.uint8,
)
# viridis at 0, .25, .5, .75, 1 (restitution colour scale, low μ dark)
_VIRIDIS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)
_SITE = {"via": "via site", "route": "routed site"}
"""Label of the landing point of a hop onto an intermediate site, by its kind (a correction
lands on its waypoint, whose label is there)."""
_CHOSEN = [230, 20, 20]
_WAYPOINT = [235, 235, 235]
_AIM = [255, 255, 255]
_ROBOT = [255, 0, 255]
_VELOCITY = [0, 210, 255]
_THRUST = [255, 110, 0]


# ------------------------------------------------------------------------------ helpers


def _ns(t):
    """Seconds → whole nanoseconds as ``timedelta64[ns]`` (rounded, not truncated)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _slug(label):
    s = re.sub(r"[^A-Za-z0-9_-]+", "_", str(label)).strip("_")
    return s or "run"


def run_slugs(result):
    """Entity-path names of the runs of ``result``: variant labels made path-safe, unique;
    ``"mission"`` for a mission without variants."""
    out, seen = [], set()
    for run in result.runs:
        base = "mission" if run.label is None else _slug(run.label)
        s, i = base, 2
        while s in seen:
            s, i = f"{base}_{i}", i + 1
        seen.add(s)
        out.append(s)
    return out


def _run_name(run):
    return "mission" if run.label is None else str(run.label)


def _colour(i, n=None):
    """Colour of the ``i``-th of ``n`` hops: the ten-colour palette while it suffices (and
    when ``n`` is not given), else ``n`` distinct hues (neighbours alternate in brightness),
    so no two hops share one."""
    if n is None or n <= len(_PALETTE):
        return _PALETTE[i % len(_PALETTE)]
    h = ((i % n) / n + 0.55) % 1.0 * 6.0  # from blue on, red (the settle points') later
    v = 0.92 if i % 2 == 0 else 0.68
    s = 0.72
    c = v * s
    x = c * (1.0 - abs(h % 2.0 - 1.0))
    rgb = [(c, x, 0), (x, c, 0), (0, c, x), (0, x, c), (x, 0, c), (c, 0, x)][int(h) % 6]
    return np.round((np.asarray(rgb) + (v - c)) * 255.0).astype(np.uint8)


def _lighter(c, f=0.45):
    return np.round(np.asarray(c, float) + (255.0 - np.asarray(c, float)) * f).astype(np.uint8)


def _restitution_colours(mu, lo, hi):
    """RGB uint8 of restitution values on the viridis scale from ``lo`` to ``hi``."""
    mu = np.asarray(mu, dtype=float)
    s = np.full(mu.shape, 0.5) if hi - lo <= 1e-12 else np.clip((mu - lo) / (hi - lo), 0.0, 1.0)
    x = s * (len(_VIRIDIS) - 1)
    i = np.minimum(x.astype(np.int64), len(_VIRIDIS) - 2)
    f = (x - i)[..., None]
    return np.round(_VIRIDIS[i] * (1.0 - f) + _VIRIDIS[i + 1] * f).astype(np.uint8)


def _mission_extent(result):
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
    terrain : hopmission.planner.terrain.Terrain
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
        colours = _restitution_colours(vmu, lo, hi)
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
    colours = _restitution_colours(mu, lo, hi)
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


def _rgba(c):
    """A colour as the packed ``0xRRGGBBAA`` integer rerun stores (alpha 255 when omitted):
    passing it skips rerun's per-call conversion of colour arrays."""
    r, g, b, *a = (int(x) for x in c)
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 255)


@functools.lru_cache(maxsize=4096)
def _packed(*rgba):
    return pa.array(rgba, type=pa.uint32())


def _colours(*cs):
    """Colours as the arrow array rerun stores (``uint32`` 0xRRGGBBAA), cached: an archetype
    takes it as it is, without converting colour arrays on every call."""
    return _packed(*(c if isinstance(c, int) else _rgba(c) for c in cs))


_TENSOR_TYPE = TensorDataBatch._ARROW_DATATYPE
_TENSOR_BUFFER_TYPE = _TENSOR_TYPE.field("buffer").type
_F64 = [f.name for f in _TENSOR_BUFFER_TYPE].index("F64")
_TENSOR_EMPTY_CHILDREN = [pa.array([], type=f.type) for f in _TENSOR_BUFFER_TYPE]
_TENSOR_NO_NAMES = pa.array([None], type=_TENSOR_TYPE.field("names").type)
_TENSOR_F64_TYPE_ID = pa.array([_TENSOR_BUFFER_TYPE.type_codes[_F64]], type=pa.int8()).buffers()[1]
_TENSOR_OFFSET_0 = pa.array([0], type=pa.int32()).buffers()[1]


def _tensor(values):
    """A 1-D float64 ``TensorData`` arrow array (one tensor), built directly.

    It is exactly what ``rr.components.TensorDataBatch(values)`` gives (the tests compare
    them), in ~20 µs instead of ~0.5 ms: rerun's generic conversion goes through a dense-union
    builder, three casts and an import per call, and bar charts (two tensors each) were most
    of the time spent writing a recording.
    """
    v = np.ascontiguousarray(values, dtype=np.float64).ravel()
    children = list(_TENSOR_EMPTY_CHILDREN)
    children[_F64] = pa.ListArray.from_arrays(
        pa.array([0, len(v)], type=pa.int32()), pa.array(v),
        type=_TENSOR_BUFFER_TYPE.field(_F64).type,
    )
    buffer = pa.Array.from_buffers(
        _TENSOR_BUFFER_TYPE, 1, [None, _TENSOR_F64_TYPE_ID, _TENSOR_OFFSET_0], children=children
    )
    shape = pa.array([[len(v)]], type=_TENSOR_TYPE.field("shape").type)
    return pa.StructArray.from_arrays([shape, _TENSOR_NO_NAMES, buffer], fields=list(_TENSOR_TYPE))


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


_STRIP2D_TYPE = rr.components.LineStrip2DBatch._ARROW_DATATYPE


def _strips2d(strips):
    """2-D line strips as the arrow array rerun stores (``list<fixed_size_list<f32, 2>>``),
    built at once: rerun's own conversion goes strip by strip, and a chart has dozens (the
    tests compare the two)."""
    lens = [len(p) for p in strips]
    flat = pa.array(np.concatenate([np.asarray(p, np.float32).reshape(-1, 2) for p in strips])
                    .ravel() if strips else np.zeros(0, np.float32), type=pa.float32())
    inner = pa.FixedSizeListArray.from_arrays(flat, type=_STRIP2D_TYPE.value_type)
    return pa.ListArray.from_arrays(pa.array(np.r_[0, np.cumsum(lens)].astype(np.int32)), inner,
                                    type=_STRIP2D_TYPE)


def _bar_chart(values, abscissa, widths, colour):
    """``rr.BarChart`` of float values at the given abscissae, its tensors built by
    :func:`_tensor`."""
    return rr.BarChart(
        _tensor(values),
        abscissa=_tensor(abscissa),
        widths=np.asarray(widths, dtype=np.float32),
        color=_colours(colour),
    )


def _curve(gamma, values):
    """Finite (γ_f in degrees, value) pairs, sorted, duplicates of γ_f merged."""
    g = np.degrees(np.asarray(gamma, dtype=float))
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(g) & np.isfinite(v)
    g, v = g[ok], v[ok]
    if len(g) == 0:
        return g, v
    o = np.argsort(g, kind="stable")
    g, v = g[o], v[o]
    keep = np.r_[True, np.diff(g) > 1e-9]
    return g[keep], v[keep]


def _nice(x):
    """The largest of 1, 2, 5 × 10^k not above ``x`` (> 0)."""
    if not (x > 0.0 and math.isfinite(x)):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**e <= x:
            return m * 10.0**e
    return 10.0**e  # pragma: no cover


def _arrow_scales(result, size):
    """(velocity scale s, thrust scale s²) for the robot's arrows."""
    vmax = max([float(np.max(np.linalg.norm(h.flight.v, axis=1))) for h in result.hops] or [1])
    umax = max([float(np.max(np.hypot(h.flight.u_v, h.flight.u_h))) for h in result.hops] or [1])
    return (
        _nice(ARROW_FRACTION * size / max(vmax, 1e-9)),
        _nice(ARROW_FRACTION * size / max(umax, 1e-9)),
    )


def _hop_table_markdown(result, summary, mu_range, decimation, scales):
    m = result.mission
    lines = [
        f"# {m.name}",
        "",
        *([m.description, ""] if m.description else []),
        f"g = {m.gravity:g} m/s², seed {result.seed}, {len(summary['hops'])} hop(s), "
        f"{m.terrain.kind} terrain ({m.terrain.n_patches} patches).",
        "",
        *hop_table(summary, markdown=True),
    ]
    lo, hi = mu_range
    scale = (
        f"μ = {lo:.3g} everywhere"
        if hi - lo <= 1e-12
        else f"viridis from μ = {lo:.3g} (dark purple) to μ = {hi:.3g} (yellow)"
    )
    lines += [
        "",
        f"**Terrain colour**: restitution μ, {scale}"
        + (f"; drawn on every {decimation}-th grid line (decimated)." if decimation > 1 else "."),
        "",
        f"**Robot** (magenta): velocity arrow (cyan) drawn as v × {scales[0]:g} s, thrust "
        f"arrow (orange) as u × {scales[1]:g} s². **Red**: settle points and the drift arrows "
        "from landing to settle. Thin pale line: the pre-launch plan.",
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------------------ 2-D charts

LEGEND_ENTITY = "/legend"
"""The legend (2-D view): the μ colour bar, the hop colours, the markers, the waypoints."""
_PLOT_W, _PLOT_H = 1.6, 1.0  # a chart's plotting box in scene units (x right, y up)
_PLOT_BACKGROUND = [18, 18, 18]
_AXIS = [150, 150, 150]
_AXIS_DIM = [80, 80, 80]
_TEXT = [210, 210, 210]
_DOT = 1e-3  # a strip this long (scene units) draws as a round dot


def _ticks(lo, hi, n=4):
    """Round tick values (1, 2, 5 × 10^k apart) covering ``[lo, hi]``, about ``n`` of them."""
    step = _nice(max(hi - lo, 1e-12) / n)
    return np.arange(math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9) + 1) * step


def _tick_text(v, step):
    nd = max(0, -math.floor(math.log10(step) + 1e-9))
    return f"{v:.{nd}f}".replace("-", "−")


_HEADER_LINE = 0.1
"""Height of a line of text above a chart's plotting box (scene units)."""


def _chart_bounds(n_marks=1, *, colour_bar=False):
    """The 2-D view's bounds of a :func:`_chart` with ``n_marks`` named points (one header
    line each above the box) and, with ``colour_bar``, a colour scale under the x axis."""
    top = -1.3 - _HEADER_LINE * (max(n_marks, 1) - 1)
    return rrb.VisualBounds2D(x_range=[-0.3, 1.72], y_range=[top, 0.52 if colour_bar else 0.3])


def _chart(rec, path, xlabel, ylabel, curves, marks=(), *, xlim=None, ylim=None, dots=False,
           point_label="chosen"):
    """A line chart in a 2-D view (a bar chart view has no abscissa tick labels).

    ``path`` gets the lines (frame, ticks, each curve split at gaps, each named point's
    vertical line: one ``LineStrips2D``) and ``path/marks`` the labelled points (tick labels,
    axis titles, the named points and their texts: one ``Points2D``). Data are mapped into a
    :data:`_PLOT_W` × :data:`_PLOT_H` box, y up (2-D views have y down, hence the sign), so
    units need not match. The texts of the named points stand above the box, one line each
    (the view's bounds: :func:`_chart_bounds`), under the y axis's title.

    ``curves`` is a list of ``(x, y, colour)``; ``marks`` of ``(x, y, text, colour)`` (the
    chosen γ_f: one, named "chosen" beside its point too; one per variant when variants are
    overlaid); ``xlim``, ``ylim`` the ranges (default: the data's); ``dots`` draws each sample
    as a dot; ``point_label`` is written beside a lone named point (None: nothing). Returns
    the mapping ``(px, py)`` from data to the view's coordinates.
    """
    curves = [(np.asarray(x, float), np.asarray(y, float), c) for x, y, c in curves]
    xs = [v for v in [c[0] for c in curves] + [[m[0] for m in marks]] if len(v)]
    ys = [v for v in [c[1] for c in curves] + [[m[1] for m in marks]] if len(v)]
    x0, x1 = xlim if xlim is not None else (min(map(np.min, xs)), max(map(np.max, xs)))
    if x1 - x0 < 1e-9:
        x0, x1 = x0 - 5.0, x1 + 5.0
    if ylim is not None:
        y0, y1 = ylim
    else:
        y1 = max(map(np.max, ys)) if ys else 1.0
        y0 = min(0.0, min(map(np.min, ys))) if ys else 0.0
        y1 = y1 + 0.1 * max(y1 - y0, 1e-12) if y1 > y0 else y0 + 1.0

    def px(v):
        return (np.asarray(v, float) - x0) / (x1 - x0) * _PLOT_W

    def py(v):
        return -(np.asarray(v, float) - y0) / (y1 - y0) * _PLOT_H

    strips, s_col, s_rad = [], [], []

    def strip(p, c, r):
        strips.append(np.asarray(p, dtype=np.float32))
        s_col.append(c)
        s_rad.append(r)

    strip([[0.0, -_PLOT_H], [0.0, 0.0], [_PLOT_W, 0.0]], _AXIS, 0.004)
    pts, labels, p_col, p_rad = [], [], [], []
    xt, yt = _ticks(x0, x1), _ticks(y0, y1 - 0.05 * (y1 - y0), 3)
    xstep = float(xt[1] - xt[0]) if len(xt) > 1 else 1.0
    ystep = float(yt[1] - yt[0]) if len(yt) > 1 else 1.0
    for v in xt:
        strip([[px(v), 0.0], [px(v), 0.03]], _AXIS, 0.004)
        pts.append([px(v), 0.04])
        labels.append(_tick_text(v, xstep))
    for v in yt:
        strip([[-0.03, py(v)], [0.0, py(v)]], _AXIS, 0.004)
        pts.append([-0.18, py(v) - 0.035])
        labels.append(_tick_text(v, ystep))
    n_head = max(len(marks), 1)
    pts += [[0.5 * _PLOT_W, 0.15],
            [0.5 * _PLOT_W, -_PLOT_H - 0.2 - _HEADER_LINE * (n_head - 1)]]
    labels += [xlabel, ylabel]
    p_col += [_TEXT] * len(labels)
    p_rad += [0.0] * len(labels)
    for x, y, colour in curves:
        if not len(x):
            continue
        gap = 2.5 * float(np.median(np.diff(x))) if len(x) > 2 else math.inf
        for seg in np.split(np.arange(len(x)), np.flatnonzero(np.diff(x) > gap) + 1):
            if len(seg) > 1:
                strip(np.column_stack([px(x[seg]), py(y[seg])]), colour, 0.008)
            elif not dots:  # a lone sample between gaps: a dot
                strip([[px(x[seg[0]]), py(y[seg[0]])], [px(x[seg[0]]) + _DOT, py(y[seg[0]])]],
                      colour, 0.012)
        if dots:  # a very short segment draws as a round dot
            for a, b in zip(px(x), py(y), strict=True):
                strip([[a, b], [a + _DOT, b]], colour, 0.018)
    for j, (cx, cy, text, colour) in enumerate(marks):
        ux, uy = float(px(cx)), float(py(cy))
        strip([[ux, 0.0], [ux, uy]], colour, 0.006)
        strip([[ux, uy], [ux + _DOT, uy]], colour, 0.03)  # the named point
        if len(marks) == 1 and point_label:
            # "chosen" above its point (a label hangs centred below its point), inside
            pts.append([min(max(ux, 0.15), _PLOT_W - 0.15), uy - 0.1])
            labels.append(point_label)
            p_col.append(colour)
            p_rad.append(0.0)
        pts.append([0.5 * _PLOT_W, -_PLOT_H - 0.08 - _HEADER_LINE * (len(marks) - 1 - j)])
        labels.append(text)
        p_col.append(colour)
        p_rad.append(0.0)
    rec.log(path, rr.LineStrips2D(_strips2d(strips), colors=_colours(*s_col), radii=s_rad),
            static=True)
    rec.log(f"{path}/marks", rr.Points2D(pts, labels=labels, colors=_colours(*p_col),
                                         radii=p_rad), static=True)
    return px, py


def _search_map(h):
    """``(along, γ_f °, error, chosen along)`` of a hop's pinpoint search: every finite
    candidate's aim offset from the waypoint along the hop (m, start → waypoint), its angle and
    predicted final error (its quantile in robust mode), and the chosen aim's offset."""
    c = h.choice
    ev = [e for e in c.search.evaluated if math.isfinite(e.error)]
    w = np.asarray(h.target, float)[:2]
    u = w - np.asarray(h.start, float)[:2]
    u = u / max(float(np.hypot(*u)), 1e-12)
    a = np.array([e.aim for e in ev], float).reshape(-1, 2) - w
    g = np.degrees([e.gamma_f for e in ev])
    err = np.array([e.error for e in ev])
    return a @ u, g, err, float((np.asarray(c.aim, float)[:2] - w) @ u)


def _error_colours(err, lo, hi):
    """Colours of final errors on a log scale from ``lo`` (green) to ``hi`` (red)."""
    t = np.clip((np.log10(np.maximum(err, lo)) - math.log10(lo))
                / max(math.log10(hi) - math.log10(lo), 1e-9), 0.0, 1.0)
    return np.column_stack([255 * t, 200 * (1 - t) + 40, 60 * (1 - t) + 40,
                            np.full_like(t, 255)]).astype(np.uint8)


def _log_search_map(rec, path, h):
    """The pinpoint search's candidate map: every evaluated (aim, γ_f) pair as a point at (aim
    offset along the hop, γ_f), coloured by its predicted final error (its quantile in robust
    mode) on a log scale from green (1 cm or less) to red (the error aimed at the waypoint, or
    more), the chosen pair marked and named."""
    c = h.choice
    along, g, err, cx = _search_map(h)
    if not len(err):
        return
    robust = c.objective == "robust"
    kind = f"p{100 * c.risk_quantile:g}" if robust else "final error"
    value = c.predicted_final_error_q if robust else c.predicted_final_error
    off = float(np.hypot(*(np.asarray(c.aim, float)[:2] - np.asarray(h.target, float)[:2])))
    g0 = math.degrees(c.gamma_f)
    px, py = _chart(rec, path, "aim offset along the hop (m)", "γ_f (°)", [],
                    [(cx, g0, f"chosen {g0:.1f}°, {off:.2f} m off: {kind} {value:.3g} m",
                      _CHOSEN)],
                    xlim=(float(min(along.min(), cx)), float(max(along.max(), cx))),
                    ylim=(float(min(g.min(), g0)) - 2.0, float(max(g.max(), g0)) + 2.0))
    hi = float(c.search.baseline.error)
    if not math.isfinite(hi):
        hi = float(np.max(err))
    hi = max(hi, 10.0 * max(float(np.min(err)), 0.01))
    order = np.argsort(-err)  # the best drawn last, on top
    rec.log(f"{path}/map", rr.Points2D(np.column_stack([px(along[order]), py(g[order])]),
                                       colors=_error_colours(err[order], 0.01, hi),
                                       radii=0.012), static=True)
    _log_error_scale(rec, f"{path}/scale", 0.01, hi, kind)


def _log_error_scale(rec, path, lo, hi, kind, n=24):
    """The colour scale of :func:`_error_colours` under a chart's x axis: a bar from ``lo``
    to ``hi`` (m, log scale) with its ends and what it measures written under it (the view's
    bounds leave room: :func:`_chart_bounds` with ``colour_bar``)."""
    e = np.geomspace(lo, hi, n + 1)
    mid = np.sqrt(e[1:] * e[:-1])
    x = 0.2 + (_PLOT_W - 0.4) * np.linspace(0.0, 1.0, n + 1)
    strips = [np.array([[x[i], 0.3], [x[i + 1], 0.3]], np.float32) for i in range(n)]
    rec.log(path, rr.LineStrips2D(strips, colors=_error_colours(mid, lo, hi), radii=0.025),
            static=True)
    rec.log(f"{path}/labels", rr.Points2D(
        [[x[0], 0.34], [0.5 * _PLOT_W, 0.34], [x[-1], 0.34]],
        labels=[f"≤ {_metres(lo)}", f"{kind} (log)", f"≥ {_metres(hi)}"],
        colors=_colours(_TEXT, _TEXT, _TEXT), radii=[0.0, 0.0, 0.0]), static=True)


def _metres(v):
    """A length for a label: cm below 1 m, m above, 2 significant digits."""
    return f"{100.0 * v:.2g} cm" if v < 1.0 else f"{v:.2g} m"


# ------------------------------------------------------------------------------ blueprint


def _traverse_points(result, step=4):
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


def _view_fill(position, target, points):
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


def _eye(result, vertical_exaggeration=1.0):
    """Camera: from the side of the overall direction of travel, 35° above, looking at the
    middle of what was flown (so the arcs are seen across, not end on), as close as lets the
    whole traverse span :data:`CAMERA_FILL` of the view."""
    position, target = _eye_position(result, vertical_exaggeration)
    return rrb.EyeControls3D(position=position, look_target=target, eye_up=[0.0, 0.0, 1.0])


def _eye_position(result, vertical_exaggeration=1.0):
    """``(position, look target)`` of :func:`_eye` (view coordinates: heights stretched)."""
    P = _traverse_points(result) * [1.0, 1.0, vertical_exaggeration]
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


def _has_alpha(result):
    """Whether the attitude correction α is non-zero anywhere (a thruster elevation limit
    bit); identically zero, it carries no information and is neither logged nor plotted."""
    return any(np.any(np.asarray(h.flight.alpha) != 0.0) for h in result.hops)


_EVENT_COLUMNS = rrb.archetypes.TextLogColumns(text_log_columns=[
    TextLogColumn(TextLogColumnKind.EntityPath, visible=False),
    TextLogColumn(TextLogColumnKind.LogLevel),
    TextLogColumn(TextLogColumnKind.Body),
])
"""The event log's columns: no entity path (``/log/<run>``; a variant's events say its label
in the text), so the text has the width."""


def _gamma_range(result):
    """The γ plot's range (°): the flown γ and the γ_f targets, widened to whole tens with a
    margin, so the curves fill the plot instead of a fixed ±90°."""
    g = [np.degrees(np.asarray(h.flight.gamma, float)) for h in result.hops]
    g += [np.array([math.degrees(h.choice.gamma_f)]) for h in result.hops]
    g = np.concatenate(g) if g else np.zeros(1)
    g = g[np.isfinite(g)]
    if not g.size:
        return (-100.0, 100.0)
    return (10.0 * math.floor(float(g.min()) / 10.0 - 0.5),
            10.0 * math.ceil(float(g.max()) / 10.0 + 0.5))


def _run_tag(run, k):
    return ("" if run.label is None else f"{run.label} ") + f"hop {k}"


def blueprint(result, campaign=None, *, vertical_exaggeration=1.0):
    """The default layout of a recording of ``result``.

    Left: the 3-D scene over the legend (μ colour bar, hop colours, markers, waypoint names)
    and the event log, hop table, per-hop figures and JSON summary (tabs). Middle: γ with its
    γ_f target, u_v and u_h, speed, the attitude correction α (only when it is non-zero
    somewhere), time to go, all against mission time (no legend inside the plots: the
    Legend view names every hop's colour). Right: the γ_f
    candidate curves (drift and effort), one tab per hop (the first
    :data:`MAX_CANDIDATE_TABS`); for a campaign, the clouds' map first. The time panel opens
    on ``mission_time``.
    """
    cand_tabs = []
    for base, title, entries in _candidate_groups(result)[:MAX_CANDIDATE_TABS]:
        n = len(entries)
        views = [
            rrb.Spatial2DView(name="predicted drift (m) vs γ_f" + (", variants" if n > 1 else ""),
                              origin=f"{base}/drift", visual_bounds=_chart_bounds(n),
                              background=_PLOT_BACKGROUND),
            rrb.Spatial2DView(name="predicted effort vs γ_f" + (", variants" if n > 1 else ""),
                              origin=f"{base}/effort", visual_bounds=_chart_bounds(n),
                              background=_PLOT_BACKGROUND),
        ]
        for j, (name, h, _) in enumerate(entries):
            if h.choice.search is not None and j < 2:
                views.append(rrb.Spatial2DView(
                    name="pinpoint candidates" + ("" if n == 1 else f": {name}"),
                    origin=_search_path(base, entries, j),
                    visual_bounds=_chart_bounds(1, colour_bar=True),
                    background=_PLOT_BACKGROUND,
                ))
        cand_tabs.append(rrb.Vertical(*views, name=title))
    if not cand_tabs:  # a run without hops cannot happen, but keep the layout valid
        cand_tabs.append(rrb.Spatial2DView(name="γ_f candidates", origin="/candidates"))

    t_end = max([h.settle_time for h in result.hops] or [1.0])
    whole = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
        end=rrb.TimeRangeBoundary.absolute(seconds=t_end),
    )

    def ts(name, origin, y_range=None):
        # no legend in the plot: a legend covers the first hop's curve and lists eight
        # entries at most; the Legend view names every hop's colour
        return rrb.TimeSeriesView(
            name=name,
            origin=origin,
            plot_legend=rrb.PlotLegend(visible=False),
            axis_x=rrb.TimeAxis(view_range=whole),
            axis_y=None if y_range is None else rrb.ScalarAxis(range=y_range),
        )

    # three plots high; the last is a tab group
    series = [
        ts("γ (°); pale: its γ_f target", "/plots/gamma", _gamma_range(result)),
        ts("lateral thrust (m/s²): u_v; pale: u_h", "/plots/thrust"),
        rrb.Tabs(
            ts("speed (m/s)", "/plots/speed"),
            ts("time to go (s)", "/plots/t_go"),
            *([ts("attitude correction α (°)", "/plots/alpha")] if _has_alpha(result) else []),
            name="speed, time to go",
        ),
    ]
    zx = "" if vertical_exaggeration == 1.0 else f", heights ×{vertical_exaggeration:g}"
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    name=f"{result.mission.name}: terrain shaded, coloured by μ; hops{zx}",
                    origin="/world",
                    eye_controls=_eye(result, vertical_exaggeration),
                ),
                rrb.Horizontal(
                    rrb.Spatial2DView(
                        name="Legend",
                        origin=LEGEND_ENTITY,
                        visual_bounds=_legend_bounds(result),
                        background=_PLOT_BACKGROUND,
                    ),
                    rrb.Tabs(
                        rrb.TextLogView(name="Events", origin="/log", columns=_EVENT_COLUMNS),
                        rrb.TextDocumentView(name="Hop table", origin="/hop_table"),
                        rrb.DataframeView(
                            name="Hop figures",
                            origin="/hops",
                            query=rrb.archetypes.DataframeQuery(timeline=HOP_TIMELINE),
                        ),
                        rrb.TextDocumentView(name="Summary (JSON)", origin=SUMMARY_ENTITY),
                        *([] if campaign is None else [
                            rrb.TextDocumentView(name="Campaign (JSON)", origin=CAMPAIGN_ENTITY)]),
                        name="Log and summary",
                    ),
                    column_shares=[2, 3],
                ),
                row_shares=[3, 2],
            ),
            rrb.Vertical(*series, name="Time series"),
            *_right_column(cand_tabs, campaign),
            column_shares=[5, 3, 2] if campaign is None else [5, 3, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.TopPanel(state="hidden"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


# ------------------------------------------------------------------------------ logging


def _log_static(rec, result, slugs, summary_text, extent, scales, vertical_exaggeration=1.0):
    m = result.mission
    size = _scene_size(extent)
    rec.send_recording_name(m.name)
    try:
        version = metadata.version("hopmission")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare tree
        version = "unknown"
    n_hops = sum(len(r.hops) for r in result.runs)
    rec.send_property(
        "mission",
        rr.AnyValues(
            name=m.name,
            source=str(m.source) if m.source is not None else m.source_name,
            source_sha256=m.source_sha256,
            package_version=version,
            rerun_sdk_version=rr.__version__,
            seed=int(result.seed),
            runs=len(result.runs),
            hops=n_hops,
            gravity=float(m.gravity),
        ),
    )
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # terrain
    t = m.terrain
    bounds = extent if t.kind == "flat" else None
    mesh = terrain_mesh(t, bounds, vertical_exaggeration=vertical_exaggeration)
    kw = {}
    if mesh["triangle_indices"] is not None:
        kw["triangle_indices"] = mesh["triangle_indices"]
    if mesh["vertex_normals"] is not None:
        kw["vertex_normals"] = mesh["vertex_normals"]
    rec.log(
        "/world/terrain",
        rr.Mesh3D(
            vertex_positions=mesh["vertex_positions"], vertex_colors=mesh["vertex_colors"], **kw
        ),
        static=True,
    )

    # waypoints (the base mission's; a variant with other waypoints gets its own)
    def log_waypoints(path, wps):
        P = np.array([np.asarray(w.position, float) for w in wps])
        labels = [_waypoint_label(i) for i in range(len(wps))]
        rec.log(
            path, rr.Points3D(P, labels=labels, colors=_WAYPOINT, radii=0.012 * size), static=True
        )

    log_waypoints("/world/waypoints", m.waypoints)
    base_wp = np.array([np.asarray(w.position, float) for w in m.waypoints])
    for run, s in zip(result.runs, slugs, strict=True):
        wp = np.array([np.asarray(w.position, float) for w in run.mission.waypoints])
        if wp.shape != base_wp.shape or not np.array_equal(wp, base_wp):
            log_waypoints(f"/world/{s}/waypoints", run.mission.waypoints)
    _log_scale_bar(rec, result, vertical_exaggeration)
    _log_legend(rec, result, mesh["mu_range"])
    if vertical_exaggeration != 1.0:
        # the view stretches heights; the data stay in metres
        stretch = rr.Transform3D(scale=[1.0, 1.0, float(vertical_exaggeration)])
        for child in ("terrain", "waypoints", "scale", *slugs):
            rec.log(f"/world/{child}", stretch, static=True)

    rec.log(
        SUMMARY_ENTITY, rr.TextDocument(summary_text, media_type=rr.MediaType.TEXT), static=True
    )
    rec.log(
        "/hop_table",
        rr.TextDocument(
            _hop_table_markdown(
                result, json.loads(summary_text), mesh["mu_range"], mesh["decimation"], scales
            ),
            media_type=rr.MediaType.MARKDOWN,
        ),
        static=True,
    )


def _scene_size(extent):
    x0, x1, y0, y1 = extent
    return max(x1 - x0, y1 - y0, 1.0)


DASH_FRACTION = 0.012
"""Dash length of a variant's arc drawn dashed (see :func:`_log_hop_geometry`), as a fraction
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


def _log_hop_geometry(rec, run, slug, h, colour, size, under=None):
    """A hop's arcs and points in the 3-D scene. ``under`` is the flown arc of the same hop
    of an earlier variant: where this hop flies along it (as variants with the same
    choices do), its arc is drawn dashed and wider, so both stay visible."""
    k = h.index
    base = f"/world/{slug}/hop_{k}"
    f, b = h.flight, h.bounces
    w = 0.0025 * size
    c, pale, red = _colours(colour), _colours(_lighter(colour)), _colours(_CHOSEN)
    name = ("" if run.label is None else f"{run.label} ") + f"hop {k}"
    planned = _planned_positions(h, run.mission)
    # the plan where it leaves the flown arc by more than the arc's width (where the two
    # coincide, two lines would only flicker through each other)
    pieces = [] if planned is None else _apart(planned, np.asarray(f.r, float), 2.0 * w)
    if pieces:
        rec.log(
            f"{base}/planned",
            rr.LineStrips3D(pieces, colors=_colours(_lighter(colour, 0.65)), radii=0.5 * w),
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
        f"{base}/aim", rr.Points3D([h.aim], colors=_colours(_AIM), radii=1.5 * w), static=True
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


def _robot_track(run):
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


def _log_robot(rec, run, slug, size, scales):
    t, r, v, u, k = _robot_track(run)
    idx = [rr.TimeColumn(TIMELINE, duration=_ns(t)), rr.TimeColumn(HOP_TIMELINE, sequence=k)]
    base = f"/world/{slug}/robot"
    rec.log(base, rr.Points3D.from_fields(colors=[_ROBOT], radii=0.015 * size), static=True)
    rec.send_columns(base, indexes=idx, columns=rr.Points3D.columns(positions=r))
    rec.log(
        f"{base}/velocity",
        rr.Arrows3D.from_fields(colors=[_VELOCITY], radii=0.003 * size),
        static=True,
    )
    rec.send_columns(
        f"{base}/velocity",
        indexes=idx,
        columns=rr.Arrows3D.columns(origins=r, vectors=v * scales[0]),
    )
    rec.log(
        f"{base}/thrust", rr.Arrows3D.from_fields(colors=[_THRUST], radii=0.003 * size), static=True
    )
    rec.send_columns(
        f"{base}/thrust", indexes=idx, columns=rr.Arrows3D.columns(origins=r, vectors=u * scales[1])
    )


def _series(rec, path, t, k, values, name, colour, width=1.5):
    """One time-series entity: its style (static) and its samples on both timelines.

    ``values`` is ``(N,)`` for one line or ``(N, m)`` for ``m`` lines on the entity, with as
    many ``name``, ``colour`` and ``width`` (a list each).
    """
    colours = _colours(colour) if isinstance(name, str) else _colours(*colour)
    rec.log(path, rr.SeriesLines(names=name, colors=colours, widths=width), static=True)
    rec.send_columns(
        path,
        indexes=[
            rr.TimeColumn(TIMELINE, duration=_ns(t)),
            rr.TimeColumn(HOP_TIMELINE, sequence=np.full(len(t), k, dtype=np.int64)),
        ],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
    )


def _log_hop_series(rec, run, slug, h, colour, alpha=True):
    """The hop's time series. Each line is named after its hop (shown on hover; the Legend
    view gives the hop colours), the second line of a plot (γ_f target, u_h) as
    ``hop k: γ_f target``, drawn wider and pale."""
    f = h.flight
    k = h.index
    t = h.launch_time + (f.t - f.t[0])
    tag = _run_tag(run, k)
    p = f"{slug}/hop_{k}"
    pale = _lighter(colour)
    # two lines per entity where a plot pairs them (one chunk instead of two)
    gamma = np.degrees(f.gamma)
    _series(
        rec,
        f"/plots/gamma/{p}",
        t,
        k,
        np.column_stack([gamma, np.full(len(gamma), math.degrees(h.choice.gamma_f))]),
        [tag, f"{tag}: γ_f target"],
        [colour, pale],
        [1.5, 2.5],
    )
    _series(
        rec,
        f"/plots/thrust/{p}",
        t,
        k,
        np.column_stack([f.u_v, f.u_h]),
        [tag, f"{tag}: u_h"],
        [colour, pale],
        [1.5, 1.0],
    )
    _series(rec, f"/plots/speed/{p}", t, k, np.linalg.norm(f.v, axis=1), tag, colour)
    if alpha:
        _series(rec, f"/plots/alpha/{p}", t, k, np.degrees(f.alpha), tag, colour)
    _series(rec, f"/plots/t_go/{p}", t, k, f.t_go, tag, colour)


def _hop_colours(result):
    """The colour of every hop, per run: hops numbered across the runs in recording order
    (:func:`_colour`)."""
    n = sum(len(run.hops) for run in result.runs)
    out, i = [], 0
    for run in result.runs:
        out.append([_colour(i + j, n) for j in range(len(run.hops))])
        i += len(run.hops)
    return out


def _candidate_groups(result):
    """``(entity base, tab title, [(variant name, hop, colour)])`` of the γ_f candidate charts,
    in tab order. One run: a group per hop under ``/candidates/<run>/hop_<k>``. Several
    variants: a group per hop index with that hop of every variant overlaid, under
    ``/candidates/all_variants/hop_<k>`` (so the variants compare on one chart)."""
    slugs = run_slugs(result)
    colours = _hop_colours(result)
    if len(result.runs) == 1:
        run, s = result.runs[0], slugs[0]
        return [(f"/candidates/{s}/hop_{h.index}", f"hop {h.index}", [(_run_name(run), h, c)])
                for h, c in zip(run.hops, colours[0], strict=True)]
    top = "all_variants"
    while top in slugs:
        top += "_"
    by_index = {}
    for run, cols in zip(result.runs, colours, strict=True):
        for h, c in zip(run.hops, cols, strict=True):
            by_index.setdefault(h.index, []).append((_run_name(run), h, c))
    return [(f"/candidates/{top}/hop_{k}", f"hop {k}, variants", by_index[k])
            for k in sorted(by_index)]


def _search_path(base, entries, j):
    """Entity of entry ``j``'s pinpoint map in a candidate group (one per variant)."""
    return f"{base}/pinpoint" if len(entries) == 1 else f"{base}/pinpoint_{j}"


def _log_candidates(rec, base, entries):
    """The γ_f candidate charts of one group of :func:`_candidate_groups`: predicted drift
    (each hop's dense scan) and predicted effort (its candidate angles, dotted) against γ_f,
    the chosen γ_f named (red for one hop; in its hop's colour when variants are overlaid);
    a γ_f fixed by the mission is named so, on the drift scan's γ_f range. With aim:
    compensate, each hop's pinpoint search map too."""
    one = len(entries) == 1
    drift, effort, d_marks, e_marks, allg = [], [], [], [], []
    for name, h, colour in entries:
        c = h.choice
        g0 = math.degrees(c.gamma_f)
        dg, dv = _curve(c.scan_gamma, c.scan_drift)
        eg, ev = _curve(c.curve_gamma, c.curve_effort)
        fixed = len(eg) < 2
        drift.append((dg, dv, colour))
        if not fixed:
            effort.append((eg, ev, colour))
        allg += [dg, eg, [g0]]
        mc = _CHOSEN if one else colour
        pd, pe = float(c.predicted_drift), float(c.predicted_effort)
        if math.isfinite(pd):
            d_marks.append((g0, pd, f"chosen γ_f {g0:.1f}°: {pd:.3g} m" if one
                            else f"{name}: γ_f {g0:.1f}°, {pd:.3g} m", mc))
        if math.isfinite(pe):
            what = "γ_f fixed by the mission" if fixed else "chosen γ_f"
            e_marks.append((g0, pe, f"{what} {g0:.1f}°: {pe:.3g} m²/s³" if one
                            else f"{name}: γ_f {g0:.1f}°{' (fixed)' if fixed else ''}, "
                                 f"{pe:.3g} m²/s³", mc))
    allg = np.concatenate([np.asarray(g, float) for g in allg])
    xlim = (float(allg.min()), float(allg.max()))
    _chart(rec, f"{base}/drift", "γ_f (°)", "predicted drift (m)", drift, d_marks, xlim=xlim)
    _chart(rec, f"{base}/effort", "γ_f (°)", "predicted effort (m²/s³)", effort, e_marks,
           xlim=xlim, dots=True)
    for j, (_, h, _) in enumerate(entries):
        if h.choice.search is not None:
            _log_search_map(rec, _search_path(base, entries, j), h)


def _label_point(pts, labels, cols, rads, xy, text, colour=_TEXT, radius=0.0):
    pts.append(xy)
    labels.append(text)
    cols.append(colour)
    rads.append(radius)


def _hop_names(result):
    """The legend's name of each hop, in recording order (the variant's label alone when
    every variant has one hop)."""
    multi = len(result.runs) > 1
    one = all(len(r.hops) == 1 for r in result.runs)
    return [(str(run.label) if multi and one else _run_tag(run, h.index) if multi
             else f"hop {h.index}") for run in result.runs for h in run.hops]


def _legend_per_row(names):
    """Swatches in a legend row: fewer for longer names, so the labels do not overlap."""
    return int(np.clip(34 // (max(map(len, names), default=5) + 3), 1, 5))


def _legend_rows(result):
    """Rows of the legend: how many hop swatches, waypoint names (for the view's bounds)."""
    names = _hop_names(result)
    return 9.4 + 0.8 * (len(result.runs) > 1) + 1.3 * math.ceil(
        len(names) / _legend_per_row(names)) + 0.8 * len(
        _waypoint_entries(result))


def _waypoint_entries(result):
    """The legend's waypoint lines: ``W3: label`` for the named ones; on a raster heightmap
    every waypoint, with its map coordinates (``W1: lander  748000 E  4052000 N``) and the
    map's CRS on the first."""
    frame = result.mission.terrain_spec.get("map")
    out = []
    for k, w in enumerate(result.mission.waypoints):
        text = f"{_waypoint_label(k)}: {w.label}" if w.label else _waypoint_label(k)
        if frame is not None:
            e, n = frame.to_map(float(w.position[0]), float(w.position[1]))
            text += f"  {float(e):.0f} E  {float(n):.0f} N" + (f"  ({frame.crs})" if k == 0
                                                                else "")
        elif not w.label:
            continue
        out.append(text)
    return out


_LEGEND_W = 10.0
_PALE_NOTE = "pale: bounce arcs; paler, thin: pre-launch plan"
"""The legend's line on the hop colours' paler shades."""
_DASH_NOTE = "dashed: a variant flying along an earlier one's arc"
"""The legend's line on dashed arcs (missions with variants)."""


def _legend_bounds(result):
    return rrb.VisualBounds2D(x_range=[-1.2, _LEGEND_W + 1.2],
                              y_range=[-0.8, _legend_rows(result) + 0.2])


def _waypoint_label(i):
    """The short label of waypoint ``i`` in the views (its name, if any, is in the legend)."""
    return f"W{i}"


def _log_legend(rec, result, mu_range):
    """The legend (2-D, y down, ~1 unit a row): the terrain's μ colour bar with its ends, one
    swatch per hop (per variant and hop), the markers, and the waypoints' names."""
    lo, hi = mu_range
    pts, labels, cols, rads = [], [], [], []
    _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, -0.6],
                 "terrain: restitution μ, shaded (light from NW)")
    n = 48
    s = np.linspace(0.0, 1.0, n + 1)
    mu = lo + s * (hi - lo)
    bar = _restitution_colours(0.5 * (mu[1:] + mu[:-1]), lo, hi)
    x = s * _LEGEND_W
    strips = [np.array([[x[i], 0.5], [x[i + 1], 0.5]], dtype=np.float32) for i in range(n)]
    rec.log(f"{LEGEND_ENTITY}/restitution", rr.LineStrips2D(
        strips, colors=_colours(*bar), radii=0.3), static=True)
    if hi - lo <= 1e-12:
        _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, 1.0], f"μ = {lo:.3g} everywhere")
    else:
        for f in (0.0, 0.5, 1.0):
            _label_point(pts, labels, cols, rads, [f * _LEGEND_W, 1.0], f"{lo + f * (hi - lo):.3g}")
    y = 2.3
    _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y],
                 "hop colours (3-D arcs and every plot)")
    y += 1.0
    names = _hop_names(result)
    per_row = _legend_per_row(names)
    for i, tag in enumerate(names):
        r, col = divmod(i, per_row)
        x = (col + 0.5) * _LEGEND_W / per_row
        _label_point(pts, labels, cols, rads, [x, y + 1.3 * r], tag, _colour(i, len(names)),
                     0.28)
    y += 1.3 * math.ceil(len(names) / per_row) - 0.1
    _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y], _PALE_NOTE)
    y += 1.2
    if len(result.runs) > 1:
        _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y - 0.4], _DASH_NOTE)
        y += 0.8
    marks = (("aim", _AIM), ("settle", _CHOSEN), ("robot", _ROBOT), ("velocity", _VELOCITY),
             ("thrust", _THRUST))
    per_row = _legend_per_row([t for t, _ in marks])
    for j, (text, c) in enumerate(marks):
        r, col = divmod(j, per_row)
        _label_point(pts, labels, cols, rads, [(col + 0.5) * _LEGEND_W / per_row, y + 1.3 * r],
                     text, c, 0.2)
    y += 1.3 * math.ceil(len(marks) / per_row) + 0.2
    for text in _waypoint_entries(result):
        _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y], text, _WAYPOINT)
        y += 0.8
    rec.log(f"{LEGEND_ENTITY}/entries", rr.Points2D(
        pts, labels=labels, colors=_colours(*cols), radii=rads), static=True)


def _log_scale_bar(rec, result, vertical_exaggeration):
    """Three labelled arrows (east, north, up) of one round length at the traverse's
    south-west corner: the scene's axes and scale."""
    P = _traverse_points(result)
    lo, hi = P.min(axis=0), P.max(axis=0)
    L = _nice(0.2 * float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0)))
    # at the corner of the traverse's box farthest from everything flown (clear of the
    # labels) of those the initial camera sees, on the ground; the arrows point into the box
    k = vertical_exaggeration
    position, target = _eye_position(result, k)
    z = result.mission.terrain.height(np.array([lo[0], lo[0], hi[0], hi[0]]),
                                      np.array([lo[1], hi[1], lo[1], hi[1]]))
    z = np.where(np.isfinite(z), z, lo[2])
    corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    corners = np.column_stack([corners, z])
    seen = [c for c in corners if _view_fill(position, target, [c * [1, 1, k]]) < 0.95]
    o = max(seen or list(corners),
            key=lambda c: np.min(np.hypot(P[:, 0] - c[0], P[:, 1] - c[1])))
    sx, sy = (1.0 if o[0] == lo[0] else -1.0), (1.0 if o[1] == lo[1] else -1.0)
    up = f"{L:g} m up" + ("" if vertical_exaggeration == 1.0 else f" ×{vertical_exaggeration:g}")
    vectors = np.array([[sx * L, 0, 0], [0, sy * L, 0], [0, 0, L]], float)
    colours = _colours([230, 80, 80], [80, 200, 80], [90, 140, 255])
    rec.log("/world/scale", rr.Arrows3D(origins=[o, o, o], vectors=vectors, colors=colours,
                                        radii=0.012 * L), static=True)
    # the names beyond the tips, not on the arrows: seen from above at an angle, labels at
    # the arrows' common origin overlap
    rec.log("/world/scale/labels", rr.Points3D(
        o + 1.25 * vectors, colors=colours, radii=0.0,
        labels=[f"{L:g} m {'E' if sx > 0 else 'W'}", f"{L:g} m {'N' if sy > 0 else 'S'}", up]),
        static=True)


def _log_events(rec, run, slug):
    ev = list(run.events)
    if not ev:
        return
    pre = "" if run.label is None else f"[{run.label}] "
    rec.send_columns(
        f"/log/{slug}",
        indexes=[
            rr.TimeColumn(TIMELINE, duration=_ns([e.time for e in ev])),
            rr.TimeColumn(
                HOP_TIMELINE, sequence=np.array([max(e.hop, 0) for e in ev], dtype=np.int64)
            ),
        ],
        columns=rr.TextLog.columns(
            text=[f"{pre}{e.kind}: {e.text}" for e in ev], level=[e.level for e in ev]
        ),
    )


_TABLE_FIELDS = (
    ("impact_angle_cmd_deg", "gamma_f_cmd_deg"),
    ("impact_angle_deg", "gamma_f_deg"),
    ("miss", "miss_m"),
    ("bounces", "bounces"),
    ("drift", "drift_m"),
    ("predicted_drift", "predicted_drift_m"),
    ("final_error", "final_error_m"),
    ("control_effort", "control_effort_m2s3"),
    ("delta_v", "delta_v_mps"),
    ("flight_time", "flight_time_s"),
    ("launch_time", "launch_time_s"),
)


def _log_hop_figures(rec, result, slugs, hop_summaries):
    """The per-hop figures as a table: entity ``/hops/<run>``, one row per hop on ``hop``.

    One entity per run: rows of one entity at the same ``hop`` index would collapse to one in
    the dataframe view (variants all have a hop 0), so variants appear side by side there; the
    markdown hop table lists them one under the other.
    """
    for run, s in zip(result.runs, slugs, strict=True):
        rows = [hs for hs in hop_summaries if hs["variant"] == run.label]
        if not rows:
            continue
        cols = {dst: np.array([float(hs[src]) for hs in rows]) for src, dst in _TABLE_FIELDS}
        cols["intermediate"] = np.array([bool(hs["intermediate"]) for hs in rows])
        k = np.array([hs["index"] for hs in rows], dtype=np.int64)
        rec.send_columns(
            f"/hops/{s}",
            indexes=[rr.TimeColumn(HOP_TIMELINE, sequence=k)],
            columns=rr.AnyValues.columns(**cols),
        )


# ------------------------------------------------------------------------------ public API


def _scatter_frame(campaign, k):
    """``(centre, half width)`` of hop ``k``'s scatter view (m, relative to the waypoint, y
    flipped as in :func:`_log_campaign`): its settle and landing clouds and its waypoint."""
    d = campaign.table.data
    target = np.asarray(campaign.nominal.hops[k].target, float)[:2]
    P = np.concatenate([d["settle"][:, k, :2], d["landing"][:, k, :2], target[None, :]])
    P = (P[np.all(np.isfinite(P), axis=1)] - target) * [1.0, -1.0]
    lo, hi = P.min(axis=0), P.max(axis=0)
    # 15 % margins; at least 2 cm across (an approached waypoint's cloud can be 1 cm wide)
    return 0.5 * (lo + hi), max(0.5 * float(max(hi - lo)) * 1.15, 0.01)


def _scatter_bounds(campaign, k):
    """Hop ``k``'s scatter view's bounds (:func:`_scatter_frame`, with room for the scale)."""
    c, half = _scatter_frame(campaign, k)
    return rrb.VisualBounds2D(x_range=[c[0] - half, c[0] + half],
                              y_range=[c[1] - half, c[1] + 1.15 * half])


def _log_scatter_axes(rec, path, centre, half):
    """A scatter view's axes and scale: thin east and north lines through the waypoint, and
    a scale bar of a round length in the top left corner, labelled under it."""
    L = _nice(0.4 * half)
    x0, y0 = centre[0] - 0.92 * half, centre[1] - 0.9 * half
    rec.log(path, rr.LineStrips2D(
        [[[centre[0] - half, 0.0], [centre[0] + half, 0.0]],
         [[0.0, centre[1] - half], [0.0, centre[1] + half]],
         [[x0, y0], [x0 + L, y0]]],
        colors=_colours(_AXIS_DIM, _AXIS_DIM, _TEXT), radii=[0.004 * half, 0.004 * half,
                                                            0.012 * half]), static=True)
    rec.log(f"{path}/labels", rr.Points2D([[x0 + 0.5 * L, y0 + 0.03 * half]],
                                          labels=[_metres(L)], colors=_colours(_TEXT),
                                          radii=[0.0]), static=True)


def _waypoint_hops(campaign):
    """Indices of the campaign's hops onto a waypoint (those its success judges)."""
    return [h.index for h in campaign.nominal.hops if not h.intermediate]


def _tolerance(campaign):
    """The mission's ``expect: max_final_error`` (m), or None."""
    return getattr(campaign.mission.expect, "max_final_error", None)


def _right_column(cand_tabs, campaign):
    """The γ_f candidates; for a campaign, its map of the clouds, the final-error
    distributions and the success rate over the runs, the statistics and per-hop scatter
    come first."""
    cands = rrb.Tabs(*cand_tabs, name="γ_f candidates")
    if campaign is None:
        return [cands]
    hops = campaign.nominal.hops[:MAX_CANDIDATE_TABS]
    bounds = {h.index: _scatter_bounds(campaign, h.index) for h in hops}  # grid and tab alike
    per_hop = [
        rrb.Vertical(
            rrb.Spatial2DView(name=f"hop {h.index}: settle (dark), landing (light) − "
                              "waypoint; 95 % ellipses",
                              origin=f"/campaign/scatter/hop_{h.index}",
                              visual_bounds=bounds[h.index],
                              background=_PLOT_BACKGROUND),
            rrb.Spatial2DView(name=f"hop {h.index}: final error CDF",
                              origin=f"/campaign/cdf/hop_{h.index}",
                              visual_bounds=_chart_bounds(1), background=_PLOT_BACKGROUND),
            row_shares=[3, 2],
            name=f"hop {h.index}",
        )
        for h in hops
    ]
    clouds = [
        rrb.Spatial2DView(
            name=f"hop {h.index}",
            origin=f"/campaign/scatter/hop_{h.index}",
            visual_bounds=bounds[h.index],
            background=_PLOT_BACKGROUND,
        )
        for h in hops
    ]
    n_wp = len(_waypoint_hops(campaign))
    return [rrb.Tabs(
        rrb.Vertical(
            rrb.Grid(*clouds, name=f"{campaign.runs} runs: settle (dark) and landing (light) "
                     "points − waypoint, north up, 95 % ellipses"),
            rrb.Horizontal(
                rrb.Spatial2DView(name="final errors",
                                  origin="/campaign/cdf/waypoints",
                                  visual_bounds=_chart_bounds(min(n_wp, 1) + 1),
                                  background=_PLOT_BACKGROUND),
                rrb.Spatial2DView(name="success (%) by runs",
                                  origin="/campaign/success", visual_bounds=_chart_bounds(1),
                                  background=_PLOT_BACKGROUND),
            ),
            rrb.TextDocumentView(name="Campaign statistics", origin="/campaign/statistics"),
            row_shares=[3, 2, 2],
            name="Campaign",
        ),
        *per_hop,
        cands,
        name="Campaign",
    )]


def _cdf(values):
    """``(sorted finite values, cumulative fraction in %)`` of a sample."""
    v = np.sort(np.asarray(values, float)[np.isfinite(values)])
    return v, 100.0 * np.arange(1, len(v) + 1) / max(len(v), 1)


def _log_campaign_charts(rec, campaign, colours):
    """The final error's distribution (CDF) of each hop, of every waypoint hop overlaid, the
    mission's tolerance (``expect: max_final_error``) marked with the fraction of runs within
    it; and the success rate (every waypoint hop within ``expect:``) over the runs so far."""
    d = campaign.table.data["final_error"]
    tol = _tolerance(campaign)
    wp = _waypoint_hops(campaign)

    def mark(v, colour, what):
        if tol is not None:
            within = 100.0 * float(np.mean(v <= tol)) if len(v) else 0.0
            return (tol, within, f"{what}{within:.3g} % ≤ {_metres(tol)}", colour)
        p = float(np.quantile(v, 0.95)) if len(v) else 0.0
        return (p, 95.0, f"{what}p95 {_metres(p)}", colour)

    for k in range(d.shape[1]):
        v, f = _cdf(d[:, k])
        hi = max(float(v[-1]) if len(v) else 0.0, 1.15 * (tol or 0.0), 1e-3)
        _chart(rec, f"/campaign/cdf/hop_{k}", "final error (m)", "runs (%)",
               [(v, f, colours[k])], [mark(v, _CHOSEN, "")], xlim=(0.0, hi),
               ylim=(0.0, 105.0), point_label=None)
    curves = [(*_cdf(d[:, k]), colours[k]) for k in wp]
    worst = min(wp, key=lambda k: float(np.mean(d[:, k] <= tol)) if tol is not None
                else -float(np.nanquantile(d[:, k], 0.95))) if wp else None
    marks = [] if worst is None else [mark(_cdf(d[:, worst])[0], _CHOSEN,
                                           f"hop {worst}: ")]
    hi = max([float(c[0][-1]) for c in curves if len(c[0])] + [1.15 * (tol or 0.0), 1e-3])
    _chart(rec, "/campaign/cdf/waypoints", "final error (m)", "runs (%)", curves, marks,
           xlim=(0.0, hi), ylim=(0.0, 105.0), point_label=None)
    ok = np.asarray(campaign.success, float)
    n = np.arange(1, len(ok) + 1)
    rate = 100.0 * np.cumsum(ok) / n
    lo = 0.0 if len(rate) < 2 else max(0.0, 10.0 * math.floor(float(
        np.min(rate[min(9, len(rate) - 1):])) / 10.0 - 0.5))
    _chart(rec, "/campaign/success", "runs flown", "success (%)",
           [(n, np.clip(rate, lo, 101.0), _TEXT)],
           [(float(n[-1]), float(rate[-1]), f"{rate[-1]:.1f} % after {len(ok)} runs",
             _CHOSEN)] if len(ok) else [],
           xlim=(0.0, float(max(len(ok), 1))), ylim=(lo, 101.0), point_label=None)


def _ellipse_points(e, n=65):
    """``(n, 2)`` points of a :func:`hopmission.planner.campaign.ellipse_95` ellipse."""
    a, b = e["semi_major"], e["semi_minor"]
    cx, cy = e["center"]
    th = math.radians(e["angle_deg"])
    s = np.linspace(0.0, 2.0 * math.pi, n)
    x, y = a * np.cos(s), b * np.sin(s)
    return np.stack([cx + x * math.cos(th) - y * math.sin(th),
                     cy + x * math.sin(th) + y * math.cos(th)], axis=1)


def _campaign_markdown(summary):
    """The campaign's statistics as markdown: rates, worst run, failures, the per-hop table."""
    s = summary
    tol = s.get("tolerance")
    within = "" if tol is None else f", ended every waypoint within {tol:g} m"
    out = [f"## {s['mission']}: {s['runs']} runs, seed {s['seed']}", "",
           f"**success {100 * s['success_rate']:.1f} %** (completed every hop{within} and met "
           f"`expect:`), completed {100 * s['completed_rate']:.1f} %", ""]
    if tol is not None and s.get("waypoints"):
        out += [f"**Waypoints** (within {tol:g} m; corrections: number → runs)", "",
                "| waypoint | hop | first try | predicted | reached | corrections |",
                "|---|---:|---:|---:|---:|---|"]
        for w in s["waypoints"]:
            rates = [w["first_try_rate"], w["predicted_first_try_rate"], w["reached_rate"]]
            cells = ["-" if r is None else f"{100 * r:.1f} %" for r in rates]
            hist = ", ".join(f"{n} → {c}" for n, c in w["corrections"].items())
            out.append(f"| W{w['waypoint']} | {w['hop']} | " + " | ".join(cells)
                       + f" | {hist} |")
        out.append("")
    w = s.get("worst_run")
    if w is not None:
        what = (f"final error {w['final_error']:.3f} m" if w["completed"]
                else f"failed: {w['failure']}")
        out += [f"worst run {w['run']} ({what}); replay it with", "",
                f"    hopmission plan <mission> --seed {w['seed']}"
                + (f" --variant {s['variant']}" if s.get("variant") else ""), ""]
    for why, n in s["failures"].items():
        out.append(f"* {n} run(s) failed: {why}")
    # two narrower tables rather than one wider than the view
    out += ["", "**Where the runs ended**", "", *campaign_table(summary, True, "outcome"),
            "", "**How they spread** (miss at landing, drift, ellipses)", "",
            *campaign_table(summary, True, "spread")]
    return "\n".join(out)


def _log_campaign(rec, campaign, summary, size):
    """Settle and landing clouds, 95 % ellipses, scatter plots with axes and scale,
    histograms, distributions, the success rate over the runs and the statistics."""
    terrain = campaign.mission.terrain
    d = campaign.table.data
    rec.log(CAMPAIGN_ENTITY, rr.TextDocument(json.dumps(summary, indent=2),
                                             media_type=rr.MediaType.TEXT), static=True)
    rec.log("/campaign/statistics", rr.TextDocument(
        _campaign_markdown(summary), media_type=rr.MediaType.MARKDOWN), static=True)
    lift = 0.003 * size
    for k, hs in enumerate(summary["hops"]):
        colour = _colour(k, len(summary["hops"]))
        target = np.asarray(hs["target"], dtype=float)
        base = f"/world/campaign/hop_{k}"
        scat = f"/campaign/scatter/hop_{k}"
        spread = max([hs["settle_ellipse_95"]["semi_major"] or 0.0, 1e-3])
        centre, half = _scatter_frame(campaign, k)
        for name, key, ell, col in (
            ("settle", "settle", "settle_ellipse_95", colour),
            ("landing", "landing", "landing_ellipse_95", _lighter(colour)),
        ):
            P = d[key][:, k]
            P = P[np.all(np.isfinite(P), axis=1)]
            if P.size == 0:
                continue
            # points small against the spread (else the cloud is one blob), visible in the scene
            r3 = float(np.clip(0.03 * spread, 0.002 * size, 0.004 * size))
            rec.log(f"{base}/{name}", rr.Points3D(P + [0.0, 0.0, lift], colors=col, radii=r3),
                    static=True)
            rel = (P[:, :2] - target[:2]) * [1.0, -1.0]  # 2-D views have y down: show north up
            # a dot a fortieth of the view across, whatever the outliers make the view
            rec.log(f"{scat}/{name}", rr.Points2D(rel, colors=col, radii=0.025 * half),
                    static=True)
            e = hs[ell]
            if e["semi_major"] is None:
                continue
            E = _ellipse_points(e)
            z = terrain.height(E[:, 0], E[:, 1])
            z = np.where(np.isfinite(z), z, np.nanmean(P[:, 2]))
            rec.log(f"{base}/{name}_ellipse_95",
                    rr.LineStrips3D([np.column_stack([E, z + 2 * lift])], colors=col,
                                    radii=max(0.0015 * size, 0.02 * spread)), static=True)
            rec.log(f"{scat}/{name}_ellipse_95",
                    rr.LineStrips2D([(E - target[:2]) * [1.0, -1.0]], colors=col,
                                    radii=0.008 * spread), static=True)
        _log_scatter_axes(rec, f"{scat}/axes", centre, half)
        # the waypoint unlabelled (a label would cover the cloud); the view's title names it
        rec.log(f"{scat}/waypoint", rr.Points2D([[0.0, 0.0]], colors=_WAYPOINT,
                                                radii=0.03 * half), static=True)
        fe = d["final_error"][:, k]
        fe = fe[np.isfinite(fe)]
        if fe.size:
            counts, edges = np.histogram(fe, bins=min(40, max(5, int(math.sqrt(fe.size)))))
            rec.log(f"/campaign/histograms/hop_{k}/final_error",
                    _bar_chart(counts, 0.5 * (edges[:-1] + edges[1:]), 0.9 * np.diff(edges),
                               colour), static=True)
    _log_campaign_charts(rec, campaign, [_colour(k, len(summary["hops"]))
                                         for k in range(len(summary["hops"]))])


OPEN_TIMEOUT = 10.0
"""Seconds opening the recording file (writing its header and blueprint) may take before the
write is given up as failed: the Rerun file writer can stall on a nearly full disk. The
environment variable ``HOPMISSION_OPEN_TIMEOUT`` (seconds, > 0) overrides it (a slow network
file system may want more, a test of a full disk less)."""


def _open_timeout():
    """:data:`OPEN_TIMEOUT`, or ``HOPMISSION_OPEN_TIMEOUT`` when it is a number > 0."""
    try:
        t = float(os.environ.get("HOPMISSION_OPEN_TIMEOUT", OPEN_TIMEOUT))
    except ValueError:
        return OPEN_TIMEOUT
    return t if math.isfinite(t) and t > 0.0 else OPEN_TIMEOUT
WRITE_TIMEOUT = 60.0
"""Seconds finishing the recording file (flushing it, writing its footer) may take."""


def temp_path(path) -> Path:
    """A fresh temporary name next to ``path`` (``.hm-<8 hex>.tmp``): short, so any name
    valid for ``path`` is valid for it, and in the same folder, so the final rename is atomic."""
    path = Path(path)
    return path.with_name(f".hm-{uuid.uuid4().hex[:8]}.tmp")


def _bounded(call, tmp, what, timeout=None):
    """Run ``call()`` in a helper thread for at most ``timeout`` s (:data:`WRITE_TIMEOUT`); a
    Rerun error or a stall becomes the :class:`OSError` of the write (:func:`_write_error`)."""
    import threading

    box = {}

    def go():
        try:
            call()
        except BaseException as exc:  # noqa: BLE001 - handed to the calling thread
            box["exc"] = exc

    th = threading.Thread(target=go, name=f"hopmission-{what}", daemon=True)
    th.start()
    timeout = WRITE_TIMEOUT if timeout is None else timeout
    th.join(timeout)
    if th.is_alive():  # stalled inside Rerun: don't let its exit hook wait for it too
        rr.unregister_shutdown()
        err = _write_error(tmp, f"the recording writer stalled for {timeout:g} s")
        err.stalled = True  # the stream is stuck: closing it would stall too
        raise err
    exc = box.get("exc")
    if isinstance(exc, (RuntimeError, OSError)):  # Rerun's "Failed to encode LogMsg: ..."
        raise _write_error(tmp, str(exc)) from None
    if exc is not None:
        raise exc


def _write_error(tmp, detail) -> OSError:
    """The :class:`OSError` of a failed write to ``tmp``.

    Rerun's file writer only logs its I/O errors, so the reason is found again by writing to
    the file (ENOSPC, EFBIG, EIO...), else taken from Rerun's ``(os error N)``, else ``detail``.
    """
    import errno
    import re as _re

    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_APPEND)
    except OSError:  # gone or not a file: no probe
        fd = None
    if fd is not None:
        try:
            for _ in range(16):  # up to 1 MiB more, removed with the file
                os.write(fd, b"\0" * 65536)
            os.fsync(fd)
        except OSError as exc:
            return OSError(exc.errno, os.strerror(exc.errno))
        finally:
            os.close(fd)
    m = _re.search(r"\(os error (\d+)\)", detail)
    if m:
        return OSError(int(m.group(1)), os.strerror(int(m.group(1))))
    return OSError(errno.EIO, " ".join(detail.split())[:200] or "write failed")


def _check_complete(tmp):
    """Raise the write's :class:`OSError` unless ``tmp`` is a complete recording on disk: it is
    synced, and its RRD footer and chunk manifest read back."""
    import warnings

    from rerun.chunk import RrdReader

    try:
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "RRD file has no footer": the failure below
            reader = RrdReader(tmp)
            ours = [e for e in reader.recordings() if e.application_id == APPLICATION_ID]
            reader.store(store=ours[0])
    except Exception as exc:  # noqa: BLE001 - truncated or unreadable: the write failed
        raise _write_error(tmp, f"incomplete recording ({exc})") from None


def _discard(rec, tmp, stalled=False):
    """Close ``rec`` (bounded, unless it ``stalled`` already) and remove ``tmp``, after a
    failure."""
    try:
        if not stalled:
            _bounded(rec.disconnect, tmp, "close", timeout=5.0)
    except OSError:  # already failing; the original error matters
        pass
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass


def write_recording(result, path, campaign=None, *, vertical_exaggeration=1.0) -> Path:
    """Write the recording of a mission run to ``path`` (.rrd), atomically.

    The data go to a temporary file in the same folder (:func:`temp_path`), the stream is
    disconnected (which writes the RRD footer), the file is synced and read back (its footer
    and manifest), and renamed onto ``path``: ``path`` appears only complete. Rerun only logs
    its I/O errors, so a short write is found by that check, a stalled one by the time bounds
    :data:`OPEN_TIMEOUT` and :data:`WRITE_TIMEOUT`, and either is raised as :class:`OSError`
    (``ENOSPC``, ``EFBIG``...). On any exception the temporary file is removed and an existing
    ``path`` is left as it was.

    Parameters
    ----------
    result : hopmission.planner.run.MissionResult
    path : str or os.PathLike
        Output file.
    campaign : hopmission.planner.campaign.Campaign, optional
        A dispersion campaign of ``result`` (its nominal run): adds the settle and landing
        point clouds with their 95 % ellipses (``/world/campaign/hop_<k>``), final-error
        histograms (``/campaign/histograms``), the statistics and the campaign's JSON
        summary (:data:`CAMPAIGN_ENTITY`).
    vertical_exaggeration : float, optional
        Heights are drawn stretched by this factor (a ``Transform3D`` scale on the scene's
        entities, which stay in metres; the shading follows it). 1: true scale.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        The file could not be written completely (full disk, file size limit, ...).
    """
    path = Path(path)
    vertical_exaggeration = float(vertical_exaggeration)
    if not (math.isfinite(vertical_exaggeration) and vertical_exaggeration > 0.0):
        raise ValueError(f"vertical_exaggeration must be a positive number, not "
                         f"{vertical_exaggeration!r}")
    tmp = temp_path(path)
    summary = result.summary(recording=str(path))
    summary_text = json.dumps(summary, indent=2)
    bp = blueprint(result, campaign, vertical_exaggeration=vertical_exaggeration)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    try:
        _bounded(lambda: rec.save(tmp, default_blueprint=bp), tmp, "open", _open_timeout())
        slugs = run_slugs(result)
        extent = _mission_extent(result)
        size = _scene_size(extent)
        scales = _arrow_scales(result, size)
        _log_static(rec, result, slugs, summary_text, extent, scales, vertical_exaggeration)
        alpha = _has_alpha(result)
        for j, (run, s, cols) in enumerate(zip(result.runs, slugs, _hop_colours(result),
                                                strict=True)):
            for h, colour in zip(run.hops, cols, strict=True):
                under = next((g.flight.r for g in result.runs[0].hops if g.index == h.index),
                             None) if j else None
                _log_hop_geometry(rec, run, s, h, colour, size, under)
                _log_hop_series(rec, run, s, h, colour, alpha)
            if run.hops:
                _log_robot(rec, run, s, size, scales)
            _log_events(rec, run, s)
        for base, _, entries in _candidate_groups(result):
            _log_candidates(rec, base, entries)
        _log_hop_figures(rec, result, slugs, summary["hops"])
        if campaign is not None:
            _log_campaign(rec, campaign, campaign.summary(recording=str(path)), size)
        _bounded(rec.disconnect, tmp, "finish")
        _check_complete(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        _discard(rec, tmp, getattr(exc, "stalled", False))
        raise
    return path


def _viewer_executable():
    exe = "rerun.exe" if os.name == "nt" else "rerun"
    here = Path(sys.executable).parent / exe
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    return shutil.which("rerun")


def spawn_viewer(path):
    """Open ``path`` in the Rerun viewer, as a detached process (returns at once).

    The ``rerun`` executable is looked for next to the running Python, then on ``PATH``.

    Raises
    ------
    RecordingError
        The file does not exist, or no ``rerun`` executable was found.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording to open")
    exe = _viewer_executable()
    if exe is None:
        raise RecordingError(
            "cannot open the viewer: no `rerun` executable next to "
            f"{sys.executable} or on PATH (pip install rerun-sdk)"
        )
    kw = {}
    if os.name == "nt":  # pragma: no cover
        kw["creationflags"] = subprocess.DETACHED_PROCESS | subprocess.CREATE_NEW_PROCESS_GROUP
    else:
        kw["start_new_session"] = True
    try:
        proc = subprocess.Popen(
            [exe, str(path)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=True,
            **kw,
        )
    except OSError as exc:
        raise RecordingError(f"cannot start the viewer {exe}: {exc.strerror or exc}") from None
    return proc
