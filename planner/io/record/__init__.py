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
bar charts' tensors are built directly as arrow arrays (:mod:`.adapter`).

The robot is one entity per run (not per hop): between hops it rests where it settled, and a
per-hop entity would leave a frozen copy of the robot at the end of every earlier hop.

The candidate curves have no time axis. A time-series view always plots against the time
panel's active timeline, so curves logged on a ``gamma_f`` timeline would vanish from view
whenever ``mission_time`` is selected (and the other plots would vanish when it is not); a bar
chart view draws no abscissa labels. They are therefore drawn as line charts in 2-D views
(:func:`.charts.line_chart`): frame, γ_f ticks and labels, the curve, the chosen γ_f red and
named. One tab per hop (the first :data:`.layout.MAX_CANDIDATE_TABS`).

Readability is judged on screenshots of the real viewer (``docs/render.py``): Rerun has no
colour bar, so the legend is a 2-D view; the relief is shaded into the vertex colours
(:mod:`.scene`); the initial camera is placed by projecting the traverse (:mod:`.camera`).

The package is split by job: :mod:`.write` (what goes into the file), :mod:`.atomic` (the
temporary file, time bounds, the read-back and the rename), :mod:`.adapter` (the only module
that depends on how Rerun stores things), :mod:`.scene` and :mod:`.camera` (the 3-D view),
:mod:`.charts` and :mod:`.legend` (2-D views), :mod:`.layout` (the layout), :mod:`.common`
(timelines, palette, labels) and :mod:`.viewer`.
"""

from __future__ import annotations

from ..inspect import RecordingError
from .common import HOP_TIMELINE, TIMELINE, run_slugs
from .layout import blueprint
from .scene import MAX_MESH_PATCHES, terrain_mesh
from .viewer import spawn_viewer
from .write import write_recording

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
