"""Calls bounded in time.

Some calls can block without end and cannot be cancelled: Rerun's file writer on a nearly full
disk, a server that accepts a connection and never answers. Such a call runs in a helper
thread, and the caller waits for it at most a given time, so that the program can report the
stall instead of hanging. The helper thread is a daemon: a stalled call is abandoned, not
stopped.
"""

from __future__ import annotations

import threading
import time

__all__ = ["Stalled", "call_with_timeout", "POLL_INTERVAL"]

POLL_INTERVAL = 0.05
"""Seconds between two calls of the ``poll`` callback of :func:`call_with_timeout`."""


class Stalled(TimeoutError):
    """A call did not return within its time bound (it goes on in its daemon thread)."""


def call_with_timeout(fn, timeout, *, name="call", poll=None, grace=0.0):
    """``fn()`` run in a daemon thread, waited for at most ``timeout`` seconds.

    Parameters
    ----------
    fn : callable
        Called with no arguments in the helper thread.
    timeout : float
        The longest wait (s), > 0.
    name : str, optional
        The helper thread is named ``hopmission-<name>``.
    poll : callable, optional
        Called in the calling thread every :data:`POLL_INTERVAL` s while it waits; an
        exception it raises ends the wait and propagates (the call goes on in its thread).
    grace : float, optional
        When ``poll`` raises, the call is given up to this many seconds more to return
        before the exception propagates (its result is then discarded).

    Returns
    -------
    object
        What ``fn()`` returned.

    Raises
    ------
    Stalled
        ``fn()`` did not return within ``timeout`` s.
    BaseException
        Whatever ``fn()`` raised, raised again in the calling thread; or what ``poll``
        raised.
    """
    box = {}

    def run():
        try:
            box["result"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the calling thread
            box["exc"] = exc

    th = threading.Thread(target=run, name=f"hopmission-{name}", daemon=True)
    th.start()
    end = time.monotonic() + timeout
    while th.is_alive():
        left = end - time.monotonic()
        if left <= 0.0:
            break
        th.join(left if poll is None else min(left, POLL_INTERVAL))
        if poll is not None and th.is_alive():
            try:
                poll()
            except BaseException:
                th.join(max(0.0, min(grace, end - time.monotonic())))
                raise
    if th.is_alive():
        raise Stalled(f"{name} did not return within {timeout:g} s")
    if "exc" in box:
        raise box["exc"]
    return box.get("result")
