"""The hop table and the campaign table, defined once, rendered as plain text or markdown.

The CLI prints them as plain text (``hopmission plan``, ``inspect``, ``montecarlo``) and the
recording shows them as markdown; both are built from the JSON summaries (the mission's, and
:func:`hopmission.planner.execute.results.campaign_summary`), so ``inspect`` can print them from a
recording alone. Each column is one :class:`Column` row of :data:`HOP_COLUMNS` or
:data:`CAMPAIGN_COLUMNS`: its headers in the two renderings and how a cell reads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Column", "Style", "TEXT", "MARKDOWN", "HOP_COLUMNS", "CAMPAIGN_COLUMNS",
           "render_text", "render_markdown", "hop_table", "campaign_table"]


@dataclass(frozen=True)
class Style:
    """How cells read in one rendering.

    Attributes
    ----------
    missing : str
        A value that is absent or not finite.
    intermediate : str
        The kind of an intermediate hop in a summary that does not name its kind.
    no_variant : str
        The run label of a mission without variants.
    times : str
        Between the axes of an ellipse.
    """

    missing: str
    intermediate: str
    no_variant: str
    times: str


TEXT = Style(missing="-", intermediate="intermediate", no_variant="", times="x")
"""Plain text (the CLI)."""
MARKDOWN = Style(missing="–", intermediate="intermediate", no_variant="mission", times="×")
"""Markdown (the recording)."""


@dataclass(frozen=True)
class Column:
    """One column of a table.

    Attributes
    ----------
    text, markdown : str or None
        Headers in plain text and in markdown; ``None`` leaves the column out of that rendering.
    cell : callable
        ``cell(record, style) -> str`` for one row's record (a summary mapping).
    left : bool
        Left-aligned in markdown (plain text right-aligns every column).
    optional : bool
        Left out when every cell of it is empty (the variant of a mission without variants).
    """

    text: str | None
    markdown: str | None
    cell: Callable[[dict, Style], str]
    left: bool = False
    optional: bool = False


def _fmt(v, nd, style):
    ok = v is not None and not (isinstance(v, float) and not math.isfinite(v))
    return f"{v:.{nd}f}" if ok else style.missing


def _num(key, nd):
    return lambda h, s: _fmt(h[key], nd, s)


def _index(h, s):
    return f"{h['index']}"


def _waypoint(h, s):
    """The waypoint the hop serves: ``W3`` and its label (``W0 lander``)."""
    if h.get("waypoint") is None:
        return s.missing
    label = h.get("waypoint_label")
    return f"W{h['waypoint']}" + (f" {label}" if label else "")


def _kind(h, s):
    """What the hop is for (``waypoint``, ``via``, ``route``); older summaries without
    ``kind`` tell only ``intermediate``."""
    kind = h.get("kind")
    if kind is None:
        kind = s.intermediate if h.get("intermediate") else "waypoint"
    return kind


def _target(h, s):
    return "(" + ", ".join(f"{c:.1f}" for c in h["target"]) + ")"


def _stats(key, nd, which=("p50", "p95", "max"), optional=False):
    def cell(h, s):
        if optional and key not in h:  # a figure only some campaigns have: an empty cell
            return ""
        return "/".join(_fmt(h[key].get(q), nd, s) for q in which)
    return cell


def _quantiles(h, s):
    """Measured final-error quantile at the mission's risk quantile / the plan's prediction."""
    meas, pred = h.get("final_error_q"), h.get("predicted_final_error_q")
    return "/".join("-" if v is None else f"{v:.3f}" for v in (meas, pred))


def _predicted_q(h, s):
    """The plan's predicted final-error quantile (robust mode), beside the measured p50/p95/max."""
    pred = h.get("predicted_final_error_q")
    return s.missing if pred is None else f"{pred:.3f}"


def _sig(v):
    """A length with 3 significant digits, never in exponent form (0.00042, 2.31, 14.2)."""
    if v == 0.0:
        return "0"
    r = float(f"{v:.3g}")  # rounded first: 0.99999 reads 1.00, not 1.000
    digits = max(0, 2 - math.floor(math.log10(abs(r))))
    return f"{r:.{digits}f}"


def _ellipse(key, nd, angle):
    def cell(h, s):
        e = h[key]
        if e["semi_major"] is None:
            return s.missing
        ab = f"{_sig(e['semi_major'])} {s.times} {_sig(e['semi_minor'])}"
        return f"{ab} @ {e['angle_deg']:.0f}°" if angle else ab

    return cell


