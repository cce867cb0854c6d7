"""Time-to-go estimators for the GENEX command.

The paper's GENEX (section 3.1) needs the time to go ``T`` but does not say how to get it.
Three estimates are provided; :mod:`guidance.laws` uses them:

* :func:`range_over_speed` -- the classic ``T = |R_f - R| / |V|`` (straight line at the
  current speed). It ignores that the path is bent by gravity and by the shaping itself, so it
  underestimates the remaining time of a shaped hop and makes the command work too hard early.
* :func:`min_effort_time_to_go` -- the ``T`` that minimises the effort the GENEX solution
  predicts on the gravity-bent coasting arc (:func:`guidance.genex.predicted_effort`), in the
  spirit of Mondal & Padhi (2019). It is re-solved at every call, so it is a feedback estimate.
* the planned time to go of :class:`guidance.plan.HopPlan` -- the remaining time of the
  minimum-effort trajectory computed before launch (the default; see :mod:`guidance.plan`).
"""

from __future__ import annotations

import numpy as np

from .genex import predicted_effort

__all__ = ["range_over_speed", "min_effort_time_to_go"]


def range_over_speed(r, v, r_f):
    """Classic time-to-go estimate ``|R_f - R| / |V|``.

    Parameters
    ----------
    r : array_like, shape (..., 3)
        Position (m).
    v : array_like, shape (..., 3)
        Velocity (m/s), nonzero.
    r_f : array_like, shape (..., 3)
        Aim point (m).

    Returns
    -------
    ndarray, shape (...)
        Time to go (s).
    """
    r, v, r_f = (np.asarray(a, dtype=float) for a in (r, v, r_f))
    return np.linalg.norm(r_f - r, axis=-1) / np.linalg.norm(v, axis=-1)


def min_effort_time_to_go(r, v, r_f, v_f, g, n=0, t_bounds=None, grid=40, refine=30):
    """Time to go that minimises the predicted GENEX effort on the gravity-bent arc.

    Minimises ``J(T)`` of :func:`guidance.genex.predicted_effort` (gravity-compensated
    zero-effort errors, so the prediction follows the arc bent by gravity) over ``T`` by a
    log-spaced grid search followed by golden-section refinement, vectorized over states.

    Parameters
    ----------
    r, v : array_like, shape (..., 3)
        Position (m) and velocity (m/s).
    r_f, v_f : array_like, shape (..., 3)
        Aim point (m) and desired final velocity (m/s).
    g : float
        Gravity (m/s²).
    n : int, optional
        GENEX order.
    t_bounds : tuple of array_like, optional
        Search interval ``(T_lo, T_hi)`` (s). Default ``[0.05, 20] × range/speed``.
    grid : int, optional
        Points of the initial grid.
    refine : int, optional
        Golden-section iterations.

    Returns
    -------
    ndarray, shape (...)
        Time to go (s).
    """
    r, v, r_f, v_f = (np.asarray(a, dtype=float) for a in (r, v, r_f, v_f))
    shape = np.broadcast_shapes(r.shape, v.shape, r_f.shape, v_f.shape)[:-1]
    if t_bounds is None:
        tr = np.maximum(range_over_speed(r, v, r_f), 1e-6)
        lo, hi = 0.05 * tr, 20.0 * tr
    else:
        lo, hi = (np.asarray(b, dtype=float) for b in t_bounds)
    lo = np.broadcast_to(lo, shape)
    hi = np.broadcast_to(hi, shape)
    s = np.linspace(0.0, 1.0, grid)
    T = lo[..., None] * (hi / lo)[..., None] ** s  # (..., grid), log-spaced
    J = predicted_effort(
        r[..., None, :], v[..., None, :], r_f[..., None, :], v_f[..., None, :], T, n, g
    )
    k = np.argmin(J, axis=-1)
    logT = np.log(T)
    a = np.take_along_axis(logT, np.clip(k - 1, 0, grid - 1)[..., None], -1)[..., 0]
    b = np.take_along_axis(logT, np.clip(k + 1, 0, grid - 1)[..., None], -1)[..., 0]
    phi = 0.5 * (np.sqrt(5.0) - 1.0)

    def f(logt):
        return predicted_effort(r, v, r_f, v_f, np.exp(logt), n, g)

    c = b - phi * (b - a)
    d = a + phi * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(refine):
        left = fc < fd  # minimum in [a, d]
        a, b = np.where(left, a, c), np.where(left, d, b)
        c_old, fc_old = c, fc
        c = np.where(left, b - phi * (b - a), d)
        d = np.where(left, c_old, a + phi * (b - a))
        new = f(np.where(left, c, d))
        fc = np.where(left, new, fd)
        fd = np.where(left, fc_old, new)
    return np.exp(0.5 * (a + b))
