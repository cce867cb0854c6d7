"""Input checks of the terrain constructors: each bad value raises one :class:`SectionFieldError`.

The error carries the field relative to the terrain (``"points[3]"``, ``"restitution"``) and the
reason as data, for the mission layer to prefix the section and find the YAML line; its message
names the field the way the mission file does (``"terrain.points[3]: ..."``), so a terrain built
directly from Python reports the same line.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import FieldError

__all__ = ["SectionFieldError", "check_restitution", "finite_vector", "finite_rows",
           "finite_positive", "finite_number"]


class SectionFieldError(FieldError):
    """A :class:`~hopmission.planner.errors.FieldError` of one section of the mission file.

    Parameters
    ----------
    field : str
        Field relative to the section, e.g. ``"points[3]"``.
    reason : str
        What is wrong, one line.
    section : str, optional
        The section (``"terrain"``, ``"bounce"``); the message reads
        ``"{section}.{field}: {reason}"``.
    """

    def __init__(self, field: str, reason: str, section: str = "terrain"):
        super().__init__(field, reason)
        self.section = section
        self.args = (f"{section}.{field}: {reason}",)

    def __str__(self):
        return self.args[0]


def _fmt_index(idx):
    return ", ".join(str(int(i)) for i in idx)


def check_restitution(mu, shape, field="restitution"):
    """Validate a scalar or per-item restitution; return a float array broadcast to ``shape``."""
    try:
        arr = np.asarray(mu, dtype=float)
    except (TypeError, ValueError):
        raise SectionFieldError(field, f"expected a number or an array of numbers, "
                                       f"got {mu!r}") from None
    if arr.ndim == 0:
        val = float(arr)
        if not (math.isfinite(val) and 0.0 < val <= 1.0):
            raise SectionFieldError(field, f"{val!r} is outside (0, 1]")
        return np.full(shape, val)
    if arr.shape != tuple(shape):
        raise SectionFieldError(
            field, f"expected a scalar or an array of shape {tuple(shape)}, got shape {arr.shape}"
        )
    bad = ~(np.isfinite(arr) & (arr > 0.0) & (arr <= 1.0))
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise SectionFieldError(f"{field}[{_fmt_index(idx)}]",
                                f"{float(arr[tuple(idx)])!r} is outside (0, 1]")
    return arr


def state3(value, name):
    """``value`` as a float array of shape (3,) (a position or velocity); ``ValueError``
    ``"<name> must be 3 finite numbers, got [...]"`` otherwise."""
    a = np.asarray(value, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {a.tolist()}")
    return a


def finite_vector(value, n, field):
    """``n`` finite numbers as an array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SectionFieldError(field, f"expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise SectionFieldError(field, f"expected {n} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SectionFieldError(field, f"must be finite, got {arr.tolist()}")
    return arr


def finite_rows(value, width, field, what, least, noun):
    """A list of rows of ``width`` finite numbers, at least ``least`` of them, as an array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SectionFieldError(field, f"expected a list of {what}") from None
    if arr.ndim != 2 or arr.shape[1] != width:
        raise SectionFieldError(field, f"expected a list of {what}, got shape {arr.shape}")
    if len(arr) < least:
        raise SectionFieldError(field, f"need at least {least} {noun}, got {len(arr)}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise SectionFieldError(f"{field}[{k}]", f"must be finite, got {arr[k].tolist()}")
    return arr


def finite_positive(value, field, section="terrain"):
    """A finite number > 0."""
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise SectionFieldError(field, f"expected a number, got {value!r}", section) from None
    if not (math.isfinite(val) and val > 0.0):
        raise SectionFieldError(field, f"must be a finite number > 0, got {val!r}", section)
    return val


def finite_number(value, field):
    """A finite number."""
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise SectionFieldError(field, f"expected a number, got {value!r}") from None
    if not math.isfinite(val):
        raise SectionFieldError(field, f"must be finite, got {val!r}")
    return val
