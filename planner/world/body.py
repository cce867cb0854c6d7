"""The robot's contact body: its shape, size and rotational inertia.

The ``specular`` and ``seed`` bounce rules treat the robot as a point. The ``impulse`` rule and
the MuJoCo contact engine need the body that strikes the ground: a sphere of radius ``r`` or a
cube of half side ``r``, of mass ``m`` and moment of inertia ``I = k m r²`` about its centre
(``k = inertia``: 2/5 for a solid sphere, 2/3 for a thin shell, 2/3 for a solid cube about a
face axis), or with its rotation locked (``inertia=None``: the body slides but cannot spin).

The mass does not enter: restitution and Coulomb friction scale every impulse with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .terrain import SectionFieldError

__all__ = ["Body", "SHAPES"]

#: Contact shapes (``robot.shape``) and the inertia ratio ``I / (m r²)`` of their solid form.
SHAPES = {"sphere": 0.4, "box": 2.0 / 3.0}


@dataclass(frozen=True)
class Body:
    """The robot as a rigid body in contact (``robot.shape``, ``robot.radius``,
    ``robot.inertia``).

    Attributes
    ----------
    shape : {"sphere", "box"}
        A sphere of radius ``radius``, or a cube of half side ``radius`` (MuJoCo only: the
        impulse rule treats every body as round, with this inertia).
    radius : float
        Sphere radius or half the cube's side (m), > 0.
    inertia : float or None
        ``I / (m r²)`` about the centre, > 0 (0.4: a solid sphere); None: rotation locked.

    Raises
    ------
    SectionFieldError
        ``robot.shape``, ``robot.radius`` or ``robot.inertia`` out of range.
    """

    shape: str = "sphere"
    radius: float = 0.1
    inertia: float | None = 0.4

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise SectionFieldError("shape", f"expected {' or '.join(map(repr, SHAPES))}, got "
                                    f"{self.shape!r}", "robot")
        r = self.radius
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (
                math.isfinite(r) and r > 0.0):
            raise SectionFieldError("radius", f"must be a finite number > 0 (m), got {r!r}",
                                    "robot")
        k = self.inertia
        if k is not None and (isinstance(k, bool) or not isinstance(k, (int, float))
                              or not (math.isfinite(k) and k > 0.0)):
            raise SectionFieldError("inertia", f"must be a finite number > 0 (I / (m r²)) or "
                                    f"'locked', got {k!r}", "robot")
        object.__setattr__(self, "radius", float(r))
        if k is not None:
            object.__setattr__(self, "inertia", float(k))

    @property
    def locked(self) -> bool:
        """The body cannot rotate (``inertia`` None)."""
        return self.inertia is None
