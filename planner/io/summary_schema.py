"""The JSON summaries' shapes, as JSON Schemas (draft 2020-12), and the check that applies them.

``hopmission inspect`` reads a summary back from a recording and refuses one that the hop and
campaign tables could not read (:func:`hopmission.planner.io.inspect.read_summary`). The shapes
are written here in the language of the mission file's schema (:mod:`.schema`), JSON Schema,
so that there is one schema language: :func:`summary_schema` gives them to any validator, and
:func:`mismatch` checks a document against them with one-line messages naming the field
(``hops[2].miss: expected a number or null``). A shape lists what the tables read: other keys
are allowed and not checked; keys that are not ``required`` may be missing.

:func:`mismatch` implements the part of JSON Schema used here: ``type`` (a name or a list),
``properties`` with ``required``, ``additionalProperties`` as a schema, ``items``, and lists of
a fixed number of numbers (``[x, y, z]``, checked as one).
"""

from __future__ import annotations

__all__ = ["summary_schema", "mismatch"]

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_STR_OR_NULL = {"type": ["string", "null"]}
_VEC3 = {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3}


#: Keys any object of a summary may lack (older recordings, plans without variants, ...).
_OPTIONAL = frozenset({"variant", "intermediate", "recording", "worst_run", "waypoint",
                       "waypoint_label", "kind", "tolerance", "waypoints", "totals"})


def _obj(props: dict, *, nullable=False) -> dict:
    """An object with the keys ``props`` (name → schema, checked in this order), each required
    unless it is one of :data:`_OPTIONAL`; other keys allowed."""
    return {"type": ["object", "null"] if nullable else "object", "properties": props,
            "required": [k for k in props if k not in _OPTIONAL]}


def _list(item: dict) -> dict:
    return {"type": "array", "items": item}


def _stats(*keys) -> dict:
    return _obj({k: _NUM_OR_NULL for k in keys})


_PLAN = _obj({
    "mission": _STR, "gravity": _NUM, "recording": _STR_OR_NULL,
    "hops": _list(_obj({
        "index": _INT, "variant": _STR_OR_NULL, "intermediate": _BOOL, "target": _VEC3,
        "waypoint": _INT, "waypoint_label": _STR_OR_NULL, "kind": _STR,
        "impact_angle_cmd_deg": _NUM_OR_NULL, "impact_angle_deg": _NUM_OR_NULL,
        "miss": _NUM_OR_NULL, "bounces": _INT, "drift": _NUM_OR_NULL,
        "final_error": _NUM_OR_NULL, "control_effort": _NUM_OR_NULL, "delta_v": _NUM_OR_NULL,
        "flight_time": _NUM_OR_NULL,
    })),
})
_STATS = _stats("p50", "p95", "max")
_CAMPAIGN = _obj({
    "mission": _STR, "runs": _INT, "seed": _INT, "recording": _STR_OR_NULL,
    "hops": _list(_obj({
        "index": _INT, "intermediate": _BOOL, "reached": _INT, "completed": _INT,
        "miss": _STATS, "waypoint": _INT, "waypoint_label": _STR_OR_NULL, "kind": _STR,
        "drift": _STATS, "final_error": _STATS,
        "settle_ellipse_95": _stats("semi_major", "semi_minor", "angle_deg"),
    })),
    "success_rate": _NUM, "completed_rate": _NUM,
    "failures": {"type": "object", "additionalProperties": _INT},
    "worst_run": _obj({"run": _INT, "seed": _INT, "completed": _BOOL,
                       "final_error": _NUM_OR_NULL, "failure": _STR_OR_NULL}, nullable=True),
    "tolerance": _NUM_OR_NULL,
    "waypoints": _list(_obj({
        "waypoint": _INT, "hop": _INT, "waypoint_label": _STR_OR_NULL,
        "first_try_rate": _NUM_OR_NULL, "reached_rate": _NUM_OR_NULL,
        "predicted_first_try_rate": _NUM_OR_NULL, "corrections": {"type": "object"},
    })),
    "totals": _obj({k: _obj({"n": _INT, "mean": _NUM_OR_NULL, "p95": _NUM_OR_NULL,
                             "max": _NUM_OR_NULL})
                    for k in ("hops", "delta_v", "control_effort", "time")}),
})


def summary_schema(campaign: bool = False) -> dict:
    """The JSON Schema (draft 2020-12) of the JSON summary of ``hopmission plan --json`` (or,
    with ``campaign``, of ``hopmission montecarlo --json``), as far as the tables read it.

    Parameters
    ----------
    campaign : bool, optional
        The campaign's summary instead of the plan's.

    Returns
    -------
    dict
    """
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": f"hopmission {'campaign' if campaign else 'plan'} summary",
            **(_CAMPAIGN if campaign else _PLAN)}


_NAMES = {"integer": "an integer", "number": "a number", "string": "a string",
          "boolean": "true/false", "object": "an object", "null": "null", "array": "a list"}
_WORDS = {2: "two", 3: "three", 4: "four"}


def _is(value, kind: str) -> bool:
    if kind == "null":
        return value is None
    if kind == "boolean":
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    return isinstance(value, {"integer": int, "number": int | float, "string": str,
                              "object": dict, "array": list}[kind])


def _is_vector(schema: dict) -> bool:
    n = schema.get("minItems")
    return n is not None and n == schema.get("maxItems") and schema.get("items") == _NUM


def mismatch(value, schema: dict, where: str = "") -> str | None:
    """Where ``value`` departs from ``schema`` (``"hops[2].miss: expected a number or
    null"``), or None.

    Parameters
    ----------
    value : object
        A JSON document, as :func:`json.loads` returns it.
    schema : dict
        One of :func:`summary_schema`'s schemas (or a part of one).
    where : str, optional
        The field path of ``value`` (``""``: the document).

    Returns
    -------
    str or None
    """
    if _is_vector(schema):  # [x, y, z]: one unit
        n = schema["minItems"]
        ok = isinstance(value, list) and len(value) == n and all(_is(v, "number") for v in value)
        return None if ok else f"{where}: expected {_WORDS[n]} numbers"
    kinds = schema.get("type")
    kinds = [kinds] if isinstance(kinds, str) else kinds
    if kinds is not None and not any(_is(value, k) for k in kinds):
        if "number" in kinds:
            kinds = [k for k in kinds if k != "integer"]
        return f"{where or 'the document'}: expected {' or '.join(_NAMES[k] for k in kinds)}"
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for key, sub in props.items():
            at = f"{where}.{key}" if where else key
            if key not in value:
                if key in schema.get("required", ()):
                    return f"{at}: missing"
                continue
            if (problem := mismatch(value[key], sub, at)) is not None:
                return problem
        if isinstance(extra := schema.get("additionalProperties"), dict):
            for key, item in value.items():
                at = f"{where}.{key}" if where else key
                if key not in props and (problem := mismatch(item, extra, at)) is not None:
                    return problem
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            if (problem := mismatch(item, schema["items"], f"{where}[{i}]")) is not None:
                return problem
    return None
