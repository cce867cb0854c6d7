"""Interrupts deferred to safe points, and calls bounded in time (the helpers of atomic
writes and of the scheduler connection)."""

import os
import signal
import threading
import time

import pytest

from hopmission.planner.interrupts import deferred
from hopmission.planner.timeouts import Stalled, call_with_timeout


@pytest.fixture
def sigint_default():
    """Python's own SIGINT handler for the test (a run started with SIGINT ignored has none)."""
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signal handlers are the main thread's")
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_a_deferred_signal_acts_at_the_check_only(sigint_default):
    with deferred() as d:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # no KeyboardInterrupt here: only noted
        assert d.pending == [signal.SIGINT]
        with pytest.raises(KeyboardInterrupt):
            d.check()
        d.check()  # acted on once
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_signal_noted_at_the_end_is_delivered_or_dropped(sigint_default):
    with pytest.raises(KeyboardInterrupt), deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
    with deferred(deliver=False):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_inner_blocks_share_the_outer_deferral(sigint_default):
    with deferred(deliver=False) as outer:
        with deferred() as inner:
            assert inner is outer
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        assert outer.pending == [signal.SIGINT]  # the inner block delivered nothing


def test_ignored_and_default_dispositions_are_left_alone(sigint_default):
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred() as d:
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            assert signal.SIGINT not in d.handlers
    finally:
        signal.signal(signal.SIGINT, old)


def test_outside_the_main_thread_nothing_is_deferred():
    seen = []

    def run():
        with deferred() as d:
            seen.append(d.handlers)
            d.check()

    th = threading.Thread(target=run)
    th.start()
    th.join()
    assert seen == [{}]


def test_call_with_timeout_returns_raises_and_gives_up():
    assert call_with_timeout(lambda: 42, 1.0) == 42
    with pytest.raises(ZeroDivisionError):
        call_with_timeout(lambda: 1 / 0, 1.0)
    t0 = time.monotonic()
    with pytest.raises(Stalled, match="slow did not return within 0.2 s"):
        call_with_timeout(lambda: time.sleep(2), 0.2, name="slow")
    assert time.monotonic() - t0 < 1.0


def test_call_with_timeout_polls_and_gives_a_grace():
    calls, done = [], threading.Event()

    def poll():
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt

    def slow():
        time.sleep(0.3)
        done.set()

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        call_with_timeout(slow, 5.0, poll=poll, grace=2.0)
    assert done.is_set() and time.monotonic() - t0 < 1.5  # waited for the call, not longer
    calls.clear()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):  # no grace: at once
        call_with_timeout(lambda: time.sleep(1.0), 5.0, poll=poll)
    assert time.monotonic() - t0 < 0.5
