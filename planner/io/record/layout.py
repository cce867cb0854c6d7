"""The recording's default layout (blueprint), embedded in the file so that ``rerun x.rrd``
opens readable without clicking: the 3-D scene, the time series against mission time, the
γ_f candidates and, for a campaign, its clouds and distributions."""

from __future__ import annotations

import math

import numpy as np
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn, TextLogColumnKind

from ..inspect import CAMPAIGN_ENTITY, SUMMARY_ENTITY
from .camera import eye_position
from .charts import candidate_groups, chart_bounds, scatter_bounds, search_path, waypoint_hops
from .common import HOP_TIMELINE, PLOT_BACKGROUND, TIMELINE, has_alpha
from .legend import LEGEND_ENTITY, legend_bounds

MAX_CANDIDATE_TABS = 32
"""The layout has one γ_f-candidate tab per hop for the first this many hops; the curves of
every hop are in the recording (``/candidates/<run>/hop_<k>``) whatever the layout shows."""


def eye_controls(result, vertical_exaggeration=1.0):
    """Camera: from the side of the overall direction of travel, 35° above, looking at the
    middle of what was flown (so the arcs are seen across, not end on), as close as lets the
    whole traverse span :data:`.camera.CAMERA_FILL` of the view."""
    position, target = eye_position(result, vertical_exaggeration)
    return rrb.EyeControls3D(position=position, look_target=target, eye_up=[0.0, 0.0, 1.0])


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
    for base, title, entries in candidate_groups(result)[:MAX_CANDIDATE_TABS]:
        n = len(entries)
        views = [
            rrb.Spatial2DView(name="predicted drift (m) vs γ_f" + (", variants" if n > 1 else ""),
                              origin=f"{base}/drift", visual_bounds=chart_bounds(n),
                              background=PLOT_BACKGROUND),
            rrb.Spatial2DView(name="predicted effort vs γ_f" + (", variants" if n > 1 else ""),
                              origin=f"{base}/effort", visual_bounds=chart_bounds(n),
                              background=PLOT_BACKGROUND),
        ]
        for j, (name, h, _) in enumerate(entries):
            if h.choice.search is not None and j < 2:
                views.append(rrb.Spatial2DView(
                    name="pinpoint candidates" + ("" if n == 1 else f": {name}"),
                    origin=search_path(base, entries, j),
                    visual_bounds=chart_bounds(1, colour_bar=True),
                    background=PLOT_BACKGROUND,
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
            *([ts("attitude correction α (°)", "/plots/alpha")] if has_alpha(result) else []),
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
                    eye_controls=eye_controls(result, vertical_exaggeration),
                ),
                rrb.Horizontal(
                    rrb.Spatial2DView(
                        name="Legend",
                        origin=LEGEND_ENTITY,
                        visual_bounds=legend_bounds(result),
                        background=PLOT_BACKGROUND,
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


def _right_column(cand_tabs, campaign):
    """The γ_f candidates; for a campaign, its map of the clouds, the final-error
    distributions and the success rate over the runs, the statistics and per-hop scatter
    come first."""
    cands = rrb.Tabs(*cand_tabs, name="γ_f candidates")
    if campaign is None:
        return [cands]
    hops = campaign.nominal.hops[:MAX_CANDIDATE_TABS]
    bounds = {h.index: scatter_bounds(campaign, h.index) for h in hops}  # grid and tab alike
    per_hop = [
        rrb.Vertical(
            rrb.Spatial2DView(name=f"hop {h.index}: settle (dark), landing (light) − "
                              "waypoint; 95 % ellipses",
                              origin=f"/campaign/scatter/hop_{h.index}",
                              visual_bounds=bounds[h.index],
                              background=PLOT_BACKGROUND),
            rrb.Spatial2DView(name=f"hop {h.index}: final error CDF",
                              origin=f"/campaign/cdf/hop_{h.index}",
                              visual_bounds=chart_bounds(1), background=PLOT_BACKGROUND),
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
            background=PLOT_BACKGROUND,
        )
        for h in hops
    ]
    n_wp = len(waypoint_hops(campaign))
    return [rrb.Tabs(
        rrb.Vertical(
            rrb.Grid(*clouds, name=f"{campaign.runs} runs: settle (dark) and landing (light) "
                     "points − waypoint, north up, 95 % ellipses"),
            rrb.Horizontal(
                rrb.Spatial2DView(name="final errors",
                                  origin="/campaign/cdf/waypoints",
                                  visual_bounds=chart_bounds(min(n_wp, 1) + 1),
                                  background=PLOT_BACKGROUND),
                rrb.Spatial2DView(name="success (%) by runs",
                                  origin="/campaign/success", visual_bounds=chart_bounds(1),
                                  background=PLOT_BACKGROUND),
            ),
            rrb.TextDocumentView(name="Campaign statistics", origin="/campaign/statistics"),
            row_shares=[3, 2, 2],
            name="Campaign",
        ),
        *per_hop,
        cands,
        name="Campaign",
    )]
