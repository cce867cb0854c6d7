"""Atomic output of a recording: a temporary file, time-bounded Rerun calls, the reason of a
failed write found again, the file read back, and the rename.

Rerun's file writer only logs its I/O errors and can stall on a nearly full disk, so a write
is judged here, not by Rerun: the open and the finish run with a time bound, a failure is
probed for its ``errno`` by writing to the file, and the finished file is synced and read back
(its footer and manifest) before it is renamed onto the output. The output therefore appears
only complete, and an existing one is left as it was on any failure.
"""

from __future__ import annotations

import contextlib
import math
import os
import uuid
from pathlib import Path

import rerun as rr

from ...timeouts import Stalled, call_with_timeout
from ..inspect import APPLICATION_ID

OPEN_TIMEOUT = 10.0
"""Seconds opening the recording file (writing its header and blueprint) may take before the
write is given up as failed: the Rerun file writer can stall on a nearly full disk. The
environment variable ``HOPMISSION_OPEN_TIMEOUT`` (seconds, > 0) overrides it (a slow network
file system may want more, a test of a full disk less)."""


def open_timeout():
    """:data:`OPEN_TIMEOUT`, or ``HOPMISSION_OPEN_TIMEOUT`` when it is a number > 0."""
    try:
        t = float(os.environ.get("HOPMISSION_OPEN_TIMEOUT", OPEN_TIMEOUT))
    except ValueError:
        return OPEN_TIMEOUT
    return t if math.isfinite(t) and t > 0.0 else OPEN_TIMEOUT


WRITE_TIMEOUT = 60.0
"""Seconds finishing the recording file (flushing it, writing its footer) may take."""


def temp_path(path) -> Path:
    """A fresh temporary name next to ``path`` (``.hm-<8 hex>.tmp``): short, so any name
    valid for ``path`` is valid for it, and in the same folder, so the final rename is atomic."""
    path = Path(path)
    return path.with_name(f".hm-{uuid.uuid4().hex[:8]}.tmp")


def bounded(call, tmp, what, timeout=None, *, poll=None, grace=0.0):
    """Run ``call()`` in a helper thread for at most ``timeout`` s (:data:`WRITE_TIMEOUT`); a
    Rerun error or a stall becomes the :class:`OSError` of the write (:func:`write_error`).

    ``poll`` and ``grace`` are those of :func:`hopmission.planner.timeouts.call_with_timeout`:
    the writer's :meth:`~hopmission.planner.interrupts.Deferral.check`, so that an interrupt
    does not wait for the call, and the time an interrupted call is given to end (the open,
    so that the file it creates exists when it is removed).
    """
    timeout = WRITE_TIMEOUT if timeout is None else timeout
    try:
        call_with_timeout(call, timeout, name=what, poll=poll, grace=grace)
    except Stalled:  # stalled inside Rerun: don't let its exit hook wait for it too
        rr.unregister_shutdown()
        err = write_error(tmp, f"the recording writer stalled for {timeout:g} s")
        err.stalled = True  # the stream is stuck: closing it would stall too
        raise err from None
    except (RuntimeError, OSError) as exc:  # Rerun's "Failed to encode LogMsg: ..."
        raise write_error(tmp, str(exc)) from None


def write_error(tmp, detail) -> OSError:
    """The :class:`OSError` of a failed write to ``tmp``.

    Rerun's file writer only logs its I/O errors, so the reason is found again by writing to
    the file (ENOSPC, EFBIG, EIO...), else taken from Rerun's ``(os error N)``, else ``detail``.
    """
    import errno
    import re as _re

    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_APPEND)
    except OSError:  # gone or not a file: no probe
        fd = None
    if fd is not None:
        try:
            for _ in range(16):  # up to 1 MiB more, removed with the file
                os.write(fd, b"\0" * 65536)
            os.fsync(fd)
        except OSError as exc:
            return OSError(exc.errno, os.strerror(exc.errno))
        finally:
            os.close(fd)
    m = _re.search(r"\(os error (\d+)\)", detail)
    if m:
        return OSError(int(m.group(1)), os.strerror(int(m.group(1))))
    return OSError(errno.EIO, " ".join(detail.split())[:200] or "write failed")


def check_complete(tmp):
    """Raise the write's :class:`OSError` unless ``tmp`` is a complete recording on disk: it is
    synced, and its RRD footer and chunk manifest read back."""
    import warnings

    from rerun.chunk import RrdReader

    try:
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "RRD file has no footer": the failure below
            reader = RrdReader(tmp)
            ours = [e for e in reader.recordings() if e.application_id == APPLICATION_ID]
            reader.store(store=ours[0])
    except Exception as exc:  # noqa: BLE001 - truncated or unreadable: the write failed
        raise write_error(tmp, f"incomplete recording ({exc})") from None


def commit(tmp, path, deferral):
    """Rename ``tmp`` onto ``path``, unless an interrupt came first.

    This is the last point where an interrupt stops the write (``deferral.check()``, see
    :mod:`hopmission.planner.interrupts`): one that comes during or after the rename finds the
    recording in place, and is the concern of whoever ends the deferral.
    """
    deferral.check()
    os.replace(tmp, path)


def discard(rec, tmp, stalled=False):
    """Remove ``tmp`` and close ``rec`` (bounded, unless it ``stalled`` already), after a
    failure or an interrupt.

    The file goes first, so that an interrupted write leaves no name behind even while the
    stream still flushes what it holds (into the removed file); where an open file cannot be
    removed, it goes after the stream is closed.
    """
    try:
        tmp.unlink()
        removed = True
    except FileNotFoundError:
        removed = True
    except PermissionError:  # an open file cannot be removed on this system
        removed = False
    try:
        if not stalled:
            bounded(rec.disconnect, tmp, "close", timeout=5.0)
    except OSError:  # already failing; the original error matters
        pass
    if not removed:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
