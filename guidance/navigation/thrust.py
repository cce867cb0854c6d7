"""Thruster realisation: the lateral command becomes a thrust through the robot's attitude.

Section 4.1 of Mondal & Upadhyay (2024) points the thruster at ``θ_d = γ ± 90°`` so that the
thrust is normal to the velocity. On a real robot that direction is known only through the
attitude the robot *believes* it has, the body turns at a finite rate and the thruster has a
largest acceleration. :func:`realise_thrust` models one guidance sample (vectorised over runs):

1. the command ``c`` (inertial, m/s²) is computed by the law from the *estimated* state, in the
   estimated velocity frame;
2. the robot expresses it in its believed attitude, corrected by its estimate ``δ̂`` of the
   attitude knowledge error: the wanted thrust axis is ``d̂``, ``d = R(-δ̂) c``;
3. the thrust axis ``b̂`` turns toward ``d̂`` by at most ``ω_max Δt`` (a great-circle slew);
4. the thruster fires the command's component along the axis, ``|d| max(b̂·d̂, 0)``, at most
   ``a_max``: the believed thrust ``u_b = m b̂``;
5. the thrust actually applied is ``R(δ) u_b``, ``δ`` the true attitude knowledge error (a
   rotation vector, inertial frame), ``R`` Rodrigues' rotation.

The thrust is held over the sample (zero-order hold in the inertial frame, as a thruster
commanded at the IMU rate): the motion over it is then exactly
:func:`~hopmission.guidance.navigation.geometry.hold_step`. Whatever part of the applied thrust
lies along the velocity changes the speed, so ``V² = V₀² - 2gΔz`` holds only approximately;
:func:`thrust_tilt` measures that part.
"""

from __future__ import annotations

import numpy as np

from .geometry import cross, dot, rotate

__all__ = ["slew", "realise_thrust", "thrust_tilt"]


def slew(axis, target, max_angle):
    """Turn unit vectors ``axis`` toward unit vectors ``target`` by at most ``max_angle``.

    Parameters
    ----------
    axis, target : ndarray, shape (M, 3)
        Unit vectors.
    max_angle : float or None
        Largest turn (rad); None: reach the target.

    Returns
    -------
    ndarray, shape (M, 3)
        The new axes (unit); the target where it is within reach.
    """
    if max_angle is None:
        return target.copy()
    cos = np.clip(dot(axis, target), -1.0, 1.0)
    far = cos < np.cos(max_angle)
    if not far.any():
        return target.copy()
    perp = target - cos[:, None] * axis
    n = np.sqrt(dot(perp, perp))
    flat = n <= 1e-12
    if flat.any():  # an antiparallel target: turn about any axis normal to the current one
        a = axis[flat]
        alt = cross(a, np.tile([0.0, 0.0, 1.0], (len(a), 1)))
        weak = np.sqrt((alt * alt).sum(axis=1)) <= 1e-9
        alt[weak] = cross(a[weak], np.tile([1.0, 0.0, 0.0], (int(weak.sum()), 1)))
        perp[flat] = alt
        n[flat] = np.sqrt((alt * alt).sum(axis=1))
    turned = np.cos(max_angle) * axis + np.sin(max_angle) * (perp / n[:, None])
    return np.where(far[:, None], turned, target)


def realise_thrust(c, axis, R_est, delta, dt, thruster):
    """One guidance sample's thrust: believed and applied acceleration, and the new axis.

    Parameters
    ----------
    c : ndarray, shape (M, 3)
        Commanded acceleration in the inertial frame, from the estimated state (m/s²).
    axis : ndarray, shape (M, 3) or None
        Thrust axis in the believed attitude at the previous sample (unit); None at launch,
        when the robot is aligned with the first command before it leaves the ground.
    R_est : ndarray, shape (k, 3, 3) or None
        ``R(δ̂)``, the rotation of the estimated attitude knowledge error of the first ``k <= M``
        runs; None: identity. The other runs point with the identity.
    delta : ndarray, shape (k, 3)
        The true attitude knowledge error of the first ``k`` runs (rotation vectors, rad); the
        other runs have none (the runs flown on the true state).
    dt : float
        Sample interval (s).
    thruster : ThrusterModel
        Slew rate and thrust limit.

    Returns
    -------
    u_b : ndarray, shape (M, 3)
        Thrust in the believed attitude (m/s²): what the accelerometer senses, resolved with
        the believed attitude.
    u : ndarray, shape (M, 3)
        The thrust applied, ``R(δ) u_b`` (m/s²).
    axis : ndarray, shape (M, 3)
        The thrust axis after this sample's slew (unit, believed attitude).
    """
    d = c
    if R_est is not None:  # R(δ̂)ᵀ c = R(-δ̂) c
        k = len(R_est)
        d = c.copy()
        d[:k] = np.einsum("mi,mij->mj", c[:k], R_est)
    mag = np.sqrt(dot(d, d))
    on = mag > 0.0
    d_hat = d / np.where(on, mag, 1.0)[:, None]
    if axis is None:  # aligned with the first command (vertical if there is none)
        new_axis = np.where(on[:, None], d_hat, np.array([0.0, 0.0, 1.0]))
    else:
        d_hat = np.where(on[:, None], d_hat, axis)  # no command: keep the axis
        turn = None if thruster.slew_rate is None else thruster.slew_rate * dt
        new_axis = slew(axis, d_hat, turn)
        if turn is not None:
            mag = mag * np.maximum(dot(new_axis, d_hat), 0.0)
    if thruster.max_accel is not None:
        mag = np.minimum(mag, thruster.max_accel)
    u_b = mag[:, None] * new_axis
    k = len(delta)
    if k == len(u_b):
        return u_b, rotate(delta, u_b), new_axis
    u = u_b.copy()
    u[:k] = rotate(delta, u_b[:k])
    return u_b, u, new_axis


def thrust_tilt(u, v):
    """Tilt ``α`` of a thrust out of the velocity's normal plane, and its along-track part.

    Parameters
    ----------
    u, v : ndarray, shape (M, 3)
        Applied thrust (m/s²) and velocity (m/s).

    Returns
    -------
    alpha : ndarray, shape (M,)
        ``asin(û·v̂)`` (rad), positive forward; 0 without thrust.
    u_t : ndarray, shape (M,)
        ``u·v̂`` (m/s²): the along-track thrust, which changes the speed.
    """
    V = np.linalg.norm(v, axis=1)
    u_t = np.einsum("ij,ij->i", u, v) / np.where(V > 0.0, V, 1.0)
    m = np.linalg.norm(u, axis=1)
    alpha = np.arcsin(np.clip(u_t / np.where(m > 0.0, m, 1.0), -1.0, 1.0))
    return np.where(m > 0.0, alpha, 0.0), u_t
