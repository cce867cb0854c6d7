"""Fuzzing the input layer and the flight: no input gets a traceback, a hang or exit 1.

Two generators (hypothesis):

* **Mission files.** Each example mission (``missions/*.yaml``, ``missions/examples``) is cut
  to at most three waypoints and two variants and then mutated: values replaced by other types,
  NaN/inf, huge, tiny and range-edge numbers, raw YAML words (dates, tags, ``=``, ``<<``,
  broken syntax, unicode), shared and recursive nodes (YAML aliases), deleted and unknown keys,
  waypoints off the terrain or coincident, degenerate terrains (collinear points, one-station
  profiles, 1 x 1 heightmaps, bad grid files), restitution 0 and 1, odd settings; or the text
  itself is broken (bytes, BOM, several documents). Every file goes through the CLI --
  ``hopmission validate``, ``plan --json --no-record`` and, for some, ``plan -o`` into an empty
  folder -- and must exit 0, 2 or 3; an error is exactly one line on stderr and nothing on
  stdout; a success prints nothing on stderr and finite JSON; the output folder ends up empty
  or holding the recording only; every call finishes within :data:`TIME_BOUND` seconds.
* **Random hops.** One hop over a random terrain (flat, or a pit, cliff, sawtooth, valley or
  incline as a profile, a heightmap or survey points) with random γ_i, γ_f, distance, gravity,
  launch-speed mode, time to go, bounce and thruster settings, flown in-process through
  :func:`hopmission.run_mission`: it completes with finite figures -- a landing within
  :data:`MISS_TOL` of the aim when the thruster is unsaturated, and the energy relation
  ``V_land² = V_0² + 2 g (z_0 - z_land)`` (the lateral command does no work) -- or raises
  :class:`~hopmission.planner.errors.InfeasibleHop` / ``MissionError`` with one line.

Calls run in a forked worker process (the CLI's ``main`` with stdout and stderr captured, a
12 GiB address-space limit) that is killed and replaced when a call passes the time bound; a
sample of the mission files also runs through the installed ``hopmission`` executable. Every
outcome is counted; failures are collected (not raised at the first one) and the test fails at
the end listing them. Faults of the flight numerics that are known and outside the input layer
are listed in :data:`KNOWN` and counted, not failed.

Profiles (tests/profiles.py): the default is fast (a few dozen cases);
``--hypothesis-profile=long`` runs 5 000 mission files, 2 000 hops and 100 runs of the
executable, randomly seeded. ``--fuzz-report=DIR`` writes the counts (``DIR/<test>.json``) and
the YAML of every failing case there.
"""

from __future__ import annotations

import copy
import io
import json
import math
import multiprocessing
import os
import re
import resource
import shutil
import subprocess
import sys
import time
import traceback
import warnings
from collections import Counter
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from profiles import is_long

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted([*ROOT.glob("missions/*.yaml"), *ROOT.glob("missions/examples/*.yaml")])
LONG = is_long()
REPORT = None  # --fuzz-report DIR (tests/conftest.py), set by the fixture below
N_FILES = 5000 if LONG else 16
N_HOPS = 2000 if LONG else 8
N_EXECUTABLE = 100 if LONG else 1
#: The long profile draws hops from the whole documented input space; the default profile
#: from the ordinary part of it (3-120 m hops, g 0.5-15 m/s², γ_i 20-75°, γ_f -85 to -20°, no
#: fixed launch speed, no min_effort), so that CI stays fast and deterministic.
EXTREME = LONG
#: Longest any one call may take (s); past it the call counts as a hang.
TIME_BOUND = 60.0
#: Largest |landing - aim| of an unsaturated guided flight (m).
MISS_TOL = 0.05

#: Faults of the flight and planning numerics (not of the input layer), counted and reported,
#: not failed: (pattern of the outcome, what it is). None is known: the drift scan on a
#: sawtooth, the landing just past a sharp edge and the min_effort hover were fixed at their
#: cause and fail again if they recur.
KNOWN: list[tuple[str, str]] = []

FUZZ_SETTINGS = dict(deadline=None, database=None, derandomize=not LONG,
                     suppress_health_check=list(HealthCheck))


@pytest.fixture(autouse=True, scope="module")
def _report_folder(request):
    global REPORT
    REPORT = request.config.getoption("fuzz_report")


# ---- the worker process --------------------------------------------------------------------

def _serve(conn):
    """Child: run tasks ``("cli", argv, cwd)`` or ``("hop", text, base_dir)`` until EOF."""
    resource.setrlimit(resource.RLIMIT_AS, (12 << 30, 12 << 30))
    from hopmission.planner.io.cli import main

    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        warnings.resetwarnings()
        warnings.simplefilter("default")  # each warning shown, as in a fresh process
        if task[0] == "cli":
            _, argv, cwd = task
            os.chdir(cwd)
            out, err = io.StringIO(), io.StringIO()
            try:
                with redirect_stdout(out), redirect_stderr(err):
                    rc = main(argv)
            except SystemExit as exc:
                rc = exc.code
            except BaseException as exc:  # noqa: BLE001 - reported as a failure
                rc = f"raised {type(exc).__name__}: {exc}\n{traceback.format_exc()}"
            conn.send((rc, out.getvalue(), err.getvalue()))
        else:
            conn.send(_fly(task[1], task[2]))


