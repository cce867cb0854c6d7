"""Exceptions raised by the guidance package."""

from __future__ import annotations

__all__ = ["InfeasibleHop"]


class InfeasibleHop(ValueError):
    """A hop that cannot be flown as specified.

    Raised, for example, when the launch angle cannot reach the aim point on an unguided arc
    (``tan γ_i <= Δz / d``), when the aim lies above the height the launch speed can climb to,
    or when no trajectory within the thruster limit reaches the aim with the commanded impact
    angle. The message says which quantity is out of reach and by how much.
    """
