"""Command-line and output-file faults: every run exits 0, 2 (bad input or environment, one
line) or 3 (a hop that cannot be flown), never 1, a traceback, a hang, or a partial or clobbered
file. Each test is the reproduction of a fault: a file size limit (RLIMIT_FSIZE, the
``ulimit -f`` of the shell) for a full disk, signals sent to a real process, FIFOs, paths that
cannot be written even by root, scheduler addresses and servers that are not Dask."""

import json
import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hopmission.planner.errors import MissionError
from hopmission.planner.io import cli
from hopmission.planner.io.inspect import read_summary
from hopmission.planner.io.record import atomic, write

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

DISPERSED = "dispersions: {launch_angle_deg: 1.0, launch_speed: 0.1}\n"

FLAT = """\
name: {name}
gravity: 1.62
terrain: {{type: flat, restitution: 0.5}}
robot: {{launch_angle_deg: 50}}
planner: {{routing: off, impact_angle_deg: {gf}}}
waypoints: [[0, 0], [30, 0], [55, 10]]
"""


def mission(folder, name="hop", gf=-70, suffix=".yaml", dispersed=False):
    """A flat 2-hop mission file; ``dispersed``: with launch errors, for a campaign (one of
    a mission without them is refused)."""
    p = Path(folder) / f"{name}{suffix}"
    p.write_text(FLAT.format(name=name, gf=gf) + (DISPERSED if dispersed else ""))
    return p


