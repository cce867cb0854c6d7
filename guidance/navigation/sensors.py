"""Sensors of a navigated flight: the IMU, beacon fixes and an altimeter (vectorised over runs).

Error model (per axis, independent; all resolved in the inertial frame -- the attitude itself is
not simulated, only its knowledge error, which is all a point-mass hop needs):

* accelerometer: the delta-velocity of a sample of length ``Δt`` is
  ``(u_b + b_a)Δt + ν``, ``ν ~ N(0, σ_a² Δt)``, with ``u_b`` the thrust in the believed
  attitude (:func:`hopmission.guidance.navigation.thrust.realise_thrust`): resolving the sensed
  specific force with the believed attitude cancels the attitude error, so the IMU cannot see it;
* attitude knowledge error ``δ`` (rotation vector): integrates the gyro errors,
  ``δ ← δ - b_g Δt - η``, ``η ~ N(0, σ_g² Δt)`` (angle random walk);
* biases: ``b ← b + N(0, σ_w² Δt)`` after each sample (random walks).

Every draw comes from the ``numpy.random.Generator`` passed in, in a fixed order, so a flight is
a function of its seed.

Fixes: :func:`beacon` (range, azimuth and elevation to a known point) and :func:`altimeter`
(``z - ground(x, y)``) return the predicted measurement *and* its Jacobian with respect to the
estimator's state; the truth's measurement is the same function of the true position plus noise
(one formula for both).
"""

from __future__ import annotations

import math

import numpy as np

from .ekf import N_STATE, POS

__all__ = ["SensorErrors", "draw_errors", "imu_sample", "walk_errors", "beacon", "altimeter",
           "beacon_noise"]


class SensorErrors:
    """The true sensor errors of ``M`` runs (mutable during a flight).

    Parameters
    ----------
    values : array_like, shape (M, 9)
        Accelerometer bias (m/s²), attitude knowledge error δ (a rotation vector, rad) and gyro
        bias (rad/s); the attributes below are views of it.
    """

    def __init__(self, values):
        self.values = np.array(values, dtype=float)

    @property
    def accel_bias(self):
        """Accelerometer bias (M, 3), m/s²."""
        return self.values[:, 0:3]

    @property
    def attitude(self):
        """Attitude knowledge error δ (M, 3), rad."""
        return self.values[:, 3:6]

    @property
    def gyro_bias(self):
        """Gyro bias (M, 3), rad/s."""
        return self.values[:, 6:9]


def draw_errors(settings, M, rng):
    """Power-on sensor errors of ``M`` runs from the settings' standard deviations.

    Parameters
    ----------
    settings : NavSettings
    M : int
        Runs.
    rng : numpy.random.Generator

    Returns
    -------
    SensorErrors
    """
    imu, th = settings.imu, settings.thruster
    z = rng.standard_normal((3, M, 3))
    return SensorErrors(np.hstack([z[0] * imu.accel_bias, z[1] * th.attitude_error,
                                   z[2] * imu.gyro_bias]))


def imu_sample(u_b, errors, imu, dt, rng):
    """The accelerometer's specific force over one sample (resolved, m/s²).

    Parameters
    ----------
    u_b : ndarray, shape (M, 3)
        Thrust in the believed attitude (m/s²).
    errors : SensorErrors
    imu : ImuModel
    dt : float
        Sample length (s).
    rng : numpy.random.Generator

    Returns
    -------
    f : ndarray, shape (M, 3)
        Sensed delta-velocity divided by ``dt``: ``u_b + b_a + ν/Δt``.
    nu : ndarray, shape (M, 3)
        The standard-normal draw of the sample's noise (for a shortened last sample).
    """
    nu = rng.standard_normal(u_b.shape)
    return u_b + errors.accel_bias + nu * (imu.accel_noise / math.sqrt(dt)), nu