def _fly(text, base_dir):
    """Child: fly one hop mission in-process; ``(outcome, detail)``."""
    from hopmission import run_mission
    from hopmission.planner.errors import InfeasibleHop, MissionError
    from hopmission.planner.mission import parse_mission

    err = io.StringIO()
    try:
        with redirect_stderr(err):
            mission = parse_mission(text, source="hop.yaml", base_dir=base_dir)
            result = run_mission(mission)
            summary = result.summary(recording=None)
    except InfeasibleHop as exc:
        return _one_line_outcome("infeasible", exc)
    except MissionError as exc:
        return _one_line_outcome("mission", exc)
    except BaseException as exc:  # noqa: BLE001 - reported as a failure
        return "error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"
    if err.getvalue():
        return "error", f"wrote to stderr: {err.getvalue()}"
    bad = _non_finite(summary)
    if bad:
        return "error", f"non-finite figures in the summary at {bad}"
    g = mission.gravity
    checked = []
    for hop in result.hops:
        f = hop.flight
        if not f.landed:
            continue
        v0 = np.asarray(hop.launch_velocity, dtype=float)
        e0 = v0 @ v0 + 2 * g * (hop.start[2] - f.landing_position[2])
        e1 = f.landing_velocity @ f.landing_velocity
        if not abs(e1 - e0) <= 1e-4 * max(e0, 1.0):
            return "error", (f"energy: V_land² = {e1:.6g}, V_0² + 2 g Δz = {e0:.6g} (hop "
                             f"{hop.index})")
        saturated = mission.robot.max_lateral_accel is not None and np.max(
            np.hypot(f.u_v, f.u_h)) >= mission.robot.max_lateral_accel * (1 - 1e-9)
        if not saturated and f.miss > MISS_TOL:
            return "error", f"miss {f.miss:.4g} m > {MISS_TOL} m unsaturated (hop {hop.index})"
        checked.append(f.miss)
    return "ok", checked


def _one_line_outcome(kind, exc):
    msg = str(exc)
    if not msg or "\n" in msg:
        return "error", f"{kind} error message is not one line: {msg!r}"
    return kind, msg


def _non_finite(obj, path="$"):
    if isinstance(obj, dict):
        return next((b for k, v in obj.items() if (b := _non_finite(v, f"{path}.{k}"))), None)
    if isinstance(obj, list | tuple):
        return next((b for i, v in enumerate(obj) if (b := _non_finite(v, f"{path}[{i}]"))),
                    None)
    if isinstance(obj, float) and not math.isfinite(obj):
        return path
    return None


class Worker:
    """A forked child running tasks, replaced when a task passes the time bound or kills it."""

    def __init__(self):
        self._ctx = multiprocessing.get_context("fork")
        self._start()

    def _start(self):
        self.conn, child = self._ctx.Pipe()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # fork with threads
            self.proc = self._ctx.Process(target=_serve, args=(child,), daemon=True)
            self.proc.start()
        child.close()

    def call(self, task, timeout=TIME_BOUND):
        """``(result, seconds)``; result is ``("hang", None)`` or ``("died", code)`` on failure."""
        t0 = time.perf_counter()
        self.conn.send(task)
        if not self.conn.poll(timeout):
            self.close()
            self._start()
            return ("hang", None), time.perf_counter() - t0
        try:
            out = self.conn.recv()
        except EOFError:
            self.proc.join()
            code = self.proc.exitcode
            self._start()
            return ("died", code), time.perf_counter() - t0
        return out, time.perf_counter() - t0

    def restart(self):
        """A fresh child: a recording leaves Rerun's threads behind in the process."""
        self.close()
        self._start()

    def close(self):
        self.proc.kill()
        self.proc.join()
        self.conn.close()


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()


class Tally:
    """Counts of outcomes and the failures (with their inputs), reported at the end."""

    def __init__(self, name, folder):
        self.name, self.folder = name, folder
        self.counts: Counter = Counter()
        self.known: Counter = Counter()
        self.failures: list[tuple[str, str]] = []
        self.slowest = 0.0

    def fail(self, why, text):
        self.failures.append((why, text))
        if REPORT:  # written at once, for a long run to be watched
            out = Path(REPORT)
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{self.name}-{len(self.failures) - 1:04d}.yaml").write_text(
                "".join(f"# {ln}\n" for ln in why.splitlines()[:30]) + text)

    def tick(self, key):
        self.counts[key] += 1
        if REPORT and self.counts[key] % 100 == 0:
            self.write()

    def known_fault(self, message):
        for pattern, what in KNOWN:
            if re.search(pattern, message):
                self.known[what] += 1
                return True
        return False

    def write(self):
        report = {"counts": dict(self.counts), "known": dict(self.known),
                  "failures": len(self.failures), "slowest_s": round(self.slowest, 2),
                  "reasons": dict(Counter(why.splitlines()[0][:160] for why, _ in self.failures))}
        if REPORT:
            out = Path(REPORT)
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{self.name}.json").write_text(json.dumps(report, indent=2) + "\n")
        return report

    def finish(self):
        report = self.write()
        print(f"\n{self.name}: {json.dumps(report)}")
        assert not self.failures, (
            f"{len(self.failures)} failure(s); first: {self.failures[0][0][:2000]}\n--- input:\n"
            f"{self.failures[0][1][:3000]}")