HOP_COLUMNS = (
    Column("variant", "run", lambda h, s: h.get("variant") or s.no_variant, left=True,
           optional=True),
    Column("hop", "hop", _index),
    Column("waypoint", "waypoint", _waypoint, left=True),
    Column("kind", "kind", _kind, left=True),
    Column("target", "target (m)", _target, left=True),
    Column("γ_f cmd", "γ_f cmd °", _num("impact_angle_cmd_deg", 2)),
    Column("γ_f", "γ_f °", _num("impact_angle_deg", 2)),
    Column("miss m", "miss m", _num("miss", 4)),
    Column("bounces", "bounces", lambda h, s: str(h["bounces"])),
    Column("drift m", "drift m", _num("drift", 3)),
    Column(None, "predicted drift m", _num("predicted_drift", 3)),
    Column("final m", "final error m", _num("final_error", 3)),
    Column("effort", "effort m²/s³", _num("control_effort", 2)),
    Column("Δv m/s", "Δv m/s", _num("delta_v", 2)),
    Column("t s", "flight s", _num("flight_time", 2)),
)
"""The hop table: one row per hop record of a mission summary."""

CAMPAIGN_COLUMNS = (
    Column("hop", "hop", _index),
    Column("waypoint", "waypoint", _waypoint, left=True),
    Column("kind", "kind", _kind, left=True),
    Column("done", "done", lambda h, s: f"{h['completed']}/{h['reached']}"),
    Column("miss p50/p95/max m", "miss p50/p95/max m", _stats("miss", 4)),
    Column("drift p50/p95/max m", "drift p50/p95/max m", _stats("drift", 3)),
    Column("final p50/p95/max m", "final p50/p95/max m", _stats("final_error", 3)),
    Column("final q pred m", None, _predicted_q),
    Column(None, "final error at the risk quantile, measured / predicted m", _quantiles),
    Column("settle 95% semi-axes m", "settle 95 % ellipse semi-axes a × b m",
           _ellipse("settle_ellipse_95", 2, angle=True)),
    Column(None, "landing 95 % ellipse semi-axes a × b m",
           _ellipse("landing_ellipse_95", 4, angle=False)),
    Column("nav err p50/p95/max m", "navigation error at landing p50/p95/max m",
           _stats("nav_error_at_landing", 3, optional=True), optional=True),
    Column("nav miss p50/p95/max m", "landing miss due to navigation p50/p95/max m",
           _stats("nav_miss", 3, optional=True), optional=True),
)
"""The campaign table: one row per hop of a campaign summary."""


def _cells(columns, records, style, header):
    """(headers, rows) of the columns shown in a rendering."""
    cols = [c for c in columns if getattr(c, header) is not None]
    rows = [[c.cell(r, style) for c in cols] for r in records]
    keep = [i for i, c in enumerate(cols) if not c.optional or any(row[i] for row in rows)]
    return ([cols[i] for i in keep], [getattr(cols[i], header) for i in keep],
            [[row[i] for i in keep] for row in rows])


def render_text(columns, records):
    """Plain-text lines: the header and one line per record; numbers right-aligned, the
    waypoint and kind columns left-aligned."""
    cols, head, rows = _cells(columns, records, TEXT, "text")
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    left = [c.cell in (_waypoint, _kind) for c in cols]
    return ["  ".join(c.ljust(w) if lf else c.rjust(w)
                      for c, w, lf in zip(r, widths, left, strict=True)).rstrip()
            for r in [head] + rows]


def render_markdown(columns, records):
    """Markdown lines of a table: header, alignment row, one row per record."""
    cols, head, rows = _cells(columns, records, MARKDOWN, "markdown")
    return [
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" if c.left else "---:" for c in cols) + "|",
        *("| " + " | ".join(r) + " |" for r in rows),
    ]


def hop_table(summary, markdown=False):
    """The hop table of a mission summary (its ``hops``), as a list of lines."""
    render = render_markdown if markdown else render_text
    return render(HOP_COLUMNS, summary["hops"])


CAMPAIGN_OUTCOME = ("hop", "waypoint", "kind", "done", "final p50/p95/max m",
                    "final error at the risk quantile, measured / predicted m")
"""The markdown headers of the campaign table's first part (where the runs ended); the
other columns (how they got there) make the second (see :func:`campaign_table`)."""


def campaign_table(summary, markdown=False, part=None):
    """The per-hop statistics table of a campaign summary, as a list of lines.

    ``part`` (markdown only): ``"outcome"`` keeps the columns of :data:`CAMPAIGN_OUTCOME`,
    ``"spread"`` the hop and the others, so that each part fits a narrow view; None: all."""
    render = render_markdown if markdown else render_text
    cols = CAMPAIGN_COLUMNS
    if part is not None:
        keep = (lambda c: c.markdown in CAMPAIGN_OUTCOME) if part == "outcome" else (
            lambda c: c.markdown == "hop" or c.markdown not in CAMPAIGN_OUTCOME)
        cols = tuple(c for c in cols if keep(c))
    return render(cols, summary["hops"])