def hopmission(args, cwd, fsize=None, timeout=120, **kw):
    """Run the console command in a fresh process; ``fsize`` bytes is its file size limit."""
    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    if fsize is not None and "env" not in kw:  # a stalled open gives up in 2 s, not 10
        kw["env"] = dict(os.environ, HOPMISSION_OPEN_TIMEOUT="2")
    return subprocess.run([sys.executable, "-m", "hopmission", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, preexec_fn=limit,
                          **kw)


def one_line(err, *needles):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hopmission ") and "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def temp_files(folder):
    return sorted(p.name for p in Path(folder).iterdir() if p.name.endswith(".tmp"))


def run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def no_flying(monkeypatch):
    """Fail the test if anything is flown: refusals must come before any work."""
    def boom(*a, **k):
        raise AssertionError("flew the mission before refusing")

    monkeypatch.setattr("hopmission.planner.execute.run.run_mission", boom)
    monkeypatch.setattr("hopmission.planner.execute.campaign._nominal", boom)


# --------------------------------------------------------------------- failed writes (fault 1)

@pytest.mark.slow
@pytest.mark.parametrize("fsize", [0, 8 * 1024, 48 * 1024])
def test_a_write_cut_short_keeps_the_old_recording(tmp_path, fsize):
    # a full disk: the writer hits the size limit at the start (0), while writing its header and
    # blueprint (where Rerun can stall), or in the data; Rerun only logs this
    m = mission(tmp_path)
    r = hopmission(["plan", m, "-q", "-o", "out.rrd"], tmp_path)
    assert r.returncode == 0, r.stderr
    old = (tmp_path / "out.rrd").read_bytes()
    assert len(old) > 48 * 1024  # the limit does cut the new recording short
    other = mission(tmp_path, name="other", gf=-50)
    t0 = time.monotonic()
    r = hopmission(["plan", other, "-q", "-o", "out.rrd"], tmp_path, fsize=fsize)
    assert time.monotonic() - t0 < 60  # the stall is bounded
    assert r.returncode == 2, r.stderr
    one_line(r.stderr, "cannot write the recording out.rrd: File too large")
    assert "recording" not in r.stdout  # no table claiming a recording
    assert (tmp_path / "out.rrd").read_bytes() == old
    assert temp_files(tmp_path) == []


def test_a_write_cut_short_leaves_no_file(tmp_path):
    m = mission(tmp_path)
    r = hopmission(["plan", m, "--json", "-o", "new.rrd"], tmp_path, fsize=20 * 1024)
    assert r.returncode == 2 and r.stdout == ""
    one_line(r.stderr, "cannot write the recording new.rrd: File too large")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hop.yaml"]


@pytest.mark.slow
def test_montecarlo_write_cut_short(tmp_path):
    m = mission(tmp_path, dispersed=True)
    r = hopmission(["montecarlo", m, "--runs", "4", "--workers", "1", "-q", "-o", "mc.rrd"],
                   tmp_path, fsize=32 * 1024)
    assert r.returncode == 2
    one_line(r.stderr, "cannot write the recording mc.rrd: File too large")
    assert not (tmp_path / "mc.rrd").exists() and temp_files(tmp_path) == []


def test_a_stalled_rerun_call_is_given_up(tmp_path):
    tmp = tmp_path / ".hm-test.tmp"
    tmp.write_bytes(b"RRF2")
    t0 = time.monotonic()
    with pytest.raises(OSError) as info:
        atomic.bounded(lambda: time.sleep(3), tmp, "open", timeout=0.2)
    assert time.monotonic() - t0 < 1.5
    assert info.value.stalled and "stalled for 0.2 s" in str(info.value)


def test_rerun_errors_become_the_os_error(tmp_path):
    tmp = tmp_path / ".hm-test.tmp"

    def fail():
        raise RuntimeError("Failed to encode LogMsg: Failed to write: No space left on device "
                           "(os error 28)")

    tmp.mkdir()  # the probe cannot write either: the reason comes from Rerun's message
    with pytest.raises(OSError) as info:
        atomic.bounded(fail, tmp, "open")
    assert info.value.errno == 28 and info.value.strerror == os.strerror(28)
    with pytest.raises(ZeroDivisionError):  # a bug stays a bug
        atomic.bounded(lambda: 1 / 0, tmp, "open")


def test_temp_name_is_short_and_in_the_same_folder(tmp_path):
    out = tmp_path / ("a" * 251 + ".rrd")
    t = atomic.temp_path(out)
    assert t.parent == tmp_path and len(t.name) == len(".hm-12345678.tmp")
    assert t != atomic.temp_path(out)


def test_longest_valid_name_is_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    m = mission(tmp_path)
    name = "a" * 251 + ".rrd"  # 255 bytes, the longest name
    code, out, err = run(["plan", m, "-q", "-o", name], capsys)
    assert code == 0, err
    assert read_summary(tmp_path / name)["mission"] == "hop"


# ----------------------------------------------------- outputs refused before any work (2, 7)

def test_mission_named_rrd_is_not_overwritten(tmp_path, monkeypatch, capsys, no_flying):
    monkeypatch.chdir(tmp_path)
    m = mission(tmp_path, suffix=".rrd", dispersed=True)  # cp m.yaml m.rrd; plan m.rrd
    text = m.read_text()
    link = tmp_path / "link.rrd"
    link.symlink_to(m)
    hard = tmp_path / "hard.rrd"
    os.link(m, hard)
    for argv in (["plan", m], ["plan", m, "-o", m], ["plan", m, "-o", link],
                 ["plan", m, "-o", hard], ["plan", m, "-o", f"{tmp_path}/./hop.rrd"],
                 ["montecarlo", m, "--runs", "3", "-o", link],
                 ["montecarlo", m, "--runs", "3", "-o", m]):
        code, out, err = run(argv, capsys)
        assert code == 2, (argv, err)
        one_line(err, "is the mission file itself")
        assert m.read_text() == text


@pytest.mark.parametrize("command", ["plan", "montecarlo"])
def test_unusable_outputs_are_refused_before_flying(tmp_path, monkeypatch, capsys, no_flying,
                                                    command):
    monkeypatch.chdir(tmp_path)
    m = mission(tmp_path, dispersed=command == "montecarlo")
    (tmp_path / "dir.rrd").mkdir()
    fifo = tmp_path / "fifo.rrd"
    os.mkfifo(fifo)
    extra = ["--runs", "3"] if command == "montecarlo" else []
    cases = [
        ("", "--output: empty file name"),
        ("dir.rrd", "dir.rrd is a folder"),
        ("missing/x.rrd", "folder missing does not exist"),
        (f"{m}/x.rrd", "is not a folder"),  # a folder under a regular file: root cannot either
        ("/proc/self/x.rrd", "cannot write in folder /proc/self"),  # root cannot create here
        ("fifo.rrd", "is not a regular file"),
        ("a" * 252 + ".rrd", "file name is longer than 255 bytes"),
        ("x.txt", "must end in .rrd"),
    ]
    for out, message in cases:
        code, stdout, err = run([command, m, *extra, "-o", out], capsys)
        assert code == 2, (out, err)
        one_line(err, message)
        assert stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.rrd", "fifo.rrd", "hop.yaml"]


# ---------------------------------------------------------------- input faults (3, 4, 6)

def test_heightmap_errors_quote_no_file_content(tmp_path, capsys):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:SECRET-CONTENT:/root:/bin/bash\n1 2\n")
    (tmp_path / "grid.csv").symlink_to(secret)
    (tmp_path / "bad.npy").write_bytes(b"\x93NUMPY\x01\x00{'SECRET-HEADER': 1}")
    for f in ("grid.csv", "bad.npy"):
        p = tmp_path / "m.yaml"
        p.write_text("name: hm\ngravity: 1.62\n"
                     f"terrain: {{type: heightmap, file: {f}, cell_size: 1.0, restitution: 0.5}}\n"
                     "waypoints: [[0, 0], [1, 0]]\n")
        code, out, err = run(["validate", p], capsys)
        assert code == 2
        line = one_line(err, "terrain.file: cannot read", f)
        assert "SECRET" not in line and "root:x" not in line


def test_fifos_are_refused_not_waited_on(tmp_path):
    os.mkfifo(tmp_path / "m.yaml")
    os.mkfifo(tmp_path / "r.rrd")
    r = hopmission(["validate", "m.yaml"], tmp_path, timeout=60)
    assert r.returncode == 2
    one_line(r.stderr, "m.yaml: cannot read the mission file: not a regular file")
    r = hopmission(["inspect", "r.rrd"], tmp_path, timeout=60)
    assert r.returncode == 2
    one_line(r.stderr, "r.rrd: not a regular file")


@pytest.mark.parametrize("n", [1001, 10**6, 10**9])
def test_max_bounces_is_bounded(tmp_path, capsys, n):
    p = tmp_path / "m.yaml"
    p.write_text(FLAT.format(name="b", gf=-70).replace(
        "terrain: {type: flat, restitution: 0.5}", "terrain: {type: flat, restitution: 1}")
        + f"bounce: {{max_bounces: {n}}}\n")
    code, out, err = run(["validate", p], capsys)
    assert code == 2
    one_line(err, "bounce.max_bounces: must be an integer in [0, 1000]", str(n))


@pytest.mark.parametrize("argv,message", [
    (["montecarlo", "{m}", "--runs", "1000000000000"], "--runs: at most 10000000 runs"),
    (["montecarlo", "{m}", "--runs", "3", "--workers", "1000000"], "--workers: at most 256"),
    (["montecarlo", "{m}", "--runs", "3", "--seed", str(2**63)], "--seed: must be an integer"),
    (["plan", "{m}", "--seed", str(2**63)], "--seed: must be an integer >= 0 and < 2**63"),
    (["montecarlo", "{m}", "--runs", "3", "--scheduler", ""], "--scheduler: expected a Dask"),
    (["montecarlo", "{m}", "--runs", "3", "--scheduler", "garbage"], "got 'garbage'"),
    (["montecarlo", "{m}", "--runs", "3", "--scheduler", "http://127.0.0.1:1"], "got 'http:"),
    (["montecarlo", "{m}", "--runs", "3", "--scheduler", "inproc://x"], "got 'inproc://x'"),
])
def test_bad_options_are_refused_before_flying(tmp_path, capsys, no_flying, argv, message):
    m = mission(tmp_path)
    code, out, err = run([a.format(m=m) for a in argv] + ["--no-record"], capsys)
    assert code == 2
    one_line(err, message)


def test_campaign_bounds_runs_itself():
    from hopmission.planner.execute.campaign import MAX_RUNS, run_campaign

    with pytest.raises(MissionError, match=f"--runs: at most {MAX_RUNS} runs"):
        run_campaign(None, MAX_RUNS + 1)


class _Server:
    """A TCP server on localhost that accepts and either never answers or answers junk."""

    def __init__(self, reply):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.reply:
                try:
                    c.sendall(self.reply)
                except OSError:
                    pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


def test_a_server_that_is_not_dask_is_refused_before_flying(tmp_path, capsys, no_flying):
    pytest.importorskip("distributed")
    srv = _Server(b"\xff" * 64 + b"HTTP/1.1 200 OK\r\n\r\nnot dask")
    try:
        m = mission(tmp_path, dispersed=True)
        code, out, err = run(["montecarlo", m, "--runs", "3", "--no-record", "--scheduler",
                              f"tcp://127.0.0.1:{srv.port}"], capsys)
    finally:
        srv.close()
    assert code == 2
    one_line(err, f"--scheduler: cannot reach the Dask scheduler at tcp://127.0.0.1:{srv.port}")


@pytest.mark.slow
def test_a_silent_server_is_given_up():
    pytest.importorskip("distributed")
    from hopmission.planner.execute.campaign import connect_scheduler

    srv = _Server(None)
    t0 = time.monotonic()
    try:
        with pytest.raises(MissionError, match="no answer from the Dask scheduler .* within 1 s"):
            connect_scheduler(f"tcp://127.0.0.1:{srv.port}", timeout=1.0)
    finally:
        srv.close()
    assert time.monotonic() - t0 < 6


def _recording_with(tmp_path, entity, doc):
    import uuid

    import rerun as rr

    p = tmp_path / "forged.rrd"
    rec = rr.RecordingStream("hopmission", recording_id=uuid.uuid4())
    rec.save(p)
    rec.log(entity, rr.TextDocument(json.dumps(doc)), static=True)
    rec.disconnect()
    return p


HOP = {"index": 0, "target": [1.0, 2.0, 0.0], "impact_angle_cmd_deg": -70.0,
       "impact_angle_deg": -70.0, "miss": 0.0, "bounces": 2, "drift": 1.0, "final_error": 1.0,
       "control_effort": 1.0, "delta_v": 1.0, "flight_time": 3.0}
STATS = {"p50": 1.0, "p95": 2.0, "max": 3.0}
CHOP = {"index": 0, "intermediate": False, "reached": 3, "completed": 3, "miss": STATS,
        "drift": STATS, "final_error": STATS,
        "settle_ellipse_95": {"semi_major": 1.0, "semi_minor": 0.5, "angle_deg": 10.0}}
CAMP = {"mission": "c", "runs": 3, "seed": 0, "hops": [CHOP], "success_rate": 1.0,
        "completed_rate": 1.0, "failures": {}, "worst_run": None}


@pytest.mark.parametrize("doc,campaign,field", [
    ({"mission": "x", "hops": [HOP]}, False, "gravity: missing"),
    ({"mission": "x", "gravity": "1.6", "hops": [HOP]}, False, "gravity: expected a number"),
    ({"mission": "x", "gravity": 1.6, "hops": [{**HOP, "miss": "0"}]}, False,
     "hops[0].miss: expected a number or null"),
    ({"mission": "x", "gravity": 1.6, "hops": [{**HOP, "target": [1, 2]}]}, False,
     "hops[0].target: expected three numbers"),
    ({"mission": "x", "gravity": 1.6, "hops": [{**HOP, "bounces": True}]}, False,
     "hops[0].bounces: expected an integer"),
    ({"mission": "x", "gravity": 1.6, "hops": ["hop"]}, False, "hops[0]: expected an object"),
    ({**CAMP, "failures": {"left": "2"}}, True, "failures.left: expected an integer"),
    ({**CAMP, "worst_run": {"run": 1}}, True, "worst_run.seed: missing"),
    ({**CAMP, "hops": [{**CHOP, "miss": {"p50": 1.0}}]}, True, "hops[0].miss.p95: missing"),
])
def test_inspect_refuses_a_malformed_summary(tmp_path, capsys, doc, campaign, field):
    from hopmission.planner.io.inspect import CAMPAIGN_ENTITY, SUMMARY_ENTITY

    p = _recording_with(tmp_path, CAMPAIGN_ENTITY if campaign else SUMMARY_ENTITY, doc)
    for extra in ([], ["--json"]):
        code, out, err = run(["inspect", p, *(["--campaign"] if campaign else []), *extra],
                             capsys)
        assert code == 2 and out == ""
        one_line(err, "document is malformed", field)


def test_inspect_accepts_a_wellformed_forged_summary(tmp_path, capsys):
    from hopmission.planner.io.inspect import CAMPAIGN_ENTITY

    p = _recording_with(tmp_path, CAMPAIGN_ENTITY, CAMP)
    code, out, err = run(["inspect", p, "--campaign"], capsys)
    assert code == 0, err
    assert "campaign c: 3 runs, seed 0" in out


# ------------------------------------------------------------- warnings and one-line errors

def test_warnings_do_not_reach_stderr(tmp_path):
    (tmp_path / "empty.csv").write_text("# no data\n")  # loadtxt warns "input contained no data"
    p = tmp_path / "m.yaml"
    p.write_text("name: hm\ngravity: 1.62\n"
                 "terrain: {type: heightmap, file: empty.csv, cell_size: 1.0, restitution: 0.5}\n"
                 "waypoints: [[0, 0], [1, 0]]\n")
    r = hopmission(["validate", p], tmp_path)
    assert r.returncode == 2
    one_line(r.stderr, "terrain.file")
    m = mission(tmp_path)
    r = hopmission(["plan", m, "-q", "-o", "q.rrd"], tmp_path)
    assert r.returncode == 0 and r.stderr == ""


# ---------------------------------------------------------------- signals (faults 4, 5, 7)

@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"),
                                           (signal.SIGINT, 130, "interrupted")])
