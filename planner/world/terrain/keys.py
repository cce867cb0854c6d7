"""Readers shared by the terrain kinds' key declarations (``mission_keys`` of each kind).

Restitution μ, the factor on the speed at each impact, is in (0, 1] on every kind: one number,
or (on kinds made of segments or survey points) one value per segment or point.
"""

from __future__ import annotations

from collections.abc import Callable

from yaml.nodes import ScalarNode, SequenceNode

from ...fields import (
    BOOL,
    FLOAT,
    INT,
    STR,
    Reader,
    describe,
    node_line,
    num,
    number,
    range_schema,
    sequence,
    with_schema,
)

__all__ = ["RESTITUTION", "RESTITUTION_RANGE", "restitution", "restitution_per"]

#: The default restitution of every kind.
RESTITUTION = 0.6
#: The range of a restitution, as keyword arguments of :func:`~hopmission.planner.fields.num`.
RESTITUTION_RANGE = {"lo": 0, "hi": 1, "lo_open": True}

restitution = num(**RESTITUTION_RANGE)
"""Reader of one restitution."""


def restitution_per(per: str, count: Callable[[dict], int]) -> Reader:
    """Reader of a restitution, or a list of one per ``per`` (``"segment"``, ``"point"``);
    ``count(values)`` is how many, from the values of the keys read before it."""
    rng = RESTITUTION_RANGE

    def read(ctx, node, path, src):
        n = count(src.values)
        what = f"a number in (0, 1] or a list of {n} (one per {per})"
        if isinstance(node, SequenceNode):
            out = []
            for i, item in enumerate(sequence(ctx, node, path, what, lengths=(n,))):
                ctx.note(f"{path}[{i}]", node_line(item))
                out.append(number(ctx, item, f"{path}[{i}]", **rng))
            return out
        if isinstance(node, ScalarNode) and node.tag in (INT, FLOAT, BOOL, STR):
            return number(ctx, node, path, **rng)
        ctx.fail(path, node_line(node), f"must be {what}, got {describe(node)}")

    read.uses_values = True
    one = range_schema("number", **rng)
    return with_schema(read, {"anyOf": [one, {"type": "array", "items": one}]},
                       "number or list", f"(0, 1]; a list has one value per {per}")
