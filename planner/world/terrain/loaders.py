"""Grid files for heightmap terrains: heights or per-point restitution from .npy, .npz, .csv.

Rows run along +y, columns along +x (element ``[j, i]`` is at ``x = ox + i dx, y = oy + j dy``).

The files are untrusted input, so they are read with bounds: at most :data:`MAX_GRID_ELEMENTS`
grid points (a heightmap terrain needs about 300 bytes per point), found from the ``.npy``
header (inside an ``.npz``, the header of the zip member) before any data is read or
decompressed, so a small compressed file cannot expand into gigabytes; only real numeric
dtypes (integers, unsigned integers, floats); never pickled objects; ``.csv`` files of at most
:data:`MAX_CSV_BYTES` bytes.
"""

from __future__ import annotations

import os
import re
import warnings

import numpy as np
from numpy.lib import format as npy_format

from ...errors import FieldError, MissionError

__all__ = ["MAX_CSV_BYTES", "MAX_GRID_ELEMENTS", "load_grid"]

#: Most grid points (rows × columns) a grid file may hold: 2048 × 2048.
MAX_GRID_ELEMENTS = 2048 * 2048
#: Largest ``.csv`` grid file (bytes).
MAX_CSV_BYTES = 64 << 20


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
        an unknown extension, a file that is not a valid ``.npy``/``.npz``, a missing key, a
        dtype that is not a real number type, more than :data:`MAX_GRID_ELEMENTS` points, a
        grid that is not 2-D or has non-finite values.
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FieldError(field, f"no such file: {p}")
    ext = os.path.splitext(p)[1].lower()
    try:
        if ext == ".npy":
            with open(p, "rb") as fh:
                arr = _read_npy(fh, p, field, "a valid .npy file")
        elif ext == ".npz":
            arr = _read_npz(p, key, field)
        elif ext == ".csv":
            arr = _read_csv(p, field)
        else:
            raise FieldError(field, f"unsupported file type {ext or '(none)'!r} for {p}; "
                                    f"use .npy, .npz, .csv or a GDAL raster (.tif, .vrt, ...)")
    except MissionError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure becomes one clear line
        raise FieldError(field, f"cannot read {p}: {_why(exc)}") from None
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


def _why(exc):
    """A reader's message without what it quotes of the file (which may be any text)."""
    why = " ".join(re.sub(r"b?'[^']*'|b?\"[^\"]*\"", "…", str(exc)).split())[:160]
    return why or type(exc).__name__


def _check_size(shape, p, field, inside=""):
    n = 1
    for s in shape:
        n *= int(s)
    if n > MAX_GRID_ELEMENTS:
        raise FieldError(field, f"{p}{inside} holds {' x '.join(map(str, shape))} = {n} values, "
                                f"more than the limit of {MAX_GRID_ELEMENTS} (2048 x 2048)")


def _read_npy(fh, p, field, what, inside=""):
    """The array of an open ``.npy`` stream, its header checked before its data is read."""
    try:
        version = npy_format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = npy_format.read_array_header_1_0(fh)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = npy_format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"unknown version {version}")
    except Exception:  # noqa: BLE001 - a bad magic string or header
        raise FieldError(field, f"cannot read {p}{inside}: not {what}") from None
    if dtype.kind not in "iuf":  # not bool, complex, datetime, timedelta, object, str, void
        raise FieldError(field, f"{p}{inside} holds an array of dtype {dtype}; grids must hold "
                                f"real numbers (an integer or float dtype)")
    if len(shape) != 2:
        raise FieldError(field, f"expected a 2-D grid in {p}{inside}, got shape {shape}")
    _check_size(shape, p, field, inside)
    fh.seek(0)
    return npy_format.read_array(fh, allow_pickle=False)


def _read_npz(p, key, field):
    """The first array (or ``key``) of an ``.npz`` file, its header read before decompressing."""
    import zipfile  # (only .npz grids need it)

    try:
        zf = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError):
        raise FieldError(field, f"cannot read {p}: not a valid .npz file (not a zip "
                                f"archive)") from None
    with zf:
        members = {i.filename[:-4]: i for i in zf.infolist() if i.filename.endswith(".npy")}
        if not members:
            raise FieldError(field, f"{p} holds no arrays")
        if key is None:
            info = next(iter(members.values()))
        elif key in members:
            info = members[key]
        else:
            raise FieldError(field, f"{p} has no array {key!r} (it has: {', '.join(members)})")
        name = info.filename[:-4]
        with zf.open(info) as member:
            # Seeking back to 0 in a compressed member re-opens it; the header is small.
            return _read_npy(member, p, field, "a valid .npz file", inside=f" (array {name!r})")


def _read_csv(p, field):
    if os.path.getsize(p) > MAX_CSV_BYTES:
        raise FieldError(field, f"{p} is larger than {MAX_CSV_BYTES} bytes, the limit for a "
                                f".csv grid (use .npy)")
    with open(p, encoding="utf-8") as fh:
        text = fh.read()
    body = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    delim = "," if any("," in ln for ln in body) else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": refused below
            arr = np.loadtxt(p, delimiter=delim, ndmin=2)
    except ValueError as exc:
        raise FieldError(field, f"cannot read {p}: not a grid of numbers ({_why(exc)})") from None
    _check_size(arr.shape, p, field)
    return arr
