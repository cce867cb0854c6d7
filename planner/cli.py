"""Command line: ``hopmission plan | inspect | validate`` (CONTRACTS §2).

Exit codes: 0 done; 2 invalid input (mission file, command line, unreadable recording);
3 a hop that cannot be planned or flown; 1 an internal error (set ``HOPMISSION_DEBUG=1`` for
the traceback). Errors are one line on stderr; ``--json`` prints only JSON on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

__all__ = ["main", "format_table"]

EXAMPLES = """\
examples:
  hopmission plan missions/paper-case-1.yaml            # fly it, write paper-case-1.rrd
  hopmission plan missions/lunar-heightmap-traverse.yaml -o lunar.rrd --json > lunar.json
  hopmission plan missions/mars-points-traverse.yaml --seed 7 --spawn   # and open the viewer
  hopmission inspect paper-case-1.rrd                    # the hop table, from the recording
  hopmission validate missions/paper-case-3.yaml        # check a mission file only

exit codes: 0 done, 2 invalid input, 3 a hop that cannot be planned or flown
"""


def _parser():
    p = argparse.ArgumentParser(
        prog="hopmission",
        description="Mission planner for thruster-assisted planetary hopping robots: GENEX "
        "impact-angle guidance (Mondal & Upadhyay 2024), impact angles chosen from the "
        "predicted bounce drift, Rerun recordings.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="{plan,inspect,validate}")
    pp = sub.add_parser("plan", help="plan and fly a mission, write its recording",
                        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    pp.add_argument("mission", help="mission file (YAML)")
    pp.add_argument("-o", "--output", metavar="OUT.rrd",
                    help="recording to write (default: <mission file stem>.rrd here)")
    pp.add_argument("--json", action="store_true", help="print the JSON summary only")
    pp.add_argument("--seed", type=int, default=None, metavar="N",
                    help="seed of the launch dispersion (default: the mission's seed, else 0)")
    pp.add_argument("--spawn", action="store_true", help="open the recording in the viewer")
    pp.add_argument("--no-record", action="store_true", help="write no recording")
    pp.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    pi = sub.add_parser("inspect", help="print the hop table stored in a recording")
    pi.add_argument("recording", help="recording written by `hopmission plan` (.rrd)")
    pi.add_argument("--json", action="store_true", help="print the JSON summary only")
    pv = sub.add_parser("validate", help="check a mission file without flying it")
    pv.add_argument("mission", help="mission file (YAML)")
    return p


def _fmt(v, nd=3):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def format_table(summary):
    """The human-readable hop table of a JSON summary (CONTRACTS §3)."""
    hops = summary["hops"]
    has_variants = any(h.get("variant") for h in hops)
    head = (["variant"] if has_variants else []) + [
        "hop", "target", "γ_f cmd", "γ_f", "miss m", "bounces", "drift m", "final m",
        "effort", "Δv m/s", "t s",
    ]
    rows = []
    for h in hops:
        tgt = "(" + ", ".join(f"{c:.1f}" for c in h["target"]) + ")"
        idx = f"{h['index']}" + ("*" if h.get("intermediate") else "")
        rows.append(([h.get("variant") or ""] if has_variants else []) + [
            idx, tgt, _fmt(h["impact_angle_cmd_deg"], 2), _fmt(h["impact_angle_deg"], 2),
            _fmt(h["miss"], 4), str(h["bounces"]), _fmt(h["drift"]), _fmt(h["final_error"]),
            _fmt(h["control_effort"], 2), _fmt(h["delta_v"], 2), _fmt(h["flight_time"], 2),
        ])
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    lines = [
        f"mission {summary['mission']}  g = {summary['gravity']:g} m/s²  "
        f"{len(hops)} hop(s)"
        + (f"  recording {summary['recording']}" if summary.get("recording") else ""),
        "  ".join(c.rjust(w) for c, w in zip(head, widths, strict=True)),
    ]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    if any(h.get("intermediate") for h in hops):
        lines.append("* intermediate hop inserted by routing")
    return "\n".join(lines)


class _Fail(Exception):
    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


def _load(path):
    from .errors import MissionError
    from .mission import load_mission

    try:
        return load_mission(path)
    except MissionError as exc:
        raise _Fail(2, str(exc)) from None


def _cmd_plan(args):
    from guidance import InfeasibleHop

    from .run import run_mission

    mission = _load(args.mission)
    progress = None
    if not args.quiet and sys.stderr.isatty():
        t0 = time.perf_counter()

        def progress(msg):
            print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    try:
        result = run_mission(mission, seed=args.seed, progress=progress)
    except InfeasibleHop as exc:
        raise _Fail(3, f"{exc}") from None
    out = None
    if not args.no_record:
        from .record import write_recording

        out = Path(args.output) if args.output else Path.cwd() / f"{Path(args.mission).stem}.rrd"
        if out.suffix != ".rrd":
            raise _Fail(2, f"--output: {out} must end in .rrd")
        if not out.parent.is_dir():
            raise _Fail(2, f"--output: folder {out.parent} does not exist")
        try:
            write_recording(result, out)
        except OSError as exc:
            raise _Fail(2, f"--output: cannot write {out}: {exc.strerror or exc}") from None
    summary = result.summary(recording=None if out is None else str(out))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_table(summary))
    if args.spawn and out is not None:
        from .record import RecordingError, spawn_viewer

        try:
            spawn_viewer(out)
        except RecordingError as exc:
            raise _Fail(2, f"--spawn: {exc}") from None
    return 0


def _cmd_inspect(args):
    from .inspect import RecordingError, read_summary

    try:
        summary = read_summary(args.recording)
    except RecordingError as exc:
        raise _Fail(2, str(exc)) from None
    print(json.dumps(summary, indent=2) if args.json else format_table(summary))
    return 0


def _cmd_validate(args):
    m = _load(args.mission)
    t = m.terrain
    hops = len(m.waypoints) - 1
    variants = f", {len(m.variants)} variants" if m.variants else ""
    print(f"ok: {m.name}: {hops} hop(s) over {t.kind} terrain ({t.n_patches} patches), "
          f"g = {m.gravity:g} m/s²{variants}")
    return 0


def main(argv=None):
    """Entry point of the ``hopmission`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        return {"plan": _cmd_plan, "inspect": _cmd_inspect, "validate": _cmd_validate}[
            args.command](args)
    except _Fail as exc:
        print(f"hopmission {args.command}: error: {exc}", file=sys.stderr)
        return exc.code
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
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
