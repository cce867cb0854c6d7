"""Writing a mission run's recording: what goes into the file, in which order.

The pieces are the scene (:mod:`.scene`), the charts (:mod:`.charts`), the legend
(:mod:`.legend`) and the layout (:mod:`.layout`); the time series, the event log, the hop
figures and the summaries are logged here. The file is written atomically (:mod:`.atomic`).
"""

from __future__ import annotations

import json
import math
import uuid
from importlib import metadata
from pathlib import Path

import numpy as np
import rerun as rr

from ...interrupts import deferred
from ..inspect import APPLICATION_ID, CAMPAIGN_ENTITY, SUMMARY_ENTITY
from ..tables import campaign_table, hop_table
from . import atomic, charts, scene
from .adapter import arrow_colours, bar_chart, to_ns
from .camera import mission_extent, scene_size
from .common import (
    HOP_TIMELINE,
    TIMELINE,
    WAYPOINT,
    has_alpha,
    hop_colour,
    hop_colours,
    lighter,
    run_slugs,
    run_tag,
    waypoint_label,
)
from .layout import blueprint
from .legend import log_legend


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


def _log_static(rec, result, slugs, summary_text, extent, scales, vertical_exaggeration=1.0):
    m = result.mission
    size = scene_size(extent)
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
    mesh = scene.terrain_mesh(t, bounds, vertical_exaggeration=vertical_exaggeration)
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
        labels = [waypoint_label(i) for i in range(len(wps))]
        rec.log(
            path, rr.Points3D(P, labels=labels, colors=WAYPOINT, radii=0.012 * size), static=True
        )

    log_waypoints("/world/waypoints", m.waypoints)
    base_wp = np.array([np.asarray(w.position, float) for w in m.waypoints])
    for run, s in zip(result.runs, slugs, strict=True):
        wp = np.array([np.asarray(w.position, float) for w in run.mission.waypoints])
        if wp.shape != base_wp.shape or not np.array_equal(wp, base_wp):
            log_waypoints(f"/world/{s}/waypoints", run.mission.waypoints)
    scene.log_scale_bar(rec, result, vertical_exaggeration)
    log_legend(rec, result, mesh["mu_range"])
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


