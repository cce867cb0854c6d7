"""Command line: ``hopmission plan | inspect | validate | montecarlo | examples``.

Exit codes: 0 done; 2 invalid input (mission file, command line, unreadable recording) or an
output that cannot be written (checked before flying where it can be: a folder, a missing or
unwritable folder, the mission file itself; a full disk after); 3 a hop that cannot be planned
or flown; 130 interrupted (Ctrl-C), 143 terminated (SIGTERM), with no output file left
behind; 1 an internal error (set ``HOPMISSION_DEBUG=1`` for the traceback). Errors are one
line on stderr; ``--json`` prints only JSON on stdout. Python warnings and Rerun's own log
(``RUST_LOG``, unless set) are silenced, so that an error stays one line.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import re
import shlex
import signal
import sys
import time
import warnings
from pathlib import Path

from hopmission import __version__

from ..interrupts import deferred

__all__ = ["main", "format_table", "format_campaign"]

EXIT_CODES = "exit codes: 0 done, 2 invalid input, 3 a hop that cannot be planned or flown\n"

EXAMPLES = """\
examples:
  hopmission examples --copy missions                   # the bundled example missions, here
  hopmission plan missions/paper-case-1.yaml            # fly one, write paper-case-1.rrd
  hopmission inspect paper-case-1.rrd                   # its hop table, from the recording
  hopmission validate missions/paper-case-3.yaml        # check a mission file only
  hopmission montecarlo missions/mars-points-traverse.yaml --runs 1000 --seed 1

Each command has its own examples: hopmission COMMAND --help
""" + "\n" + EXIT_CODES

#: The examples of each subcommand's --help.
COMMAND_EXAMPLES = {
    "plan": """\
  hopmission plan missions/paper-case-1.yaml                 # table; writes paper-case-1.rrd here
  hopmission plan missions/lunar-heightmap-traverse.yaml -o lunar.rrd --spawn   # and view it
  hopmission plan missions/mars-points-traverse.yaml --json --no-record > mars.json
  hopmission plan missions/mars-points-traverse.yaml --seed 4879600830898846275
      # on a mission with dispersions: replays the montecarlo run with that seed
  hopmission plan MISSION.yaml --variant imu-only --seed 77   # a run of its campaign
""",
    "inspect": """\
  hopmission inspect paper-case-1.rrd                   # the hop table, no re-simulation
  hopmission inspect paper-case-1.rrd --json            # the JSON summary, as plan --json
  hopmission inspect mars-points-traverse-montecarlo.rrd --campaign   # campaign statistics
