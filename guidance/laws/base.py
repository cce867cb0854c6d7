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
``evaluate(t, x, y, z, vx, vy, vz) -> (u_v, u_h, t_go)``
    The command on plain floats (m/s², m/s², s); ``t_go`` is the time to go the law used,
    before the terminal floor, never negative. This is the flight's hot loop.
    ``law(t, r, v)`` returns the same as a :class:`Command` (provided by :class:`Law`).
``reset()``
    Forget the warm starts (caches that do not change the command), at the start of a flight.
``batched(n) -> BatchedLaw``
    The same law over ``n`` runs at once (:class:`BatchedLaw`), for
    :func:`~hopmission.guidance.batch.fly_batch`. A law without it is flown run by run.

A law's scalar and batched forms live side by side in the law's module and do the same
arithmetic (a batched run equals the scalar flight to the integration tolerance).
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Command", "Law", "BatchedLaw", "default_time_floor"]


class Command(NamedTuple):
    """Lateral acceleration command at one state."""

    u_v: float
    """Along ``n̂_v``, normal to the velocity in the vertical plane (m/s²)."""
    u_h: float
    """Along ``n̂_h``, normal to the velocity in the horizontal plane (m/s²)."""
    t_go: float
    """Time to go the law used, before the terminal floor (s)."""


def default_time_floor(t_f):
    """Terminal floor on the time to go in the gains: ``max(0.02 s, 0.02 t_f)`` (s)."""
    return max(0.02, 0.02 * float(t_f))


class Law:
    """Base of the guidance laws: ``law(t, r, v)`` from :meth:`evaluate` (see the module)."""

    plan = None

    def __call__(self, t, r, v):
        """The command at time ``t`` (s), position ``r`` (m), velocity ``v`` (m/s)."""
        x, y, z = r
        vx, vy, vz = v
        return Command(*self.evaluate(t, x, y, z, vx, vy, vz))

    def evaluate(self, t, x, y, z, vx, vy, vz):  # pragma: no cover - the protocol
        """``(u_v, u_h, t_go)`` on plain floats (m/s², m/s², s)."""
        raise NotImplementedError

    def reset(self):
        """Forget the warm starts (called at the start of a flight)."""

    def batched(self, n):
        """The law over ``n`` runs at once (:class:`BatchedLaw`)."""
        raise NotImplementedError(f"{type(self).__name__} has no batched form")


class BatchedLaw:
    """A law over ``n`` runs: the arrays of one per run.

    Every run keeps its own warm starts, so a run's command does not depend on the others.
    """

    def __call__(self, idx, t, x, y, z, vx, vy, vz):  # pragma: no cover - the protocol
        """``(u_v, u_h, t_go)`` arrays for the runs ``idx`` at their times and states."""
        raise NotImplementedError

    def cache(self, idx):
        """The warm starts of runs ``idx`` (to :meth:`restore` after a side evaluation)."""
        return ()

    def restore(self, idx, saved):
        """Put back what :meth:`cache` returned."""

    def forget(self, idx):
        """Reset the warm starts of runs ``idx``, as :meth:`Law.reset` does for one flight."""
