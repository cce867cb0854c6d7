"""Thruster direction and attitude correction, section 4.1 of Mondal & Upadhyay (2024).

The lateral acceleration ``u_v`` must act normal to the velocity, so the thruster points at
elevation ``θ_d = γ + 90°`` for ``u_v >= 0`` and ``θ_d = γ - 90°`` for ``u_v < 0`` (angles in
the vertical plane of the hop, measured from the horizontal in the body frame, which is taken
aligned with the inertial frame before any correction, as in Fig. 3A). A cable-actuated
thruster (Kim et al. 2016) reaches only elevations in ``[θ_min, θ_max]``; outside that range
the body is rotated by the attitude correction

* ``α = θ_d - θ_max`` when ``θ_d > θ_max`` (paper, Fig. 3B),
* ``α = θ_d - θ_min`` when ``θ_d < θ_min``. The paper writes ``α = -(θ_min + |θ_d|)`` for the
  negative case; with ``θ_d < 0`` that is the same number, ``θ_d - θ_min``, and the form used
  here also covers a negative ``θ_d`` that is still inside the range (no correction).

and ``α = 0`` inside the range. After the rotation the thruster is exactly normal to the velocity,
so the applied acceleration is unchanged; ``α`` is what the attitude controller must deliver.

:class:`Thruster` is what a flight knows of the actuator: its saturation, the elevation range of
the attitude correction, and the share of the command it delivers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Thruster", "thruster_direction", "attitude_correction"]


@dataclass(frozen=True)
class Thruster:
    """The lateral thruster a hop is flown with.

    Attributes
    ----------
    max_lateral_accel : float or None
        Saturation (m/s²): the command is scaled down to ``|u| <= max_lateral_accel`` (the
        pre-launch plan uses at most ``PLAN_ACCEL_MARGIN`` of it). None: unlimited.
    elevation : tuple of float or None
        ``(θ_min, θ_max)``, the reachable thruster elevation (rad) for the attitude correction
        (:func:`attitude_correction`). None: unlimited.
    scale : float
        The thruster delivers this multiple of the (saturated) command, ``> 0``: an actuator
        gain error the law does not know of (default 1).
    """

    max_lateral_accel: float | None = None
    elevation: tuple | None = None
    scale: float = 1.0

    @property
    def elevation_range(self):
        """``(θ_min, θ_max)`` with None for an unlimited side (rad)."""
        return self.elevation if self.elevation is not None else (None, None)


def thruster_direction(gamma, u_v):
    """Desired thruster elevation ``θ_d`` (rad).

    Parameters
    ----------
    gamma : array_like
        Flight-path angle (rad).
    u_v : array_like
        Vertical-plane lateral acceleration (m/s²); its sign picks the side.

    Returns
    -------
    ndarray
        ``γ + π/2`` where ``u_v >= 0``, else ``γ - π/2``.
    """
    gamma = np.asarray(gamma, dtype=float)
    return np.where(np.asarray(u_v) >= 0.0, gamma + 0.5 * np.pi, gamma - 0.5 * np.pi)


def attitude_correction(theta_d, theta_min=None, theta_max=None):
    """Body rotation ``α`` (rad) that brings ``θ_d`` inside the thruster's elevation range.

    Parameters
    ----------
    theta_d : array_like
        Desired thruster elevation (rad).
    theta_min, theta_max : float or None
        Reachable elevation range (rad). ``None`` means unlimited on that side.

    Returns
    -------
    ndarray
        ``θ_d - θ_max`` above the range, ``θ_d - θ_min`` below it, ``0`` inside.
    """
    theta_d = np.asarray(theta_d, dtype=float)
    alpha = np.zeros_like(theta_d)
    if theta_max is not None:
        alpha = np.where(theta_d > theta_max, theta_d - theta_max, alpha)
    if theta_min is not None:
        alpha = np.where(theta_d < theta_min, theta_d - theta_min, alpha)
    return alpha
