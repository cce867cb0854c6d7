"""The mission file's JSON Schema (draft 2020-12) and its documentation's key tables, derived
from the key declarations the loader validates with.

``hopmission schema`` prints the schema. Every section (``robot:``, ``planner:``,
``dispersions:``, ``navigation:``, ...) comes from the same key table
:func:`hopmission.planner.mission.load_mission` validates with (``SECTIONS``), and every terrain
kind from its own declaration (``mission_keys`` of the registered kinds): each key's reader
carries the schema of what it accepts, ranges included, and each key its meaning (the
schema's ``description``, which editors show). So the loader, the schema and docs/missions.md
(:func:`key_tables`; ``python -m hopmission.planner.io.schema docs/missions.md`` rewrites its
tables) cannot disagree on a key, a type, a default or a range. Waypoints, gravity, the top
level and ``variants:`` are written here, from the loader's names and constants. The schema
checks the shape a file must have; the loader still gives the one-line, line-numbered errors
and the checks across keys (a robust objective needs ``aim: compensate``, a waypoint inside
the terrain, ...).

Editors that read JSON Schema complete and check mission files with it: with the YAML
extension of VS Code (Red Hat's), write it once with ``hopmission schema > hopmission.schema.json``
and put ``# yaml-language-server: $schema=hopmission.schema.json`` at the top of a mission
file (or map ``*.yaml`` of the missions folder to it in ``yaml.schemas``).
"""

from __future__ import annotations

from .. import mission as _m
from ..fields import markdown_table
from ..world.terrain import mission_kinds

__all__ = ["SCHEMA_ID", "doc_table", "key_tables", "mission_schema", "with_key_tables"]

SCHEMA_ID = "https://hopmission.invalid/schema/mission-1.json"
"""The schema's ``$id`` (a name, not an address to fetch)."""

def _terrain():
    kinds = [keys.json_schema(kind) for kind, keys in mission_kinds().items()]
    return {"oneOf": kinds, "description": "the terrain; `type` names its kind"}


def _partial_terrain():
    """A variant's terrain: any key of any kind, each with the schemas the kinds give it."""
    props: dict = {"type": {"enum": list(mission_kinds())}}
    for keys in mission_kinds().values():
        for k in keys.keys:
            alts = props.setdefault(k.key, {"anyOf": [{"type": "null"}]})["anyOf"]
            if k.read.json_schema not in alts:
                alts.append(k.read.json_schema)
    return {"type": "object", "additionalProperties": False, "properties": props}


def _waypoints():
    keys = _m.WAYPOINT_KEYS
    one = {"anyOf": [
        keys[0].read.json_schema,
        {"type": "object", "required": [k.key for k in keys if k.required],
         "additionalProperties": False, "properties": {k.key: k.json_schema() for k in keys}},
    ]}
    return {"type": "array", "items": one, "minItems": 2}


def key_tables() -> dict[str, str]:
    """The key tables of docs/missions.md, generated from the same declarations: heading
    line → Markdown table (the top level, the waypoints, the mapping sections and their nested
    mappings, the terrain kinds)."""
    out = {"### Top level": markdown_table([k.row() for k, _ in _m.TOP_LEVEL]),
           "### `waypoints`": markdown_table([k.row() for k in _m.WAYPOINT_KEYS])}
    for name, section in _m.SECTIONS.items():
        out[f"### `{name}`"] = section.markdown()
        for k in section.keys:
            if (nested := getattr(k.read, "section", None)) is not None:
                out[f"#### `{name}.{k.key}`"] = nested.markdown()
    rows = [r for kind, keys in mission_kinds().items() for r in keys.rows(kind)]
    out["### `terrain`"] = markdown_table(
        rows, ("type", "key", "type", "default", "allowed", "meaning"))
    return out


def _table_at(text: str, heading: str) -> tuple[int, int]:
    """``(start, end)`` of the first table under the line ``heading`` in ``text``."""
    at = text.index(f"\n{heading}\n") + len(heading) + 2
    start = text.index("\n|", at) + 1
    nxt = text.find("\n#", at)
    if nxt != -1 and nxt < start:
        raise ValueError(f"no table under {heading!r}")
    end = start
    while end < len(text) and text.startswith("|", end):
        end = text.index("\n", end) + 1
    return start, end


def doc_table(text: str, heading: str) -> str:
    """The first table under the line ``heading`` of a Markdown ``text``, as written."""
    start, end = _table_at(text, heading)
    return text[start:end]


def with_key_tables(text: str) -> str:
    """``text`` (docs/missions.md) with every key table replaced by the generated one."""
    for heading, table in key_tables().items():
        start, end = _table_at(text, heading)
        text = text[:start] + table + text[end:]
    return text


def mission_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a mission file, as a JSON-able dict."""
    own = {"terrain": _terrain(), "waypoints": _waypoints()}
    top = {k.key: k.json_schema(own.get(k.key)) for k, _ in _m.TOP_LEVEL}
    # a variant overrides parts of the mission: its terrain may name only the keys it changes
    partial = {k: top[k] for k in _m._VARIANT_KEYS if k != "label"}
    partial["terrain"] = _partial_terrain()
    variant = {"type": "object", "required": ["label"], "additionalProperties": False,
               "properties": {"label": {"type": "string"}, **partial}}
    top["variants"] = _m._TOP["variants"].json_schema({"type": "array", "items": variant})
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "hopmission mission file",
        "type": "object",
        "required": [k.key for k, _ in _m.TOP_LEVEL if k.required],
        "additionalProperties": False,
        "properties": {k: top[k] for k in _m._TOP_KEYS},
    }


if __name__ == "__main__":  # python -m hopmission.planner.io.schema docs/missions.md
    import sys
    from pathlib import Path

    for name in sys.argv[1:]:
        doc = Path(name)
        doc.write_text(with_key_tables(doc.read_text(encoding="utf-8")), encoding="utf-8")