def walk_errors(errors, imu, dt, rng):
    """Advance the attitude error and the biases over one sample, in place.

    Parameters
    ----------
    errors : SensorErrors
        Updated in place.
    imu : ImuModel
        Gyro noise and the bias random walks.
    dt : float
        Sample length (s).
    rng : numpy.random.Generator
    """
    e = errors.values
    z = rng.standard_normal((3, len(e), 3))
    sq = math.sqrt(dt)
    e[:, 3:6] -= e[:, 6:9] * dt + z[0] * (imu.gyro_noise * sq)
    e[:, 0:3] += z[1] * (imu.accel_bias_walk * sq)
    e[:, 6:9] += z[2] * (imu.gyro_bias_walk * sq)


def beacon(r, position):
    """Range, azimuth and elevation of a beacon seen from ``r``, with their Jacobian.

    .. math:: \\rho = |\\mathbf d|, \\quad \\beta = \\operatorname{atan2}(d_y, d_x), \\quad
              \\epsilon = \\operatorname{atan2}(d_z, \\sqrt{d_x^2 + d_y^2}), \\qquad
              \\mathbf d = \\mathbf r - \\mathbf p_b

    Parameters
    ----------
    r : ndarray, shape (M, 3)
        Positions (m).
    position : sequence of float
        Beacon position ``p_b`` (m).

    Returns
    -------
    z : ndarray, shape (M, 3)
        ``(ρ (m), β (rad), ε (rad))``.
    H : ndarray, shape (M, 3, N_STATE)
        ``∂z/∂x`` (nonzero in the position columns only).
    valid : ndarray of bool, shape (M,)
        False within 1 cm of the beacon or above it (the angles are singular there).
    """
    d = r - np.asarray(position, dtype=float)
    dx, dy, dz = d.T
    h2 = dx * dx + dy * dy
    hz = np.sqrt(h2)
    rho2 = h2 + dz * dz
    rho = np.sqrt(rho2)
    valid = hz > 1e-2
    hs, h2s, r2s, rs = (np.where(valid, x, 1.0) for x in (hz, h2, rho2, rho))
    z = np.stack([rho, np.arctan2(dy, dx), np.arctan2(dz, hz)], axis=1)
    H = np.zeros((len(r), 3, N_STATE))
    H[:, 0, POS] = d / rs[:, None]
    H[:, 1, 0], H[:, 1, 1] = -dy / h2s, dx / h2s
    H[:, 2, 0] = -dx * dz / (r2s * hs)
    H[:, 2, 1] = -dy * dz / (r2s * hs)
    H[:, 2, 2] = hz / r2s
    return z, H, valid


def beacon_noise(model):
    """Measurement covariance of one beacon fix, ``diag(σ_ρ², σ_β², σ_ε²)``.

    Parameters
    ----------
    model : BeaconModel
    """
    return np.diag([model.range_noise**2, model.bearing_noise**2, model.bearing_noise**2])


def altimeter(r, ground, step=1e-3):
    """Height above the ground below, with its Jacobian.

    .. math:: h = z - G(x, y), \\qquad
              \\partial h/\\partial\\mathbf r = (-G_x, -G_y, 1)

    with ``G_x``, ``G_y`` central differences over ``±step``.

    Parameters
    ----------
    r : ndarray, shape (M, 3)
        Positions (m).
    ground : callable
        ``ground(x, y) -> float`` (m), nan off the terrain.
    step : float, optional
        Difference step (m).

    Returns
    -------
    z : ndarray, shape (M, 1)
    H : ndarray, shape (M, 1, N_STATE)
    valid : ndarray of bool, shape (M,)
        False where the ground below is unknown.
    """
    M = len(r)
    z = np.empty((M, 1))
    H = np.zeros((M, 1, N_STATE))
    for i, (x, y, zz) in enumerate(r.tolist()):
        gx = (ground(x + step, y) - ground(x - step, y)) / (2.0 * step)
        gy = (ground(x, y + step) - ground(x, y - step)) / (2.0 * step)
        z[i, 0] = zz - ground(x, y)
        H[i, 0, 0:3] = (-gx, -gy, 1.0)
    valid = np.isfinite(z[:, 0]) & np.isfinite(H[:, 0, :3]).all(axis=1)
    return z, H, valid
