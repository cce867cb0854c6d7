"""Worker processes for the independent evaluations inside one hop's choice (``plan --workers``).

A mission's hops are planned one after another (each starts where the previous one settles),
but inside one hop some evaluations do not depend on each other: an approach's via sites
(:mod:`hopmission.planner.decide.approach`) are each planned as two hops of their own. With more
than one worker they are evaluated ahead of the serial loop, on a process pool: each idle worker
takes the next item nobody has started, the calling process computes the others (also while it
waits for a worker's), and the results are handed back in the serial order. Each item is computed
by the same code from the same inputs wherever it runs, so a plan is the same, bit for bit, for
any number of workers; an item the serial loop would not have reached (it stopped early) is
computed and discarded.

Items can also be started before the caller knows it will want them (:meth:`Workers.ahead`):
an approach's first via sites while the direct hop is chosen, which decides whether there is an
approach at all. Dropped while a worker still computes one, the pool is stopped and started
again on next use, so that the next items do not wait behind it.

The pool is started on first use and lives for one :func:`using` block. Forked workers inherit
the missions given to :func:`using` (nothing is pickled for them); a mission not among them
travels with its task.

This module also keeps the process-pool plumbing shared with campaigns: workers that die with
the process that started them (:func:`die_with`) and a pool stopped at once (:func:`process_pool`,
:func:`stop_pool`).
"""

from __future__ import annotations

import contextlib
import os
import sys
import weakref

from ..timeouts import Stalled, call_with_timeout

__all__ = ["Workers", "Ahead", "using", "active", "default_workers", "inherited", "inheritance",
           "die_with", "process_pool", "stop_pool"]

_ACTIVE = None
"""The :class:`Workers` of the running :func:`using` block, or None."""
_WORKER_MISSIONS = ()
"""In a pool worker: the missions the pool was started with."""


def default_workers() -> int:
    """The number of cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - no affinity on this platform
        return max(1, os.cpu_count() or 1)


def _init(missions, parent):
    global _WORKER_MISSIONS
    _WORKER_MISSIONS = missions
    die_with(parent)


class _Inherited(int):
    """A task's mission given as its index among the missions the workers inherited."""


def _call(fn, mission, item):
    """A task in a worker: ``fn(mission, item)``, the mission one the worker inherited
    (:class:`_Inherited`) or the mission itself."""
    if isinstance(mission, _Inherited):
        mission = _WORKER_MISSIONS[mission]
    return fn(mission, item)


