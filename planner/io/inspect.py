"""Read the JSON summary back from a recording written by :mod:`hopmission.planner.io.record`.

Reads the recording alone (no mission file, no re-simulation): the summary is stored in the
``.rrd`` as a static text document at :data:`SUMMARY_ENTITY`, exactly as
``json.dumps`` wrote it, so every float comes back bit for bit. Only the chunk holding it is
read (:class:`rerun.chunk.RrdReader`, the chunk API; no dataframe engine needed). A summary
the tables could not read is refused against its JSON Schema (:mod:`.summary_schema`).
"""

from __future__ import annotations

import json
import os
import stat
import warnings
from pathlib import Path

from .summary_schema import mismatch, summary_schema

__all__ = ["RecordingError", "NotACampaign", "read_summary", "APPLICATION_ID",
           "SUMMARY_ENTITY", "CAMPAIGN_ENTITY"]

APPLICATION_ID = "hopmission"
"""Application id of every recording hopmission writes."""
SUMMARY_ENTITY = "/summary"
"""Entity holding the JSON summary (a static ``TextDocument``)."""
CAMPAIGN_ENTITY = "/campaign/summary"
"""Entity holding a dispersion campaign's JSON summary (``hopmission montecarlo``)."""
_MAGIC = b"RRF2"


class RecordingError(ValueError):
    """A recording that cannot be read back (one line, names the file), or the viewer cannot
    be started."""


class NotACampaign(RecordingError):
    """A campaign's summary was asked of a plan recording (``hopmission plan``'s, which holds
    the hop summary only)."""


def read_summary(path, entity=SUMMARY_ENTITY) -> dict:
    """The JSON summary stored in a hopmission recording.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.rrd`` written by ``hopmission plan`` (or ``montecarlo``).
    entity : str, optional
        :data:`SUMMARY_ENTITY` (default: the mission's hop summary) or
        :data:`CAMPAIGN_ENTITY` (a campaign's statistics).

    Returns
    -------
    dict

    Raises
    ------
    NotACampaign
        (a :class:`RecordingError`) ``entity`` is :data:`CAMPAIGN_ENTITY` and the file is a plan
        recording: it holds the hop summary (:data:`SUMMARY_ENTITY`) only.
    RecordingError
        One line: the file is missing or unreadable, is not an RRD file, is truncated or was
        never finished (no RRD footer), or was not written by hopmission (no summary).
    """
    p = Path(path)
    name = str(p)
    try:  # non-blocking, so that a FIFO or device is refused instead of waited on
        with open(os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)), "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if stat.S_ISDIR(mode):
                raise IsADirectoryError
            if not stat.S_ISREG(mode):
                raise RecordingError(f"{name}: not a regular file, not a recording")
            head = fh.read(len(_MAGIC))
    except FileNotFoundError:
        raise RecordingError(f"{name}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{name}: is a folder, not a recording") from None
    except OSError as exc:
        raise RecordingError(f"{name}: cannot read: {exc.strerror or exc}") from None
    if head != _MAGIC:
        raise RecordingError(f"{name}: not an RRD recording (no Rerun file header)")

    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "RRD file has no footer": reported below
            reader = RrdReader(p)
            entries = reader.recordings()
    except Exception as exc:  # noqa: BLE001 - the reader's errors are not typed
        raise RecordingError(f"{name}: truncated or damaged RRD file ({_one_line(exc)})") from None
    ours = [e for e in entries if e.application_id == APPLICATION_ID]
    if not ours:
        apps = sorted({e.application_id for e in entries})
        found = f"application id {', '.join(apps)}" if apps else "no recording in it"
        raise RecordingError(f"{name}: not a hopmission recording ({found})")
    try:
        store = reader.store(store=ours[0])
    except Exception:  # noqa: BLE001 - RuntimeError "Legacy RRD without footer", ...
        raise RecordingError(
            f"{name}: truncated or incomplete recording (no RRD footer); write it again with "
            "`hopmission plan`"
        ) from None
    try:
        texts = _texts(store, entity)
    except Exception as exc:  # noqa: BLE001
        raise RecordingError(f"{name}: damaged recording ({_one_line(exc)})") from None
    if not texts:
        if entity == CAMPAIGN_ENTITY and _texts(store, SUMMARY_ENTITY):
            raise NotACampaign(f"{name} is a plan recording, not a campaign's (it holds no "
                               f"{entity} summary); read its hop summary instead")
        what = "plan" if entity == SUMMARY_ENTITY else "campaign"
        raise RecordingError(
            f"{name}: not a hopmission {what} recording (no {entity} summary in it)"
        )
    try:
        summary = json.loads(texts[-1])
    except ValueError:
        raise RecordingError(f"{name}: the {entity} document is not valid JSON") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("hops"), list):
        raise RecordingError(f"{name}: the {entity} document has no hop list")
    problem = mismatch(summary, summary_schema(campaign=entity != SUMMARY_ENTITY))
    if problem is not None:
        raise RecordingError(f"{name}: the {entity} document is malformed: {problem}")
    return summary


def _texts(store, entity):
    """The static text documents logged at ``entity``, in order."""
    chunks = (
        store.stream()
        .filter(content=entity, is_static=True, components="TextDocument:text")
        .to_chunks()
    )
    texts = []
    for ch in chunks:
        col = ch.to_record_batch().column("TextDocument:text")
        texts += [t for cell in col.to_pylist() if cell for t in cell]
    return texts


def _one_line(exc):
    s = " ".join(str(exc).split())
    return (s[:200] + "…") if len(s) > 200 else (s or type(exc).__name__)