# ---- mission files: bases and mutations ----------------------------------------------------

def _base(path):
    """An example mission as plain data, paths absolute, cut to <= 3 waypoints, <= 2 variants."""
    data = yaml.safe_load(path.read_text())
    t = data["terrain"]
    for key in ("file", "restitution"):
        if isinstance(t.get(key), str):
            t[key] = str((path.parent / t[key]).resolve())
    data["waypoints"] = data["waypoints"][:3]
    if "variants" in data:
        data["variants"] = data["variants"][:2]
        for v in data["variants"]:
            if "waypoints" in v:
                v["waypoints"] = v["waypoints"][:3]
    if isinstance(data.get("planner"), dict):
        data["planner"]["candidates"] = min(data["planner"].get("candidates", 5), 5)
    else:
        data["planner"] = {"candidates": 5}
    return data


BASES = [_base(p) for p in EXAMPLES]


class Raw(str):
    """A token written into the YAML text as it is (a placeholder during the dump)."""


RAW = ["2024-05-01", "2024-05-01 10:30:00", "=", "<<", ".nan", ".inf", "-.inf", ".NaN", "1e400",
       "-1e-400", "1e-320", "0x1F", "0o17", "0b101", "1_000", "190:20:30", "1:30.5", "~", "yes",
       "off", "On", "y", "1e3", "1E-3", "+.5", "0.", "-0", "007", "!!float 1", "!!str 3",
       "!!int '3'", "!!binary aGVsbG8=", "!!timestamp 2024-05-01", "!custom 3",
       "!!python/object/apply:os.system ['true']", "!!set {a, b}", "!!omap [a: 1]",
       "*undefined", "&a 3", "[1, 2", "{a: 1", "'open", "\"open", "@at", "`tick", "%pct",
       "é✓漢字", "\u202eevil", "a\u0000b", "\U0001F600", "|\n  block\n", ">-\n  folded\n",
       "- dash", "? key", "[]", "{}", "[[]]", "[.nan, 0]", "[1e308, 1e308]", "[0, 0, 0, 0]"]

NUMBERS = st.one_of(
    st.sampled_from([0, 0.0, -0.0, 1, -1, 1e-320, 5e-324, 1e-300, 1e-9, 1e-3, 0.999999, 1.0,
                     1.0000001, 89.999999, 90, -90, 360, 1000, 1e6, 1e6 + 1, 2**63, 1e300,
                     1e308, -1e308, math.nan, math.inf, -math.inf]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.floats(-100, 100),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=12),
                    st.sampled_from(RAW).map(Raw))
VALUES = st.one_of(SCALARS, st.lists(NUMBERS, max_size=4), st.lists(SCALARS, max_size=3),
                   st.dictionaries(st.text(max_size=6), SCALARS, max_size=2))

EDGES = {  # documented range edges and just past them
    ("gravity",): [1e-3, 100, 9.99e-4, 100.1, {"earth_fraction": 1e-4}, {"earth_fraction": 10}],
    ("robot", "launch_angle_deg"): [1e-6, 0.01, 89.99, 89.999999, 90],
    ("robot", "launch_speed"): [1e-6, 0.1, 1000, 1000.1, "seed", "ballistic"],
    ("robot", "max_lateral_accel"): [1e-300, 1e-3, 1000],
    ("robot", "max_launch_speed"): [1e-300, 0.5, 1000],
    ("robot", "thruster_elevation_deg"): [[-180, 180], [0, 1e-9], [89, 90], [-1, 1]],
    ("guidance", "time_to_go"): ["min_effort", "range", "planned"],
    ("guidance", "order"): [0, 6, 7],
    ("bounce", "model"): ["seed", "specular"],
    ("bounce", "stop_speed"): [1e-3, 1000, 0.01],
    ("bounce", "max_bounces"): [0, 1, 10**6],
    ("planner", "impact_angle_deg"): [-90, -1e-9, -89.999, -0.5, "auto"],
    ("planner", "impact_angle_range_deg"): [[-90, -89.999], [-1, -1e-9], [-90, -1e-9]],
    ("planner", "aim"): ["compensate", "waypoint"],
    ("planner", "max_landing_slope_deg"): [1e-9, 89.999],
    ("planner", "routing"): ["auto", "off"],
    ("terrain", "restitution"): [0, 1, 1.0, 1e-300, 1.0000001],
    ("dispersions", "start_position"): [100, 100.1],
    ("dispersions", "launch_speed"): [100, 100.1],
    ("seed",): [0, -1, 2**64, 10**40],
    ("description",): [Raw("2024-05-01"), Raw("="), "", "x" * 10000],
}


def _paths(tree, limit=2000):
    """(path, node) of the tree, each shared or recursive collection entered once."""
    out, seen, stack = [], set(), [((), tree)]
    while stack and len(out) < limit:
        path, node = stack.pop()
        out.append((path, node))
        if isinstance(node, dict | list):
            if id(node) in seen:
                continue
            seen.add(id(node))
            items = node.items() if isinstance(node, dict) else enumerate(node)
            stack.extend(((*path, k), v) for k, v in reversed(list(items)))
    return out


def _get(tree, path):
    for k in path:
        tree = tree[k]
    return tree


def _set(tree, path, value):
    if not path:
        return value
    parent = _get(tree, path[:-1])
    parent[path[-1]] = value
    return tree