class Workers:
    """A pool of ``n - 1`` worker processes beside the calling one, started on first use.

    Parameters
    ----------
    n : int
        Processes evaluating items, the calling one included (>= 1; 1 evaluates everything
        in the calling process). In a daemonic process (one of another pool's workers), which
        may not start processes of its own, everything is evaluated in it: the same plan.
    missions : sequence of Mission, optional
        The missions the tasks will be about; forked workers inherit them.
    """

    def __init__(self, n, missions=()):
        self.n = 1 if _daemonic() else int(n)
        self.missions = tuple(missions)
        self._pool = None

    def _executor(self):
        if self._pool is None:
            import multiprocessing

            methods = multiprocessing.get_all_start_methods()
            ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
            self._pool = process_pool(self.n - 1, mp_context=ctx, initializer=_init,
                                      initargs=(self.missions, os.getpid()))
        return self._pool

    def _ref(self, mission):
        ref = _index(mission, self.missions)
        return mission if ref is None else ref

    def ahead(self, fn, mission, items):
        """Start ``fn(mission, item)`` for the first ``n - 1`` of ``items`` on the workers now,
        before the caller knows whether it will want them (while it computes what decides
        that); None with one process.

        Returns
        -------
        Ahead or None
            To give :meth:`ordered` the same ``fn``, ``mission`` and ``items`` (it takes the
            results from there), or to :meth:`Ahead.cancel` when they are not wanted.
        """
        items = list(items)
        if self.n <= 1 or not items:
            return None
        ex = self._executor()
        ref = self._ref(mission)
        return Ahead(self, {j: ex.submit(_call, fn, ref, items[j])
                            for j in range(min(self.n - 1, len(items)))})

    def ordered(self, fn, mission, items, ahead=None):
        """``fn(mission, item)`` for every item, yielded in the order of ``items``.

        ``fn`` must be a module-level function (it is pickled by name) whose result depends
        only on its arguments. Each idle worker takes the next item nobody has started (one
        at a time, so that no item waits behind a busy worker), and while the calling process
        waits for an item a worker computes, it computes the next free item itself; an item
        nobody has started when its turn comes is computed in the calling process. Closing the
        generator early (the caller's loop stops) drops the items not finished, and stops the
        pool if a worker still computes one (it starts again on next use). ``ahead``
        (:meth:`ahead` of the same ``fn``, ``mission`` and ``items``) holds items already
        started; while one of them is awaited nothing else is started (the caller may stop
        there).
        """
        items = list(items)
        futures = {} if ahead is None else ahead.take()
        if self.n <= 1 or (len(items) <= 1 and not futures):
            for item in items:
                yield fn(mission, item)
            return
        ex = self._executor()
        ref = self._ref(mission)
        early = set(futures)
        done = {}  # results the calling process computed ahead of their turn

        def free(i):  # the first item after i that nobody has started, or None
            return next((j for j in range(i + 1, len(items))
                         if j not in futures and j not in done), None)

        try:
            for i, item in enumerate(items):
                if i not in early:
                    busy = sum(not f.done() for f in futures.values())
                    while busy < self.n - 1 and (j := free(i)) is not None:
                        futures[j] = ex.submit(_call, fn, ref, items[j])
                        busy += 1
                if i in done:
                    yield done.pop(i).get()
                    continue
                f = futures.pop(i, None)
                if f is None:
                    yield fn(mission, item)
                    continue
                # (an idle worker was there for it: it is started, or about to be); one item
                # meanwhile, not more, so that a caller stopping at this one waits one at most
                if i not in early and not f.done() and (j := free(i)) is not None:
                    done[j] = _Result.of(fn, mission, items[j])
                yield f.result()
        finally:  # a worker still computing an item nobody wants is stopped (Ahead.cancel)
            if [f for f in futures.values() if not f.cancel() and not f.done()]:
                self.close()

    def close(self):
        """Stop the workers (at once: what they still compute is not wanted)."""
        if self._pool is not None:
            stop_pool(self._pool)
            self._pool = None


class _Result:
    """What ``fn(mission, item)`` returned or raised (an :class:`Exception`), computed ahead
    of its turn in :meth:`Workers.ordered` and handed over, or raised, at its turn."""

    def __init__(self, value=None, error=None):
        self.value, self.error = value, error

    @classmethod
    def of(cls, fn, mission, item):
        try:
            return cls(fn(mission, item))
        except Exception as exc:  # noqa: BLE001 - raised again at the item's turn
            return cls(error=exc)

    def get(self):
        if self.error is not None:
            raise self.error
        return self.value


class Ahead:
    """Items started on the workers by :meth:`Workers.ahead`: ``{index: future}``."""

    def __init__(self, workers, futures):
        self._workers = workers
        self._futures = futures

    def take(self):
        """The futures, handed over once (to :meth:`Workers.ordered`)."""
        futures, self._futures = self._futures, {}
        return futures

    def cancel(self):
        """Drop the items: those not started are cancelled, and a worker still computing one
        is stopped (the pool starts again on next use), so that the next items do not queue
        behind work nobody wants."""
        running = [f for f in self.take().values() if not f.cancel() and not f.done()]
        if running:
            self._workers.close()


@contextlib.contextmanager
def using(n, missions=()):
    """Make a :class:`Workers` of ``n`` processes the active one inside the block.

    Parameters
    ----------
    n : int or None
        Processes, the calling one included; None: :func:`default_workers`.
    missions : sequence of Mission, optional
        As :class:`Workers`.
    """
    global _ACTIVE
    w = Workers(default_workers() if n is None else n, missions)
    saved, _ACTIVE = _ACTIVE, w
    try:
        yield w
    finally:
        _ACTIVE = saved
        w.close()


def active():
    """The :class:`Workers` of the enclosing :func:`using` block, or None (serial)."""
    return _ACTIVE


def inherited(mission):
    """In a worker process of :class:`Workers`: ``mission``'s index among the missions the
    workers inherited (what :func:`inheritance` turns back into the calling process's own copy),
    or None (not in a worker, or a mission that travelled with its task)."""
    return _index(mission, _WORKER_MISSIONS)


def _index(mission, missions):
    """``mission``'s index among ``missions`` (an :class:`_Inherited`), or None."""
    for i, m in enumerate(missions):
        if m is mission:
            return _Inherited(i)
    return None