def test_a_signal_during_the_write_removes_the_temp_file(tmp_path, monkeypatch, capsys, sig,
                                                         code, word):
    monkeypatch.chdir(tmp_path)
    m = mission(tmp_path)
    assert run(["plan", m, "-q", "-o", "out.rrd"], capsys)[0] == 0
    old = (tmp_path / "out.rrd").read_bytes()
    real = write._log_hop_figures

    def signalled(*a, **k):  # the signal arrives while the temporary file is being written
        assert temp_files(tmp_path)
        os.kill(os.getpid(), sig)
        time.sleep(1.0)
        return real(*a, **k)

    monkeypatch.setattr(write, "_log_hop_figures", signalled)
    got, out, err = run(["plan", mission(tmp_path, "other", -50), "-q", "-o", "out.rrd"], capsys)
    assert got == code
    one_line(err, word)
    assert (tmp_path / "out.rrd").read_bytes() == old and temp_files(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) is not cli._on_sigterm  # handler restored


def _children(pid):
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _campaign_running(tmp_path, out="mc.rrd"):
    """A montecarlo process whose pool workers are flying; returns (process, worker pids).

    The mission plans in a moment and its 200,000 runs take about a minute."""
    m = mission(tmp_path, name="dispersed", dispersed=True)
    p = subprocess.Popen([sys.executable, "-m", "hopmission", "montecarlo", str(m), "--runs",
                          "200000", "--workers", "2", "-q", "-o", out], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while len(_children(p.pid)) < 2:
        assert p.poll() is None and time.monotonic() - t0 < 90, "no pool workers started"
        time.sleep(0.1)
    time.sleep(1.0)  # the workers are inside a chunk
    return p, _children(p.pid)


@pytest.mark.slow
@pytest.mark.parametrize("sig,code,word", [(signal.SIGINT, 130, "interrupted"),
                                           (signal.SIGTERM, 143, "terminated")])
def test_stopping_a_campaign_is_prompt_and_writes_nothing(tmp_path, sig, code, word):
    (tmp_path / "mc.rrd").write_bytes(b"previous output")
    p, workers = _campaign_running(tmp_path)
    t0 = time.monotonic()
    p.send_signal(sig)
    out, err = p.communicate(timeout=30)
    assert time.monotonic() - t0 < 5.0
    assert p.returncode == code
    one_line(err, word)
    assert (tmp_path / "mc.rrd").read_bytes() == b"previous output"
    assert temp_files(tmp_path) == []
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)]