@st.composite
def mutation(draw, tree, files):
    """Apply one mutation to ``tree`` (mutating it); return the tree."""
    paths = _paths(tree)
    kind = draw(st.sampled_from(["set", "set", "set", "delete", "unknown", "edge", "edge",
                                 "share", "recursive", "laughs", "waypoint", "terrain",
                                 "terrain", "variant"]))
    if not isinstance(tree, dict):
        kind = "set"
    if kind == "set":
        path, _ = paths[draw(st.integers(0, len(paths) - 1))]
        return _set(tree, path, draw(VALUES))
    if kind == "delete":
        cands = [p for p, _ in paths if p and isinstance(_get(tree, p[:-1]), dict | list)]
        if cands:
            path = cands[draw(st.integers(0, len(cands) - 1))]
            del _get(tree, path[:-1])[path[-1]]
        return tree
    if kind == "unknown":
        dicts = [n for _, n in paths if isinstance(n, dict)]
        target = dicts[draw(st.integers(0, len(dicts) - 1))]
        target[draw(st.sampled_from(["extra", "Gravity", "<<", "é", "1", ""]))] = draw(SCALARS)
        return tree
    if kind == "edge":
        key = draw(st.sampled_from(sorted(EDGES)))
        where = tree
        for k in key[:-1]:
            if not isinstance(where.get(k), dict):
                where[k] = {}
            where = where[k]
        where[key[-1]] = copy.deepcopy(draw(st.sampled_from(EDGES[key])))
        return tree
    if kind == "share":  # YAML anchor and alias: one node referred to twice
        a = draw(st.integers(0, len(paths) - 1))
        b = draw(st.integers(0, len(paths) - 1))
        if paths[b][0] and not _is_prefix(paths[b][0], paths[a][0]):
            _set(tree, paths[b][0], paths[a][1])
        return tree
    if kind == "recursive":
        lst: list = [1]
        lst.append(lst)
        tree[draw(st.sampled_from(["waypoints", "robot", "terrain", "extra"]))] = lst
        return tree
    if kind == "laughs":
        node: object = "lol"
        for _ in range(draw(st.integers(2, 7))):
            node = [node] * 10
        tree[draw(st.sampled_from(["description", "waypoints", "expect"]))] = node
        return tree
    if kind == "waypoint":
        wps = tree.get("waypoints")
        if not isinstance(wps, list) or not wps:
            return tree
        i = draw(st.integers(0, len(wps) - 1))
        how = draw(st.sampled_from(["far", "coincident", "z", "one", "many", "edge"]))
        if how == "far":
            wps[i] = [draw(st.sampled_from([1e5, -1e6, 1e6, 2e6])), 0]
        elif how == "coincident":
            wps.insert(i, copy.deepcopy(wps[i]))
        elif how == "z":
            at = wps[i]["at"] if isinstance(wps[i], dict) else wps[i]
            if isinstance(at, list) and len(at) >= 2:
                wps[i] = [at[0], at[1], draw(st.sampled_from([0.0, 1e-4, 1e6, -1e6]))]
        elif how == "one":
            del wps[1:]
        elif how == "many":
            wps.extend(copy.deepcopy(wps[-1:]) * draw(st.integers(1, 3)))
        else:
            wps[i] = [draw(st.floats(-300, 300)), draw(st.floats(-300, 300))]
        return tree
    if kind == "terrain":
        tree["terrain"] = copy.deepcopy(draw(st.sampled_from(files["terrains"])))
        if draw(st.booleans()):
            tree.pop("variants", None)
        return tree
    # variant
    vs = tree.setdefault("variants", [])
    if not isinstance(vs, list):
        return tree
    vs.append({"label": draw(st.sampled_from(["a", "b", "a", ""])),
               draw(st.sampled_from(["gravity", "robot", "planner", "terrain", "waypoints",
                                     "name", "seed"])): draw(VALUES)})
    return tree


def _is_prefix(a, b):
    return b[:len(a)] == a


def _dump(tree):
    """YAML text of the tree, with Raw tokens written as they are."""
    raws: list[str] = []

    def swap(node, memo):
        if id(node) in memo:
            return memo[id(node)]
        if isinstance(node, Raw):
            raws.append(str(node))
            return f"RAWTOKEN{len(raws) - 1}X"
        if isinstance(node, dict):
            out: dict = {}
            memo[id(node)] = out
            out.update({swap(k, memo): swap(v, memo) for k, v in node.items()})
            return out
        if isinstance(node, list):
            out_l: list = []
            memo[id(node)] = out_l
            out_l.extend(swap(v, memo) for v in node)
            return out_l
        return node

    text = yaml.safe_dump(swap(tree, {}), sort_keys=False, allow_unicode=True, width=100)
    for i in reversed(range(len(raws))):
        text = text.replace(f"RAWTOKEN{i}X", raws[i])
    return text


