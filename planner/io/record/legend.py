"""The legend, a 2-D view: Rerun has no colour bar, so the terrain's μ scale, the hop colours,
the markers and the waypoints' names are drawn as labelled points and strips."""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .adapter import arrow_colours
from .common import (
    AIM,
    CHOSEN,
    ROBOT,
    TEXT,
    THRUST,
    VELOCITY,
    WAYPOINT,
    hop_colour,
    restitution_colours,
    run_tag,
    waypoint_label,
)

LEGEND_ENTITY = "/legend"
"""The legend (2-D view): the μ colour bar, the hop colours, the markers, the waypoints."""


def _label_point(pts, labels, cols, rads, xy, text, colour=TEXT, radius=0.0):
    pts.append(xy)
    labels.append(text)
    cols.append(colour)
    rads.append(radius)


def hop_names(result):
    """The legend's name of each hop, in recording order (the variant's label alone when
    every variant has one hop)."""
    multi = len(result.runs) > 1
    one = all(len(r.hops) == 1 for r in result.runs)
    return [(str(run.label) if multi and one else run_tag(run, h.index) if multi
             else f"hop {h.index}") for run in result.runs for h in run.hops]


def _legend_per_row(names):
    """Swatches in a legend row: fewer for longer names, so the labels do not overlap."""
    return int(np.clip(34 // (max(map(len, names), default=5) + 3), 1, 5))


def _legend_rows(result):
    """Rows of the legend: how many hop swatches, waypoint names (for the view's bounds)."""
    names = hop_names(result)
    return 9.4 + 0.8 * (len(result.runs) > 1) + 1.3 * math.ceil(
        len(names) / _legend_per_row(names)) + 0.8 * len(
        waypoint_entries(result))


def waypoint_entries(result):
    """The legend's waypoint lines: ``W3: label`` for the named ones; on a raster heightmap
    every waypoint, with its map coordinates (``W1: lander  748000 E  4052000 N``) and the
    map's CRS on the first."""
    frame = result.mission.terrain_spec.get("map")
    out = []
    for k, w in enumerate(result.mission.waypoints):
        text = f"{waypoint_label(k)}: {w.label}" if w.label else waypoint_label(k)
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


def legend_bounds(result):
    return rrb.VisualBounds2D(x_range=[-1.2, _LEGEND_W + 1.2],
                              y_range=[-0.8, _legend_rows(result) + 0.2])


def log_legend(rec, result, mu_range):
    """The legend (2-D, y down, ~1 unit a row): the terrain's μ colour bar with its ends, one
    swatch per hop (per variant and hop), the markers, and the waypoints' names."""
    lo, hi = mu_range
    pts, labels, cols, rads = [], [], [], []
    _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, -0.6],
                 "terrain: restitution μ, shaded (light from NW)")
    n = 48
    s = np.linspace(0.0, 1.0, n + 1)
    mu = lo + s * (hi - lo)
    bar = restitution_colours(0.5 * (mu[1:] + mu[:-1]), lo, hi)
    x = s * _LEGEND_W
    strips = [np.array([[x[i], 0.5], [x[i + 1], 0.5]], dtype=np.float32) for i in range(n)]
    rec.log(f"{LEGEND_ENTITY}/restitution", rr.LineStrips2D(
        strips, colors=arrow_colours(*bar), radii=0.3), static=True)
    if hi - lo <= 1e-12:
        _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, 1.0], f"μ = {lo:.3g} everywhere")
    else:
        for f in (0.0, 0.5, 1.0):
            _label_point(pts, labels, cols, rads, [f * _LEGEND_W, 1.0], f"{lo + f * (hi - lo):.3g}")
    y = 2.3
    _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y],
                 "hop colours (3-D arcs and every plot)")
    y += 1.0
    names = hop_names(result)
    per_row = _legend_per_row(names)
    for i, tag in enumerate(names):
        r, col = divmod(i, per_row)
        x = (col + 0.5) * _LEGEND_W / per_row
        _label_point(pts, labels, cols, rads, [x, y + 1.3 * r], tag, hop_colour(i, len(names)),
                     0.28)
    y += 1.3 * math.ceil(len(names) / per_row) - 0.1
    _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y], _PALE_NOTE)
    y += 1.2
    if len(result.runs) > 1:
        _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y - 0.4], _DASH_NOTE)
        y += 0.8
    marks = (("aim", AIM), ("settle", CHOSEN), ("robot", ROBOT), ("velocity", VELOCITY),
             ("thrust", THRUST))
    per_row = _legend_per_row([t for t, _ in marks])
    for j, (text, c) in enumerate(marks):
        r, col = divmod(j, per_row)
        _label_point(pts, labels, cols, rads, [(col + 0.5) * _LEGEND_W / per_row, y + 1.3 * r],
                     text, c, 0.2)
    y += 1.3 * math.ceil(len(marks) / per_row) + 0.2
    for text in waypoint_entries(result):
        _label_point(pts, labels, cols, rads, [0.5 * _LEGEND_W, y], text, WAYPOINT)
        y += 0.8
    rec.log(f"{LEGEND_ENTITY}/entries", rr.Points2D(
        pts, labels=labels, colors=arrow_colours(*cols), radii=rads), static=True)
