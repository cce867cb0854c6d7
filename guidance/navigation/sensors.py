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

Every draw of a run comes from that run's own ``numpy.random.Generator``, in a fixed order
(:class:`NoiseStreams`), so a flight is a function of its seed and does not depend on the other
runs flown with it.

Fixes: :func:`beacon` (range, azimuth and elevation to a known point) and :func:`altimeter`
(``z - ground(x, y)``) return the predicted measurement *and* its Jacobian with respect to the
estimator's state; the truth's measurement is the same function of the true position plus noise
(one formula for both).
"""

from __future__ import annotations

import math

import numpy as np

from .ekf import N_STATE, POS

__all__ = ["SensorErrors", "scale_errors", "BLOCK", "NoiseStreams", "imu_sample", "walk_errors",
           "beacon", "altimeter", "beacon_noise"]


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


def scale_errors(settings, z):
    """Power-on sensor errors of ``M`` runs from standard-normal draws.

    Parameters
    ----------
    settings : NavSettings
    z : ndarray, shape (M, 9)
        Standard normals: accelerometer bias, attitude error, gyro bias (3 each).

    Returns
    -------
    SensorErrors
        ``z`` times the settings' standard deviations.
    """
    imu, th = settings.imu, settings.thruster
    sd = np.repeat([imu.accel_bias, th.attitude_error, imu.gyro_bias], 3)
    return SensorErrors(np.asarray(z, dtype=float) * sd)


BLOCK = 64
"""IMU samples of noise a run draws from its generator at a time (:class:`NoiseStreams`)."""


class NoiseStreams:
    """The flight noise of ``M`` runs, each drawn from its own generator.

    Every sample of a run takes ``width`` standard normals (the IMU's, the random walks', one
    set per fix model whether a fix is due or not); a run draws them ``BLOCK`` samples at a
    time from its generator, and only while it flies. So a run's draws depend on its own
    flight alone, not on the other runs of its batch, and a flight is a function of its
    generators' seeds.

    Parameters
    ----------
    rngs : sequence of numpy.random.Generator
        One per run.
    width : int
        Normals per sample.
    block : int, optional
        Samples per draw.
    """

    def __init__(self, rngs, width, block=BLOCK):
        self.rngs = list(rngs)
        self.width, self.block = int(width), int(block)
        self.buf = np.zeros((len(self.rngs), self.block, self.width))
        self.pos = self.block  # runs in flight have all taken the same number of samples

    def take(self, rows):
        """One sample's normals (M, width): those of the runs ``rows`` (the runs in flight).

        The other rows hold stale values, not to be used.
        """
        if self.pos == self.block:
            for i in rows.tolist():
                self.rngs[i].standard_normal(out=self.buf[i])
            self.pos = 0
        self.pos += 1
        return self.buf[:, self.pos - 1]


def imu_sample(u_b, accel_bias, imu, dt, nu):
    """The accelerometer's specific force over one sample (resolved, m/s²).

    Parameters
    ----------
    u_b : ndarray, shape (M, 3)
        Thrust in the believed attitude (m/s²).
    accel_bias : ndarray, shape (M, 3)
        True accelerometer bias (m/s²).
    imu : ImuModel
    dt : float or ndarray, shape (M,)
        Sample length (s), or one per run.
    nu : ndarray, shape (M, 3)
        Standard normals of the sample's noise.

    Returns
    -------
    ndarray, shape (M, 3)
        Sensed delta-velocity divided by ``dt``: ``u_b + b_a + σ_a ν/√Δt``.
    """
    d = np.asarray(dt, dtype=float)
    w = imu.accel_noise / np.sqrt(d if d.ndim == 0 else d[:, None])
    return u_b + accel_bias + nu * w


def walk_errors(errors, imu, dt, z, rows):
    """Advance the attitude error and the biases of the runs ``rows`` over one sample.

    Parameters
    ----------
    errors : SensorErrors
        Updated in place.
    imu : ImuModel
        Gyro noise and the bias random walks.
    dt : float
        Sample length (s).
    z : ndarray, shape (M, 9)
        Standard normals: angle random walk, accelerometer bias walk, gyro bias walk.
    rows : ndarray of int
        The runs that walk (those still in flight).
    """
    e = errors.values
    if len(rows) and rows[-1] - rows[0] + 1 == len(rows):  # a range of runs: no gathering
        rows = slice(int(rows[0]), int(rows[-1]) + 1)
    zr = z[rows]
    sq = math.sqrt(dt)
    e[rows, 3:6] -= e[rows, 6:9] * dt + zr[:, 0:3] * (imu.gyro_noise * sq)
    e[rows, 0:3] += zr[:, 3:6] * (imu.accel_bias_walk * sq)
    e[rows, 6:9] += zr[:, 6:9] * (imu.gyro_bias_walk * sq)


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


def altimeter(r, height, step=1e-3):
    """Height above the ground below, with its Jacobian.

    .. math:: h = z - G(x, y), \\qquad
              \\partial h/\\partial\\mathbf r = (-G_x, -G_y, 1)

    with ``G_x``, ``G_y`` central differences over ``±step``.

    Parameters
    ----------
    r : ndarray, shape (M, 3)
        Positions (m).
    height : callable
        ``height(x, y)`` on arrays (m), nan off the terrain.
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
    x, y = r[:, 0], r[:, 1]
    gx = (height(x + step, y) - height(x - step, y)) / (2.0 * step)
    gy = (height(x, y + step) - height(x, y - step)) / (2.0 * step)
    z = (r[:, 2] - height(x, y))[:, None]
    H = np.zeros((M, 1, N_STATE))
    H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = -gx, -gy, 1.0
    valid = np.isfinite(z[:, 0]) & np.isfinite(H[:, 0, :3]).all(axis=1)
    return z, H, valid
