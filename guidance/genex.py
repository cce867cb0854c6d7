"""Generalized Vector Explicit (GENEX) guidance, section 3.1 of Mondal & Upadhyay (2024).

The command of Ohlmeyer & Phillips (2006) minimises ``J = ∫ u² / (2 T^n) dT`` for the double
integrator ``r̈ = u`` and, for order ``n >= 0``, reads

.. math:: \\mathbf{u} = \\frac{1}{T^2}\\left[K_1\\,\\mathbf{z} + K_2\\,\\mathbf{w}\\,T\\right],
          \\qquad K_1 = (n+2)(n+3), \\quad K_2 = -(n+1)(n+2),

with ``T`` the time to go, ``z`` the zero-effort miss and ``w`` the zero-effort velocity error.
The paper writes ``z = R_f - R - V T`` and ``w = V_f - V`` (no gravity). A hop flies under
gravity, ``r̈ = g + u`` with ``g = (0, 0, -g)``; because gravity is a known constant it is
absorbed exactly into the coasting prediction:

.. math:: \\mathbf{z} = \\mathbf{R}_f - \\mathbf{R} - \\mathbf{V}T - \\tfrac12\\mathbf{g}T^2,
          \\qquad \\mathbf{w} = \\mathbf{V}_f - \\mathbf{V} - \\mathbf{g}T .

With that substitution ``r̈ - g = u`` is again a double integrator in the deviation from the
gravity-bent coasting arc, so the derivation of section 3.1 carries over unchanged and the
command above (with gravity-compensated ``z``, ``w``) is the exact optimum of the unconstrained
problem. Setting ``g = 0`` recovers the paper's expression term for term.

The paper's inverse of ``Q`` drops the minus signs of the off-diagonal terms; the gains
``C₁ = (n+2)(n+3)/T²`` and ``C₂ = -(n+1)(n+2)/T`` it derives (and these functions use) follow
from the correct inverse ``Q⁻¹ = (n+1)(n+2)²(n+3)/T^{2n+4} [[T^{n+1}/(n+1), -T^{n+2}/(n+2)],
[-T^{n+2}/(n+2), T^{n+3}/(n+3)]]``.

A hopping robot's thrust is lateral, so only the part of ``u`` normal to the velocity is applied
(:func:`hopmission.guidance.frames.lateral_components`); see :mod:`hopmission.guidance.laws` for how
the flight uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Gains",
    "gains",
    "zero_effort_errors",
    "genex_command",
    "genex_components",
    "effort_coefficients",
    "predicted_effort",
]


@dataclass(frozen=True)
class Gains:
    """GENEX gains of order ``n``: ``K1 = (n+2)(n+3)``, ``K2 = -(n+1)(n+2)``."""

    n: int
    k1: float
    k2: float


def gains(n: int = 0) -> Gains:
    """GENEX gains for cost order ``n`` (section 3.1).

    Parameters
    ----------
    n : int
        Order of the cost ``∫ u²/(2 T^n) dT``, ``n >= 0``.

    Returns
    -------
    Gains
        ``K1 = (n+2)(n+3)`` and ``K2 = -(n+1)(n+2)``; ``n = 0`` gives 6 and -2.
    """
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise ValueError(f"GENEX order n must be an integer >= 0, got {n!r}")
    n = int(n)
    return Gains(n, float((n + 2) * (n + 3)), float(-(n + 1) * (n + 2)))


def _gravity_vector(g, like):
    gv = np.zeros(np.shape(like)[-1:])
    gv[2] = -g
    return gv


def zero_effort_errors(state, target, t_go, g=0.0):
    """Zero-effort miss and zero-effort velocity error on the gravity-bent coasting arc.

    Parameters
    ----------
    state : tuple of array_like, each shape (..., 3)
        ``(r, v)``: position (m) and velocity (m/s).
    target : tuple of array_like, each shape (..., 3)
        ``(r_f, v_f)``: aim point (m) and desired final velocity (m/s).
    t_go : array_like, shape (...)
        Time to go ``T`` (s).
    g : float, optional
        Gravitational acceleration (m/s²), acting along -z. ``0`` gives the paper's form.

    Returns
    -------
    zem, zev : ndarray, shape (..., 3)
        ``R_f - R - V T - ½ g T²`` (m) and ``V_f - V - g T`` (m/s).
    """
    r, v, r_f, v_f = (np.asarray(a, dtype=float) for a in (*state, *target))
    T = np.asarray(t_go, dtype=float)[..., None]
    gv = _gravity_vector(g, r)
    return r_f - r - v * T - 0.5 * gv * T * T, v_f - v - gv * T


def genex_command(state, target, t_go, n=0, g=0.0):
    """GENEX acceleration command in the inertial frame (vectorized).

    .. math:: \\mathbf{U}^I = \\frac{1}{T^2}\\left[K_1 \\mathbf{z} + K_2 \\mathbf{w} T\\right]

    Parameters
    ----------
    state : tuple of array_like, each shape (..., 3)
        ``(r, v)``: position (m) and velocity (m/s) of one or many robots.
    target : tuple of array_like, each shape (..., 3)
        ``(r_f, v_f)``: aim point (m) and desired final velocity (m/s).
    t_go : array_like, shape (...)
        Time to go (s), > 0.
    n : int, optional
        GENEX order (cost ``∫ u²/(2T^n) dT``).
    g : float, optional
        Gravity (m/s², along -z) absorbed into ``z`` and ``w``; ``0`` is the paper's closed form.

    Returns
    -------
    ndarray, shape (..., 3)
        Acceleration command (m/s²) that the unconstrained double integrator would apply
        *in addition to* gravity.
    """
    k = gains(n)
    r, v, r_f, v_f = (np.asarray(a, dtype=float) for a in (*state, *target))
    dr, w = r_f - r, v_f - v
    u = genex_components(tuple(np.moveaxis(dr, -1, 0)), tuple(np.moveaxis(v, -1, 0)),
                         tuple(np.moveaxis(w, -1, 0)), np.asarray(t_go, dtype=float),
                         (k.k1, k.k2), g)
    return np.stack(np.broadcast_arrays(*u), axis=-1)


def genex_components(dr, v, w, T, k, g=0.0):
    """:func:`genex_command` component by component, on floats or arrays alike.

    The one copy of the command: the laws call it on floats (one state) and on arrays (one
    state per run).

    Parameters
    ----------
    dr : tuple of float or ndarray
        ``(dx, dy, dz) = R_f - R`` (m).
    v : tuple of float or ndarray
        ``(vx, vy, vz) = V`` (m/s).
    w : tuple of float or ndarray
        ``(wx, wy, wz) = V_f - V`` (m/s).
    T : float or ndarray
        Time to go (s), > 0.
    k : tuple of float or ndarray
        ``(k1, k2)``: the GENEX gains (:func:`gains`), or the laws' gains scaled near the end.
    g : float, optional
        Gravity (m/s², along -z) absorbed into the zero-effort errors.

    Returns
    -------
    ux, uy, uz
        ``K1 z / T² + K2 w / T`` (m/s²), ``z = R_f - R - V T - ½ g T²``, ``w = V_f - V - g T``.
    """
    dx, dy, dz = dr
    vx, vy, vz = v
    wx, wy, wz = w
    k1, k2 = k
    c1, c2 = k1 / (T * T), k2 / T
    return (
        c1 * (dx - vx * T) + c2 * wx,
        c1 * (dy - vy * T) + c2 * wy,
        c1 * (dz - vz * T + 0.5 * g * T * T) + c2 * (wz + g * T),
    )


def effort_coefficients(n=0):
    """Constants ``(A, B, C)`` of the predicted effort ``A|z|²/T³ + B z·w/T² + C|w|²/T``.

    The open-loop optimum of order ``n`` over the time to go ``T`` is ``u(s) = s^n (a s + b)``
    in the remaining time ``s``, with ``(a, b) = Q⁻¹ (z, w)`` per axis (section 3.1). Its
    effort ``½∫|u|²ds`` is a quadratic form in ``z`` and ``w`` whose powers of ``T`` factor out;
    for ``n = 0`` the constants are ``(6, -6, 2)``, the classic minimum-energy double integrator.

    Parameters
    ----------
    n : int
        GENEX order.

    Returns
    -------
    tuple of float
        ``(A, B, C)``.
    """
    n = gains(n).n
    k2 = float((n + 1) * (n + 2) ** 2 * (n + 3)) ** 2
    p, q, r = n + 1, n + 2, n + 3
    # ½[|a|² T^{2n+3}/(2n+3) + 2 a·b T^{2n+2}/(2n+2) + |b|² T^{2n+1}/(2n+1)], term by term
    A = 0.5 * k2 * (1 / (p * p * (2 * n + 3)) - 1 / (p * p * q) + 1 / (q * q * (2 * n + 1)))
    B = (
        0.5
        * k2
        * (-2 / (p * q * (2 * n + 3)) + (1 / (p * r) + 1 / (q * q)) / p - 2 / (q * r * (2 * n + 1)))
    )
    C = 0.5 * k2 * (1 / (q * q * (2 * n + 3)) - 1 / (p * q * r) + 1 / (r * r * (2 * n + 1)))
    return A, B, C


def predicted_effort(state, target, t_go, n=0, g=0.0):
    """Effort ``½∫|u|² dt`` of the open-loop GENEX solution over the time to go.

    .. math:: J(T) = A\frac{|\\mathbf z|^2}{T^3} + B\frac{\\mathbf z\\cdot\\mathbf w}{T^2}
              + C\frac{|\\mathbf w|^2}{T}

    with the zero-effort errors ``z``, ``w`` of :func:`zero_effort_errors` and the constants of
    :func:`effort_coefficients` (``6, -6, 2`` for ``n = 0``).

    Parameters
    ----------
    state, target, t_go, n, g
        As in :func:`genex_command`.

    Returns
    -------
    ndarray, shape (...)
        Predicted effort (m²/s³) of the unconstrained (double-integrator) problem.
    """
    A, B, C = effort_coefficients(n)
    zem, zev = zero_effort_errors(state, target, t_go, g)
    T = np.asarray(t_go, dtype=float)
    zz = np.einsum("...i,...i->...", zem, zem)
    zw = np.einsum("...i,...i->...", zem, zev)
    ww = np.einsum("...i,...i->...", zev, zev)
    return A * zz / T**3 + B * zw / T**2 + C * ww / T
