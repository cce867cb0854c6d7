"""Line charts drawn in 2-D views, with their own axes, ticks and labels.

A time-series view always plots against the time panel's active timeline, so curves with no
time axis (the γ_f candidates, a campaign's final-error distributions, its success rate over
the runs) would vanish whenever ``mission_time`` is selected; a bar chart view draws no
abscissa labels. They are therefore drawn here as line charts in 2-D views
(:func:`line_chart`): frame, round ticks and labels, the curves, the named points.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .adapter import arrow_colours, strips2d
from .common import (
    AXIS,
    AXIS_DIM,
    CHOSEN,
    TEXT,
    error_colours,
    hop_colours,
    length_label,
    nice,
    run_name,
    run_slugs,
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


_PLOT_W, _PLOT_H = 1.6, 1.0  # a chart's plotting box in scene units (x right, y up)
_DOT = 1e-3  # a strip this long (scene units) draws as a round dot


def _ticks(lo, hi, n=4):
    """Round tick values (1, 2, 5 × 10^k apart) covering ``[lo, hi]``, about ``n`` of them."""
    step = nice(max(hi - lo, 1e-12) / n)
    return np.arange(math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9) + 1) * step


def _tick_text(v, step):
    nd = max(0, -math.floor(math.log10(step) + 1e-9))
    return f"{v:.{nd}f}".replace("-", "−")


_HEADER_LINE = 0.1
"""Height of a line of text above a chart's plotting box (scene units)."""


def chart_bounds(n_marks=1, *, colour_bar=False):
    """The 2-D view's bounds of a :func:`line_chart` with ``n_marks`` named points (one header
    line each above the box) and, with ``colour_bar``, a colour scale under the x axis."""
    top = -1.3 - _HEADER_LINE * (max(n_marks, 1) - 1)
    return rrb.VisualBounds2D(x_range=[-0.3, 1.72], y_range=[top, 0.52 if colour_bar else 0.3])


def line_chart(rec, path, xlabel, ylabel, curves, marks=(), *, xlim=None, ylim=None, dots=False,
           point_label="chosen"):
    """A line chart in a 2-D view (a bar chart view has no abscissa tick labels).

    ``path`` gets the lines (frame, ticks, each curve split at gaps, each named point's
    vertical line: one ``LineStrips2D``) and ``path/marks`` the labelled points (tick labels,
    axis titles, the named points and their texts: one ``Points2D``). Data are mapped into a
    :data:`_PLOT_W` × :data:`_PLOT_H` box, y up (2-D views have y down, hence the sign), so
    units need not match. The texts of the named points stand above the box, one line each
    (the view's bounds: :func:`chart_bounds`), under the y axis's title.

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

    strip([[0.0, -_PLOT_H], [0.0, 0.0], [_PLOT_W, 0.0]], AXIS, 0.004)
    pts, labels, p_col, p_rad = [], [], [], []
    xt, yt = _ticks(x0, x1), _ticks(y0, y1 - 0.05 * (y1 - y0), 3)
    xstep = float(xt[1] - xt[0]) if len(xt) > 1 else 1.0
    ystep = float(yt[1] - yt[0]) if len(yt) > 1 else 1.0
    for v in xt:
        strip([[px(v), 0.0], [px(v), 0.03]], AXIS, 0.004)
        pts.append([px(v), 0.04])
        labels.append(_tick_text(v, xstep))
    for v in yt:
        strip([[-0.03, py(v)], [0.0, py(v)]], AXIS, 0.004)
        pts.append([-0.18, py(v) - 0.035])
        labels.append(_tick_text(v, ystep))
    n_head = max(len(marks), 1)
    pts += [[0.5 * _PLOT_W, 0.15],
            [0.5 * _PLOT_W, -_PLOT_H - 0.2 - _HEADER_LINE * (n_head - 1)]]
    labels += [xlabel, ylabel]
    p_col += [TEXT] * len(labels)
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
    rec.log(path, rr.LineStrips2D(strips2d(strips), colors=arrow_colours(*s_col), radii=s_rad),
            static=True)
    rec.log(f"{path}/marks", rr.Points2D(pts, labels=labels, colors=arrow_colours(*p_col),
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
    px, py = line_chart(rec, path, "aim offset along the hop (m)", "γ_f (°)", [],
                    [(cx, g0, f"chosen {g0:.1f}°, {off:.2f} m off: {kind} {value:.3g} m",
                      CHOSEN)],
                    xlim=(float(min(along.min(), cx)), float(max(along.max(), cx))),
                    ylim=(float(min(g.min(), g0)) - 2.0, float(max(g.max(), g0)) + 2.0))
    hi = float(c.search.baseline.error)
    if not math.isfinite(hi):
        hi = float(np.max(err))
    hi = max(hi, 10.0 * max(float(np.min(err)), 0.01))
    order = np.argsort(-err)  # the best drawn last, on top
    rec.log(f"{path}/map", rr.Points2D(np.column_stack([px(along[order]), py(g[order])]),
                                       colors=error_colours(err[order], 0.01, hi),
                                       radii=0.012), static=True)
    _log_error_scale(rec, f"{path}/scale", 0.01, hi, kind)


def _log_error_scale(rec, path, lo, hi, kind, n=24):
    """The colour scale of :func:`.common.error_colours` under a chart's x axis: a bar from ``lo``
    to ``hi`` (m, log scale) with its ends and what it measures written under it (the view's
    bounds leave room: :func:`chart_bounds` with ``colour_bar``)."""
    e = np.geomspace(lo, hi, n + 1)
    mid = np.sqrt(e[1:] * e[:-1])
    x = 0.2 + (_PLOT_W - 0.4) * np.linspace(0.0, 1.0, n + 1)
    strips = [np.array([[x[i], 0.3], [x[i + 1], 0.3]], np.float32) for i in range(n)]
    rec.log(path, rr.LineStrips2D(strips, colors=error_colours(mid, lo, hi), radii=0.025),
            static=True)
    rec.log(f"{path}/labels", rr.Points2D(
        [[x[0], 0.34], [0.5 * _PLOT_W, 0.34], [x[-1], 0.34]],
        labels=[f"≤ {length_label(lo)}", f"{kind} (log)", f"≥ {length_label(hi)}"],
        colors=arrow_colours(TEXT, TEXT, TEXT), radii=[0.0, 0.0, 0.0]), static=True)


def candidate_groups(result):
    """``(entity base, tab title, [(variant name, hop, colour)])`` of the γ_f candidate charts,
    in tab order. One run: a group per hop under ``/candidates/<run>/hop_<k>``. Several
    variants: a group per hop index with that hop of every variant overlaid, under
    ``/candidates/all_variants/hop_<k>`` (so the variants compare on one chart)."""
    slugs = run_slugs(result)
    colours = hop_colours(result)
    if len(result.runs) == 1:
        run, s = result.runs[0], slugs[0]
        return [(f"/candidates/{s}/hop_{h.index}", f"hop {h.index}", [(run_name(run), h, c)])
                for h, c in zip(run.hops, colours[0], strict=True)]
    top = "all_variants"
    while top in slugs:
        top += "_"
    by_index = {}
    for run, cols in zip(result.runs, colours, strict=True):
        for h, c in zip(run.hops, cols, strict=True):
            by_index.setdefault(h.index, []).append((run_name(run), h, c))
    return [(f"/candidates/{top}/hop_{k}", f"hop {k}, variants", by_index[k])
            for k in sorted(by_index)]


def search_path(base, entries, j):
    """Entity of entry ``j``'s pinpoint map in a candidate group (one per variant)."""
    return f"{base}/pinpoint" if len(entries) == 1 else f"{base}/pinpoint_{j}"


def log_candidates(rec, base, entries):
    """The γ_f candidate charts of one group of :func:`candidate_groups`: predicted drift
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
        mc = CHOSEN if one else colour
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
    line_chart(rec, f"{base}/drift", "γ_f (°)", "predicted drift (m)", drift, d_marks, xlim=xlim)
    line_chart(rec, f"{base}/effort", "γ_f (°)", "predicted effort (m²/s³)", effort, e_marks,
           xlim=xlim, dots=True)
    for j, (_, h, _) in enumerate(entries):
        if h.choice.search is not None:
            _log_search_map(rec, search_path(base, entries, j), h)


def scatter_frame(campaign, k):
    """``(centre, half width)`` of hop ``k``'s scatter view (m, relative to the waypoint, y
    flipped as in :func:`.write._log_campaign`): its settle and landing clouds and its waypoint."""
    d = campaign.table.data
    target = np.asarray(campaign.nominal.hops[k].target, float)[:2]
    P = np.concatenate([d["settle"][:, k, :2], d["landing"][:, k, :2], target[None, :]])
    P = (P[np.all(np.isfinite(P), axis=1)] - target) * [1.0, -1.0]
    lo, hi = P.min(axis=0), P.max(axis=0)
    # 15 % margins; at least 2 cm across (an approached waypoint's cloud can be 1 cm wide)
    return 0.5 * (lo + hi), max(0.5 * float(max(hi - lo)) * 1.15, 0.01)


def scatter_bounds(campaign, k):
    """Hop ``k``'s scatter view's bounds (:func:`scatter_frame`, with room for the scale)."""
    c, half = scatter_frame(campaign, k)
    return rrb.VisualBounds2D(x_range=[c[0] - half, c[0] + half],
                              y_range=[c[1] - half, c[1] + 1.15 * half])


def log_scatter_axes(rec, path, centre, half):
    """A scatter view's axes and scale: thin east and north lines through the waypoint, and
    a scale bar of a round length in the top left corner, labelled under it."""
    L = nice(0.4 * half)
    x0, y0 = centre[0] - 0.92 * half, centre[1] - 0.9 * half
    rec.log(path, rr.LineStrips2D(
        [[[centre[0] - half, 0.0], [centre[0] + half, 0.0]],
         [[0.0, centre[1] - half], [0.0, centre[1] + half]],
         [[x0, y0], [x0 + L, y0]]],
        colors=arrow_colours(AXIS_DIM, AXIS_DIM, TEXT), radii=[0.004 * half, 0.004 * half,
                                                            0.012 * half]), static=True)
    rec.log(f"{path}/labels", rr.Points2D([[x0 + 0.5 * L, y0 + 0.03 * half]],
                                          labels=[length_label(L)], colors=arrow_colours(TEXT),
                                          radii=[0.0]), static=True)


def waypoint_hops(campaign):
    """Indices of the campaign's hops onto a waypoint (those its success judges)."""
    return [h.index for h in campaign.nominal.hops if not h.intermediate]


