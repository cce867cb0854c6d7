"""Interrupts (SIGINT from Ctrl-C, SIGTERM) taken at safe points while an output is written.

Python runs a signal's handler in the main thread between any two bytecodes, so the
``KeyboardInterrupt`` of Ctrl-C can be raised inside third-party code, and some of it drops
exceptions: Arrow's C++ imports pandas lazily on its first conversion of Python values and
discards whatever that import raised, so a Ctrl-C landing in it was lost and the write went on
to replace the output. Inside :func:`deferred` the handlers of SIGINT and SIGTERM only note the
signal; the writer calls :meth:`Deferral.check` between its steps, while it waits, and just
before its rename, and there the handler that was installed before runs (and raises). An
interrupt therefore stops a write at every instant before its rename, and one that comes after
the rename is held until the block ends.

Only signals whose installed handler is a Python callable are deferred (Python's
``default_int_handler`` for SIGINT, the command line's handler for SIGTERM); an ignored signal
stays ignored, and a default action (terminating the process) is left as it is.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Deferral", "deferred", "SIGNALS"]

SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM") if hasattr(signal, n))
"""The signals :func:`deferred` holds."""

_ACTIVE = None
"""The :class:`Deferral` of the outermost running :func:`deferred` block, or None."""


class Deferral:
    """The signals noted inside a :func:`deferred` block, and the handlers they are for.

    Parameters
    ----------
    handlers : dict
        ``{signal number: the Python handler installed before the block}``; empty outside the
        main thread (where Python runs no handler), and then :meth:`check` does nothing.
    """

    def __init__(self, handlers):
        self.handlers = dict(handlers)
        self.pending = []

    def note(self, signum, frame):
        """The handler inside the block: remember ``signum``, do nothing else."""
        self.pending.append(signum)

    def check(self):
        """Act on the first noted signal now: call its handler (which normally raises,
        ``KeyboardInterrupt`` for SIGINT). Does nothing when no signal came."""
        if self.pending:
            signum = self.pending[0]
            self.pending.clear()
            self.handlers[signum](signum, None)


@contextlib.contextmanager
def deferred(*, deliver=True):
    """Defer SIGINT and SIGTERM inside the block to :meth:`Deferral.check` calls.

    Blocks nest: an inner block uses the outer one's :class:`Deferral`, and only the outermost
    decides what becomes of a signal still noted when it ends.

    Parameters
    ----------
    deliver : bool, optional
        When the outermost block ends normally, act on a signal still noted (its handler
        runs, and raises there). False: drop it -- for a command whose remaining work after
        its output's rename is only to report, so that it finishes.

    Yields
    ------
    Deferral
    """
    global _ACTIVE
    if _ACTIVE is not None:
        yield _ACTIVE
        return
    if threading.current_thread() is not threading.main_thread():
        yield Deferral({})
        return
    handlers = {s: h for s in SIGNALS if callable(h := signal.getsignal(s))}
    d = Deferral(handlers)
    for s in handlers:
        signal.signal(s, d.note)
    _ACTIVE = d
    try:
        yield d
    finally:
        _ACTIVE = None
        _run_pending_handlers()  # a signal that came just now is noted, not acted on later
        for s, h in handlers.items():
            signal.signal(s, h)
    if deliver:
        d.check()


def _run_pending_handlers():
    """Nothing: calling a Python function lets the interpreter run the handlers of signals
    that arrived (it does so when a function starts)."""