@st.composite
def mission_files(draw, files):
    """``(bytes of a mission file, label)``."""
    tree = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(0, 4))):
        tree = draw(mutation(tree, files))
    try:
        text = _dump(tree)
    except (yaml.YAMLError, RecursionError, ValueError):
        text = "name: x\n"
    data = text.encode("utf-8", "surrogatepass")
    how = draw(st.sampled_from(["plain"] * 12 + ["bom", "crlf", "bytes", "twice", "cut", "tab",
                                                 "empty", "latin1"]))
    if how == "bom":
        data = b"\xef\xbb\xbf" + data
    elif how == "crlf":
        data = data.replace(b"\n", b"\r\n")
    elif how == "bytes":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    elif how == "twice":
        data = data + b"---\n" + data
    elif how == "cut":
        data = data[:draw(st.integers(0, len(data)))]
    elif how == "tab":
        data = data.replace(b"  ", b"\t", 1)
    elif how == "empty":
        data = draw(st.sampled_from([b"", b"\n", b"---\n", b"~\n", b"[]\n", b"42\n", b"#\n"]))
    elif how == "latin1":
        data = text.encode("latin-1", "replace") + "é".encode("latin-1")
    return data, how


def _grid_files(folder):
    """Degenerate and hostile grid files, and the terrains that use them."""
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "one.npy", np.zeros((1, 1)))
    np.save(folder / "row.npy", np.zeros((1, 40)))
    np.save(folder / "two.npy", np.array([[0.0, 1.0], [2.0, 3.0]]))
    np.save(folder / "nan.npy", np.array([[0.0, np.nan], [0.0, 0.0]]))
    np.save(folder / "huge.npy", np.full((3, 3), 1e300))
    np.save(folder / "cliff.npy", np.where(np.arange(60)[None, :] < 30, 0.0, 40.0)
            * np.ones((40, 1)))
    np.save(folder / "bool.npy", np.ones((4, 4), bool))
    np.save(folder / "c.npy", np.ones((4, 4), complex))
    np.save(folder / "i8.npy", np.arange(64, dtype=np.int8).reshape(8, 8))
    np.save(folder / "mu0.npy", np.zeros((40, 60)))
    np.save(folder / "mu1.npy", np.ones((40, 60)))
    np.savez_compressed(folder / "z.npz", b=np.zeros((40, 60)))
    (folder / "junk.npz").write_bytes(np.random.default_rng(0).bytes(3000))
    (folder / "junk.npy").write_bytes(np.random.default_rng(1).bytes(3000))
    (folder / "empty.csv").write_text("")
    (folder / "ragged.csv").write_text("1,2,3\n4,5\n")
    (folder / "g.csv").write_text("\n".join(",".join(["0"] * 50) for _ in range(50)) + "\n")
    os.mkfifo(folder / "fifo.npy")
    hm = {"type": "heightmap", "cell_size": 2.0, "origin": [-20, -20]}
    terrains = [
        {"type": "points", "points": [[0, 0, 0], [10, 10, 0], [20, 20, 0]]},  # collinear
        {"type": "points", "points": [[0, 0, 0], [100, 0, 0], [0, 100, 0], [1e-9, 1e-9, 5]]},
        {"type": "points", "points": [[0, 0, 0], [0, 0, 1], [100, 0, 0], [0, 100, 0]]},
        {"type": "points", "points": [[-50, -50, 0], [200, -50, 0], [-50, 200, 0],
                                      [1e-7, 0, 0], [0, 1e-7, 0]]},
        {"type": "profile", "origin": [0, 0], "heading_deg": 0, "stations": [[0, 0]]},
        {"type": "profile", "origin": [0, 0], "heading_deg": 0, "stations": [[0, 0], [0, 1]]},
        {"type": "profile", "origin": [0, 0], "heading_deg": 0,
         "stations": [[-50, 0], [25, 0], [25.000001, 30], [300, 30]]},
        {"type": "profile", "origin": [0, 0], "heading_deg": 33, "half_width": 1e-9,
         "stations": [[-50, 0], [300, 0]]},
        {"type": "profile", "origin": [0, 0], "toward": [0, 0], "stations": [[0, 0], [9, 0]]},
        {"type": "profile", "origin": [0, 0], "heading_deg": 0,
         "stations": [[-50, 0], [300, 0]], "restitution": [1.0]},
        {"type": "flat", "restitution": 1.0},
        {"type": "flat", "restitution": 0},
        {"type": "flat", "z": 1e6},
    ]
    for name in ["one.npy", "row.npy", "two.npy", "nan.npy", "huge.npy", "cliff.npy",
                 "bool.npy", "c.npy", "i8.npy", "z.npz", "junk.npz", "junk.npy", "empty.csv",
                 "ragged.csv", "g.csv", "fifo.npy", "missing.npy"]:
        terrains.append({**hm, "file": str(folder / name)})
    terrains += [
        {**hm, "file": str(folder / "cliff.npy"), "restitution": str(folder / "mu0.npy")},
        {**hm, "file": str(folder / "cliff.npy"), "restitution": str(folder / "mu1.npy")},
        {**hm, "file": str(folder / "cliff.npy"), "restitution": str(folder / "two.npy")},
        {**hm, "file": str(folder / "cliff.npy"), "cell_size": [1e-3, 1e4]},
        {**hm, "file": str(folder / "cliff.npy"), "z_scale": 1e-6},
    ]
    return {"terrains": terrains}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return _grid_files(tmp_path_factory.mktemp("grids"))


_PROGRESS = re.compile(r"\[ *\d+\.\d s\] .*\n|montecarlo: \d+/\d+ runs \(.*\)\n")
"""A progress line (printed without a terminal once a run has taken a few seconds)."""