""",
    "validate": """\
  hopmission validate missions/paper-case-3.yaml
      # ok: paper-case-3: 1 hop(s) over profile terrain (...), or one line naming the
      # file, line and field that is wrong (exit 2)
  for f in missions/*.yaml; do hopmission validate "$f" || break; done
""",
    "montecarlo": """\
  hopmission montecarlo missions/mars-points-traverse.yaml --runs 1000 --seed 1
  hopmission montecarlo missions/lunar-heightmap-traverse.yaml --runs 200 --workers 2 --no-record
  hopmission montecarlo missions/mars-points-traverse.yaml --runs 200 --json --rows > runs.json
  hopmission montecarlo MISSION.yaml --runs 100000 --scheduler tcp://host:8786   # Dask cluster
  hopmission montecarlo MISSION.yaml --runs 200 --variant imu+beacon   # one of its variants
  hopmission montecarlo MISSION.yaml --runs 200 --variant all   # each variant in turn
""",
    "schema": """\
  hopmission schema > hopmission.schema.json
      # then, at the top of a mission file (VS Code with the YAML extension):
      # yaml-language-server: $schema=hopmission.schema.json
  hopmission schema --summary plan > summary.schema.json   # what plan --json prints
""",
    "examples": """\
  hopmission examples                       # list the bundled missions
  hopmission examples --copy missions       # write them, with their terrain data, to missions/
  hopmission plan missions/paper-case-1.yaml
""",
}


def _epilog(command):
    return "examples:\n" + COMMAND_EXAMPLES[command] + "\n" + EXIT_CODES


def _sub(sub, name, help_text, description=None):
    return sub.add_parser(name, help=help_text, description=description or help_text,
                          epilog=_epilog(name),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _parser():
    p = argparse.ArgumentParser(
        prog="hopmission",
        description="Mission planner for thruster-assisted planetary hopping robots: GENEX "
        "impact-angle guidance (Mondal & Upadhyay 2024), impact angles chosen from the "
        "predicted bounce drift, Rerun recordings.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"hopmission {__version__}")
    sub = p.add_subparsers(dest="command", required=True,
                           metavar="{plan,inspect,validate,montecarlo,examples}")
    _plan_parser(sub)
    _inspect_parser(sub)
    _validate_parser(sub)
    _montecarlo_parser(sub)
    _examples_parser(sub)
    _schema_parser(sub)
    return p


def _plan_parser(sub):
    """``hopmission plan``'s arguments."""
    pp = _sub(sub, "plan", "plan and fly a mission, write its recording")
    pp.add_argument("mission", help="mission file (YAML)")
    pp.add_argument("-o", "--output", metavar="OUT.rrd",
                    help="recording to write (default: <mission file stem>.rrd here)")
    pp.add_argument("--json", action="store_true", help="print the JSON summary only")
    pp.add_argument("--seed", type=int, default=None, metavar="N",
                    help="for a mission with dispersions: (or navigation: and no variants), "
                    "the seed of one montecarlo run to replay (without it, the nominal "
                    "mission is flown); otherwise the seed "
                    "reported in the summary (default: the mission's seed, else 0)")
    pp.add_argument("--spawn", action="store_true",
                    help="open the recording in the Rerun viewer (a warning on stderr when no "
                    "viewer can start: no display, or no rerun executable)")
    pp.add_argument("--vertical-exaggeration", type=float, default=1.0, metavar="K",
                    help="draw the heights ×K in the recording's 3-D view (default 1)")
    pp.add_argument("--no-record", action="store_true", help="write no recording")
    pp.add_argument("--variant", default=None, metavar="LABEL",
                    help="fly only the variant with this label (with --seed: replay a run of "
                    "that variant's campaign, montecarlo --variant LABEL)")
    pp.add_argument("--workers", type=int, default=None, metavar="K",
                    help="processes that plan a hop's independent candidates (an approach's "
                    "via sites), this one included (default: all cores; the plan is the same "
                    "for any K)")
    pp.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    pp.add_argument("--verify", choices=("mujoco",), default=None,
                    help="settle every hop's planned landing again with MuJoCo and print the "
                         "two rest points side by side (needs the mujoco extra)")


def _inspect_parser(sub):
    """``hopmission inspect``'s arguments."""
    pi = _sub(sub, "inspect", "print the hop table stored in a recording")
    pi.add_argument("recording", help="recording written by `hopmission plan` (.rrd)")
    pi.add_argument("--json", action="store_true", help="print the JSON summary only")
    pi.add_argument("--campaign", action="store_true",
                    help="a montecarlo recording: the campaign's statistics instead of the "
                    "nominal hop table")


def _validate_parser(sub):
    """``hopmission validate``'s arguments."""
    pv = _sub(sub, "validate", "check a mission file without flying it")
    pv.add_argument("mission", help="mission file (YAML)")


def _montecarlo_parser(sub):
    """``hopmission montecarlo``'s arguments."""
    pm = _sub(sub, "montecarlo", "dispersion campaign: fly the plan N times with random "
              "errors (the mission's dispersions:)")
    pm.add_argument("mission", help="mission file (YAML)")
    pm.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    pm.add_argument("--seed", type=int, default=None, metavar="S",
                    help="campaign seed (default: the mission's seed, else 0)")
    pm.add_argument("--workers", type=int, default=None, metavar="K",
                    help="local worker processes (default: all cores)")
    pm.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="Dask scheduler address, e.g. tcp://host:8786 (needs the "
                    "hopmission[cluster] extra)")
    pm.add_argument("-o", "--output", metavar="OUT.rrd",
                    help="recording to write (default: <mission file stem>-montecarlo.rrd here)")
    pm.add_argument("--no-record", action="store_true", help="write no recording")
    pm.add_argument("--vertical-exaggeration", type=float, default=1.0, metavar="K",
                    help="draw the heights ×K in the recording's 3-D view (default 1)")
    pm.add_argument("--json", action="store_true", help="print the JSON summary only")
    pm.add_argument("--rows", action="store_true",
                    help="with --json: also every run's per-hop figures and seed")
    pm.add_argument("--variant", default=None, metavar="LABEL",
                    help="fly the variant of the mission with this label (a mission with "
                    "variants flies one campaign per variant); 'all': each variant in turn, "
                    "one table and one recording (<stem>-<label>-montecarlo.rrd) each; with "
                    "--json, {\"variants\": [summary, ...]}")
    pm.add_argument("-q", "--quiet", action="store_true", help="no progress bar on stderr")


def _examples_parser(sub):
    """``hopmission examples``'s arguments."""
    pe = _sub(sub, "examples", "list the example missions that come with hopmission, or copy "
              "them (with their terrain data) to a folder",
              description="List the example missions that come with hopmission (name and "
              "description), or with --copy write them, with the data/ files they read, to a "
              "folder (created if needed). Existing files are never overwritten unless --force "
              "is given: the copy is refused as a whole, before anything is written.")
    pe.add_argument("--copy", metavar="DIR", default=None,
                    help="write every example mission and its data below DIR")
    pe.add_argument("--force", action="store_true",
                    help="with --copy: overwrite files that exist already")


def _schema_parser(sub):
    """``hopmission schema``'s arguments."""
    s = _sub(sub, "schema", "print the mission file's JSON Schema (draft 2020-12)",
             description="Print the JSON Schema (draft 2020-12) of a mission file on stdout: "
             "every key, its type, range, default and meaning, from the key declarations "
             "`validate` checks with. Editors that read JSON Schema (VS Code's YAML extension "
             "and others) then complete and check mission files; `validate` still gives the "
             "line-numbered errors and the checks across keys.")
    s.add_argument("--summary", choices=("plan", "campaign"),
                   help="print instead the JSON Schema of the JSON summary of `plan --json` "
                        "(and `inspect --json`) or of `montecarlo --json`")


def format_table(summary):
    """The human-readable hop table of a JSON summary."""
    from .tables import hop_table

    hops = summary["hops"]
    lines = [
        f"mission {summary['mission']}  g = {summary['gravity']:g} m/s²  {_counts(hops)}"
        + (f"  recording {summary['recording']}" if summary.get("recording") else ""),
        *([f"a dispersed campaign run replayed (run seed {summary['seed']}"
           + (f", variant {summary['variant']}" if summary.get("variant") else "")
           + "): its launch errors, not the nominal mission"] if summary.get("replay") else []),
        *hop_table(summary),
    ]
    kinds = {h.get("kind") for h in hops}
    if kinds & {"via", "route"}:
        lines.append("kind: waypoint = onto the waypoint"
                     + (", via = onto an approach's via site" if "via" in kinds else "")
                     + (", route = onto a site inserted by routing" if "route" in kinds else ""))
    return "\n".join(lines)


def _counts(hops):
    """``8 waypoints, 15 hops`` (per variant when the mission has several)."""
    runs = {}
    for h in hops:
        runs.setdefault(h.get("variant"), []).append(h)
    per = next(iter(runs.values()), [])
    hops = f"{len(per)} hop{'s' * (len(per) != 1)}"
    if any(h.get("waypoint") is None for h in per):  # an older summary: hops only
        text = hops
    else:
        n_wp = len({h["waypoint"] for h in per})
        text = f"{n_wp} waypoint{'s' * (n_wp != 1)}, {hops}"
    return text + (f" in each of {len(runs)} variants" if len(runs) > 1 else "")


class _Fail(Exception):
    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


def _load(path):
    from ..errors import MissionError
    from ..mission import load_mission

    try:
        return load_mission(path)
    except MissionError as exc:
        raise _Fail(2, str(exc)) from None


MAX_SEED = 2**63 - 1
"""Largest ``--seed`` (seeds are stored as 64-bit signed integers in the recording)."""
MAX_WORKERS = 256
"""Most ``--workers`` (local processes)."""
PROGRESS_AFTER = 2.0
"""Seconds after which a run without a terminal on stderr reports its progress there, one
line per hop (``plan``) or per chunk of the runs (``montecarlo``: a tenth of them, within
:func:`~hopmission.planner.execute.campaign.chunk_size`'s bounds); the environment variable
``HOPMISSION_PROGRESS_AFTER`` overrides it."""


def _progress_after():
    try:
        return float(os.environ.get("HOPMISSION_PROGRESS_AFTER", PROGRESS_AFTER))
    except ValueError:
        return PROGRESS_AFTER


def _check_workers(args):
    if args.workers is not None and args.workers < 1:
        raise _Fail(2, f"--workers: must be an integer >= 1, got {args.workers}")
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise _Fail(2, f"--workers: at most {MAX_WORKERS}, got {args.workers}")
_SCHEDULER = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)"
                        r":(\d{1,5})")


def _output(args, default_name, mission=None):
    """The recording path of ``-o`` (or the default), refused unless it can be written: ends in
    ``.rrd``, is not a folder, its folder exists and takes a new file, it is not the mission.

    The path is kept as the user gave it (the default: ``default_name``, in the current
    folder), so the table's first line, the JSON's ``recording`` and the summary stored in the
    file name it the same way whether ``-o`` was given or not."""
    if args.output is not None and not args.output.strip():
        raise _Fail(2, "--output: empty file name")
    out = Path(args.output) if args.output else Path(default_name)
    if out.suffix != ".rrd":
        raise _Fail(2, f"--output: {out} must end in .rrd")
    folder = out.parent
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(out.name)) > limit:
        raise _Fail(2, f"--output: the file name is longer than {limit} bytes")
    try:
        return _check_output(out, folder, mission)
    except OSError as exc:  # a path the checks themselves cannot stat
        raise _Fail(2, f"--output: {out}: {exc.strerror or exc}") from None


def _check_output(out, folder, mission):
    if not folder.exists():
        raise _Fail(2, f"--output: folder {folder} does not exist")
    if not folder.is_dir():
        raise _Fail(2, f"--output: {folder} is not a folder")
    if out.is_dir():
        raise _Fail(2, f"--output: {out} is a folder")
    if out.exists() and not out.is_file():
        raise _Fail(2, f"--output: {out} exists and is not a regular file")
    if mission is not None and (out.resolve() == Path(mission).resolve() or (
            out.exists() and os.path.samefile(out, mission))):
        raise _Fail(2, f"--output: {out} is the mission file itself; choose another name")
    from .record.atomic import temp_path

    probe = temp_path(out)
    try:  # the folder must take a new file (root passes any permission test, not this)
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        os.unlink(probe)
    except OSError as exc:
        raise _Fail(2, f"--output: cannot write in folder {folder}: "
                    f"{exc.strerror or exc}") from None
    return out


def _write(result, out, **kw):
    from .record import write_recording

    try:
        write_recording(result, out, **kw)
    except OSError as exc:
        raise _Fail(2, f"cannot write the recording {out}: {exc.strerror or exc}") from None


def _check_seed(seed):
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise _Fail(2, f"--seed: must be an integer >= 0 and < 2**63, got {seed}")


def _check_exaggeration(args):
    k = args.vertical_exaggeration
    if not (math.isfinite(k) and k > 0.0):
        raise _Fail(2, f"--vertical-exaggeration: must be a number > 0, got {k:g}")


def _cmd_plan(args):
    from hopmission.guidance import InfeasibleHop

    from ..errors import MissionError
    from ..execute.run import run_mission

    _check_seed(args.seed)
    _check_workers(args)
    mission = _load(args.mission)
    _check_exaggeration(args)
    label = args.variant
    stem = Path(args.mission).stem + ("" if label is None else f"-{_slug(label)}")
    if label is not None:
        chosen = _variant(mission, label)
        if args.seed is not None and (chosen.mission.dispersions is not None
                                      or chosen.mission.navigation is not None):
            mission = chosen.mission  # a run of that variant's campaign
        else:
            mission = dataclasses.replace(mission, variants=(chosen,))
    if not args.no_record:
        _output(args, f"{stem}.rrd", args.mission)  # check before flying
    if args.verify == "mujoco":
        from ..world import mujoco_engine

        if not mujoco_engine.available():
            raise _Fail(2, "--verify mujoco needs the MuJoCo extra: pip install "
                        "'hopmission[mujoco]'")
    progress = _hop_progress(args.quiet)
    try:
        if args.seed is not None and (mission.dispersions is not None or (
                mission.navigation is not None and not mission.variants)):
            from ..execute.campaign import replay_run

            result = replay_run(mission, args.seed)
            if label is not None:
                result.meta["variant"] = label
        else:
            result = run_mission(mission, seed=args.seed, progress=progress,
                                 workers=args.workers)
    except InfeasibleHop as exc:
        raise _Fail(3, f"{exc}") from None
    except MissionError as exc:
        raise _Fail(2, f"{exc}") from None
    check = None
    if args.verify == "mujoco":  # before the recording: its rename ends what Ctrl-C can stop
        from ..execute.verify import verify_mujoco

        if progress is not None:
            progress("verify: settling every hop again with MuJoCo")
        check = verify_mujoco(result)
    out = None if args.no_record else _output(args, f"{stem}.rrd", args.mission)
    with deferred(deliver=False):  # from here on, an interrupt stops only the write
        if out is not None:
            _write(result, out, vertical_exaggeration=args.vertical_exaggeration)
        summary = result.summary(recording=None if out is None else str(out))
        if check is not None:
            summary["verify"] = check.summary()
        for w in summary["warnings"]:
            _warn(w)
        if args.json:
            print(json.dumps(summary, indent=2))
        else:
            print(format_table(summary))
            if check is not None:
                print()
                print(check.table())
        if args.spawn:
            _spawn(out)
    return 0


def _warn(message):
    print(f"hopmission plan: warning: {message}", file=sys.stderr)


def _no_display():
    """True where a viewer window cannot open: X11/Wayland systems without a display."""
    if sys.platform in ("win32", "darwin"):
        return False
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _spawn(out):
    """Open ``out`` in the viewer, or say on stderr why it cannot be (the run still succeeds)."""
    if out is None:
        _warn("--spawn: nothing to open with --no-record")
        return
    if _no_display():
        _warn(f"--spawn: no display (DISPLAY and WAYLAND_DISPLAY are unset), the viewer cannot "
              f"start; open the recording where there is one: rerun {shlex.quote(str(out))}")
        return
    from .record import RecordingError, spawn_viewer

    try:
        spawn_viewer(out)
    except RecordingError as exc:
        _warn(f"--spawn: {exc}")


def _cmd_inspect(args):
    from .inspect import (
        CAMPAIGN_ENTITY,
        SUMMARY_ENTITY,
        NotACampaign,
        RecordingError,
        read_summary,
    )

    try:
        summary = read_summary(args.recording, CAMPAIGN_ENTITY if args.campaign else SUMMARY_ENTITY)
    except NotACampaign:
        raise _Fail(2, f"{args.recording} is a plan recording, not a campaign's: drop --campaign "
                    f"(hopmission inspect {shlex.quote(args.recording)})") from None
    except RecordingError as exc:
        raise _Fail(2, str(exc)) from None
    try:
        text = (json.dumps(summary, indent=2) if args.json
                else (format_campaign if args.campaign else format_table)(summary))
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        raise _Fail(2, f"{args.recording}: the summary in it is malformed "
                    f"({type(exc).__name__})") from None
    print(text)
    return 0


def _cmd_validate(args):
    m = _load(args.mission)
    t = m.terrain
    hops = len(m.waypoints) - 1
    variants = f", {len(m.variants)} variants" if m.variants else ""
    spec = m.terrain_spec
    raster = ""
    if "map" in spec:  # a raster heightmap: what was read of it
        i0, i1, j0, j1 = spec["window_grid"]
        n = spec["decimate"]
        raster = (f"; read {(j1 - j0) // n + 1} x {(i1 - i0) // n + 1} grid points of "
                  f"{Path(spec['file']).name} ({spec['crs']})"
                  + (f", one in {n} along each axis (decimate: {n})" if n > 1 else ""))
    print(f"ok: {m.name}: {hops} hop(s) over {t.kind} terrain ({t.n_patches} patches), "
          f"g = {m.gravity:g} m/s²{variants}{raster}")
    return 0


def _hop_progress(quiet):
    """``progress(message)`` printing a line per hop on stderr, with the time so far: always
    on a terminal, else once the plan has taken :data:`PROGRESS_AFTER` seconds."""
    if quiet:
        return None
    after = 0.0 if sys.stderr.isatty() else _progress_after()
    t0 = time.perf_counter()

    def progress(msg):
        el = time.perf_counter() - t0
        if el >= after:
            print(f"[{el:6.1f} s] {msg}", file=sys.stderr, flush=True)

    return progress


def _progress_bar(quiet):
    """``progress(done, total)`` drawing a bar on stderr (when not a tty, a line per chunk, at
    most one per 10 %, once the campaign has taken :data:`PROGRESS_AFTER` seconds)."""
    if quiet:
        return None
    tty = sys.stderr.isatty()
    after = _progress_after()
    t0 = time.perf_counter()
    last = [-1]

    def progress(done, total):
        el = time.perf_counter() - t0
        frac = done / total
        if tty:
            n = int(30 * frac)
            eta = el / frac - el if frac > 0 else 0.0
            print(f"\r[{'#' * n}{'.' * (30 - n)}] {done}/{total} runs  {el:5.1f} s"
                  f"  eta {eta:5.1f} s", end="" if done < total else "\n", file=sys.stderr,
                  flush=True)
        elif int(10 * frac) > last[0] and el >= after:
            last[0] = int(10 * frac)
            print(f"montecarlo: {done}/{total} runs ({el:.1f} s)", file=sys.stderr, flush=True)

    return progress


def _pct(v):
    """A rate as a percentage, ``-`` where there is none."""
    return "-" if v is None else f"{100 * v:.1f} %"


def format_campaign(summary, mission="<mission>"):
    """The human-readable statistics of a campaign summary."""
    from .tables import campaign_table

    lines = [f"campaign {summary['mission']}: {summary['runs']} runs, seed {summary['seed']}"
             + (f"  recording {summary['recording']}" if summary.get("recording") else ""),
             *campaign_table(summary)]
    q = next((h.get("risk_quantile") for h in summary["hops"]), None)
    lines.append("miss, drift, final: over the runs (final = distance from the hop's target at "
                 "rest); final q pred: the plan's predicted "
                 + (f"p{100 * q:g}" if q is not None else "quantile")
                 + " of the final error (robust mode); settle 95% semi-axes: of the ellipse "
                 "holding 95 % of the settle points, and the angle of its major axis from east")
    tol = summary.get("tolerance")
    wps = summary.get("waypoints") or []
    if tol is not None and wps:
        lines.append(f"waypoints (within {tol:g} m): first try measured / predicted, "
                     "reached after corrections, corrections per run")
        for w in wps:
            name = f"W{w['waypoint']}" + (f" {w['waypoint_label']}" if w["waypoint_label"]
                                           else "")
            hist = ", ".join(f"{n}: {c}" for n, c in w["corrections"].items())
            mean, pred = w.get("corrections_mean"), w.get("predicted_corrections_mean")
            per = "" if mean is None or pred is None else (
                f" (mean {mean:.3f} / predicted {pred:.3f})")
            lines.append(f"  {name} hop {w['hop']}: first try {_pct(w['first_try_rate'])} / "
                         f"{_pct(w['predicted_first_try_rate'])}, reached "
                         f"{_pct(w['reached_rate'])}, corrections {{{hist}}}{per}")
    tot = summary.get("totals") or {}
    if tot.get("hops", {}).get("n"):
        f = {k: tot[k] for k in ("hops", "delta_v", "control_effort", "time")}

        def three(key, fmt, unit):
            return " / ".join("-" if f[key][q] is None else format(f[key][q], fmt)
                              for q in ("mean", "p95", "max")) + unit

        lines.append(f"per completed run (mean / p95 / max): hops {three('hops', '.2f', '')}, "
                     f"Δv {three('delta_v', '.2f', ' m/s')}, effort "
                     f"{three('control_effort', '.3g', ' m²/s³')}, time "
                     f"{three('time', '.1f', ' s')}")
    within = "" if tol is None else f"ended every waypoint within {tol:g} m, "
    lines.append(f"success {100 * summary['success_rate']:.1f} % (completed every hop, "
                 f"{within}met expect: on every hop onto a waypoint), completed "
                 f"{100 * summary['completed_rate']:.1f} %")
    for why, n in summary["failures"].items():
        lines.append(f"  {n} run(s) failed: {why}")
    w = summary.get("worst_run")
    if w is not None:
        what = (f"hop {w['hop']} settled {w['final_error']:.3f} m from its waypoint, the "
                "largest final error of any hop onto a waypoint" if w["completed"]
                else f"failed: {w['failure']}")
        lines.append(f"worst run {w['run']} ({what}); replay it with: hopmission plan "
                     f"{mission} --seed {w['seed']}")
    return "\n".join(lines)


def _slug(label):
    """A label as a file-name part (``imu+beacon`` → ``imu-beacon``)."""
    return re.sub(r"[^A-Za-z0-9._=-]+", "-", label).strip("-") or "variant"


def _variant(mission, label):
    """The variant of ``mission`` labelled ``label``; refused in one line (exit 2) when the
    mission has no variants or none with that label."""
    if not mission.variants:
        raise _Fail(2, f"--variant: {mission.source_name} has no variants")
    chosen = [v for v in mission.variants if v.label == label]
    if not chosen:
        labels = ", ".join(repr(v.label) for v in mission.variants)
        raise _Fail(2, f"--variant: {mission.source_name} has no variant labelled "
                    f"{label!r}; its variants are {labels}")
    return chosen[0]


def _campaign_mission(mission, args, label=None):
    """The mission a campaign flies: the variant ``label`` (default ``--variant``); refused in
    one line when a mission has variants and none is asked for, or when nothing in it is
    random (every run would be the same run)."""
    labels = ", ".join(repr(v.label) for v in mission.variants)
    base = mission
    label = args.variant if label is None else label
    if label is not None:
        mission = _variant(mission, label).mission
    elif mission.variants:
        raise _Fail(2, f"{mission.where('variants')}: a campaign flies one mission; this one "
                    f"has {len(mission.variants)} variants: pick one with --variant LABEL "
                    f"({labels})")
    d = mission.dispersions
    if (d is None or d.zero) and mission.navigation is None:
        raise _Fail(2, f"{base.where('dispersions')}: the mission has no dispersions, so "
                    "every run of a campaign would be the same run; add a dispersions: block "
                    "(standard deviations, e.g. dispersions: {launch_angle_deg: 1.0, "
                    "launch_speed: 0.1}), or fly it once with hopmission plan")
    return mission


def _cmd_montecarlo(args):
    from ..execute.campaign import MAX_RUNS

    if args.runs < 1:
        raise _Fail(2, f"--runs: must be an integer >= 1, got {args.runs}")
    if args.runs > MAX_RUNS:
        raise _Fail(2, f"--runs: at most {MAX_RUNS} runs, got {args.runs}")
    _check_workers(args)
    _check_seed(args.seed)
    if args.rows and not args.json:
        raise _Fail(2, "--rows: only with --json")
    if args.scheduler is not None and not _SCHEDULER.fullmatch(args.scheduler):
        raise _Fail(2, f"--scheduler: expected a Dask scheduler address such as "
                    f"tcp://host:8786 (tcp, tls, ws, wss or ucx), got {args.scheduler!r}")
    _check_exaggeration(args)
    loaded = _load(args.mission)
    if args.variant == "all" and not any(v.label == "all" for v in loaded.variants):
        if not loaded.variants:
            raise _Fail(2, f"--variant all: {loaded.source_name} has no variants")
        if args.output is not None:
            raise _Fail(2, "--output: with --variant all each variant writes its own "
                        "recording (<stem>-<label>-montecarlo.rrd); drop --output")
        labels = [v.label for v in loaded.variants]
        for label in labels:  # every refusal before the first campaign flies
            _campaign_mission(loaded, args, label)
        with contextlib.ExitStack() as tail:
            summaries = [_campaign(args, loaded, label, tail if i == len(labels) - 1 else None)
                         for i, label in enumerate(labels)]
            if args.json:
                print(json.dumps({"variants": summaries}, indent=2))
        return 0
    with contextlib.ExitStack() as tail:
        summary = _campaign(args, loaded, args.variant, tail)
        if args.json:
            print(json.dumps(summary, indent=2))
    return 0


def _campaign(args, loaded, label, tail=None):
    """Fly the campaign of ``loaded`` (its variant ``label``, or itself), write its
    recording, print its table (unless ``--json``) and return its summary.

    From the write on, an interrupt stops only the write (before its rename): for the
    command's last campaign (``tail``, the command's exit stack) until the command ends, for
    an earlier one until its table is printed, and then before the next campaign flies."""
    from hopmission.guidance import InfeasibleHop

    from ..errors import MissionError
    from ..execute.campaign import run_campaign

    mission = _campaign_mission(loaded, args, label)
    stem = Path(args.mission).stem + ("" if label is None else f"-{_slug(label)}")
    out = None if args.no_record else _output(args, f"{stem}-montecarlo.rrd", args.mission)
    try:
        c = run_campaign(mission, args.runs, seed=args.seed, workers=args.workers,
                         scheduler=args.scheduler, progress=_progress_bar(args.quiet))
    except InfeasibleHop as exc:
        raise _Fail(3, f"the nominal mission cannot be flown: {exc}") from None
    except MissionError as exc:
        raise _Fail(2, f"{exc}") from None
    if label is not None:
        c.meta["variant"] = label
    target = None if out is None else _output(args, out.name, args.mission)
    with contextlib.ExitStack() as here:
        (here if tail is None else tail).enter_context(deferred(deliver=tail is None))
        if target is not None:
            _write(c.nominal, target, campaign=c,
                   vertical_exaggeration=args.vertical_exaggeration)
        summary = c.summary(recording=None if out is None else str(out), rows=args.rows)
        if not args.json:
            replay = shlex.quote(args.mission) + ("" if label is None
                                                  else f" --variant {shlex.quote(label)}")
            print(format_campaign(summary, replay), flush=True)
    return summary


def _cmd_schema(args):
    if args.summary is not None:
        from .summary_schema import summary_schema

        schema = summary_schema(campaign=args.summary == "campaign")
    else:
        from .schema import mission_schema

        schema = mission_schema()
    print(json.dumps(schema, indent=2, ensure_ascii=False))
    return 0


def _cmd_examples(args):
    from hopmission.bundled import CopyRefused, copy_examples, list_examples

    if args.force and args.copy is None:
        raise _Fail(2, "--force: only with --copy DIR")
    if args.copy is None:
        found = list_examples()
        width = max(len(e.name) for e in found)
        for e in found:
            print(f"{e.name.ljust(width)}  {e.description}")
        print(f"\n{len(found)} missions; write them (with their data) to a folder with: "
              "hopmission examples --copy DIR")
        return 0
    try:
        written = copy_examples(args.copy, overwrite=args.force)
    except CopyRefused as exc:
        raise _Fail(2, f"--copy: {exc}") from None
    except OSError as exc:
        raise _Fail(2, f"--copy: cannot write to {args.copy}: {exc.strerror or exc}") from None
    n = sum(p.suffix == ".yaml" for p in written)
    first = Path(args.copy) / "paper-case-1.yaml"
    print(f"wrote {n} missions and {len(written) - n} data files to {args.copy}; try: "
          f"hopmission plan {shlex.quote(str(first))}")
    return 0


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread: unwinds like Ctrl-C (temporary files removed, the
    pool stopped), then exit 143."""


def _on_sigterm(signum, frame):
    raise _Terminated


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""The thread counts of numpy's BLAS the command line sets to 1 where they are not set."""


def single_threaded_blas():
    """Run numpy's BLAS on one thread unless the environment says otherwise (only before numpy
    is imported: it reads them then). The planner's linear algebra is on small matrices (the
    optimiser's subproblems, 3×3 and 15×15 filters), where BLAS threads only wait on each
    other -- a floor-bound plan took twice as long with them on a busy machine -- and a
    campaign already runs one process per core (its workers inherit this)."""
    if "numpy" in sys.modules:
        return
    for k in BLAS_THREADS:
        os.environ.setdefault(k, "1")


def main(argv=None):
    """Entry point of the ``hopmission`` console script; returns the exit code.

    Called with no ``argv`` (the command line itself), an interrupted or terminated run exits
    at once after its one line (:func:`os._exit`, 130 or 143): the outputs are already cleaned
    up, and the interpreter's exit hooks (a stopped process pool's among them) would only add
    noise to stderr."""
    if argv is None:
        single_threaded_blas()
    code = _main(argv)
    if argv is None and code in (130, 143):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _main(argv):
    args = _parser().parse_args(argv)
    os.environ.setdefault("RUST_LOG", "off")  # Rerun's logger, read when rerun is imported
    debug = bool(os.environ.get("HOPMISSION_DEBUG"))
    handlers = {}
    try:
        with warnings.catch_warnings():
            if not debug:
                warnings.simplefilter("ignore")
            if sys.platform != "win32" and _in_main_thread():
                handlers[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_sigterm)
                # a file size limit (ulimit -f) fails the write with EFBIG, not kills us
                handlers[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            return _dispatch(args)
    finally:
        for sig, old in handlers.items():
            signal.signal(sig, old)


def _in_main_thread():
    import threading

    return threading.current_thread() is threading.main_thread()


def _dispatch(args):
    try:
        return {"plan": _cmd_plan, "inspect": _cmd_inspect, "validate": _cmd_validate,
                "montecarlo": _cmd_montecarlo, "examples": _cmd_examples,
                "schema": _cmd_schema}[args.command](args)
    except _Fail as exc:
        print(f"hopmission {args.command}: error: {exc}", file=sys.stderr)
        return exc.code
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except _Terminated:
        print(f"hopmission {args.command}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"hopmission {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: one line unless debugging
        if os.environ.get("HOPMISSION_DEBUG"):
            raise
        print(f"hopmission {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(set HOPMISSION_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
