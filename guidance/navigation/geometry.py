"""Small vector kernels of the navigation, vectorised over runs: rotations and held motion."""

from __future__ import annotations

import numpy as np

__all__ = ["dot", "cross", "cross_matrix", "rotation_matrix", "rotate", "hold_step", "wrap_angle"]


def wrap_angle(a):
    """Angles wrapped to ``[-π, π)`` (rad)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def dot(a, b):
    """Row-wise dot products of (M, 3) arrays (a few times faster than ``(a * b).sum(axis=1)``)."""
    return np.einsum("ij,ij->i", a, b)


def cross(a, b):
    """Row-wise cross products of (M, 3) arrays (``numpy.cross`` without its overhead)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)


def cross_matrix(a):
    """``[a×]`` of vectors ``a`` (M, 3) → (M, 3, 3), ``[a×] b = a × b``."""
    M = np.zeros(a.shape[:-1] + (3, 3))
    M[..., 0, 1], M[..., 0, 2] = -a[..., 2], a[..., 1]
    M[..., 1, 0], M[..., 1, 2] = a[..., 2], -a[..., 0]
    M[..., 2, 0], M[..., 2, 1] = -a[..., 1], a[..., 0]
    return M


def rotation_matrix(w):
    """``R(w)`` of rotation vectors ``w`` (M, 3) → (M, 3, 3), Rodrigues' formula.

    .. math:: R(\\mathbf w) = I\\cos\\theta + [\\hat k\\times]\\sin\\theta
              + \\hat k\\hat k^\\mathsf T(1-\\cos\\theta),
              \\qquad \\theta = |\\mathbf w|,\\ \\hat k = \\mathbf w/\\theta

    Exactly the identity where ``w = 0``.
    """
    th = np.sqrt(dot(w, w))
    k = w / np.where(th == 0.0, 1.0, th)[:, None]
    c, s = np.cos(th), np.sin(th)
    R = ((1.0 - c)[:, None] * k)[:, :, None] * k[:, None, :]
    R += s[:, None, None] * cross_matrix(k)
    R.reshape(len(w), 9)[:, ::4] += c[:, None]
    return R


def rotate(w, u):
    """``R(w) u`` for rotation vectors ``w`` and vectors ``u``, both (M, 3).

    Rodrigues' formula on the vectors, ``u cosθ + (k̂ × u) sinθ + k̂ (k̂·u)(1 - cosθ)``,
    without forming :func:`rotation_matrix`; exactly ``u`` where ``w = 0``.
    """
    if not w.any():
        return u.copy()
    th = np.sqrt(dot(w, w))
    k = w / np.where(th == 0.0, 1.0, th)[:, None]
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    return u * c + cross(k, u) * s + k * (dot(k, u)[:, None] * (1.0 - c))


def hold_step(r, v, a, g, dt):
    """Exact motion over ``dt`` under gravity and a held acceleration.

    .. math:: \\mathbf r' = \\mathbf r + \\mathbf v\\,\\Delta t
              + \\tfrac12(\\mathbf a + \\mathbf g)\\Delta t^2, \\qquad
              \\mathbf v' = \\mathbf v + (\\mathbf a + \\mathbf g)\\Delta t

    The one formula for the truth and for the estimator's mean propagation.

    Parameters
    ----------
    r, v, a : ndarray, shape (M, 3)
        Position (m), velocity (m/s), held acceleration (m/s²).
    g : float
        Gravity (m/s²), along -z.
    dt : float or ndarray, shape (M, 1)
        Interval (s), or one per run.

    Returns
    -------
    r, v : ndarray, shape (M, 3)
    """
    acc = a.copy()
    acc[:, 2] -= g
    return r + v * dt + (0.5 * dt * dt) * acc, v + acc * dt
