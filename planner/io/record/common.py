"""Names, colours, labels and round numbers shared by the recording's modules.

The timelines and the palette are the recording's conventions: the scene, the charts, the
legend and the layout must agree on them, so they are defined once, here.
"""

from __future__ import annotations

import math
import re

import numpy as np

TIMELINE = "mission_time"
"""Duration timeline of mission time (s)."""
HOP_TIMELINE = "hop"
"""Sequence timeline of the hop index within its run."""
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
CHOSEN = [230, 20, 20]
WAYPOINT = [235, 235, 235]
AIM = [255, 255, 255]
ROBOT = [255, 0, 255]
VELOCITY = [0, 210, 255]
THRUST = [255, 110, 0]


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


def run_name(run):
    return "mission" if run.label is None else str(run.label)


def hop_colour(i, n=None):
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


def lighter(c, f=0.45):
    return np.round(np.asarray(c, float) + (255.0 - np.asarray(c, float)) * f).astype(np.uint8)


def restitution_colours(mu, lo, hi):
    """RGB uint8 of restitution values on the viridis scale from ``lo`` to ``hi``."""
    mu = np.asarray(mu, dtype=float)
    s = np.full(mu.shape, 0.5) if hi - lo <= 1e-12 else np.clip((mu - lo) / (hi - lo), 0.0, 1.0)
    x = s * (len(_VIRIDIS) - 1)
    i = np.minimum(x.astype(np.int64), len(_VIRIDIS) - 2)
    f = (x - i)[..., None]
    return np.round(_VIRIDIS[i] * (1.0 - f) + _VIRIDIS[i + 1] * f).astype(np.uint8)


def nice(x):
    """The largest of 1, 2, 5 × 10^k not above ``x`` (> 0)."""
    if not (x > 0.0 and math.isfinite(x)):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**e <= x:
            return m * 10.0**e
    return 10.0**e  # pragma: no cover


PLOT_BACKGROUND = [18, 18, 18]
AXIS = [150, 150, 150]
AXIS_DIM = [80, 80, 80]
TEXT = [210, 210, 210]


def error_colours(err, lo, hi):
    """Colours of final errors on a log scale from ``lo`` (green) to ``hi`` (red)."""
    t = np.clip((np.log10(np.maximum(err, lo)) - math.log10(lo))
                / max(math.log10(hi) - math.log10(lo), 1e-9), 0.0, 1.0)
    return np.column_stack([255 * t, 200 * (1 - t) + 40, 60 * (1 - t) + 40,
                            np.full_like(t, 255)]).astype(np.uint8)


def length_label(v):
    """A length for a label: cm below 1 m, m above, 2 significant digits."""
    return f"{100.0 * v:.2g} cm" if v < 1.0 else f"{v:.2g} m"


def has_alpha(result):
    """Whether the attitude correction α is non-zero anywhere (a thruster elevation limit
    bit); identically zero, it carries no information and is neither logged nor plotted."""
    return any(np.any(np.asarray(h.flight.alpha) != 0.0) for h in result.hops)


def run_tag(run, k):
    return ("" if run.label is None else f"{run.label} ") + f"hop {k}"


def hop_colours(result):
    """The colour of every hop, per run: hops numbered across the runs in recording order
    (:func:`hop_colour`)."""
    n = sum(len(run.hops) for run in result.runs)
    out, i = [], 0
    for run in result.runs:
        out.append([hop_colour(i + j, n) for j in range(len(run.hops))])
        i += len(run.hops)
    return out


def waypoint_label(i):
    """The short label of waypoint ``i`` in the views (its name, if any, is in the legend)."""
    return f"W{i}"