def _without_progress(err):
    """``err`` without its progress lines: what the contract is about."""
    return _PROGRESS.sub("", err) if isinstance(err, str) else err


def _check_cli(tally, worker, argv, cwd, text, out_dir=None):
    """Run one CLI call in the worker and check the contract; return the exit code."""
    res, dt = worker.call(("cli", argv, str(cwd)))
    rc, out, err = res if len(res) == 3 else (res[0], "", res[1])  # ("hang" | "died", code)
    err = _without_progress(err)
    tally.slowest = max(tally.slowest, dt)
    cmd = argv[0] + (" -o" if out_dir is not None else "")
    code = rc.split(":")[0] if isinstance(rc, str) else rc
    tally.counts[f"{cmd} exit {code}"] += 1
    if rc in ("hang", "died"):
        why = f"no answer within {TIME_BOUND} s" if rc == "hang" else f"died (exit code {err})"
        tally.fail(f"{' '.join(argv)}: {why}", text)
        for d in (out_dir, cwd):  # what a killed call left is not the next case's
            for p in d.iterdir() if d is not None else ():
                p.unlink() if p.is_file() else shutil.rmtree(p)
        return rc
    if rc not in (0, 2, 3):
        if isinstance(rc, int) and tally.known_fault(err):
            return rc
        tally.fail(f"{' '.join(argv)}: exit {rc!s:.3000}\nstderr: {err[:3000]}", text)
        return rc
    if rc == 0:
        if err:
            tally.fail(f"{' '.join(argv)}: exit 0 with stderr: {err[:2000]}", text)
        if argv[0] == "plan" and "--json" in argv:
            try:
                summary = json.loads(out, parse_constant=lambda c: (_ for _ in ()).throw(
                    ValueError(f"{c} in the JSON")))
            except ValueError as exc:
                tally.fail(f"{' '.join(argv)}: stdout is not finite JSON: {exc}", text)
            else:
                if bad := _non_finite(summary):
                    tally.fail(f"{' '.join(argv)}: non-finite number at {bad}", text)
    else:
        lines = err.splitlines()
        if len(lines) != 1 or not err.endswith("\n") or out:
            tally.fail(f"{' '.join(argv)}: exit {rc}, stderr of {len(lines)} lines, stdout "
                       f"{len(out)} chars: {err[:2000]!r}", text)
        elif not lines[0].startswith(f"hopmission {argv[0]}: error: "):
            tally.fail(f"{' '.join(argv)}: error line {lines[0]!r}", text)
        elif "Traceback" in err or "internal error" in err:
            tally.fail(f"{' '.join(argv)}: {lines[0]}", text)
    if out_dir is not None:
        worker.restart()
        left = sorted(p.name for p in out_dir.iterdir())
        expect = ["out.rrd"] if rc == 0 else []
        if left != expect:
            tally.fail(f"{' '.join(argv)}: exit {rc}, the output folder holds {left}", text)
        for p in out_dir.iterdir():
            p.unlink() if p.is_file() else shutil.rmtree(p)
    if any(cwd.iterdir()):
        tally.fail(f"{' '.join(argv)}: files written to the current folder: "
                   f"{sorted(p.name for p in cwd.iterdir())}", text)
        for p in cwd.iterdir():
            p.unlink() if p.is_file() else shutil.rmtree(p)
    return rc


def test_mutated_mission_files_through_the_cli(worker, files, tmp_path):
    tally = Tally("fuzz-missions", tmp_path)
    cwd, out_dir, mdir = tmp_path / "cwd", tmp_path / "out", tmp_path / "m"
    for d in (cwd, out_dir, mdir):
        d.mkdir()

    @settings(max_examples=N_FILES, **FUZZ_SETTINGS)
    @given(case=mission_files(files), record=st.integers(0, 3))
    def run(case, record):
        data, how = case
        tally.tick("files")
        tally.counts[f"form {how}"] += 1
        path = mdir / "case.yaml"
        path.write_bytes(data)
        text = data.decode("utf-8", "replace")
        rc = _check_cli(tally, worker, ["validate", str(path)], cwd, text)
        if rc != 0:
            return
        rc = _check_cli(tally, worker, ["plan", str(path), "--json", "--no-record"], cwd, text)
        if rc in (0, 3) and record == 0:
            _check_cli(tally, worker, ["plan", str(path), "-q", "-o", str(out_dir / "out.rrd")],
                       cwd, text, out_dir=out_dir)

    run()
    tally.finish()


