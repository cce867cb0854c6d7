"""Atomic output of a recording: a temporary file, time-bounded Rerun calls, the reason of a
failed write found again, the file read back, and the rename.

Rerun's file writer only logs its I/O errors and can stall on a nearly full disk, so a write
is judged here, not by Rerun: the open and the finish run with a time bound, a failure is
probed for its ``errno`` by writing to the file, and the finished file is synced and read back
(its footer and manifest) before it is renamed onto the output. The output therefore appears
only complete, and an existing one is left as it was on any failure.
"""

from __future__ import annotations

import math
import os
import uuid
from pathlib import Path

import rerun as rr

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


def bounded(call, tmp, what, timeout=None):
    """Run ``call()`` in a helper thread for at most ``timeout`` s (:data:`WRITE_TIMEOUT`); a
    Rerun error or a stall becomes the :class:`OSError` of the write (:func:`write_error`)."""
    import threading

    box = {}

    def go():
        try:
            call()
        except BaseException as exc:  # noqa: BLE001 - handed to the calling thread
            box["exc"] = exc

    th = threading.Thread(target=go, name=f"hopmission-{what}", daemon=True)
    th.start()
    timeout = WRITE_TIMEOUT if timeout is None else timeout
    th.join(timeout)
    if th.is_alive():  # stalled inside Rerun: don't let its exit hook wait for it too
        rr.unregister_shutdown()
        err = write_error(tmp, f"the recording writer stalled for {timeout:g} s")
        err.stalled = True  # the stream is stuck: closing it would stall too
        raise err
    exc = box.get("exc")
    if isinstance(exc, (RuntimeError, OSError)):  # Rerun's "Failed to encode LogMsg: ..."
        raise write_error(tmp, str(exc)) from None
    if exc is not None:
        raise exc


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


def discard(rec, tmp, stalled=False):
    """Close ``rec`` (bounded, unless it ``stalled`` already) and remove ``tmp``, after a
    failure."""
    try:
        if not stalled:
            bounded(rec.disconnect, tmp, "close", timeout=5.0)
    except OSError:  # already failing; the original error matters
        pass
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass
