"""The vocabulary of mission-file keys: typed readers of YAML nodes, and key tables.

A mission file is validated from the YAML node graph, so that every error names its field and
line (:mod:`hopmission.planner.mission`). This module holds what every part of the file is read
with, so that the mission loader and the terrain kinds (each declares its own keys in its module,
:mod:`hopmission.planner.world.terrain`) share one language:

* checks of one node -- :func:`number`, :func:`integer`, :func:`string`, :func:`choice`,
  :func:`vector`, :func:`mapping`, ... -- that raise a one-line
  :class:`~hopmission.planner.errors.MissionError` through :meth:`Ctx.fail`;
* readers, ``read(ctx, node, path) -> value``, made by :func:`num`, :func:`deg`, :func:`int_in`,
  :func:`one_of`, ... from a range or a list of choices. A reader carries what it accepts in
  three forms derived from that one statement: the check itself, its JSON Schema
  (``read.json_schema``) and its "type" and "allowed" texts for the documentation's key tables
  (``read.doc_type``, ``read.doc_allowed``);
* :class:`Key` (one key: its reader, default and meaning) and :class:`Section` (a mapping of
  keys that builds a dataclass); :class:`KindKeys` is the same for a terrain kind, whose
  builder turns the values read into a terrain.

The JSON Schema (:mod:`hopmission.planner.io.schema`) and the key tables of docs/missions.md
(:func:`markdown_table`) are generated from these declarations.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from .errors import FieldError, MissionError

__all__ = [
    "COORD", "DEG", "MAX_COORD", "Ctx", "Key", "KindInput", "KindKeys", "Reader", "Section",
    "angle_deg", "boolean", "choice", "choice_or_number", "deg", "deg_pair", "describe",
    "doc_range", "doc_value", "int_in", "integer", "markdown_table", "mapping", "num", "number",
    "one_of", "point", "point_list", "range_schema", "replaced", "required", "resolve_path",
    "sequence", "string", "sub", "text", "value_of", "vector", "with_schema", "word_of",
    "word_or_deg", "word_or_num",
]

#: Largest |coordinate| of any position, station, height or width in a mission (m).
MAX_COORD = 1e6
#: The range of a coordinate, as keyword arguments of :func:`number` and :func:`num`.
COORD = {"lo": -MAX_COORD, "hi": MAX_COORD}
DEG = math.pi / 180.0
"""Radians per degree."""

TAG = "tag:yaml.org,2002:"
STR, INT, FLOAT, BOOL, NULL = (TAG + t for t in ("str", "int", "float", "bool", "null"))
SEQ, MAP, MERGE = TAG + "seq", TAG + "map", TAG + "merge"
PLAIN_TAGS = {STR, INT, FLOAT, BOOL, NULL}
# YAML 1.1 reads 1e3 (no dot) as a string; accept it as a float when unquoted.
EXP_FLOAT = re.compile(r"[-+]?(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)[eE][-+]?\d+")

def one_line(text: str) -> str:
    """``text`` on one line (runs of whitespace, newlines included, made one space)."""
    return " ".join(str(text).split())


def node_line(node: Node) -> int:
    """The 1-based line where ``node`` starts."""
    return node.start_mark.line + 1


def lookup_line(line_of: Mapping[str, int], path: str, default: int) -> int:
    """Line of ``path`` or of its longest known parent."""
    while path:
        if path in line_of:
            return line_of[path]
        cut = max(path.rfind("."), path.rfind("["))
        if cut <= 0:
            break
        path = path[:cut]
    return line_of.get(path, default)


def fmt(x: float) -> str:
    """Compact number for messages: -90, 0.5, 1e-06."""
    return format(float(x), "g")


class Ctx:
    """Where errors go: the source name, a field prefix and the path → line map."""

    def __init__(self, source: str, base_dir: Path, prefix: str = ""):
        self.source = source
        self.base_dir = base_dir
        self.prefix = prefix
        self.line_of: dict[str, int] = {}

    def fail(self, path: str, line: int, message: str) -> NoReturn:
        """Raise the one-line :class:`MissionError` ``<source>:<line>: <field>: <message>``."""
        field = f"{self.prefix}{path}".rstrip(".")
        head = f"{field}: " if field else ""
        raise MissionError(one_line(f"{self.source}:{line}: {head}{message}"))

    def note(self, path: str, line: int) -> None:
        """Remember the line of field ``path``."""
        self.line_of[path] = line


CONSTRUCTOR = SafeConstructor()


def scalar(node: ScalarNode) -> Any:
    """Python value of a plain scalar node (str, int, float, bool, None)."""
    tag = node.tag
    if tag == STR:
        if node.style is None and EXP_FLOAT.fullmatch(node.value):
            return float(node.value.replace("_", ""))
        return node.value
    if tag == INT:
        return CONSTRUCTOR.construct_yaml_int(node)
    if tag == FLOAT:
        return CONSTRUCTOR.construct_yaml_float(node)
    if tag == BOOL:
        return CONSTRUCTOR.construct_yaml_bool(node)
    if tag == NULL:
        return None
    raise TypeError(tag)


def describe(node: Node) -> str:
    """The offending value, as written, for messages."""
    if isinstance(node, ScalarNode):
        text = node.value if len(node.value) <= 60 else node.value[:57] + "..."
        if node.tag == BOOL:
            return f"{text} (a boolean)"
        if node.tag == NULL:
            return "null"
        if node.tag in (INT, FLOAT) or (
            node.tag == STR and node.style is None and EXP_FLOAT.fullmatch(node.value)
        ):
            return text
        if node.tag == STR:
            return repr(text)
        return f"{text!r} (tagged {node.tag})"
    if isinstance(node, SequenceNode):
        n = len(node.value)
        return f"a list of {n} item{'s' if n != 1 else ''}"
    return "a mapping"


def is_null(node: Node | None) -> bool:
    """``node`` is absent or an explicit null (the default applies)."""
    return node is None or (isinstance(node, ScalarNode) and node.tag == NULL)


def check_tag(ctx: Ctx, node: Node, path: str) -> None:
    """Refuse a node with an explicit tag other than the plain ones."""
    ok = {ScalarNode: PLAIN_TAGS, SequenceNode: {SEQ}, MappingNode: {MAP}}[type(node)]
    if node.tag not in ok:
        ctx.fail(path, node_line(node), f"unsupported YAML tag {node.tag!r}; plain values only")


def mapping(ctx: Ctx, node: Node, path: str, allowed, required=(), what="a mapping"):
    """Check a mapping node; return {key: (key_node, value_node)} in file order.

    Unknown, duplicate and non-string keys are errors; required keys must be present and not
    null. Every key is noted in ``ctx.line_of`` (line of the key for collections, of the value
    for scalars).
    """
    if not isinstance(node, MappingNode):
        ctx.fail(path, node_line(node), f"must be {what}, got {describe(node)}")
    check_tag(ctx, node, path)
    out: dict[str, tuple[Node, Node]] = {}
    for knode, vnode in node.value:
        if not isinstance(knode, ScalarNode) or knode.tag not in (
            STR,
            INT,
            FLOAT,
            BOOL,
            NULL,
            MERGE,
        ):
            ctx.fail(path, node_line(knode), f"keys must be plain names, got {describe(knode)}")
        key = knode.value
        sub = f"{path}.{key}" if path else key
        if knode.tag == MERGE or (knode.style is None and key == "<<"):
            ctx.fail(
                sub,
                node_line(knode),
                "YAML merge keys ('<<') are not supported; use variants or write the keys out",
            )
        if key in out:
            ctx.fail(sub, node_line(knode),
                     f"duplicate key (first on line {node_line(out[key][0])})")
        if key not in allowed:
            ctx.fail(sub, node_line(knode), f"unknown key {key!r}; allowed: {', '.join(allowed)}")
        out[key] = (knode, vnode)
        ctx.note(sub, node_line(vnode) if isinstance(vnode, ScalarNode) else node_line(knode))
    for key in required:
        if key not in out or is_null(out[key][1]):
            sub = f"{path}.{key}" if path else key
            line = node_line(out[key][1]) if key in out else ctx.line_of.get(path, node_line(node))
            ctx.fail(sub, line, f"is required in {path}" if path else "is required")
    return out


def value_of(m: dict, key: str) -> Node | None:
    """The value node of ``key``, or None when absent or null."""
    if key not in m or is_null(m[key][1]):
        return None
    return m[key][1]


def range_text(lo, hi, lo_open, hi_open) -> str:
    """`` in [lo, hi)``, `` >= lo``, ... for messages (empty without bounds)."""
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{fmt(lo)}, {fmt(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {fmt(lo)}"
    if hi is not None:
        return f" {'<' if hi_open else '<='} {fmt(hi)}"
    return ""


def in_range(x, lo, hi, lo_open, hi_open) -> bool:
    """``x`` lies within the range (a bound of None: unbounded)."""
    if lo is not None and (x <= lo if lo_open else x < lo):
        return False
    return not (hi is not None and (x >= hi if hi_open else x > hi))


def number(ctx, node, path, lo=None, hi=None, lo_open=False, hi_open=False, alt="") -> float:
    """A finite number (not a boolean) within the given range.

    ``alt`` (e.g. ``"'auto' or "``) is put in front of the description of what is allowed.
    """
    what = f"must be {alt}a number{range_text(lo, hi, lo_open, hi_open)}"
    if not isinstance(node, ScalarNode):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)}")
    check_tag(ctx, node, path)
    try:
        x = scalar(node)
    except (ValueError, OverflowError, TypeError):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)} (unreadable number)")
    if isinstance(x, bool) or not isinstance(x, int | float):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)}")
    try:
        x = float(x)
    except OverflowError:
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)} (too large)")
    if not math.isfinite(x):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)} (not finite)")
    if not in_range(x, lo, hi, lo_open, hi_open):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)}")
    return x


def integer(ctx, node, path, lo=None, hi=None) -> int:
    """An integer (written as one, not a boolean) within ``[lo, hi]``."""
    what = f"must be an integer{range_text(lo, hi, False, False)}"
    if not isinstance(node, ScalarNode):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)}")
    check_tag(ctx, node, path)
    if node.tag != INT:
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)}")
    try:
        x = scalar(node)
    except (ValueError, OverflowError):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)} (unreadable number)")
    if not in_range(x, lo, hi, False, False):
        ctx.fail(path, node_line(node), f"{what}, got {describe(node)}")
    return int(x)


def string(ctx, node, path, pattern=None, allowed_text="a string") -> str:
    """A non-empty string (not a number or boolean YAML would read), matching ``pattern``
    when given; ``allowed_text`` says what is allowed in the message."""
    if (
        not isinstance(node, ScalarNode)
        or node.tag != STR
        or (node.style is None and EXP_FLOAT.fullmatch(node.value))
    ):
        hint = "; quote it" if isinstance(node, ScalarNode) and node.tag != NULL else ""
        ctx.fail(path, node_line(node), f"must be {allowed_text}, got {describe(node)}{hint}")
    s = node.value
    if not s.strip():
        ctx.fail(path, node_line(node), f"must be {allowed_text}, got an empty string")
    if pattern is not None and not re.fullmatch(pattern, s):
        ctx.fail(path, node_line(node), f"must be {allowed_text}, got {describe(node)}")
    return s


def word_of(node: Node) -> str | None:
    """The text of a plain or quoted word scalar, as written (so ``off`` stays ``off``)."""
    if isinstance(node, ScalarNode) and node.tag in (STR, BOOL):
        return node.value
    return None


def choice(ctx, node, path, choices) -> str:
    """One of the words ``choices``, as written."""
    word = word_of(node)
    if word not in choices:
        ctx.fail(path, node_line(node),
                 f"must be one of {', '.join(choices)}, got {describe(node)}")
    return word


def choice_or_number(ctx, node, path, choices, **rng):
    """One of the words ``choices``, or a number in the range ``rng`` (see :func:`number`)."""
    word = word_of(node)
    if word in choices:
        return word
    alt = " or ".join(map(repr, choices)) + " or "
    if isinstance(node, ScalarNode) and word is None:  # int, float, null
        return number(ctx, node, path, alt=alt, **rng)
    if isinstance(node, ScalarNode) and node.style is None and EXP_FLOAT.fullmatch(node.value):
        return number(ctx, node, path, alt=alt, **rng)
    what = range_text(
        rng.get("lo"), rng.get("hi"), rng.get("lo_open", False), rng.get("hi_open", False)
    )
    ctx.fail(path, node_line(node), f"must be {alt}a number{what}, got {describe(node)}")


def sequence(ctx, node, path, what, lengths=None, min_len=None) -> list[Node]:
    """The items of a list of one of ``lengths`` or at least ``min_len`` items (``what``
    describes it in the message, on the key's line for a block list)."""
    line = ctx.line_of.get(path, node_line(node))  # the key's line for a block list
    if not isinstance(node, SequenceNode):
        ctx.fail(path, line, f"must be {what}, got {describe(node)}")
    check_tag(ctx, node, path)
    n = len(node.value)
    if lengths is not None and n not in lengths:
        ctx.fail(path, line, f"must be {what}, got {describe(node)}")
    if min_len is not None and n < min_len:
        ctx.fail(path, line, f"must be {what}, got {describe(node)}")
    return node.value


def vector(ctx, node, path, lengths, what, **rng) -> list[float]:
    """A list of one of ``lengths`` numbers, each within ``rng``."""
    items = sequence(ctx, node, path, what, lengths=lengths)
    out = []
    for i, item in enumerate(items):
        sub = f"{path}[{i}]"
        ctx.note(sub, node_line(item))
        out.append(number(ctx, item, sub, **rng))
    return out


def angle_deg(ctx, node, path, **rng) -> float:
    """An angle in degrees within ``rng``, in radians."""
    return number(ctx, node, path, **rng) * DEG


Reader = Callable[[Ctx, Node, str], Any]
"""``read(ctx, value_node, field_path) -> value``: check one value and return it read."""


def doc_number(x) -> str:
    """A number as the documentation writes it: ``0.5``, ``1000``, ``1e6``, ``1e-6``."""
    s = fmt(x)
    return s.replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")


def doc_range(lo=None, hi=None, lo_open=False, hi_open=False, integer=False) -> str:
    """The "allowed" text of a range: ``(0, 90)``, ``>= 0``, ``±1e6``, ``0 … 6``."""
    if lo is not None and hi is not None:
        if lo == -hi and hi >= 1e5 and not lo_open and not hi_open:
            return f"±{doc_number(hi)}"
        if integer:
            return f"{doc_number(lo)} … {doc_number(hi)}"
        return (f"{'(' if lo_open else '['}{doc_number(lo)}, {doc_number(hi)}"
                f"{')' if hi_open else ']'}")
    if lo is not None:
        return f"{'>' if lo_open else '>='} {doc_number(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {doc_number(hi)}"
    return ""


def with_schema(read: Reader, schema: dict, type: str = "", allowed: str = "",
                scale: float = 1.0) -> Reader:
    """``read`` carrying what it accepts: its JSON Schema (``read.json_schema``,
    :mod:`hopmission.planner.io.schema`), the key tables' type and allowed texts
    (``read.doc_type``, ``read.doc_allowed``) and the factor from the file's unit to the value
    read (``read.scale``: :data:`DEG` for degrees read as radians)."""
    read.json_schema = schema
    read.doc_type = type
    read.doc_allowed = allowed
    read.scale = scale
    return read


def range_schema(kind, lo=None, hi=None, lo_open=False, hi_open=False):
    """The JSON Schema of a number (``kind``: ``"number"``, ``"integer"``) in a range."""
    out = {"type": kind}
    if lo is not None:
        out["exclusiveMinimum" if lo_open else "minimum"] = lo
    if hi is not None:
        out["exclusiveMaximum" if hi_open else "maximum"] = hi
    return out


def num(**rng) -> Reader:
    """A number in the range ``rng`` (see :func:`number`)."""
    return with_schema(lambda ctx, v, p: number(ctx, v, p, **rng), range_schema("number", **rng),
                       "number", doc_range(**rng))


def deg(**rng) -> Reader:
    """An angle in degrees within ``rng``, read as radians."""
    return with_schema(lambda ctx, v, p: angle_deg(ctx, v, p, **rng),
                       {**range_schema("number", **rng), "description": "degrees"},
                       "number", doc_range(**rng), DEG)


def int_in(**rng) -> Reader:
    """An integer in the range ``rng``."""
    return with_schema(lambda ctx, v, p: integer(ctx, v, p, **rng),
                       range_schema("integer", **rng), "integer",
                       doc_range(**rng, integer=True))


def _boolean(ctx, v, p) -> bool:
    if isinstance(v, ScalarNode) and v.tag == BOOL:
        return bool(CONSTRUCTOR.construct_yaml_bool(v))
    ctx.fail(p, node_line(v), f"must be true or false, got {describe(v)}")


boolean = with_schema(_boolean, {"type": "boolean"}, "boolean")
"""Reader of ``true`` or ``false``."""


def words_schema(choices) -> dict:
    """The JSON Schema of one of the words ``choices``; a word YAML 1.1 reads as a boolean
    (``off``, ``on``, ``yes``, ``no``), which the loader takes as the word, may be that
    boolean too."""
    bools = {"off": False, "no": False, "on": True, "yes": True}
    extra = [bools[c] for c in choices if c in bools]
    return {"enum": list(choices) + extra}


def doc_words(choices) -> str:
    """```a`, `b``` for the key tables."""
    return ", ".join(f"`{c}`" for c in choices)


def one_of(choices) -> Reader:
    """One of the words ``choices``."""
    return with_schema(lambda ctx, v, p: choice(ctx, v, p, choices), words_schema(choices),
                       doc_words(choices))


def word_or_num(choices, **rng) -> Reader:
    """One of the words ``choices`` or a number in ``rng``."""
    return with_schema(lambda ctx, v, p: choice_or_number(ctx, v, p, choices, **rng),
                       {"anyOf": [words_schema(choices), range_schema("number", **rng)]},
                       f"{doc_words(choices)} or number", f"number in {doc_range(**rng)}")


def word_or_deg(choices, **rng) -> Reader:
    """One of the words ``choices`` or an angle in degrees within ``rng``, read as radians."""

    def read(ctx, v, p):
        a = choice_or_number(ctx, v, p, choices, **rng)
        return a if a in choices else a * DEG

    return with_schema(read, {"anyOf": [words_schema(choices),
                                        {**range_schema("number", **rng),
                                         "description": "degrees"}]},
                       f"{doc_words(choices)} or number", f"number in {doc_range(**rng)}", DEG)


def deg_pair(what, names, **rng) -> Reader:
    """A list ``[lo, hi]`` of degrees within ``rng``, ``lo < hi``; read as radians."""

    def read(ctx, v, p):
        lo, hi = vector(ctx, v, p, (2,), what, **rng)
        if not lo < hi:
            ctx.fail(p, node_line(v), f"{names[0]} must be less than {names[1]}, got "
                     f"[{fmt(lo)}, {fmt(hi)}]")
        return (lo * DEG, hi * DEG)

    return with_schema(read, {"type": "array", "items": range_schema("number", **rng),
                              "minItems": 2, "maxItems": 2, "description": f"degrees: {what}"},
                       f"`[{names[0]}, {names[1]}]`",
                       f"each in {doc_range(**rng)}, {names[0]} < {names[1]}", DEG)


def point(n: int, names: str, **rng) -> Reader:
    """A list of ``n`` numbers in ``rng``, written ``names`` (``"[x, y]"``)."""
    items = range_schema("number", **rng)
    return with_schema(lambda ctx, v, p: vector(ctx, v, p, (n,), names, **rng),
                       {"type": "array", "items": items, "minItems": n, "maxItems": n},
                       f"`{names}`", doc_range(**rng))


def point_list(n: int, names: str, least: int, what: str, check=None, item_what=None,
               **rng) -> Reader:
    """A list of at least ``least`` lists of ``n`` numbers in ``rng`` (each written ``names``,
    described ``item_what`` in messages; the whole ``what``); ``check(ctx, item_node,
    item_path, row, rows_before)`` may refuse a row."""

    def read(ctx, node, path):
        rows: list[list[float]] = []
        for i, item in enumerate(sequence(ctx, node, path, what, min_len=least)):
            sub = f"{path}[{i}]"
            ctx.note(sub, node_line(item))
            row = vector(ctx, item, sub, (n,), item_what or names, **rng)
            if check is not None:
                check(ctx, item, sub, row, rows)
            rows.append(row)
        return rows

    item = {"type": "array", "items": range_schema("number", **rng), "minItems": n,
            "maxItems": n}
    return with_schema(read, {"type": "array", "items": item, "minItems": least},
                       f"list of `{names}`", f"≥ {least}; each within {doc_range(**rng)}")


def text(ctx, v, p) -> str:
    """Reader of a non-empty string."""
    return string(ctx, v, p)


with_schema(text, {"type": "string", "minLength": 1}, "string")


def sub(section: Section, type: str = "mapping") -> Reader:
    """A nested section (``read.section``)."""
    read = with_schema(lambda ctx, v, p: section.read(ctx, v, p), section.json_schema(), type)
    read.section = section
    return read


def replaced(message) -> Reader:
    """A key that is no longer read: its use fails with ``message`` (naming its successor)."""
    return with_schema(
        lambda ctx, v, p: ctx.fail(p, node_line(v), f"{message}, got {describe(v)}"),
        {"not": {}, "description": message}, "—", "refused")


@dataclass(frozen=True)
class Key:
    """One key of a mapping: the YAML key, its reader, the dataclass field it sets (default:
    the key) and its documentation.

    Attributes
    ----------
    key : str
        The YAML key.
    read : Reader
        Checks and reads the value; carries its JSON Schema and table texts.
    attr : str
        The dataclass field (``""``: the key).
    doc : str
        Unit and meaning: the key table's last column and the JSON Schema's ``description``.
    default : str
        The default as the key table shows it (Markdown); ``""``: :attr:`value` written out,
        or "none".
    note : str
        What is allowed beyond the reader's own range (checks across keys), appended to the
        table's "allowed" cell.
    required : bool
        The key must be given (and not null).
    value : object
        The value when the key is not given (read units), for readers that fill in defaults
        themselves (terrain kinds); a section's defaults are its dataclass's.
    """

    key: str
    read: Reader
    attr: str = ""
    doc: str = ""
    default: str = ""
    note: str = ""
    required: bool = False
    value: Any = None

    def json_schema(self, schema: dict | None = None) -> dict:
        """The key's JSON Schema: ``schema`` (default: its reader's), or null (the default)
        unless it is required, described by :attr:`doc`."""
        if schema is None:
            schema = getattr(self.read, "json_schema", {})
        out = dict(schema) if self.required else {"anyOf": [schema, {"type": "null"}]}
        if self.doc:
            out["description"] = self.doc
        return out

    def row(self) -> list[str]:
        """The key table's cells: key, type, default, allowed, meaning."""
        allowed = "; ".join(t for t in (getattr(self.read, "doc_allowed", ""), self.note) if t)
        default = "**required**" if self.required else (
            self.default or ("none" if self.value is None else doc_value(self.value)))
        return [f"`{self.key}`", getattr(self.read, "doc_type", ""), default, allowed,
                self.doc]


def doc_value(x) -> str:
    """A default value as the key tables write it: ``0.6``, ``[0, 0]``, ```ballistic```."""
    if isinstance(x, bool):
        return f"`{str(x).lower()}`"
    if isinstance(x, int | float):
        return doc_number(x)
    if isinstance(x, list | tuple):
        return "`[" + ", ".join(doc_number(v) for v in x) + "]`"
    return f"`{x}`"


def markdown_table(rows, header=("key", "type", "default", "allowed", "unit / meaning")) -> str:
    """A Markdown table of ``rows`` (lists of cells) under ``header``; ``|`` in a cell is
    escaped."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["|" + "|".join(f" {c.replace('|', chr(92) + '|')} " if c else " " for c in r) + "|"
              for r in rows]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Section:
    """A mapping section: the dataclass it builds and its keys, in reading order."""

    cls: type
    keys: tuple[Key, ...]

    @property
    def allowed(self) -> tuple[str, ...]:
        """The keys, in reading order."""
        return tuple(k.key for k in self.keys)

    def json_schema(self, required=()) -> dict:
        """The JSON Schema of the mapping: every key with its reader's schema (a key that may
        also be null: null means its default), nothing else."""
        props = {k.key: k.json_schema() for k in self.keys}
        out = {"type": "object", "properties": props, "additionalProperties": False}
        required = tuple(required) + tuple(k.key for k in self.keys if k.required)
        if required:
            out["required"] = list(dict.fromkeys(required))
        return out

    def default(self, k: Key) -> str:
        """The default of key ``k`` as the key table writes it: its own text, else the
        dataclass field's default in the file's unit."""
        if k.required:
            return "**required**"
        if k.default:
            return k.default
        f = {f.name: f for f in dataclasses.fields(self.cls)}[k.attr or k.key]
        x = f.default
        if x is None or x is dataclasses.MISSING:
            return "none"
        scale = getattr(k.read, "scale", 1.0)
        if isinstance(x, int | float) and not isinstance(x, bool):
            x = x / scale
        elif isinstance(x, tuple):
            x = [v / scale for v in x]
        return doc_value(x)

    def markdown(self) -> str:
        """The section's key table (docs/missions.md)."""
        return markdown_table([[r[0], r[1], self.default(k), *r[3:]]
                               for k, r in ((k, k.row()) for k in self.keys)])

    def read(self, ctx: Ctx, node: Node, path: str):
        """Check the mapping at ``path`` and build the dataclass (absent/null keys: defaults)."""
        m = mapping(ctx, node, path, self.allowed,
                    required=tuple(k.key for k in self.keys if k.required))
        kw: dict[str, Any] = {}
        for k in self.keys:
            if (v := value_of(m, k.key)) is not None:
                kw[k.attr or k.key] = k.read(ctx, v, f"{path}.{k.key}")
        return self.cls(**kw)


def resolve_path(ctx: Ctx, node: Node, path: str) -> Path:
    """The existing file a string names, relative to the mission file's folder."""
    name = string(ctx, node, path, allowed_text="a file path (a string)")
    p = Path(name).expanduser()
    if not p.is_absolute():
        p = ctx.base_dir / p
    if not p.is_file():
        ctx.fail(path, node_line(node), f"file {name!r} not found (looked for {p})")
    return p


def required(ctx: Ctx, m: dict, path: str, key: str) -> Node:
    """The value node of ``key`` in the checked mapping ``m``; fails when it is absent or
    null."""
    v = value_of(m, key)
    if v is None:
        line = node_line(m[key][1]) if key in m else ctx.line_of.get(path, 1)
        ctx.fail(f"{path}.{key}", line, f"is required in {path}")
    return v


# ---- terrain kinds ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class KindInput:
    """What a terrain kind's builder gets: the values read and where they were written.

    Attributes
    ----------
    ctx : Ctx
        Where errors go (:meth:`fail`).
    path : str
        The terrain's field path (``"terrain"``).
    nodes : dict
        Key → ``(key node, value node)`` as written.
    values : dict
        Key → value read by its reader; a key not given has its :attr:`Key.value` (filled in
        reading order).
    line : int
        The line of the terrain mapping.
    waypoints : yaml.Node or None
        The mission's waypoints as written (a heightmap's default window is around them).
    """

    ctx: Ctx
    path: str
    nodes: dict
    values: dict
    line: int
    waypoints: Node | None = None

    def node(self, key: str) -> Node | None:
        """The value node of ``key``, or None when absent or null."""
        return value_of(self.nodes, key)

    def line_of(self, key: str) -> int:
        """The line of ``key``, else the terrain's."""
        return self.ctx.line_of.get(f"{self.path}.{key}", self.line)

    def fail(self, key: str | None, message: str, line: int | None = None) -> NoReturn:
        """A one-line error about ``terrain.<key>`` (``None``: the terrain itself)."""
        path = f"{self.path}.{key}" if key else self.path
        self.ctx.fail(path, line if line is not None else
                      (self.line_of(key) if key else self.line), message)

    def make(self, factory, *args, **kwargs):
        """``factory(*args, **kwargs)``, its :class:`FieldError` turned into the one-line error
        naming ``terrain.<field>``."""
        try:
            return factory(*args, **kwargs)
        except FieldError as exc:
            field = f"{self.path}.{exc.field}"
            self.ctx.fail(field, lookup_line(self.ctx.line_of, field, self.line),
                          one_line(exc.reason))
        except ValueError as exc:  # MissionError is a ValueError
            self.ctx.fail(self.path, self.line, one_line(str(exc)))