def test_mission_files_through_the_executable(files, tmp_path):
    """A sample through the installed console script: exit codes, one line, nothing left."""
    exe = Path(sys.executable).with_name("hopmission")
    tally = Tally("fuzz-executable", tmp_path)
    out_dir = tmp_path / "out"
    out_dir.mkdir()

    @settings(max_examples=N_EXECUTABLE, **FUZZ_SETTINGS)
    @given(case=mission_files(files))
    def run(case):
        data, _ = case
        path = tmp_path / "case.yaml"
        path.write_bytes(data)
        text = data.decode("utf-8", "replace")
        tally.counts["files"] += 1
        try:
            p = subprocess.run([str(exe), "plan", str(path), "-o", str(out_dir / "out.rrd")],
                               capture_output=True, text=True, timeout=TIME_BOUND,
                               cwd=tmp_path, errors="replace")
        except subprocess.TimeoutExpired:
            tally.fail(f"no answer within {TIME_BOUND} s", text)
            return
        tally.counts[f"exit {p.returncode}"] += 1
        p.stderr = _without_progress(p.stderr)
        left = sorted(q.name for q in out_dir.iterdir())
        if p.returncode not in (0, 2, 3) and not tally.known_fault(p.stderr):
            tally.fail(f"exit {p.returncode}: {p.stderr[:2000]}", text)
        elif p.returncode != 0 and len(p.stderr.splitlines()) != 1:
            tally.fail(f"exit {p.returncode}, stderr: {p.stderr[:2000]!r}", text)
        elif left != (["out.rrd"] if p.returncode == 0 else []):
            tally.fail(f"exit {p.returncode}, the output folder holds {left}", text)
        for q in out_dir.iterdir():
            q.unlink()

    run()
    tally.finish()


# ---- random hops ---------------------------------------------------------------------------

def _profile_shape(kind, d, h, w, rng_pts):
    """Stations [s, z] of a terrain feature around the target at s = d."""
    s0, s1 = -40.0, d + 60.0
    if kind == "flat":
        return [[s0, 0.0], [s1, 0.0]]
    if kind == "incline":
        return [[s0, 0.0], [0.0, 0.0], [s1, h * (s1 / max(d, 1.0))]]
    if kind == "pit":  # a pit of depth h, width w, between start and target
        c = d / 2
        return [[s0, 0.0], [c - w, 0.0], [c - w / 2, -h], [c + w / 2, -h], [c + w, 0.0],
                [s1, 0.0]]
    if kind == "cliff":  # a step of height h just before the target
        c = d - min(w, d / 2)
        return [[s0, 0.0], [c, 0.0], [c + 1e-3 + w * 1e-3, h], [s1, h]]
    if kind == "valley":
        return [[s0, h], [d / 2, 0.0], [s1, h]]
    # sawtooth: teeth of period w, amplitude h
    n = max(2, min(200, int((s1 - s0) / max(w, 0.5))))
    s = np.linspace(s0, s1, n + 1)
    z = np.where(np.arange(n + 1) % 2 == 0, 0.0, h) + 0.01 * rng_pts[: n + 1]
    return [[float(a), float(b)] for a, b in zip(s, z, strict=True)]


@st.composite
def hop_missions(draw, folder):
    """``(YAML text of a one-hop mission, label)`` over a random terrain."""
    d = draw(st.floats(1.0, 200.0) | st.sampled_from([0.01, 0.5, 500.0]) if EXTREME
             else st.floats(3.0, 120.0))
    kind = draw(st.sampled_from(["flat", "incline", "pit", "cliff", "valley", "sawtooth"]))
    h = draw(st.floats(0.0, 40.0 if EXTREME else 15.0))
    w = draw(st.floats(0.5, 30.0))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    stations = _profile_shape(kind, d, h, w, rng.standard_normal(400))
    heading = draw(st.floats(-180, 180))
    ch, sh = math.cos(math.radians(heading)), math.sin(math.radians(heading))
    mu = draw(st.floats(0.05, 1.0) | st.just(1.0))
    form = draw(st.sampled_from(["profile", "profile", "heightmap", "points", "flat"]))
    s_arr = np.array([s for s, _ in stations])
    z_arr = np.array([z for _, z in stations])

    def f(s):
        return np.interp(s, s_arr, z_arr)

    if form == "flat" or kind == "flat":
        terrain = {"type": "flat", "z": draw(st.floats(-100, 100)), "restitution": mu}
        form = "flat"
    elif form == "profile":
        terrain = {"type": "profile", "origin": [0, 0], "heading_deg": heading,
                   "stations": stations, "half_width": 80, "restitution": mu}
    elif form == "heightmap":
        cell = draw(st.floats(0.25, 4.0))
        xs = np.arange(-50.0, d + 70.0 + cell, cell)
        ys = np.arange(-50.0, 50.0 + cell, cell)
        if xs.size * ys.size > 400_000:
            cell = math.sqrt((d + 120.0) * 100.0 / 400_000) * 1.01
            xs = np.arange(-50.0, d + 70.0 + cell, cell)
            ys = np.arange(-50.0, 50.0 + cell, cell)
        z = f(xs)[None, :] * np.ones((ys.size, 1))
        if draw(st.booleans()):
            z = z + 0.2 * h * rng.standard_normal(z.shape)
        name = folder / f"hm-{seed}-{xs.size}x{ys.size}.npy"
        np.save(name, z)
        heading, ch, sh = 0.0, 1.0, 0.0
        terrain = {"type": "heightmap", "file": str(name), "cell_size": cell,
                   "origin": [-50.0, -50.0], "restitution": mu}
    else:
        n = draw(st.integers(4, 120))
        pts = rng.uniform([-45, -45], [d + 55, 45], size=(n, 2))
        pts = np.vstack([pts, [[-50, -50], [d + 65, -50], [-50, 50], [d + 65, 50]]])
        zs = f(pts[:, 0]) + (0.1 * h * rng.standard_normal(len(pts)) if h else 0.0)
        heading, ch, sh = 0.0, 1.0, 0.0
        terrain = {"type": "points", "points": [[float(a), float(b), float(c)]
                                                for (a, b), c in zip(pts, zs, strict=True)],
                   "restitution": mu}
    lateral = draw(st.floats(-0.3, 0.3)) * (0 if form == "profile" else 1)
    start = [0.0, 0.0]
    target = [d * ch - lateral * sh, d * sh + lateral * ch]
    speeds = st.sampled_from(["ballistic", "ballistic", "seed"])
    robot = {"launch_angle_deg": draw(st.floats(5, 85) | st.sampled_from([0.5, 89.5])
                                      if EXTREME else st.floats(20, 75)),
             "launch_speed": draw(speeds | st.floats(0.5, 60.0) if EXTREME else speeds)}
    if draw(st.booleans()):
        robot["max_lateral_accel"] = draw(st.floats(0.05 if EXTREME else 1.0, 50.0))
    if draw(st.integers(0, 5)) == 0:
        robot["thruster_elevation_deg"] = sorted(draw(st.lists(st.floats(-180, 180),
                                                               min_size=2, max_size=2,
                                                               unique=True)))
    gamma_f = draw(st.sampled_from(["auto"]) | st.floats(-90 if EXTREME else -85,
                                                         -1 if EXTREME else -20))
    modes = ["planned", "planned", "range"] + ["min_effort"] * EXTREME
    mission = {
        "name": "hop", "gravity": draw(st.floats(0.1, 25.0) | st.floats(0.01, 0.1)
                                       | st.sampled_from([1e-3, 100.0]) if EXTREME
                                       else st.floats(0.5, 15.0)),
        "terrain": terrain, "robot": robot,
        "guidance": {"order": draw(st.integers(0, 6)),
                     "time_to_go": draw(st.sampled_from(modes))},
        "bounce": {"model": draw(st.sampled_from(["specular", "seed"])),
                   "stop_speed": draw(st.floats(0.05, 3.0)),
                   "max_bounces": draw(st.integers(0, 30))},
        "planner": {"impact_angle_deg": gamma_f, "candidates": draw(st.integers(2, 6)),
                    "aim": draw(st.sampled_from(["waypoint", "waypoint", "compensate"])),
                    "routing": draw(st.sampled_from(["off", "off", "auto"]))},
        "waypoints": [start, target],
    }
    label = (f"{form}/{kind} d={d:.3g} g={mission['gravity']:.3g} "
             f"ttg={mission['guidance']['time_to_go']}")
    return yaml.safe_dump(mission, sort_keys=False, width=100), label


