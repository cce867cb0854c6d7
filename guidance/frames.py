"""Velocity-frame geometry (Fig. 2A of Mondal & Upadhyay 2024).

Inertial frame: x east, y north, z up. The flight-path angle ``γ`` is measured from the
horizontal, positive up; the heading ``ψ`` from +x toward +y. At a velocity ``v`` the frame is

* ``t̂ = (cos γ cos ψ, cos γ sin ψ, sin γ)`` along the velocity,
* ``n̂_v = (-sin γ cos ψ, -sin γ sin ψ, cos γ)`` normal to it in the vertical plane (``u_v``),
* ``n̂_h = (-sin ψ, cos ψ, 0)`` normal to it in the horizontal plane (``u_h``).

All functions broadcast over leading axes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "flight_path_angles",
    "direction",
    "velocity_frame",
    "hop_frame",
    "hop_frame_scalar",
    "lateral_components",
]


def flight_path_angles(v, heading=None):
    """Flight-path angle and heading of velocities.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Velocities (m/s).
    heading : float, optional
        Heading (rad) to report where the velocity is vertical (``|v_xy| < 1e-9 |v|``), where
        ``ψ`` is otherwise undefined. Default: ``atan2(v_y, v_x)`` everywhere.

    Returns
    -------
    gamma, psi : ndarray, shape (...)
        ``γ = atan2(v_z, |v_xy|)`` and ``ψ = atan2(v_y, v_x)`` (rad).
    """
    v = np.asarray(v, dtype=float)
    vh = np.hypot(v[..., 0], v[..., 1])
    psi = np.arctan2(v[..., 1], v[..., 0])
    if heading is not None:
        psi = np.where(vh > 1e-9 * np.abs(v[..., 2]), psi, heading)
    return np.arctan2(v[..., 2], vh), psi


def direction(gamma, psi):
    """Unit vector with flight-path angle ``gamma`` and heading ``psi`` (rad)."""
    gamma, psi = np.broadcast_arrays(np.asarray(gamma, float), np.asarray(psi, float))
    c = np.cos(gamma)
    return np.stack([c * np.cos(psi), c * np.sin(psi), np.sin(gamma)], axis=-1)


def velocity_frame(v, heading=None):
    """Unit vectors ``t̂, n̂_v, n̂_h`` of the velocity frame.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Velocities (m/s), nonzero.
    heading : float, optional
        Heading (rad) used where the velocity is vertical (see :func:`flight_path_angles`).

    Returns
    -------
    t, n_v, n_h : ndarray, shape (..., 3)
    """
    gamma, psi = flight_path_angles(v, heading)
    sg, cg, sp, cp = np.sin(gamma), np.cos(gamma), np.sin(psi), np.cos(psi)
    t = np.stack([cg * cp, cg * sp, sg], axis=-1)
    n_v = np.stack([-sg * cp, -sg * sp, cg], axis=-1)
    n_h = np.stack([-sp, cp, np.zeros_like(sp)], axis=-1)
    return t, n_v, n_h


def hop_frame(v, heading):
    """Velocity normals referenced to the vertical plane of the hop (non-singular).

    ``n̂_v = (v × ê_l)/|v × ê_l|`` and ``n̂_h = n̂_v × t̂``, with ``ê_l`` the horizontal unit
    vector to the left of the hop heading. For a velocity in the hop plane these are exactly
    the ``n̂_v``, ``n̂_h`` of :func:`velocity_frame`; unlike those they stay defined and smooth
    through a vertical velocity (a ``γ_f = -90°`` landing), where the heading ``ψ`` of the
    velocity itself is undefined. Singular only for a velocity along ``ê_l``.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Velocities (m/s).
    heading : float
        Heading of the hop plane (rad).

    Returns
    -------
    t, n_v, n_h : ndarray, shape (..., 3)
    """
    v = np.asarray(v, dtype=float)
    vx, vy, vz = np.moveaxis(v, -1, 0)
    n = hop_frame_scalar((vx, vy, vz), (-math.sin(heading), math.cos(heading)), np.sqrt)
    t = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return t, np.stack(n[:3], axis=-1), np.stack(n[3:], axis=-1)


def hop_frame_scalar(v, left, sqrt=math.sqrt, speed=None):
    """The normals of :func:`hop_frame` component by component: ``n̂_v`` and ``n̂_h``.

    The one copy of the hop frame: on floats (one velocity, the default ``sqrt``) or on arrays
    of components (``sqrt=np.sqrt``). ``v = (vx, vy, vz)`` is the velocity by components and
    ``left = (lx, ly)`` the horizontal unit vector ``ê_l`` to the left of the hop heading.
    ``speed`` is ``sqrt(vx * vx + vy * vy + vz * vz)`` where the caller has it already (the
    same number).

    Returns
    -------
    tuple of float or ndarray
        ``(n_vx, n_vy, n_vz, n_hx, n_hy, n_hz)``.
    """
    vx, vy, vz = v
    lx, ly = left
    nx, ny, nz = -vz * ly, vz * lx, vx * ly - vy * lx
    m = sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / m, ny / m, nz / m
    V = sqrt(vx * vx + vy * vy + vz * vz) if speed is None else speed
    tx, ty, tz = vx / V, vy / V, vz / V
    return nx, ny, nz, ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx


def lateral_components(u, v, heading=None):
    """Split an inertial acceleration into the parts the lateral thruster can apply.

    Only the component normal to the velocity can be produced (the thrust is lateral,
    section 3.1): it is returned as ``u_v`` along ``n̂_v`` and ``u_h`` along ``n̂_h``; the
    along-velocity part ``u·t̂`` is discarded.

    Parameters
    ----------
    u : array_like, shape (..., 3)
        Inertial acceleration command (m/s²).
    v : array_like, shape (..., 3)
        Velocity (m/s).
    heading : float, optional
        Heading of the hop plane (rad). When given, the components are taken in
        :func:`hop_frame` (what :func:`hopmission.guidance.flight.fly` applies); otherwise in
        :func:`velocity_frame`.

    Returns
    -------
    u_v, u_h : ndarray, shape (...)
        Lateral components (m/s²).
    """
    u = np.asarray(u, dtype=float)
    frame = velocity_frame(v) if heading is None else hop_frame(v, heading)
    _, n_v, n_h = frame
    return np.einsum("...i,...i->...", u, n_v), np.einsum("...i,...i->...", u, n_h)
