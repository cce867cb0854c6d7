"""Opening the recording's viewer on a written file."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..inspect import RecordingError


def _viewer_executable():
    exe = "rerun.exe" if os.name == "nt" else "rerun"
    here = Path(sys.executable).parent / exe
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    return shutil.which("rerun")


def spawn_viewer(path):
    """Open ``path`` in the Rerun viewer, as a detached process (returns at once).

    The ``rerun`` executable is looked for next to the running Python, then on ``PATH``.

    Raises
    ------
    RecordingError
        The file does not exist, or no ``rerun`` executable was found.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording to open")
    exe = _viewer_executable()
    if exe is None:
        raise RecordingError(
            "cannot open the viewer: no `rerun` executable next to "
            f"{sys.executable} or on PATH (pip install rerun-sdk)"
        )
    kw = {}
    if os.name == "nt":  # pragma: no cover
        kw["creationflags"] = subprocess.DETACHED_PROCESS | subprocess.CREATE_NEW_PROCESS_GROUP
    else:
        kw["start_new_session"] = True
    try:
        proc = subprocess.Popen(
            [exe, str(path)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=True,
            **kw,
        )
    except OSError as exc:
        raise RecordingError(f"cannot start the viewer {exe}: {exc.strerror or exc}") from None
    return proc