def _keep_grids(text, folder):
    """The case's text, its heightmap copied to the report folder (the case's grids are
    removed after it) and the path in the text pointing there."""
    if not REPORT:
        return text
    out = Path(REPORT)
    out.mkdir(parents=True, exist_ok=True)
    for p in folder.glob("hm-*.npy"):
        if str(p) in text:
            shutil.copy(p, out / p.name)
            text = text.replace(str(p), str(out / p.name))
    return text


def test_random_hops_complete_or_refuse_in_one_line(worker, tmp_path):
    tally = Tally("fuzz-hops", tmp_path)
    folder = tmp_path / "grids"
    folder.mkdir()

    @settings(max_examples=N_HOPS, **FUZZ_SETTINGS)
    @given(case=hop_missions(folder))
    def run(case):
        text, label = case
        tally.tick("hops")
        (outcome, detail), dt = worker.call(("hop", text, str(folder)))
        tally.slowest = max(tally.slowest, dt)
        tally.counts[outcome] += 1
        if outcome == "ok":
            tally.counts["landings checked"] += len(detail)
        elif outcome == "hang":
            tally.fail(f"{label}: no answer within {TIME_BOUND} s", _keep_grids(text, folder))
        elif outcome == "died":
            tally.fail(f"{label}: the worker died (exit code {detail})",
                       _keep_grids(text, folder))
        elif outcome == "error" and not tally.known_fault(detail):
            tally.fail(f"{label}: {detail}", _keep_grids(text, folder))
        for p in folder.glob("hm-*.npy"):
            p.unlink()

    run()
    tally.finish()


VALLEY_HOP = """
name: hop
gravity: 100.0
terrain:
  type: profile
  origin: [0, 0]
  heading_deg: 0
  stations: [[-40.0, 23.444207216935617], [0.005, 0.0], [60.01, 23.444207216935617]]
  half_width: 80
  restitution: 0.1304747003073211
robot: {launch_angle_deg: %s, launch_speed: ballistic}
guidance: {order: 0, time_to_go: range}
bounce: {model: seed, stop_speed: 2.715328336353141, max_bounces: 26}
planner: {impact_angle_deg: auto, aim: waypoint, routing: 'off'}
waypoints: [[0.0, 0.0], [0.01, 0.0]]
"""


@pytest.mark.parametrize("launch_deg", [5.517426201284934, 0.5])
def test_a_found_one_centimetre_hop_into_a_valley_lands_on_the_far_slope(launch_deg, tmp_path):
    # found by the long profile: launched from the surface, the arc meets the far slope within
    # the first integrator step; that step used to end below the ground unnoticed, and the
    # robot flew under the valley for 7-13 s (the energy check caught it)
    outcome, detail = _fly(VALLEY_HOP % launch_deg, str(tmp_path))
    assert outcome == "ok", detail
    assert len(detail) == 1 and detail[0] < 1e-6  # the miss (m)
