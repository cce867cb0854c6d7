"""What a guidance law provides: the protocol :func:`hopmission.guidance.flight.fly` and
:func:`hopmission.guidance.batch.fly_batch` fly.

A law commands the lateral acceleration ``(u_v, u_h)`` at a state, along the normals of
:func:`hopmission.guidance.frames.hop_frame` (the paper's ``n̂_v``, ``n̂_h`` for a velocity in the
hop's vertical plane, still defined when the velocity is vertical). It is closed form and costs
O(1) per call (the paper's requirement 3); whatever needs an optimisation is done before launch,
by the law's ``prepare`` function in :data:`hopmission.guidance.laws.REGISTRY`.

A law (subclass :class:`Law`) has

``aim`` : ndarray, shape (3,)
    The aim point (m).
``gamma_f``, ``heading`` : float
    The commanded impact flight-path angle and the heading of the hop plane (rad).
``plan`` : HopPlan or None
    The pre-launch plan it follows, if any (the flight's default ``t_max`` and the clearance
    check read it).
``evaluate(t, state) -> (u_v, u_h, t_go)``
    The command at time ``t`` (s) and ``state = (x, y, z, vx, vy, vz)`` (m, m/s), on plain
    floats (m/s², m/s², s); ``t_go`` is the time to go the law used, before the terminal floor,
    never negative. This is the flight's hot loop.
    ``law(t, r, v)`` returns the same as a :class:`Command` (provided by :class:`Law`).
``reset()``
    Forget the warm starts (caches that do not change the command), at the start of a flight.
``batched(n, moves=None) -> BatchedLaw``
    The same law over ``n`` runs at once (:class:`BatchedLaw`: ``blaw(idx, t, state)`` with
    the six components of ``state`` arrays, one element per run), for
    :func:`~hopmission.guidance.batch.fly_batch`. A law without it is flown run by run.
    With :class:`Moves`, run ``j`` flies the law moved rigidly (:meth:`Law.moved`): a policy
    that re-aims each run flies one law in one batch.
``moved(rotation, shift) -> Law``
    The same law turned by ``rotation`` (rad) about the vertical through its aim and shifted by
    ``shift`` (m): the equations of motion (eq. 1: gravity vertical, thrust lateral) do not
    change under such a move, so the moved law flies the moved hop.

A law's scalar and batched forms live side by side in the law's module and do the same
arithmetic (a batched run equals the scalar flight to the integration tolerance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Command", "Law", "BatchedLaw", "LawSettings", "Moves", "moved_heading",
           "default_time_floor"]


class Command(NamedTuple):
    """Lateral acceleration command at one state."""

    u_v: float
    """Along ``n̂_v``, normal to the velocity in the vertical plane (m/s²)."""
    u_h: float
    """Along ``n̂_h``, normal to the velocity in the horizontal plane (m/s²)."""
    t_go: float
    """Time to go the law used, before the terminal floor (s)."""


@dataclass(frozen=True)
class LawSettings:
    """How a hop's law is chosen and tuned (the mission's ``guidance:``).

    Attributes
    ----------
    time_to_go : str
        The law, by its name in :data:`hopmission.guidance.laws.REGISTRY` (default
        ``"planned"``); for :class:`~hopmission.guidance.laws.genex.GenexLaw` the time-to-go
        estimator, ``"min_effort"`` or ``"range"``.
    order : int
        GENEX order ``n``.
    t_floor : float or None
        Terminal floor on the time to go (s); None: the law's default.
    gravity_compensation : bool
        For the GENEX laws: absorb gravity in the zero-effort errors (default). ``False`` is the
        paper's gravity-free form.
    """

    time_to_go: str = "planned"
    order: int = 0
    t_floor: float | None = None
    gravity_compensation: bool = True


def default_time_floor(t_f):
    """Terminal floor on the time to go in the gains: ``max(0.02 s, 0.02 t_f)`` (s)."""
    return max(0.02, 0.02 * float(t_f))


@dataclass(frozen=True, eq=False)
class Moves:
    """Rigid moves of a hop, one per run: turned about the vertical through the aim, shifted.

    Attributes
    ----------
    rotation : ndarray, shape (n,)
        Turn of run ``j``'s hop about the vertical through the law's aim (rad, counter-clockwise
        seen from above): its heading is the law's plus ``rotation[j]``.
    shift : ndarray, shape (n, 3)
        Shift of run ``j``'s hop after the turn (m): its aim is the law's plus ``shift[j]``.
    """

    rotation: np.ndarray
    shift: np.ndarray

    def __post_init__(self):
        rot = np.atleast_1d(np.asarray(self.rotation, dtype=float))
        sh = np.atleast_2d(np.asarray(self.shift, dtype=float))
        if rot.ndim != 1 or sh.shape != (rot.size, 3):
            raise ValueError(f"Moves: rotation (n,) and shift (n, 3), got {rot.shape} and "
                             f"{sh.shape}")
        if not (np.all(np.isfinite(rot)) and np.all(np.isfinite(sh))):
            raise ValueError("Moves: rotation and shift must be finite")
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "shift", sh)

    @property
    def n(self):
        """Number of runs."""
        return int(self.rotation.size)

    def point(self, p, pivot):
        """Where each run's move takes the point ``p`` (3,), turned about ``pivot`` (3,):
        shape (n, 3) (m)."""
        d = np.asarray(p, float) - np.asarray(pivot, float)
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        out = np.empty((self.n, 3))
        out[:, 0] = c * d[0] - s * d[1]
        out[:, 1] = s * d[0] + c * d[1]
        out[:, 2] = d[2]
        return out + np.asarray(pivot, float) + self.shift

    def take(self, rows):
        """The moves of runs ``rows``."""
        return Moves(self.rotation[rows], self.shift[rows])

    def tile(self, k):
        """The moves repeated ``k`` times (rows ``j + i n`` are run ``j``'s)."""
        return Moves(np.tile(self.rotation, k), np.tile(self.shift, (k, 1)))

    def one(self, j):
        """Run ``j``'s ``(rotation, shift)``."""
        return float(self.rotation[j]), self.shift[j].copy()


def moved_heading(heading, rotation):
    """A heading turned by ``rotation``, in (-π, π] (rad)."""
    return math.remainder(float(heading) + float(rotation), 2.0 * math.pi)


class Law:
    """Base of the guidance laws: ``law(t, r, v)`` from :meth:`evaluate` (see the module)."""

    plan = None

    def __call__(self, t, r, v):
        """The command at time ``t`` (s), position ``r`` (m), velocity ``v`` (m/s)."""
        x, y, z = r
        vx, vy, vz = v
        return Command(*self.evaluate(t, (x, y, z, vx, vy, vz)))

    def evaluate(self, t, state):  # pragma: no cover - the protocol
        """``(u_v, u_h, t_go)`` (m/s², m/s², s) at time ``t`` (s) and
        ``state = (x, y, z, vx, vy, vz)`` (m, m/s), plain floats."""
        raise NotImplementedError

    def reset(self):
        """Forget the warm starts (called at the start of a flight)."""

    def batched(self, n, moves=None):
        """The law over ``n`` runs at once (:class:`BatchedLaw`), each moved by ``moves``."""
        raise NotImplementedError(f"{type(self).__name__} has no batched form")

    def moved(self, rotation, shift):
        """This law turned by ``rotation`` (rad) about the vertical through its aim, then
        shifted by ``shift`` (m) (see :class:`Moves`)."""
        raise NotImplementedError(f"{type(self).__name__} cannot be moved")


class BatchedLaw:
    """A law over ``n`` runs: the arrays of one per run.

    Every run keeps its own warm starts, so a run's command does not depend on the others.
    """

    def __call__(self, idx, t, state):  # pragma: no cover - the protocol
        """``(u_v, u_h, t_go)`` arrays for the runs ``idx`` at their times ``t`` (s) and states
        ``state = (x, y, z, vx, vy, vz)``, six arrays of one element per run (m, m/s)."""
        raise NotImplementedError

    def cache(self, idx):
        """The warm starts of runs ``idx`` (to :meth:`restore` after a side evaluation)."""
        return ()

    def restore(self, idx, saved):
        """Put back what :meth:`cache` returned."""

    def forget(self, idx):
        """Reset the warm starts of runs ``idx``, as :meth:`Law.reset` does for one flight."""