@pytest.mark.slow
def test_workers_die_with_a_killed_campaign(tmp_path):
    p, workers = _campaign_running(tmp_path)
    p.kill()
    p.wait(timeout=10)
    t0 = time.monotonic()
    while [w for w in workers if _alive(w)] and time.monotonic() - t0 < 5:
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "orphaned pool workers"
    assert not (tmp_path / "mc.rrd").exists()


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_killing_a_plan_keeps_the_previous_output(tmp_path, sig):
    m = mission(tmp_path)
    (tmp_path / "out.rrd").write_bytes(b"previous output")
    p = subprocess.Popen([sys.executable, "-m", "hopmission", "plan",
                          str(MISSIONS / "lunar-heightmap-traverse.yaml"), "-q", "-o", "out.rrd"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    p.send_signal(sig)
    p.communicate(timeout=30)
    # 130, or killed by the signal itself when it comes before the CLI is up (still importing)
    assert p.returncode in (130, -signal.SIGINT, -signal.SIGKILL)
    assert (tmp_path / "out.rrd").read_bytes() == b"previous output"
    assert m.is_file()


def test_concurrent_plans_to_one_output_leave_one_complete_recording(tmp_path):
    a, b = mission(tmp_path, "a", -70), mission(tmp_path, "b", -50)
    procs = [subprocess.Popen([sys.executable, "-m", "hopmission", "plan", str(m), "-q", "-o",
                               "same.rrd"], cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for m in (a, b)]
    for p in procs:
        p.communicate(timeout=120)
        assert p.returncode == 0
    assert read_summary(tmp_path / "same.rrd")["mission"] in ("a", "b")
    from rerun.chunk import RrdReader

    RrdReader(tmp_path / "same.rrd").store()  # footer and manifest: a complete file
    assert temp_files(tmp_path) == []


# ------------------------------------------------- signals at every instant of a write (fault 8)

def long_mission(folder, hops=60):
    """A flat mission of ``hops`` short hops at a fixed γ_f: planned in a second or two, it
    writes a recording of several megabytes, whose write takes about a second."""
    p = Path(folder) / "long.yaml"
    wps = ", ".join(f"[{10 * i}, {5 * (i % 2)}]" for i in range(hops + 1))
    p.write_text(FLAT.format(name="long", gf=-70).replace("[[0, 0], [30, 0], [55, 10]]",
                                                          f"[{wps}]"))
    return p


def _await_write(folder, child):
    """Wait until the child's temporary recording exists (the output checks' probe files,
    gone at once, are not it); False if the child ended first."""
    while os.waitpid(child, os.WNOHANG) == (0, 0):
        if temp_files(folder):
            time.sleep(0.002)
            if temp_files(folder):
                return True
        time.sleep(0.0005)
    return False


def _attack(mission_file, folder, instants):
    """Run ``hopmission plan MISSION -o out.rrd`` over an existing ``out.rrd`` once per
    instant and signal it then; print one JSON line per run.

    The mission is planned once, here; every run is a child forked from this process whose
    ``plan`` takes that plan and writes the recording through the command line. An instant
    is ``[signal name, when]``: ``when`` a fraction of the write's duration after the
    temporary recording appeared (measured first, by runs without a signal: the first line,
    ``{"write_s": ...}``), or ``"rename"``: as soon as ``out.rrd`` is replaced."""
    import hopmission.planner.io.record  # noqa: F401 -- imported once, not by every child
    from hopmission.planner.execute import run as run_module
    from hopmission.planner.mission import load_mission

    signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal

    result = run_module.run_mission(load_mission(mission_file))
    run_module.run_mission = lambda *a, **k: result
    out = Path(folder) / "out.rrd"
    old = b"the previous recording"

    def child():
        pid = os.fork()
        if pid == 0:  # the command line, as `hopmission plan` runs it
            code = 99
            try:
                os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
                os.dup2(os.open(Path(folder) / "stderr", os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                                0o600), 2)
                code = cli.main(["plan", str(mission_file), "-q", "-o", str(out)])
            finally:
                os._exit(code)
        return pid

    writes = []
    for _ in range(2):  # the write's duration: the shorter of two runs without a signal
        out.write_bytes(old)
        ino = os.stat(out).st_ino
        pid = child()
        _await_write(folder, pid)
        t0 = time.monotonic()
        while os.stat(out).st_ino == ino:
            time.sleep(0.0005)
        writes.append(time.monotonic() - t0)
        os.waitpid(pid, 0)
    write = min(writes)
    print(json.dumps({"write_s": write}), flush=True)
    for name, when in instants:
        out.write_bytes(old)
        ino = os.stat(out).st_ino
        pid = child()
        assert _await_write(folder, pid), "the child ended before it wrote"
        if when == "rename":
            while os.stat(out).st_ino == ino and os.waitpid(pid, os.WNOHANG) == (0, 0):
                time.sleep(0.0002)
        else:
            time.sleep(when * write)
        renamed_before = os.stat(out).st_ino != ino
        os.kill(pid, getattr(signal, name))
        renamed_after = os.stat(out).st_ino != ino
        _, status = os.waitpid(pid, 0)
        data = out.read_bytes()
        print(json.dumps({
            "signal": name, "when": when, "code": os.waitstatus_to_exitcode(status),
            "renamed_before": renamed_before, "renamed_after": renamed_after,
            "old_kept": data == old, "new_complete": data != old and _complete(out),
            "temp_files": temp_files(folder),
            "stderr": (Path(folder) / "stderr").read_text()}), flush=True)


def _complete(path):
    from rerun.chunk import RrdReader

    try:
        RrdReader(path).store()
        return read_summary(path)["mission"] == "long"
    except Exception:  # noqa: BLE001 - anything unreadable is not complete
        return False


SLOW_PANDAS = """\
import time
time.sleep(0.25)
raise ImportError("pandas is not installed")
"""
"""A pandas that takes as long to import as a real one, and then is absent: Arrow imports pandas
lazily on its first conversion of Python values (the write's first) and drops whatever that
import raises -- a Ctrl-C's KeyboardInterrupt among it."""


@pytest.mark.slow
def test_a_signal_at_any_instant_of_the_write_stops_it_before_the_rename_only(tmp_path):
    # SIGINT and SIGTERM in turn at 18 instants spread over the write of a recording of some
    # megabytes over an existing one, and twice as soon as it is renamed: every time either
    # the run stopped (130 / 143, the old file as it was, no temporary file), or -- only
    # when the signal came after the rename -- it completed (0, the new recording)
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "pandas.py").write_text(SLOW_PANDAS)
    m = long_mission(tmp_path)
    instants = [[("SIGINT", "SIGTERM")[k % 2], k / 18] for k in range(18)]  # over the write
    instants += [["SIGINT", "rename"], ["SIGTERM", "rename"]]
    p = subprocess.run([sys.executable, __file__, str(m), str(tmp_path), json.dumps(instants)],
                       capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, OPENBLAS_NUM_THREADS="1", RUST_LOG="off",
                                PYTHONPATH=os.pathsep.join([str(lib), *sys.path])))
    assert p.returncode == 0, p.stderr
    write, *runs = [json.loads(line) for line in p.stdout.splitlines()]
    assert write["write_s"] > 0.2, write  # long enough to be hit at 18 instants
    assert len(runs) == 20
    code = {"SIGINT": 130, "SIGTERM": 143}
    word = {"SIGINT": "interrupted", "SIGTERM": "terminated"}
    for r in runs:
        assert r["temp_files"] == [], r
        if r["code"] == code[r["signal"]]:
            assert r["old_kept"] and not r["renamed_before"], r
            one_line(r["stderr"], word[r["signal"]])
        else:  # completed: only a signal that came after the rename may find it so
            assert r["code"] == 0 and r["new_complete"] and r["renamed_after"], r
    stopped = [r for r in runs if r["code"] != 0]
    assert len(stopped) >= 12, runs  # most instants are before the rename
    assert all(r["code"] == 0 for r in runs if r["when"] == "rename"), runs


if __name__ == "__main__":  # the helper process of the test above
    _attack(Path(sys.argv[1]), Path(sys.argv[2]), json.loads(sys.argv[3]))
