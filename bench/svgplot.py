"""Line charts as standalone SVG, for the studies in bench/ (no plotting library needed).

:func:`line_panels` draws side-by-side panels sharing an x axis, each with its own y axis and a
legend: a few series of points, solid or dashed, and optional horizontal reference lines. The
output is plain SVG 1.1 text (it renders in a browser, on GitHub, and with ImageMagick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


@dataclass(frozen=True)
class Series:
    """One line: ``x`` and ``y`` values, a legend label, a colour index, dashed or solid."""

    label: str
    x: tuple
    y: tuple
    colour: int = 0
    dashed: bool = False


@dataclass(frozen=True)
class Panel:
    """One chart: its title, y-axis label, series, horizontal reference lines ``(y, label)``,
    and a logarithmic y axis or not."""

    title: str
    ylabel: str
    series: tuple
    refs: tuple = field(default=())
    log: bool = False


def _ticks(lo, hi, n=5):
    """Round tick values covering ``[lo, hi]``."""
    span = hi - lo if hi > lo else 1.0
    raw = span / n
    mag = 10.0 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    start = math.floor(lo / step) * step
    out = []
    v = start
    while v <= hi + 1e-9 * step:
        out.append(round(v, 10))
        v += step
    return out


def _esc(text):
    return str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def line_panels(panels, xlabel, path, *, title="", xticks=None, width=460, height=340):
    """Write ``panels`` side by side as one SVG file at ``path``; returns the path.

    Parameters
    ----------
    panels : sequence of Panel
    xlabel : str
        The shared x-axis label.
    path : str or Path
        Output file (overwritten).
    title : str, optional
        A line above the panels.
    xticks : sequence of float, optional
        x-axis ticks (default: every x value of the series).
    width, height : int, optional
        Size of one panel (px), its legend included.
    """
    left, right, top, bottom, legend = 64, 16, 40 + (24 if title else 0), 52, 232
    pw, ph = width - left - right, height - top - bottom - 0
    W = len(panels) * width + legend
    H = height + 0
    xs = sorted({v for p in panels for s in p.series for v in s.x})
    xt = list(xticks) if xticks is not None else xs
    x0, x1 = min(xt + xs), max(xt + xs)
    if x1 == x0:
        x1 = x0 + 1.0
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
           f'viewBox="0 0 {W} {H}" font-family="Helvetica, Arial, sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>']
    if title:
        out.append(f'<text x="{W / 2}" y="22" text-anchor="middle" font-size="14" '
                   f'font-weight="bold">{_esc(title)}</text>')
    for n, p in enumerate(panels):
        ox = n * width + left
        ys = [v for s in p.series for v in s.y if math.isfinite(v)] + [r[0] for r in p.refs]
        if p.log:
            pos = [v for v in ys if v > 0.0] or [1.0]
            y0, y1 = min(pos) / 1.3, max(pos) * 1.3
            yt = [m * 10.0 ** e for e in range(math.floor(math.log10(y0)),
                                               math.ceil(math.log10(y1)) + 1)
                  for m in (1, 2, 5) if y0 <= m * 10.0 ** e <= y1]
            fy = math.log10
        else:
            y0, y1 = 0.0, max(ys) * 1.08 if ys else 1.0
            yt = _ticks(y0, y1)
            y1 = max(y1, yt[-1])

            def fy(v):
                return v

        def X(v, ox=ox):
            return ox + (v - x0) / (x1 - x0) * pw

        def Y(v, y0=y0, y1=y1, fy=fy):
            return top + ph - (fy(v) - fy(y0)) / (fy(y1) - fy(y0)) * ph

        out.append(f'<text x="{ox + pw / 2}" y="{top - 12}" text-anchor="middle" '
                   f'font-size="13" font-weight="bold">{_esc(p.title)}</text>')
        for v in yt:
            out.append(f'<line x1="{ox}" x2="{ox + pw}" y1="{Y(v):.1f}" y2="{Y(v):.1f}" '
                       'stroke="#e4e4e4"/>')
            out.append(f'<text x="{ox - 6}" y="{Y(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
        for v in xt:
            out.append(f'<line x1="{X(v):.1f}" x2="{X(v):.1f}" y1="{top + ph}" '
                       f'y2="{top + ph + 5}" stroke="black"/>')
            out.append(f'<text x="{X(v):.1f}" y="{top + ph + 18}" text-anchor="middle">'
                       f'{v:g}</text>')
        out.append(f'<rect x="{ox}" y="{top}" width="{pw}" height="{ph}" fill="none" '
                   'stroke="black"/>')
        out.append(f'<text x="{ox + pw / 2}" y="{top + ph + 38}" text-anchor="middle">'
                   f'{_esc(xlabel)}</text>')
        out.append(f'<text transform="translate({ox - 46},{top + ph / 2}) rotate(-90)" '
                   f'text-anchor="middle">{_esc(p.ylabel)}</text>')
        for yv, label in p.refs:
            out.append(f'<line x1="{ox}" x2="{ox + pw}" y1="{Y(yv):.1f}" y2="{Y(yv):.1f}" '
                       'stroke="black" stroke-dasharray="2,3"/>')
            out.append(f'<text x="{ox + 4}" y="{Y(yv) - 4:.1f}" font-size="11">'
                       f'{_esc(label)}</text>')
        for s in p.series:
            c = COLOURS[s.colour % len(COLOURS)]
            pts = " ".join(f"{X(a):.1f},{Y(b):.1f}" for a, b in zip(s.x, s.y, strict=True)
                           if math.isfinite(b))
            dash = ' stroke-dasharray="6,4"' if s.dashed else ""
            out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" '
                       f'stroke-width="2"{dash}/>')
            for a, b in zip(s.x, s.y, strict=True):
                if math.isfinite(b):
                    out.append(f'<circle cx="{X(a):.1f}" cy="{Y(b):.1f}" r="3" fill="{c}"/>')
    # one legend for all panels (the first panel's series)
    lx, ly = len(panels) * width + 4, top + 4
    for k, s in enumerate(panels[0].series if panels else ()):
        c = COLOURS[s.colour % len(COLOURS)]
        yy = ly + 18 * k
        dash = ' stroke-dasharray="6,4"' if s.dashed else ""
        out.append(f'<line x1="{lx}" x2="{lx + 26}" y1="{yy}" y2="{yy}" stroke="{c}" '
                   f'stroke-width="2"{dash}/>')
        out.append(f'<text x="{lx + 32}" y="{yy + 4}" font-size="11">{_esc(s.label)}</text>')
    out.append("</svg>")
    path = Path(path)
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path
