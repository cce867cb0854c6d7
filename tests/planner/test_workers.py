"""Worker processes for a hop's independent candidates (``plan --workers``): results in the
serial order, whatever runs where, and the same plan for any number of workers."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import hopmission.planner.decide.approach as approach
from hopmission import run_mission
from hopmission.planner.decide.workers import Workers, using
from hopmission.planner.errors import MissionError

sys.path.insert(0, os.path.dirname(__file__))
from test_approach import ramp  # noqa: E402


def _square(mission, item):
    return mission * item * item, os.getpid()


def test_results_come_in_the_serial_order_from_every_process():
    w = Workers(2)
    try:
        got = list(w.ordered(_square, 3, range(6)))
    finally:
        w.close()
    assert [v for v, _ in got] == [3 * i * i for i in range(6)]
    assert len({pid for _, pid in got}) >= 1  # the caller or the worker, as they come


def test_a_loop_stopped_early_cancels_the_rest_and_one_worker_is_serial():
    w = Workers(2)
    try:
        gen = w.ordered(_square, 1, range(50))
        first = [next(gen)[0] for _ in range(3)]
        gen.close()
        assert first == [0, 1, 4]
        assert [v for v, _ in w.ordered(_square, 2, [5])] == [50]
    finally:
        w.close()
    serial = list(Workers(1).ordered(_square, 1, range(4)))
    assert [v for v, _ in serial] == [0, 1, 4, 9] and {p for _, p in serial} == {os.getpid()}


def _slow_square(mission, item):
    import time

    time.sleep(mission)
    return item * item, os.getpid()


def _nap(mission, item):
    """``item = (seconds, value)``: sleeps, then ``(value, pid)``; a value ``"bad"`` raises."""
    import time

    time.sleep(item[0])
    if item[1] == "bad":
        raise ValueError("a bad item")
    return item[1], os.getpid()


def test_the_caller_computes_the_next_item_while_a_worker_computes_its_own():
    """Item 1 takes a second on the worker; the calling process computes item 2 in the
    meantime instead of waiting (it would otherwise queue behind item 1 on the worker), one
    item only (a caller stopping at item 1 waits for one at most), and the results still
    come in the serial order."""
    w = Workers(2)
    try:
        list(w.ordered(_nap, None, [(0.0, -1)]))  # the pool started
        got = list(w.ordered(_nap, None, [(0.0, 0), (1.0, 1), (0.2, 2), (0.0, 3), (0.0, 4)]))
    finally:
        w.close()
    assert [v for v, _ in got] == [0, 1, 2, 3, 4]
    me = os.getpid()
    assert got[0][1] == me and got[1][1] != me and got[2][1] == me


def test_a_loop_stopped_while_a_worker_computes_an_item_stops_that_worker():
    """The caller stops after item 1 while the worker has started item 2 (5 s): the pool is
    stopped at once, so the next items do not wait behind it."""
    import time

    w = Workers(2)
    try:
        gen = w.ordered(_nap, None, [(0.3, 0), (0.0, 1), (5.0, 2), (0.0, 3)])
        assert [next(gen)[0], next(gen)[0]] == [0, 1]
        time.sleep(0.5)  # the worker has taken item 2
        t0 = time.perf_counter()
        gen.close()
        assert w._pool is None
        got = list(w.ordered(_nap, None, [(0.0, 4), (0.0, 5), (0.0, 6)]))
        assert time.perf_counter() - t0 < 4.0  # not behind the 5 s item
        assert [v for v, _ in got] == [4, 5, 6]
    finally:
        w.close()


def test_an_error_of_an_item_computed_ahead_of_its_turn_is_raised_at_its_turn():
    w = Workers(2)
    try:
        gen = w.ordered(_nap, None, [(0.0, 0), (0.5, 1), (0.0, "bad"), (0.0, 3)])
        assert next(gen)[0] == 0
        assert next(gen)[0] == 1  # "bad" was computed while item 1 was awaited: not raised yet
        with pytest.raises(ValueError, match="a bad item"):
            next(gen)
    finally:
        w.close()


def test_items_started_ahead_are_taken_in_the_serial_order():
    """Items started before the caller asks (:meth:`Workers.ahead`) come back from the worker
    that computed them, in the serial order with the rest; one process starts nothing."""
    assert Workers(1).ahead(_square, 1, range(3)) is None
    w = Workers(2)
    try:
        ahead = w.ahead(_square, 2, range(5))
        got = list(w.ordered(_square, 2, range(5), ahead))
        assert [v for v, _ in got] == [2 * i * i for i in range(5)]
        assert got[0][1] != os.getpid()  # the item started ahead ran on the worker
        assert ahead.take() == {}  # handed over once
    finally:
        w.close()


def test_items_not_wanted_are_dropped_and_a_busy_worker_is_stopped():
    """Cancelled while a worker still computes one (the caller decided it does not want
    them), the pool stops at once rather than queue the next items behind it, and starts
    again on next use."""
    import time

    w = Workers(2)
    try:
        ahead = w.ahead(_slow_square, 5.0, range(3))
        time.sleep(0.5)  # the worker has taken the first item
        t0 = time.perf_counter()
        ahead.cancel()
        assert w._pool is None
        got = list(w.ordered(_square, 1, range(4)))
        assert time.perf_counter() - t0 < 4.0  # not behind the 5 s item
        assert [v for v, _ in got] == [0, 1, 4, 9]
    finally:
        w.close()


def test_using_makes_a_pool_active_for_its_block_only():
    from hopmission.planner.decide.workers import active

    assert active() is None
    with using(2) as w:
        assert active() is w and w.n == 2
    assert active() is None


@pytest.mark.parametrize("bad", [0, -1, True, 1.5])
def test_a_bad_number_of_workers_is_refused(bad):
    with pytest.raises(MissionError, match="workers: must be an integer >= 1"):
        run_mission(ramp("auto"), workers=bad)


@pytest.mark.slow
def test_an_approach_plans_the_same_on_one_and_two_workers(monkeypatch):
    """Every via site tried (none is good enough to stop at; three of them here), on one
    process and on two: the same sites, the same choice, the same summary to the last
    digit."""
    monkeypatch.setattr(approach, "APPROACH_GOOD", 0.0)
    monkeypatch.setattr(approach, "APPROACH_SHARES", (0.25,))
    plans = {n: run_mission(ramp("auto"), workers=n) for n in (1, 2)}
    events = {n: [e.text for e in r.runs[0].events if e.kind == "approach"]
              for n, r in plans.items()}
    assert events[1] == events[2] and "(3 sites tried)" in events[1][0]
    assert json.dumps(plans[1].summary()) == json.dumps(plans[2].summary())


def test_via_sites_start_ahead_only_with_workers_and_a_robust_objective():
    """The direct hop's first via sites are started only where workers would plan them and
    the objective is robust; they are exactly the items the approach then plans."""
    import numpy as np

    from hopmission.planner.decide.choose import ChoiceContext, HopToChoose

    m = ramp("auto")
    a, b = (w.position for w in m.waypoints)
    hop = HopToChoose(np.asarray(a, float), np.asarray(b, float), index=0)
    assert approach.start_ahead(ChoiceContext(m), hop) is None  # serial
    nominal = ramp("auto", **{"dispersions: {launch_speed: 0.05, restitution: 0.03, "
                              "start_position: 0.05}": ""})
    w = Workers(2, [m, nominal])
    try:
        assert approach.start_ahead(ChoiceContext(nominal, workers=w), hop) is None
        ahead = approach.start_ahead(ChoiceContext(m, workers=w), hop)
        items = approach._site_items(ChoiceContext(m, workers=w), hop, robust=True)
        assert len(ahead.take()) == 1 and len(items) == 6
        ahead.cancel()
    finally:
        w.close()


def _plan_in_a_daemon(q):
    w = Workers(2)
    q.put((w.n, [v for v, _ in w.ordered(_square, 1, range(3))],
           w.ahead(_square, 1, range(3)) is None))


def test_a_daemonic_process_plans_serially():
    """A daemonic process (another pool's worker) may not start processes: its workers
    evaluate everything in it, the same results."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_plan_in_a_daemon, args=(q,), daemon=True)
    p.start()
    try:
        assert q.get(timeout=30) == (1, [0, 1, 4], True)
    finally:
        p.join(10)


@pytest.mark.slow
def test_via_sites_started_for_a_direct_hop_that_is_kept_change_nothing(monkeypatch):
    """The direct hop keeps its waypoint (no approach asked for): the sites started while it
    was chosen are dropped, and the plan is the one of one process to the last digit."""
    monkeypatch.setattr(approach, "APPROACH_ABOVE", 1e9)
    started = []
    orig = approach.start_ahead

    def spy(context, hop):
        a = orig(context, hop)
        started.append(a is not None)
        return a

    import hopmission.planner.decide.route as route

    monkeypatch.setattr(route, "start_ahead", spy)
    plans = {n: run_mission(ramp("auto"), workers=n) for n in (1, 2)}
    assert started == [False, True]  # one process starts nothing; two start the sites
    assert not [e for e in plans[2].runs[0].events if e.kind == "approach"]
    assert json.dumps(plans[1].summary()) == json.dumps(plans[2].summary())


def _first_choice(mission, item):
    from hopmission.planner.decide.choose import ChoiceContext, HopToChoose, choose_impact_angle

    start, target = item
    return choose_impact_angle(ChoiceContext(mission), HopToChoose(start, target))


def test_a_workers_choice_arrives_with_its_curves_to_compute_and_computes_the_same():
    """A choice made on a worker about the mission the workers inherited reaches the main
    process with its drift scan and candidate curve still to compute (the via sites not taken
    never pay for them); read there, they are the serial choice's, bit for bit. Unpickled
    outside the pool's block, it says where it belongs."""
    import pickle

    import numpy as np

    from hopmission.planner.mission import load_mission

    m = load_mission(os.path.join(os.path.dirname(__file__), "..", "..", "missions",
                                  "lunar-heightmap-traverse.yaml"))
    item = (m.waypoints[0].position, m.waypoints[1].position)
    here = _first_choice(m, item)
    with using(2, [m]) as pool:
        ahead = pool.ahead(_first_choice, m, [item])
        (there,) = list(pool.ordered(_first_choice, m, [item], ahead))
        assert there.evidence._values is None and there.evidence._hop.m is m
        sent = pickle.dumps(there)  # (in the main process: computed, then pickled)
        assert there.evidence._values is not None
    assert there.gamma_f == here.gamma_f and np.array_equal(there.aim, here.aim)
    for name in ("scan_gamma", "scan_drift", "curve_gamma", "curve_effort", "curve_drift"):
        np.testing.assert_array_equal(getattr(there, name), getattr(here, name))
    np.testing.assert_array_equal(pickle.loads(sent).curve_drift, here.curve_drift)
    from hopmission.planner.decide.workers import inheritance

    with pytest.raises(RuntimeError, match="unpickle it inside that pool's `using` block"):
        inheritance(0)



HALF_SENT = """
import os, struct, sys, threading, time
from hopmission.planner.decide.workers import process_pool, stop_pool

def half_sent(marker):  # a worker killed while it sends a result leaves the first bytes of it
    f = sys._getframe()
    while "result_queue" not in f.f_locals:
        f = f.f_back
    os.write(f.f_locals["result_queue"]._writer.fileno(), struct.pack("!i", 1 << 20) + b"x" * 99)
    open(marker, "w").close()
    time.sleep(60)

if __name__ == "__main__":
    ex = process_pool(1)
    ex.submit(half_sent, sys.argv[1])
    while not os.path.exists(sys.argv[1]):
        time.sleep(0.01)
    time.sleep(0.2)  # the pool's manager thread reads the message and waits for the rest
    t0 = time.monotonic()
    stop_pool(ex)
    print(f"{time.monotonic() - t0:.3f}", len(threading.enumerate()))
"""


def test_a_pool_whose_worker_died_sending_a_result_stops_at_once(tmp_path):
    from hopmission.planner.decide.workers import STOP_TIMEOUT

    script = tmp_path / "half_sent.py"
    script.write_text(HALF_SENT)
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "sent")],
                       capture_output=True, text=True, timeout=60)  # the exit does not hang
    assert r.returncode == 0, r.stderr
    took, threads = r.stdout.split()
    assert float(took) < STOP_TIMEOUT / 2
    assert threads == "1"  # the pool's manager thread ended: nothing for the exit to wait for
