"""Read the JSON summary back from a recording written by :mod:`hopmission.planner.record`.

Reads the recording alone (no mission file, no re-simulation): the summary is stored in the
``.rrd`` as a static text document at :data:`SUMMARY_ENTITY`, exactly as
``json.dumps`` wrote it, so every float comes back bit for bit. Only the chunk holding it is
read (:class:`rerun.chunk.RrdReader`, the chunk API; no dataframe engine needed).
"""

from __future__ import annotations

import json
import os
import stat
import warnings
from pathlib import Path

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
    problem = _mismatch(summary, _PLAN if entity == SUMMARY_ENTITY else _CAMPAIGN, "")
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


# The shape of the summaries, as far as the hop and campaign tables read them: a field maps to
# a type, a tuple of allowed types, a dict (a nested object), a one-element list (a list of
# those), or _VEC3. Keys in _OPTIONAL may be missing; other keys are not checked.
_NUM = (int, float)
_NUM_OR_NONE = (int, float, type(None))
_VEC3 = "three numbers"
_OPTIONAL = frozenset({"variant", "intermediate", "recording", "worst_run", "waypoint",
                       "waypoint_label", "kind", "tolerance", "waypoints", "totals"})
_PLAN = {
    "mission": str, "gravity": _NUM, "recording": (str, type(None)),
    "hops": [{
        "index": int, "variant": (str, type(None)), "intermediate": bool, "target": _VEC3,
        "waypoint": int, "waypoint_label": (str, type(None)), "kind": str,
        "impact_angle_cmd_deg": _NUM_OR_NONE, "impact_angle_deg": _NUM_OR_NONE,
        "miss": _NUM_OR_NONE, "bounces": int, "drift": _NUM_OR_NONE,
        "final_error": _NUM_OR_NONE, "control_effort": _NUM_OR_NONE, "delta_v": _NUM_OR_NONE,
        "flight_time": _NUM_OR_NONE,
    }],
}
_STATS = {"p50": _NUM_OR_NONE, "p95": _NUM_OR_NONE, "max": _NUM_OR_NONE}
_CAMPAIGN = {
    "mission": str, "runs": int, "seed": int, "recording": (str, type(None)),
    "hops": [{
        "index": int, "intermediate": bool, "reached": int, "completed": int, "miss": _STATS,
        "waypoint": int, "waypoint_label": (str, type(None)), "kind": str,
        "drift": _STATS, "final_error": _STATS,
        "settle_ellipse_95": {"semi_major": _NUM_OR_NONE, "semi_minor": _NUM_OR_NONE,
                              "angle_deg": _NUM_OR_NONE},
    }],
    "success_rate": _NUM, "completed_rate": _NUM, "failures": dict,
    "worst_run": (dict, type(None)),
    "tolerance": _NUM_OR_NONE,
    "waypoints": [{
        "waypoint": int, "hop": int, "waypoint_label": (str, type(None)),
        "first_try_rate": _NUM_OR_NONE, "reached_rate": _NUM_OR_NONE,
        "predicted_first_try_rate": _NUM_OR_NONE, "corrections": dict,
    }],
    "totals": {k: {"n": int, "mean": _NUM_OR_NONE, "p95": _NUM_OR_NONE, "max": _NUM_OR_NONE}
               for k in ("hops", "delta_v", "control_effort", "time")},
}
_WORST = {"run": int, "seed": int, "completed": bool, "final_error": _NUM_OR_NONE,
          "failure": (str, type(None))}


def _mismatch(value, spec, where):
    """Where ``value`` departs from ``spec`` (``"hops[2].miss: ..."``), or None."""
    if isinstance(spec, dict):
        if not isinstance(value, dict):
            return f"{where or 'the document'}: expected an object"
        for key, sub in spec.items():
            at = f"{where}.{key}" if where else key
            if key not in value:
                if key in _OPTIONAL:
                    continue
                return f"{at}: missing"
            problem = _mismatch(value[key], sub, at)
            if problem is None and key == "worst_run" and value[key] is not None:
                problem = _mismatch(value[key], _WORST, at)
            if problem is None and key == "failures":
                bad = [k for k, n in value[key].items() if not isinstance(n, int)
                       or isinstance(n, bool)]
                problem = f"{at}.{bad[0]}: expected an integer" if bad else None
            if problem is not None:
                return problem
        return None
    if isinstance(spec, list):
        if not isinstance(value, list):
            return f"{where}: expected a list"
        for i, item in enumerate(value):
            problem = _mismatch(item, spec[0], f"{where}[{i}]")
            if problem is not None:
                return problem
        return None
    if spec is _VEC3:
        ok = (isinstance(value, list) and len(value) == 3
              and all(isinstance(v, _NUM) and not isinstance(v, bool) for v in value))
        return None if ok else f"{where}: expected {_VEC3}"
    types = spec if isinstance(spec, tuple) else (spec,)
    if isinstance(value, bool) and bool not in types:
        ok = False
    else:
        ok = isinstance(value, types)
    if ok:
        return None
    names = {int: "an integer", float: "a number", str: "a string", bool: "true/false",
             dict: "an object", type(None): "null"}
    if float in types:
        types = tuple(t for t in types if t is not int)
    return f"{where}: expected {' or '.join(names[t] for t in types)}"


def _one_line(exc):
    s = " ".join(str(exc).split())
    return (s[:200] + "…") if len(s) > 200 else (s or type(exc).__name__)
