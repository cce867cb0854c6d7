"""What a settle chain starts from and produces: the landing state (:class:`LandingState`), one
hop's chain (:class:`Bounces`) and many at once (:class:`SettleBatch`), whichever model made
them (:mod:`.bounce`, :mod:`.mujoco_engine`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import TerrainExit

__all__ = ["LandingState", "Bounces", "SettleBatch", "STATUS", "SETTLED", "CAPPED", "LEFT",
           "INVALID", "check_g", "landing_arrays"]


def check_g(g) -> float:
    """Gravity ``g`` (m/s²) as a float; ValueError naming ``g`` unless finite and > 0."""
    try:
        g = float(g)
    except (TypeError, ValueError):
        raise ValueError(f"g: must be a finite number > 0, got {g!r}") from None
    if not (math.isfinite(g) and g > 0.0):
        raise ValueError(f"g: must be a finite number > 0, got {g!r}")
    return g


def landing_arrays(r_land, v_land):
    """``(r, v)``, the landing points and velocities of a batch of settle chains as float
    arrays of shape (N, 3) (copies); ValueError naming both otherwise."""
    r = np.array(r_land, dtype=float)
    v = np.array(v_land, dtype=float)
    if r.ndim != 2 or r.shape[1:] != (3,) or v.shape != r.shape:
        raise ValueError(f"r_land, v_land: expected two arrays of shape (N, 3), got {r.shape} "
                         f"and {v.shape}")
    return r, v


@dataclass(frozen=True, eq=False)
class LandingState:
    """The state a settle chain starts from: one landing, or ``N`` of them.

    The analytic chains (:func:`.bounce.settle`, :func:`.bounce.settle_many`) treat the robot
    as a point that lands without spin; the MuJoCo engine (:mod:`.mujoco_engine`) also takes
    the body's attitude and spin. The restitution and friction shifts are a dispersed Monte
    Carlo run's ground. The arrays are checked by the function that takes them.

    Attributes
    ----------
    position : array_like, shape (3,) or (N, 3)
        Landing point (m), on the terrain (within 1e-6 m; its height is snapped to the
        surface).
    velocity : array_like, shape (3,) or (N, 3)
        Incoming velocity at landing (m/s), pointing into the terrain.
    heading : float or array_like, shape (N,), optional
        Hop heading (rad): the hop plane of a vertical landing under ``seed``
        (:func:`.bounce.bounce_velocity`); nan or None for none.
    restitution_shift : float or array_like, shape (N,), optional
        Added to every patch's restitution μ, the sum clipped to [0, 1]; None: no shift.
    friction_shift : float or array_like, shape (N,), optional
        Added to the settings' friction coefficient, the sum kept >= 0 (``impulse``; MuJoCo
        runs every chain with the settings' friction); None: no shift.
    attitude : array_like, shape (4,) or (N, 4), optional
        Attitude quaternions (w, x, y, z) at landing (MuJoCo only); default: a cube face-first
        (a face on the patch, yawed to the velocity's trace on it).
    spin : array_like, shape (3,) or (N, 3), optional
        Angular velocity at landing (rad/s, world axes; MuJoCo only); default 0.
    tilt : array_like, shape (3,) or (N, 3), optional
        The attitude (given, or the default) turned by this rotation vector (rad, world axes;
        MuJoCo only): a dispersed attitude at touchdown, or the navigation's attitude error.
    """

    position: object
    velocity: object
    heading: object = None
    restitution_shift: object = None
    friction_shift: object = None
    attitude: object = None
    spin: object = None
    tilt: object = None

    def check_point(self, model: str) -> None:
        """ValueError unless the landing is a point's, without attitude, tilt or spin: the
        analytic chain ``model`` has no body orientation."""
        if self.attitude is not None or self.spin is not None or self.tilt is not None:
            raise ValueError(f"attitude, spin, tilt: the {model!r} chain starts from a point "
                             f"without spin; only the mujoco model takes them")

    def row(self, i) -> LandingState:
        """Landing ``i`` of ``N``: its arrays' row ``i``, its shifts and heading as floats (a
        nan heading, none, as None)."""

        def one(a, shape):
            if a is None:
                return None
            a = np.asarray(a, dtype=float)
            return a if a.ndim == shape else a[i]

        def scalar(a):
            return None if a is None else float(one(a, 0))

        heading = scalar(self.heading)
        heading = None if heading is None or math.isnan(heading) else heading
        return LandingState(one(self.position, 1), one(self.velocity, 1), heading,
                            scalar(self.restitution_shift), scalar(self.friction_shift),
                            one(self.attitude, 1), one(self.spin, 1), one(self.tilt, 1))


@dataclass(frozen=True, eq=False)
class Bounces:
    """The after-landing bounce chain of one hop (section 2.1).

    Impact 0 is the landing; every later impact ends one bounce flight. The chain stops at the
    first impact that leaves the robot slower than ``stop_speed`` (it settles there), or after
    ``max_bounces`` flights.

    Attributes
    ----------
    impacts : ndarray, shape (K, 3)
        Impact points (m), on the terrain; ``impacts[0]`` is the landing point.
    patches : ndarray of int, shape (K,)
        Patch of each impact.
    v_in : ndarray, shape (K, 3)
        Incoming velocity at each impact (m/s).
    v_out : ndarray, shape (K, 3)
        Outgoing velocity given by the bounce rule (m/s), μ-scaled; for the settling impact its
        speed is below ``stop_speed`` and it is not flown.
    times : ndarray, shape (K,)
        Time of each impact after the landing (s); ``times[0] = 0``.
    arcs : tuple of ndarray
        ``K - 1`` arrays of shape (S, 3): sampled points of each bounce flight (m), endpoints
        included, for drawing.
    settle : ndarray, shape (3,)
        Where the robot comes to rest (m): the last impact point.
    settled : bool
        False when ``max_bounces`` stopped the chain before the robot was slow enough.
    model : str
        Bounce model used.
    rollout : ndarray, shape (S, 3), or None
        ``impulse`` and ``mujoco``: the path on the ground from the last impact to the settle
        point (m), when the robot slid or rolled there; None otherwise (then ``settle`` is the
        last impact point).
    rollout_times : ndarray, shape (S,), or None
        Time of each ``rollout`` point after the last impact (s).
    """

    impacts: np.ndarray
    patches: np.ndarray
    v_in: np.ndarray
    v_out: np.ndarray
    times: np.ndarray
    arcs: tuple
    settle: np.ndarray
    settled: bool
    model: str
    rollout: np.ndarray | None = None
    rollout_times: np.ndarray | None = None

    @property
    def bounces(self) -> int:
        """Number of flights after the landing, ``K - 1``."""
        return len(self.arcs)

    @property
    def drift(self) -> np.ndarray:
        """``settle - impacts[0]`` (m), z component kept."""
        return self.settle - self.impacts[0]

    @property
    def drift_horizontal(self) -> float:
        """Horizontal distance from the landing point to the settle point (m)."""
        d = self.drift
        return float(math.hypot(d[0], d[1]))

    @property
    def duration(self) -> float:
        """Time from landing to rest (s): to the last impact, or the end of the roll-out."""
        extra = 0.0 if self.rollout_times is None else float(self.rollout_times[-1])
        return float(self.times[-1]) + extra

    def raised(self, dz: float) -> Bounces:
        """The same chain ``dz`` (m) higher: on a terrain raised by ``dz`` everywhere (the
        impact patches' normals, restitutions and the bounce flights are unchanged)."""
        if dz == 0.0:
            return self
        up = np.array([0.0, 0.0, float(dz)])
        return dataclasses.replace(
            self, impacts=self.impacts + up, arcs=tuple(a + up for a in self.arcs),
            settle=self.settle + up, rollout=None if self.rollout is None else self.rollout + up)



#: Outcome of one run of :func:`settle_many`, as coded in :attr:`SettleBatch.status`: the
#: chain settled, stopped at ``max_bounces``, or failed where :func:`settle` raises
#: :class:`TerrainExit` (left the terrain) or :class:`ValueError` (bad landing state).
STATUS = ("settled", "max_bounces", "left_terrain", "invalid")
SETTLED, CAPPED, LEFT, INVALID = range(4)


@dataclass(frozen=True, eq=False)
class SettleBatch:
    """Settle chains of many landing states (:func:`~.bounce.settle_many`), run ``i`` in row ``i``.

    Attributes
    ----------
    landing : ndarray, shape (N, 3)
        Landing points snapped to the surface (m), ``Bounces.impacts[0]``.
    settle : ndarray, shape (N, 3)
        Settle points (m), ``Bounces.settle``; nan for a failed run.
    bounces : ndarray of int, shape (N,)
        Flights after the landing, ``Bounces.bounces``; 0 for a failed run.
    duration : ndarray, shape (N,)
        Time from landing to the last impact (s), ``Bounces.duration``; nan for a failed run.
    status : ndarray of int8, shape (N,)
        Index into :data:`STATUS`.
    reason : tuple of (str or None)
        For a failed run, the message :func:`settle` raises with; None otherwise.
    records : tuple of (Bounces or None), or None
        With ``record=True``: every run's whole chain, as :func:`settle` gives it (None for a
        failed run); None otherwise.
    """

    landing: np.ndarray
    settle: np.ndarray
    bounces: np.ndarray
    duration: np.ndarray
    status: np.ndarray
    reason: tuple
    records: tuple | None = None

    @property
    def ok(self) -> np.ndarray:
        """True for the runs that came to rest or reached ``max_bounces`` (no failure)."""
        return self.status <= CAPPED

    @property
    def settled(self) -> np.ndarray:
        """True where the robot came to rest (``Bounces.settled``)."""
        return self.status == SETTLED

    @property
    def drift_horizontal(self) -> np.ndarray:
        """Horizontal landing-to-settle distance (m), ``Bounces.drift_horizontal``."""
        d = self.settle - self.landing
        return np.hypot(d[:, 0], d[:, 1])

    def error(self, i) -> Exception | None:
        """The exception :func:`settle` raises for run ``i`` (:class:`TerrainExit` or
        :class:`ValueError`), or None."""
        st = int(self.status[i])
        if st == LEFT:
            return TerrainExit(self.reason[i])
        if st == INVALID:
            return ValueError(self.reason[i])
        return None