def inheritance(ref):
    """In the process that started the workers, inside its :func:`using` block: the mission that
    :func:`inherited` gave the index ``ref`` of in a worker.

    Raises
    ------
    RuntimeError
        Outside the :func:`using` block whose workers sent it (a worker's result unpickled
        anywhere else).
    """
    w = _ACTIVE
    if w is None or not 0 <= int(ref) < len(w.missions):
        raise RuntimeError("a plan worker's result refers to a mission of its pool: unpickle it "
                           "inside that pool's `using` block")
    return w.missions[int(ref)]


def _daemonic():
    """Whether this process is a daemonic :mod:`multiprocessing` process (another pool's
    worker), which may not start processes of its own. A process :mod:`multiprocessing` did not
    start has no need to import it (tens of modules, about 15 ms) to know it is not one."""
    mp = sys.modules.get("multiprocessing")
    return mp is not None and bool(mp.current_process().daemon)


def die_with(parent):
    """Make this pool worker end with the process ``parent`` that started the pool.

    Ctrl-C and SIGTERM are the parent's to handle (it stops the pool); on Linux the kernel
    kills the worker when the parent dies (``PR_SET_PDEATHSIG``), and a thread watching the
    parent's pid does it elsewhere, or if the parent died before that was set.
    """
    import signal
    import threading
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    ppid = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread does it
            pass

    def gone():
        if os.getppid() != ppid:
            return True
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            return True
        except OSError:
            pass
        return False

    def watch():
        while not gone():
            time.sleep(0.5)
        os._exit(1)

    if gone():
        os._exit(1)
    threading.Thread(target=watch, name="hopmission-parent-watch", daemon=True).start()


def process_pool(max_workers, *, initializer=None, initargs=(), mp_context=None):
    """A :class:`~concurrent.futures.ProcessPoolExecutor` that :func:`stop_pool` can stop at
    once: it notes the child processes that exist before it, so that the ones started after
    (its workers) are known without reading the executor's internals.

    Parameters
    ----------
    max_workers : int
        Worker processes.
    initializer, initargs, mp_context
        As :class:`~concurrent.futures.ProcessPoolExecutor`.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    earlier = {p.pid for p in multiprocessing.active_children()}
    ex = ProcessPoolExecutor(max_workers=max_workers, mp_context=mp_context,
                             initializer=initializer, initargs=initargs)
    _EARLIER_CHILDREN[ex] = earlier
    return ex


_EARLIER_CHILDREN = weakref.WeakKeyDictionary()
"""``{pool of process_pool: pids of this process's children from before it}``."""

STOP_TIMEOUT = 5.0
"""Seconds :func:`stop_pool` waits for a pool's manager to wind up once its workers are
killed."""


def stop_pool(ex):
    """Stop a process pool now: cancel what waits, kill its workers (a task cannot be
    interrupted any other way) and let the pool wind up, for at most :data:`STOP_TIMEOUT` s.

    The workers are this process's children (:func:`multiprocessing.active_children`)
    started since :func:`process_pool` made the pool (all of them, for another pool); the
    pool's manager thread is joined through :meth:`~concurrent.futures.Executor.shutdown`
    once they are dead (and the result pipe closed, :func:`_end_results`), so that the
    interpreter's exit hook finds it finished."""
    import multiprocessing

    earlier = _EARLIER_CHILDREN.pop(ex, set())
    procs = [p for p in multiprocessing.active_children() if p.pid not in earlier]
    for p in procs:
        with contextlib.suppress(OSError, ValueError):
            p.kill()
    for p in procs:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            p.join(2.0)
    _end_results(ex)
    with contextlib.suppress(Stalled):
        call_with_timeout(lambda: ex.shutdown(wait=True, cancel_futures=True), STOP_TIMEOUT,
                          name="pool-stop")


def _end_results(ex):
    """Close this process's end of the pipe that ``ex``'s workers send their results on.

    A worker killed while it sends a result leaves part of a message in that pipe, and the
    pool's manager thread waits for the rest of it for ever: its ``shutdown`` would not return
    and the interpreter's exit would hang on that thread. The workers dead, this process holds
    the pipe's last writing end; closing it ends the wait (end of file), the manager takes the
    pool as broken and winds up. A pool without that pipe (another Python) is left as it is."""
    writer = getattr(getattr(ex, "_result_queue", None), "_writer", None)
    if writer is not None:
        with contextlib.suppress(OSError):
            writer.close()
