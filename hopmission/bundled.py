"""The example missions that come with the package (``hopmission examples``).

They are installed as the data package :mod:`hopmission.examples` (the repository's
``missions/`` folder): the mission files, ``examples/`` and the terrain files in ``data/``
that the lunar mission reads (paths in a mission are relative to the mission file, so the
layout is kept when they are copied).

Examples
--------
>>> from hopmission.bundled import list_examples, copy_examples
>>> [e.name for e in list_examples()][:2]                                 # doctest: +SKIP
['lunar-heightmap-traverse', 'mars-points-traverse']
>>> copy_examples("my-missions")                                          # doctest: +SKIP
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path, PurePosixPath

__all__ = ["Example", "list_examples", "example_files", "copy_examples", "CopyRefused"]

_PACKAGE = "hopmission.examples"
_SKIP_DIRS = {"__pycache__"}
_SKIP_FILES = {"__init__.py"}
_DESCRIPTION = re.compile(r"^description:[ \t]*(.*?)[ \t]*$", re.MULTILINE)


@dataclass(frozen=True)
class Example:
    """One bundled mission.

    Attributes
    ----------
    name : str
        Its path below the examples folder without ``.yaml`` (``examples/route-around-ridge``).
    path : str
        Its path below the examples folder (``paper-case-1.yaml``), as ``--copy`` writes it.
    description : str
        The mission's ``description:`` (one line; empty when it has none).
    """

    name: str
    path: str
    description: str


class CopyRefused(Exception):
    """``copy_examples`` would overwrite files (nothing was written)."""


def _walk(node, prefix=None):
    prefix = PurePosixPath() if prefix is None else prefix
    for child in sorted(node.iterdir(), key=lambda c: c.name):
        rel = prefix / child.name
        if child.is_dir():
            if child.name not in _SKIP_DIRS:
                yield from _walk(child, rel)
        elif child.name not in _SKIP_FILES and not child.name.endswith(".pyc"):
            yield rel, child


def example_files():
    """Every bundled file: ``[(relative POSIX path, importlib Traversable)]``, sorted."""
    return list(_walk(files(_PACKAGE)))


def _description(text: str) -> str:
    m = _DESCRIPTION.search(text)
    if m is None:
        return ""
    raw = m.group(1)
    if raw[:1] in "\"'":
        import yaml

        try:
            return str(yaml.safe_load(raw))
        except yaml.YAMLError:
            return raw.strip("\"'")
    return raw.split(" #")[0].strip()


def list_examples() -> list[Example]:
    """The bundled missions (top-level ones first, then those in sub-folders), with their
    one-line descriptions."""
    out = []
    for rel, node in example_files():
        if rel.suffix == ".yaml":
            text = node.read_text(encoding="utf-8")
            out.append(Example(str(rel.with_suffix("")), str(rel), _description(text)))
    return sorted(out, key=lambda e: (e.name.count("/"), e.name))


def copy_examples(dest, overwrite: bool = False) -> list[Path]:
    """Write every bundled mission with its data to the folder ``dest`` (created if needed).

    Parameters
    ----------
    dest : str or os.PathLike
        The folder; the layout below it is that of the examples package
        (``dest/paper-case-1.yaml``, ``dest/examples/…``, ``dest/data/…``).
    overwrite : bool
        Replace files that exist already. Without it, any existing file refuses the copy
        as a whole, before anything is written.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    CopyRefused
        Files exist and ``overwrite`` is false (the message names one and the count).
    OSError
        The folder cannot be created or written (``dest`` is a file, no permission, ...).
    """
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise NotADirectoryError(f"{dest} exists and is not a folder")
    items = [(dest.joinpath(*rel.parts), node) for rel, node in example_files()]
    if not overwrite:
        existing = [p for p, _ in items if p.exists()]
        if existing:
            more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
            raise CopyRefused(f"{existing[0]} exists{more}; nothing written (use --force to "
                              "overwrite)")
    written = []
    for path, node in items:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(node.read_bytes())
        written.append(path)
    return written
