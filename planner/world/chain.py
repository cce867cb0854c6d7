"""What a settle chain produces: one hop's chain (:class:`Bounces`) and many at once
(:class:`SettleBatch`), whichever model made them (:mod:`.bounce`, :mod:`.mujoco_engine`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import TerrainExit

__all__ = ["Bounces", "SettleBatch", "STATUS", "SETTLED", "CAPPED", "LEFT", "INVALID",
           "check_g", "landing_arrays"]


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
    """

    landing: np.ndarray
    settle: np.ndarray
    bounces: np.ndarray
    duration: np.ndarray
    status: np.ndarray
    reason: tuple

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