def _tolerance(campaign):
    """The mission's ``expect: max_final_error`` (m), or None."""
    return getattr(campaign.mission.expect, "max_final_error", None)


def _cdf(values):
    """``(sorted finite values, cumulative fraction in %)`` of a sample."""
    v = np.sort(np.asarray(values, float)[np.isfinite(values)])
    return v, 100.0 * np.arange(1, len(v) + 1) / max(len(v), 1)


def log_campaign_charts(rec, campaign, colours):
    """The final error's distribution (CDF) of each hop, of every waypoint hop overlaid, the
    mission's tolerance (``expect: max_final_error``) marked with the fraction of runs within
    it; and the success rate (every waypoint hop within ``expect:``) over the runs so far."""
    d = campaign.table.data["final_error"]
    tol = _tolerance(campaign)
    wp = waypoint_hops(campaign)

    def mark(v, colour, what):
        if tol is not None:
            within = 100.0 * float(np.mean(v <= tol)) if len(v) else 0.0
            return (tol, within, f"{what}{within:.3g} % ≤ {length_label(tol)}", colour)
        p = float(np.quantile(v, 0.95)) if len(v) else 0.0
        return (p, 95.0, f"{what}p95 {length_label(p)}", colour)

    for k in range(d.shape[1]):
        v, f = _cdf(d[:, k])
        hi = max(float(v[-1]) if len(v) else 0.0, 1.15 * (tol or 0.0), 1e-3)
        line_chart(rec, f"/campaign/cdf/hop_{k}", "final error (m)", "runs (%)",
               [(v, f, colours[k])], [mark(v, CHOSEN, "")], xlim=(0.0, hi),
               ylim=(0.0, 105.0), point_label=None)
    curves = [(*_cdf(d[:, k]), colours[k]) for k in wp]
    worst = min(wp, key=lambda k: float(np.mean(d[:, k] <= tol)) if tol is not None
                else -float(np.nanquantile(d[:, k], 0.95))) if wp else None
    marks = [] if worst is None else [mark(_cdf(d[:, worst])[0], CHOSEN,
                                           f"hop {worst}: ")]
    hi = max([float(c[0][-1]) for c in curves if len(c[0])] + [1.15 * (tol or 0.0), 1e-3])
    line_chart(rec, "/campaign/cdf/waypoints", "final error (m)", "runs (%)", curves, marks,
           xlim=(0.0, hi), ylim=(0.0, 105.0), point_label=None)
    ok = np.asarray(campaign.success, float)
    n = np.arange(1, len(ok) + 1)
    rate = 100.0 * np.cumsum(ok) / n
    lo = 0.0 if len(rate) < 2 else max(0.0, 10.0 * math.floor(float(
        np.min(rate[min(9, len(rate) - 1):])) / 10.0 - 0.5))
    line_chart(rec, "/campaign/success", "runs flown", "success (%)",
           [(n, np.clip(rate, lo, 101.0), TEXT)],
           [(float(n[-1]), float(rate[-1]), f"{rate[-1]:.1f} % after {len(ok)} runs",
             CHOSEN)] if len(ok) else [],
           xlim=(0.0, float(max(len(ok), 1))), ylim=(lo, 101.0), point_label=None)