def _series(rec, path, t, k, values, name, colour, width=1.5):
    """One time-series entity: its style (static) and its samples on both timelines.

    ``values`` is ``(N,)`` for one line or ``(N, m)`` for ``m`` lines on the entity, with as
    many ``name``, ``colour`` and ``width`` (a list each).
    """
    colours = arrow_colours(colour) if isinstance(name, str) else arrow_colours(*colour)
    rec.log(path, rr.SeriesLines(names=name, colors=colours, widths=width), static=True)
    rec.send_columns(
        path,
        indexes=[
            rr.TimeColumn(TIMELINE, duration=to_ns(t)),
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
    tag = run_tag(run, k)
    p = f"{slug}/hop_{k}"
    pale = lighter(colour)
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


def _log_events(rec, run, slug):
    ev = list(run.events)
    if not ev:
        return
    pre = "" if run.label is None else f"[{run.label}] "
    rec.send_columns(
        f"/log/{slug}",
        indexes=[
            rr.TimeColumn(TIMELINE, duration=to_ns([e.time for e in ev])),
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
        colour = hop_colour(k, len(summary["hops"]))
        target = np.asarray(hs["target"], dtype=float)
        base = f"/world/campaign/hop_{k}"
        scat = f"/campaign/scatter/hop_{k}"
        spread = max([hs["settle_ellipse_95"]["semi_major"] or 0.0, 1e-3])
        centre, half = charts.scatter_frame(campaign, k)
        for name, key, ell, col in (
            ("settle", "settle", "settle_ellipse_95", colour),
            ("landing", "landing", "landing_ellipse_95", lighter(colour)),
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
            E = scene.ellipse_points(e)
            z = terrain.height(E[:, 0], E[:, 1])
            z = np.where(np.isfinite(z), z, np.nanmean(P[:, 2]))
            rec.log(f"{base}/{name}_ellipse_95",
                    rr.LineStrips3D([np.column_stack([E, z + 2 * lift])], colors=col,
                                    radii=max(0.0015 * size, 0.02 * spread)), static=True)
            rec.log(f"{scat}/{name}_ellipse_95",
                    rr.LineStrips2D([(E - target[:2]) * [1.0, -1.0]], colors=col,
                                    radii=0.008 * spread), static=True)
        charts.log_scatter_axes(rec, f"{scat}/axes", centre, half)
        # the waypoint unlabelled (a label would cover the cloud); the view's title names it
        rec.log(f"{scat}/waypoint", rr.Points2D([[0.0, 0.0]], colors=WAYPOINT,
                                                radii=0.03 * half), static=True)
        fe = d["final_error"][:, k]
        fe = fe[np.isfinite(fe)]
        if fe.size:
            counts, edges = np.histogram(fe, bins=min(40, max(5, int(math.sqrt(fe.size)))))
            rec.log(f"/campaign/histograms/hop_{k}/final_error",
                    bar_chart(counts, 0.5 * (edges[:-1] + edges[1:]), 0.9 * np.diff(edges),
                               colour), static=True)
    charts.log_campaign_charts(rec, campaign, [hop_colour(k, len(summary["hops"]))
                                         for k in range(len(summary["hops"]))])


def write_recording(result, path, campaign=None, *, vertical_exaggeration=1.0) -> Path:
    """Write the recording of a mission run to ``path`` (.rrd), atomically.

    The data go to a temporary file in the same folder (:func:`.atomic.temp_path`), the stream
    is disconnected (which writes the RRD footer), the file is synced and read back (its
    footer and manifest), and renamed onto ``path``: ``path`` appears only complete. Rerun only
    logs its I/O errors, so a short write is found by that check, a stalled one by the time
    bounds :data:`.atomic.OPEN_TIMEOUT` and :data:`.atomic.WRITE_TIMEOUT`, and either is raised
    as :class:`OSError` (``ENOSPC``, ``EFBIG``...). On any exception the temporary file is
    removed and an existing ``path`` is left as it was.

    A Ctrl-C (SIGINT) or SIGTERM stops the write at every instant before the rename: the
    handlers only note it while the file is written, and it is acted on between the steps,
    while Rerun's open and finish are waited for, and just before the rename
    (:mod:`hopmission.planner.interrupts`), so third-party code cannot swallow it. One that
    comes during or after the rename finds the recording in place and is acted on when the
    function returns (or by the caller's enclosing deferral).

    Parameters
    ----------
    result : hopmission.planner.execute.run.MissionResult
    path : str or os.PathLike
        Output file.
    campaign : hopmission.planner.execute.campaign.Campaign, optional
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
    with deferred() as interrupt:  # Ctrl-C and SIGTERM act between steps, not inside them
        _write(result, path, campaign, vertical_exaggeration, interrupt)
    return path


OPEN_GRACE = 2.0
"""Seconds an interrupted open of the recording file is given to end, so that the file it
creates exists when the write removes it."""


def _write(result, path, campaign, vertical_exaggeration, interrupt):
    """The body of :func:`write_recording`, inside its deferral of interrupts: every
    ``step()`` is a point where a Ctrl-C or SIGTERM that came stops the write."""
    step = interrupt.check
    tmp = atomic.temp_path(path)
    summary = result.summary(recording=str(path))
    summary_text = json.dumps(summary, indent=2)
    bp = blueprint(result, campaign, vertical_exaggeration=vertical_exaggeration)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    try:
        atomic.bounded(lambda: rec.save(tmp, default_blueprint=bp), tmp, "open",
                       atomic.open_timeout(), poll=step, grace=OPEN_GRACE)
        step()
        slugs = run_slugs(result)
        extent = mission_extent(result)
        size = scene_size(extent)
        scales = scene.arrow_scales(result, size)
        _log_static(rec, result, slugs, summary_text, extent, scales, vertical_exaggeration)
        step()
        alpha = has_alpha(result)
        for j, (run, s, cols) in enumerate(zip(result.runs, slugs, hop_colours(result),
                                                strict=True)):
            for h, colour in zip(run.hops, cols, strict=True):
                under = next((g.flight.r for g in result.runs[0].hops if g.index == h.index),
                             None) if j else None
                scene.log_hop_geometry(rec, run, s, h, colour, size, under)
                _log_hop_series(rec, run, s, h, colour, alpha)
                step()
            if run.hops:
                scene.log_robot(rec, run, s, size, scales)
            _log_events(rec, run, s)
            step()
        for base, _, entries in charts.candidate_groups(result):
            charts.log_candidates(rec, base, entries)
            step()
        _log_hop_figures(rec, result, slugs, summary["hops"])
        step()
        if campaign is not None:
            _log_campaign(rec, campaign, campaign.summary(recording=str(path)), size)
            step()
        atomic.bounded(rec.disconnect, tmp, "finish", poll=step)
        step()
        atomic.check_complete(tmp)
        atomic.commit(tmp, path, interrupt)
    except BaseException as exc:
        atomic.discard(rec, tmp, getattr(exc, "stalled", False))
        raise
