"""Time-to-go estimators for the GENEX command.

The paper's GENEX (section 3.1) needs the time to go ``T`` but does not say how to get it.
Three estimates are provided; :mod:`hopmission.guidance.laws` uses them:

* :func:`range_over_speed` -- the classic ``T = |R_f - R| / |V|`` (straight line at the
  current speed). It ignores that the path is bent by gravity and by the shaping itself, so it
  underestimates the remaining time of a shaped hop and makes the command work too hard early.
* :func:`min_effort_time_to_go` -- the ``T`` that minimises the effort the GENEX solution predicts
  on the gravity-bent coasting arc (:func:`hopmission.guidance.genex.predicted_effort`), in the
  spirit of Mondal & Padhi (2019). It is re-solved at every call, so it is a feedback estimate.
* the planned time to go of :class:`hopmission.guidance.plan.HopPlan` -- the remaining time of the
  minimum-effort trajectory computed before launch (the default; see
  :mod:`hopmission.guidance.plan`).
"""

from __future__ import annotations

import numpy as np

from .genex import effort_coefficients

__all__ = [
    "range_over_speed",
    "min_effort_time_to_go",
    "effort_quartic",
    "min_effort_root",
    "min_effort_root_batch",
]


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

    The predicted effort (:func:`hopmission.guidance.genex.predicted_effort`) with the
    gravity-compensated zero-effort errors ``z(T) = R_f - R - V T - ½ g T²`` and ``w(T) = V_f - V -
    g T`` is ``J(T) = P(T) / T³`` with the quartic ``P(T) = A|z|² + B T z·w + C T²|w|²``. Its
    stationary points solve ``T P'(T) - 3 P(T) = p₄T⁴ - p₂T² - 2p₁T - 3p₀ = 0``: a quartic, solved
    in closed form (companion-matrix eigenvalues, vectorized). The positive real root that is a
    minimum of ``J`` with the smallest ``J`` is returned; this is the optimal time to go of Mondal &
    Padhi (2019) extended to any order ``n`` and with gravity in the prediction. Without gravity
    ``J`` can decrease without bound in ``T`` (no finite minimum); the range/speed estimate is
    returned then.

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
    shape = np.broadcast_shapes(r.shape, v.shape, r_f.shape, v_f.shape)
    dr = np.moveaxis(np.broadcast_to(r_f - r, shape), -1, 0)
    vv = np.moveaxis(np.broadcast_to(v, shape), -1, 0)
    dv = np.moveaxis(np.broadcast_to(v_f - v, shape), -1, 0)
    p0, p1, p2, p3, p4 = effort_quartic(dr, vv, dv, g, n)
    p4 = p4 + 0.0 * p0
    # stationary points: roots of p4 T⁴ + 0 T³ - p2 T² - 2 p1 T - 3 p0 (companion matrix; a
    # quadratic when p4 = 0, i.e. without gravity: leading coefficients shifted down)
    quartic = np.abs(p4) > 1e-12 * (np.abs(p2) + np.abs(p1) + np.abs(p0) + 1e-300)
    lead = np.where(quartic, p4, 1.0)
    comp = np.zeros(p0.shape + (4, 4))
    comp[..., 0, :] = np.stack([np.zeros_like(p0), p2 / lead, 2 * p1 / lead, 3 * p0 / lead], -1)
    comp[..., 1, 0] = comp[..., 2, 1] = comp[..., 3, 2] = 1.0
    roots = np.linalg.eigvals(comp)
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(p1 * p1 - 3.0 * p0 * p2 + 0j)  # -p2 T² - 2 p1 T - 3 p0 = 0
        quad = np.stack(
            [
                (-p1 + disc) / p2,
                (-p1 - disc) / p2,
                np.full_like(disc, np.nan),
                np.full_like(disc, np.nan),
            ],
            -1,
        )
    roots = np.where(quartic[..., None], roots, quad)
    real = np.abs(roots.imag) <= 1e-9 * np.maximum(np.abs(roots.real), 1.0)
    Tr = roots.real
    # a minimum of J: dJ/dT = q(T)/T⁴ goes from negative to positive, q'(T) > 0
    dq = (4 * p4[..., None] * Tr * Tr - 2 * p2[..., None]) * Tr - 2 * p1[..., None]
    T = np.where(real & (Tr > 1e-9) & (dq > 0), Tr, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        P = p0[..., None] + T * (
            p1[..., None] + T * (p2[..., None] + T * (p3[..., None] + T * p4[..., None]))
        )
        J = np.where(np.isnan(T), np.inf, P / T**3)
    best = np.take_along_axis(T, np.argmin(J, axis=-1)[..., None], -1)[..., 0]
    fallback = range_over_speed(r, v, r_f)
    return np.where(np.isfinite(best), best, fallback)


def effort_quartic(dr, v, dv, g, n=0):
    """Coefficients ``p₀ … p₄`` of ``P(T) = T³ J(T)``, the predicted effort times ``T³``.

    Component-wise arithmetic only, so it serves one state (Python floats) and many (arrays)
    alike.

    Parameters
    ----------
    dr : sequence of 3 float or ndarray
        ``R_f - R`` (m).
    v : sequence of 3 float or ndarray
        ``V`` (m/s).
    dv : sequence of 3 float or ndarray
        ``V_f - V`` (m/s).
    g : float
        Gravity (m/s²), along -z.
    n : int, optional
        GENEX order.

    Returns
    -------
    tuple
        ``(p0, p1, p2, p3, p4)`` with
        ``P(T) = A|z0 + z1 T + z2 T²|² + B T (z0 + z1 T + z2 T²)·(w0 + w1 T) + C T²|w0 + w1 T|²``,
        ``z0 = R_f - R``, ``z1 = -V``, ``z2 = (0, 0, g/2)``, ``w0 = V_f - V``, ``w1 = (0, 0, g)``.
    """
    A, B, C = effort_coefficients(n)
    (dx, dy, dz), (vx, vy, vz), (wx, wy, wz) = dr, v, dv
    h = 0.5 * g
    z0z0 = dx * dx + dy * dy + dz * dz
    z0z1 = -(dx * vx + dy * vy + dz * vz)
    z0w0 = dx * wx + dy * wy + dz * wz
    z1z1 = vx * vx + vy * vy + vz * vz
    z1w0 = -(vx * wx + vy * wy + vz * wz)
    w0w0 = wx * wx + wy * wy + wz * wz
    p0 = A * z0z0
    p1 = 2 * A * z0z1 + B * z0w0
    p2 = A * (z1z1 + 2 * h * dz) + B * (z1w0 + g * dz) + C * w0w0
    p3 = -2 * A * h * vz + B * (h * wz - g * vz) + 2 * C * g * wz
    p4 = (A * h * h + B * h * g + C * g * g) + 0.0 * dx
    return p0, p1, p2, p3, p4


def min_effort_root(p, T0, iterations=8):
    """Newton's method on ``p₄T⁴ - p₂T² - 2p₁T - 3p₀ = 0`` from ``T0`` (scalar, for tracking).

    Returns the root, or ``None`` when Newton leaves ``T > 0`` or does not converge; the caller
    then falls back to :func:`min_effort_time_to_go`.
    """
    p0, p1, p2, _, p4 = p
    T = T0
    for _ in range(iterations):
        q = ((p4 * T * T - p2) * T - 2 * p1) * T - 3 * p0
        dq = (4 * p4 * T * T - 2 * p2) * T - 2 * p1
        if not dq > 0.0:  # not heading for a minimum of J
            return None
        step = q / dq
        T -= step
        if not T > 0.0:
            return None
        if abs(step) <= 1e-12 * T:
            return T
    return None


def min_effort_root_batch(p, T0, iterations=8):
    """:func:`min_effort_root` on arrays, each element on its own (``nan`` where it fails).

    ``p`` are arrays of the coefficients (:func:`effort_quartic`), ``T0`` the starting points;
    a ``nan`` start is not tracked (the caller solves the quartic outright there).
    """
    p0, p1, p2, _, p4 = p
    T = np.array(T0, dtype=float)
    res = np.full(T.size, np.nan)
    live = np.isfinite(T)
    if not np.count_nonzero(live):  # .any() of a bool array, faster
        return res
    a0, a1, a2, a4, a4x4, a2x2 = 3 * p0, 2 * p1, p2, p4, 4 * p4, 2 * p2
    with np.errstate(over="ignore", invalid="ignore"):  # the elements already out are dropped
        for _ in range(iterations):  # on whole arrays (a gather per iteration costs more)
            q = ((a4 * T * T - a2) * T - a1) * T - a0
            dq = (a4x4 * T * T - a2x2) * T - a1
            good = live & (dq > 0.0)
            step = np.where(good, q / np.where(good, dq, 1.0), 0.0)
            T = T - step
            good &= T > 0.0
            conv = good & (np.abs(step) <= 1e-12 * T)
            res = np.where(conv, T, res)
            live = good & ~conv
            if not np.count_nonzero(live):  # .any() of a bool array, faster
                break
    return res
