"""Settings of a navigated flight: the IMU, the thruster's realisation, the fixes, the prior.

Frozen dataclasses in SI units and radians; each validates its own fields (a
:class:`ValueError` naming the field). Every error source defaults to zero, so
``NavSettings()`` is a perfect robot: an IMU without errors and an exactly known start.

The estimator (:mod:`hopmission.guidance.navigation.ekf`) is matched to these models: it is
told the same standard deviations the truth is drawn with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["ImuModel", "ThrusterModel", "BeaconModel", "AltimeterModel", "NavSettings"]


def _check(owner, name, value, *, positive=False, optional=False):
    if value is None and optional:
        return
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0.0 or (positive and value == 0.0):
        need = "> 0" if positive else ">= 0"
        raise ValueError(f"{owner}.{name} must be a finite number {need}, got {value!r}")


@dataclass(frozen=True)
class ImuModel:
    """Accelerometer and gyro errors (per axis, independent), sampled at ``rate``.

    Attributes
    ----------
    rate : float
        Sample rate (Hz), > 0; also the rate of the guidance loop.
    accel_noise : float
        Velocity random walk: white-noise density of the specific force (m/s/√s); a sample's
        delta-velocity has ``σ = accel_noise·√Δt``.
    accel_bias : float
        1σ of the accelerometer bias at power-on (m/s²).
    accel_bias_walk : float
        Random walk of the accelerometer bias (m/s²/√s).
    gyro_noise : float
        Angle random walk (rad/√s): the attitude knowledge error's random walk.
    gyro_bias : float
        1σ of the gyro bias (rad/s): the attitude knowledge error's drift rate.
    gyro_bias_walk : float
        Random walk of the gyro bias (rad/s/√s).
    """

    rate: float = 100.0
    accel_noise: float = 0.0
    accel_bias: float = 0.0
    accel_bias_walk: float = 0.0
    gyro_noise: float = 0.0
    gyro_bias: float = 0.0
    gyro_bias_walk: float = 0.0

    def __post_init__(self):
        _check("imu", "rate", self.rate, positive=True)
        for name in ("accel_noise", "accel_bias", "accel_bias_walk", "gyro_noise", "gyro_bias",
                     "gyro_bias_walk"):
            _check("imu", name, getattr(self, name))


@dataclass(frozen=True)
class ThrusterModel:
    """How the lateral command becomes a thrust: pointing, slew limit, magnitude limit.

    Attributes
    ----------
    attitude_error : float
        1σ per axis of the attitude knowledge error at the first launch (rad): the thruster is
        pointed with the attitude the robot believes, so this error rotates the applied thrust.
    slew_rate : float or None
        Largest rate at which the thrust axis turns (rad/s), > 0; None: unlimited.
    max_accel : float or None
        Largest thrust acceleration (m/s²), > 0; None: unlimited.
    """

    attitude_error: float = 0.0
    slew_rate: float | None = None
    max_accel: float | None = None

    def __post_init__(self):
        _check("thruster", "attitude_error", self.attitude_error)
        _check("thruster", "slew_rate", self.slew_rate, positive=True, optional=True)
        _check("thruster", "max_accel", self.max_accel, positive=True, optional=True)


@dataclass(frozen=True)
class BeaconModel:
    """Range, azimuth and elevation to a beacon at a known position (the lander).

    Attributes
    ----------
    position : tuple of float
        Beacon position (m), three coordinates.
    rate : float
        Fix rate in flight (Hz), > 0; a fix is taken every ``round(imu.rate / rate)`` IMU
        samples.
    range_noise : float
        1σ of the range (m), > 0.
    bearing_noise : float
        1σ of the azimuth and of the elevation (rad), > 0.
    rest_fixes : int
        Fixes taken at rest after each settle (0: none); they reset the next start.
    """

    position: tuple = (0.0, 0.0, 0.0)
    rate: float = 1.0
    range_noise: float = 0.05
    bearing_noise: float = math.radians(0.5)
    rest_fixes: int = 0

    def __post_init__(self):
        pos = tuple(float(p) for p in self.position)
        if len(pos) != 3 or not all(math.isfinite(p) for p in pos):
            raise ValueError(f"beacon.position must be three finite numbers, got "
                             f"{self.position!r}")
        object.__setattr__(self, "position", pos)
        _check("beacon", "rate", self.rate, positive=True)
        _check("beacon", "range_noise", self.range_noise, positive=True)
        _check("beacon", "bearing_noise", self.bearing_noise, positive=True)
        if not isinstance(self.rest_fixes, int) or isinstance(self.rest_fixes, bool) \
                or self.rest_fixes < 0:
            raise ValueError(f"beacon.rest_fixes must be an integer >= 0, got "
                             f"{self.rest_fixes!r}")


@dataclass(frozen=True)
class AltimeterModel:
    """Height above the ground directly below (``z - ground(x, y)``).

    Attributes
    ----------
    rate : float
        Sample rate (Hz), > 0.
    noise : float
        1σ (m), > 0.
    """

    rate: float = 10.0
    noise: float = 0.02

    def __post_init__(self):
        _check("altimeter", "rate", self.rate, positive=True)
        _check("altimeter", "noise", self.noise, positive=True)


@dataclass(frozen=True)
class NavSettings:
    """Everything a navigated flight needs to know about the robot's sensing.

    Attributes
    ----------
    imu : ImuModel
    thruster : ThrusterModel
    beacon : BeaconModel or None
        No beacon fixes when None.
    altimeter : AltimeterModel or None
        No altimeter when None.
    position_sigma : float
        1σ per axis of the first start's position knowledge (m).
    launch_velocity_sigma : float
        1σ per axis of the launch velocity as measured on board (m/s).
    guidance_rate : float or None
        Rate of the guidance law (Hz): its command is evaluated every :meth:`period` IMU
        samples on the estimate and held in between (the filter and the thruster run at the
        IMU rate). None: at every IMU sample.
    """

    imu: ImuModel = field(default_factory=ImuModel)
    thruster: ThrusterModel = field(default_factory=ThrusterModel)
    beacon: BeaconModel | None = None
    altimeter: AltimeterModel | None = None
    position_sigma: float = 0.0
    launch_velocity_sigma: float = 0.0
    guidance_rate: float | None = None

    def __post_init__(self):
        _check("navigation", "position_sigma", self.position_sigma)
        _check("navigation", "launch_velocity_sigma", self.launch_velocity_sigma)
        _check("navigation", "guidance_rate", self.guidance_rate, positive=True, optional=True)

    @property
    def guidance_period(self):
        """IMU samples between two evaluations of the guidance law, at least 1."""
        return 1 if self.guidance_rate is None else self.period(self.guidance_rate)

    def period(self, rate):
        """IMU samples between two samples of a sensor, at least 1.

        Parameters
        ----------
        rate : float
            The sensor's rate (Hz).
        """
        return max(1, round(self.imu.rate / rate))
