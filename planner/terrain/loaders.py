"""Grid files for heightmap terrains: heights or per-point restitution from .npy, .npz, .csv.

Rows run along +y, columns along +x (element ``[j, i]`` is at ``x = ox + i dx, y = oy + j dy``).
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..errors import FieldError, MissionError

__all__ = ["load_grid"]


def load_grid(path, key=None, field="terrain.file") -> np.ndarray:
    """Read a 2-D grid (heights, or per-point restitution) from a file.

    Parameters
    ----------
    path : str or path-like
        ``.npy``, ``.npz`` (the first array, or ``key``) or ``.csv`` (comma or whitespace
        separated, ``#`` comments). Rows run along +y, columns along +x.
    key : str, optional
        Array name inside an ``.npz`` file.
    field : str, optional
        Field named in error messages.

    Returns
    -------
    ndarray, shape (ny, nx)

    Raises
    ------
    FieldError
        ``field`` (default ``terrain.file``) with the reason, for a missing or unreadable file,
        an unknown extension, a missing key, a grid that is not 2-D or has non-finite values.
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FieldError(field, f"no such file: {p}")
    ext = os.path.splitext(p)[1].lower()
    try:
        if ext == ".npy":
            arr = np.load(p, allow_pickle=False)
        elif ext == ".npz":
            with np.load(p, allow_pickle=False) as data:
                names = list(data.files)
                if not names:
                    raise FieldError(field, f"{p} holds no arrays")
                if key is None:
                    arr = data[names[0]]
                elif key in names:
                    arr = data[key]
                else:
                    raise FieldError(field, f"{p} has no array {key!r} "
                                            f"(it has: {', '.join(names)})")
        elif ext == ".csv":
            with open(p, encoding="utf-8") as fh:
                text = fh.read()
            body = [ln for ln in text.splitlines() if ln.strip() and
                    not ln.lstrip().startswith("#")]
            delim = "," if any("," in ln for ln in body) else None
            arr = np.loadtxt(p, delimiter=delim, ndmin=2)
        else:
            raise FieldError(field, f"unsupported file type {ext or '(none)'!r} for {p}; "
                                    f"use .npy, .npz or .csv")
    except MissionError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure becomes one clear line
        # the reader's message, without what it quotes of the file (which may be any text)
        why = " ".join(re.sub(r"b?'[^']*'|b?\"[^\"]*\"", "…", str(exc)).split())[:160]
        raise FieldError(field, f"cannot read {p}: {why or type(exc).__name__}") from None
    try:
        arr = np.asarray(arr, dtype=float)
    except (TypeError, ValueError):
        raise FieldError(field, f"{p} does not hold numbers") from None
    if arr.ndim != 2:
        raise FieldError(field, f"expected a 2-D grid in {p}, got shape {arr.shape}")
    fin = np.isfinite(arr)
    if not fin.all():
        j, i = np.argwhere(~fin)[0]
        raise FieldError(field, f"non-finite value {float(arr[j, i])!r} at row {j}, "
                                f"column {i} of {p}")
    return arr