@dataclass(frozen=True)
class KindKeys:
    """A terrain kind as a mission file writes it: ``terrain: {type: <kind>, <keys>}``.

    A :class:`~hopmission.planner.world.terrain.Terrain` subclass declares it as its
    ``mission_keys``; the mission loader reads the keys in order with their readers (a key not
    given takes :attr:`Key.value`), then calls :attr:`build`. The JSON Schema and the
    documentation's terrain table come from the same declaration.

    Attributes
    ----------
    keys : tuple of Key
        The keys besides ``type``, in reading order. A reader with ``uses_values`` is called
        ``read(ctx, node, path, src)``: ``src`` is the :class:`KindInput` with the values read
        before it (and every key as written).
    build : callable
        ``build(KindInput) -> (Terrain, spec)``: the checks across keys, the terrain, and the
        spec (the validated mapping, YAML units, for the recording).
    extent : callable, optional
        ``extent(spec, x, y, box) -> str``: what the terrain covers, for the message about a
        waypoint ``(x, y)`` off it (default: ``box``, the text of its bounding box).
    doc : str
        One line on the kind, for the JSON Schema.
    """

    keys: tuple[Key, ...]
    build: Callable[[KindInput], tuple[Any, dict]]
    extent: Callable[[dict, float, float, str], str] | None = None
    doc: str = ""

    @property
    def allowed(self) -> tuple[str, ...]:
        """``type`` and the keys, as the unknown-key message lists them."""
        return ("type",) + tuple(k.key for k in self.keys)

    def read(self, ctx: Ctx, m: dict, path: str, line: int, waypoints: Node | None = None):
        """Read the keys of the checked mapping ``m`` and build: ``(terrain, spec)``."""
        src = KindInput(ctx, path, m, {}, line, waypoints)
        for k in self.keys:
            v = value_of(m, k.key)
            if v is None:
                if k.required:
                    required(ctx, m, path, k.key)
                src.values[k.key] = list(k.value) if isinstance(k.value, list) else k.value
            elif getattr(k.read, "uses_values", False):
                src.values[k.key] = k.read(ctx, v, f"{path}.{k.key}", src)
            else:
                src.values[k.key] = k.read(ctx, v, f"{path}.{k.key}")
        return self.build(src)

    def json_schema(self, kind: str) -> dict:
        """The JSON Schema of a terrain of this kind."""
        props = {"type": {"const": kind}} | {k.key: k.json_schema() for k in self.keys}
        out = {"type": "object", "properties": props,
               "required": ["type"] + [k.key for k in self.keys if k.required],
               "additionalProperties": False}
        if self.doc:
            out["description"] = self.doc
        return out

    def rows(self, kind: str) -> list[list[str]]:
        """The kind's rows of the terrain table: type (on the first row), key, type, default,
        allowed, meaning."""
        return [[f"`{kind}`" if i == 0 else ""] + k.row() for i, k in enumerate(self.keys)]
