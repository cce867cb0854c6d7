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

from .genex import effort_coefficients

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


def min_effort_time_to_go(r, v, r_f, v_f, g, n=0):
    """Time to go that minimises the predicted GENEX effort on the gravity-bent arc.

    The predicted effort (:func:`guidance.genex.predicted_effort`) with the gravity-compensated
    zero-effort errors ``z(T) = R_f - R - V T - ½ g T²`` and ``w(T) = V_f - V - g T`` is
    ``J(T) = P(T) / T³`` with the quartic ``P(T) = A|z|² + B T z·w + C T²|w|²``. Its stationary
    points solve ``T P'(T) - 3 P(T) = p₄T⁴ - p₂T² - 2p₁T - 3p₀ = 0``: a quartic, solved in
    closed form (companion-matrix eigenvalues, vectorized). The positive real root with the
    smallest ``J`` is returned; this is the optimal time to go of Mondal & Padhi (2019) extended
    to any order ``n`` and with gravity in the prediction.

    Parameters
    ----------
    r, v : array_like, shape (..., 3)
        Position (m) and velocity (m/s).
    r_f, v_f : array_like, shape (..., 3)
        Aim point (m) and desired final velocity (m/s).
    g : float
        Gravity (m/s²), along -z.
    n : int, optional
        GENEX order.

    Returns
    -------
    ndarray, shape (...)
        Time to go (s); the range/speed estimate where no positive root exists.
    """
    r, v, r_f, v_f = (np.asarray(a, dtype=float) for a in (r, v, r_f, v_f))
    A, B, C = effort_coefficients(n)
    shape = np.broadcast_shapes(r.shape, v.shape, r_f.shape, v_f.shape)
    gv = np.zeros(3)
    gv[2] = -g
    z0, z1, z2 = np.broadcast_to(r_f - r, shape), np.broadcast_to(-v, shape), -0.5 * gv
    w0, w1 = np.broadcast_to(v_f - v, shape), -gv

    def dot(a, b):
        return np.einsum("...i,...i->...", a, b)

    # P(T) = A|z0 + z1 T + z2 T²|² + B T (z0 + z1 T + z2 T²)·(w0 + w1 T) + C T² |w0 + w1 T|²
    p0 = A * dot(z0, z0)
    p1 = A * 2 * dot(z0, z1) + B * dot(z0, w0)
    p2 = A * (dot(z1, z1) + 2 * dot(z0, z2)) + B * (dot(z1, w0) + dot(z0, w1)) + C * dot(w0, w0)
    p3 = A * 2 * dot(z1, z2) + B * (dot(z2, w0) + dot(z1, w1)) + C * 2 * dot(w0, w1)
    p4 = A * dot(z2, z2) + B * dot(z2, w1) + C * dot(w1, w1) + 0.0 * p0
    # roots of p4 T⁴ + 0 T³ - p2 T² - 2 p1 T - 3 p0 via the companion matrix
    lead = np.where(np.abs(p4) > 1e-300, p4, 1e-300)
    comp = np.zeros(p0.shape + (4, 4))
    comp[..., 0, :] = np.stack([np.zeros_like(p0), p2 / lead, 2 * p1 / lead, 3 * p0 / lead], -1)
    comp[..., 1, 0] = comp[..., 2, 1] = comp[..., 3, 2] = 1.0
    roots = np.linalg.eigvals(comp)
    real = np.abs(roots.imag) <= 1e-9 * np.maximum(np.abs(roots.real), 1.0)
    T = np.where(real & (roots.real > 1e-9), roots.real, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        P = p0[..., None] + T * (
            p1[..., None] + T * (p2[..., None] + T * (p3[..., None] + T * p4[..., None]))
        )
        J = np.where(np.isnan(T), np.inf, P / T**3)
    best = np.take_along_axis(T, np.argmin(J, axis=-1)[..., None], -1)[..., 0]
    fallback = range_over_speed(r, v, r_f)
    return np.where(np.isfinite(best), best, fallback)
