"""Launch rules: the speed and velocity a hop starts with.

Two rules are provided:

* :func:`ballistic_launch_speed` -- the exact speed for which the *unguided* arc launched at
  ``gamma_i`` passes through the aim point, height difference included. With this launch a hop
  whose commanded impact angle equals the arc's own impact angle needs no thrust at all.
* :func:`seed_launch_speed` -- the formula of Mondal & Upadhyay (2024), section 5,
  ``V = sqrt(d g cos²β / (2 cos γ_i sin γ_i))``, kept to reproduce the paper. It uses the 3-D
  distance ``d`` and the landing-surface inclination ``β`` and ignores the height difference,
  so with a rise the unguided arc falls short and the guidance makes up the difference.

A hop is a :class:`Hop` (where from, where to, launch and impact angles), and how it is
launched a :class:`Launch` (the speed rule and the launch's error against the plan).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleHop

__all__ = ["Hop", "Launch", "ballistic_launch_speed", "seed_launch_speed", "launch_velocity",
           "hop_geometry"]


@dataclass(frozen=True, eq=False)
class Hop:
    """One hop: from a start to an aim, launched and arriving at given flight-path angles.

    Attributes
    ----------
    start, aim : ndarray, shape (3,)
        Launch and aim points (m).
    gamma_i, gamma_f : float
        Launch and commanded impact flight-path angles (rad).
    """

    start: np.ndarray
    aim: np.ndarray
    gamma_i: float
    gamma_f: float

    def __post_init__(self):
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float))
        object.__setattr__(self, "aim", np.asarray(self.aim, dtype=float))


@dataclass(frozen=True)
class Launch:
    """How a hop is launched.

    Attributes
    ----------
    speed : {"ballistic", "seed"} or float
        The launch speed rule (:func:`hopmission.guidance.flight.launch_speed_for`), or the
        speed (m/s). Default ``"ballistic"``.
    slope : float
        Landing-surface inclination for the ``"seed"`` rule (rad).
    error : tuple of float
        ``(Δγ (rad), Δψ (rad), ΔV/V)`` of the actual launch against the planned one: the plan
        is made for the planned launch, the flight starts from the actual one.
    """

    speed: object = "ballistic"
    slope: float = 0.0
    error: tuple = (0.0, 0.0, 0.0)


def hop_geometry(start, aim):
    """Horizontal distance, height difference and heading of a hop.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Start and aim points (m), z up.

    Returns
    -------
    d : float
        Horizontal distance (m).
    dz : float
        Height of the aim above the start (m).
    psi : float
        Heading from +x toward +y (rad).
    """
    start = np.asarray(start, dtype=float)
    aim = np.asarray(aim, dtype=float)
    dx, dy, dz = aim - start
    return float(np.hypot(dx, dy)), float(dz), float(np.arctan2(dy, dx))


def ballistic_launch_speed(start, aim, gamma_i, g):
    """Exact launch speed of the unguided arc from ``start`` through ``aim``.

    The arc launched at flight-path angle ``γ_i`` with speed ``V`` reaches height
    ``z(x) = x tan γ_i - g x² / (2 V² cos² γ_i)`` at horizontal distance ``x`` (eq. (1) with
    ``u_v = 0``). Setting ``z(d) = Δz`` gives

    .. math:: V^2 = \\frac{g d^2}{2 \\cos^2\\gamma_i \\,(d \\tan\\gamma_i - \\Delta z)},

    which exists only when ``tan γ_i > Δz / d``.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Start and aim points (m).
    gamma_i : float
        Launch flight-path angle (rad), in (0, π/2).
    g : float
        Gravitational acceleration (m/s²), > 0.

    Returns
    -------
    float
        Launch speed (m/s).

    Raises
    ------
    InfeasibleHop
        If the hop has no horizontal extent, or the launch angle cannot reach the aim
        (``tan γ_i <= Δz / d``).
    """
    d, dz, _ = hop_geometry(start, aim)
    if not 0.0 < gamma_i < 0.5 * np.pi:
        raise InfeasibleHop(f"launch angle {np.degrees(gamma_i):.2f}° must lie in (0°, 90°)")
    if d <= 1e-9:
        raise InfeasibleHop(
            "start and aim are on the same vertical: a hop needs horizontal distance"
        )
    margin = d * np.tan(gamma_i) - dz
    if margin <= 1e-9 * d:
        raise InfeasibleHop(
            f"launch angle {np.degrees(gamma_i):.2f}° cannot reach the aim: it is "
            f"{dz:.3f} m higher at {d:.3f} m, which needs tan γ_i > Δz/d = {dz / d:.4f} "
            f"(γ_i > {np.degrees(np.arctan2(dz, d)):.2f}°)"
        )
    return float(np.sqrt(g * d * d / (2.0 * np.cos(gamma_i) ** 2 * margin)))


def seed_launch_speed(start, aim, gamma_i, g, slope=0.0):
    """Launch speed by the formula of section 5 of Mondal & Upadhyay (2024).

    .. math:: V = \\sqrt{\\frac{d\\, g \\cos^2\\beta}{2 \\cos\\gamma_i \\sin\\gamma_i}},
              \\qquad d = |\\mathbf{R}_f - \\mathbf{R}_i| \\text{ (3-D)}

    Exact for a level hop (``β = 0``, no height difference); otherwise the unguided arc misses.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Start and aim points (m).
    gamma_i : float
        Launch flight-path angle (rad), in (0, π/2).
    g : float
        Gravitational acceleration (m/s²).
    slope : float, optional
        Inclination ``β`` of the landing surface (rad).

    Returns
    -------
    float
        Launch speed (m/s).
    """
    if not 0.0 < gamma_i < 0.5 * np.pi:
        raise InfeasibleHop(f"launch angle {np.degrees(gamma_i):.2f}° must lie in (0°, 90°)")
    d3 = float(np.linalg.norm(np.asarray(aim, float) - np.asarray(start, float)))
    return float(np.sqrt(d3 * g * np.cos(slope) ** 2 / (2.0 * np.cos(gamma_i) * np.sin(gamma_i))))


def launch_velocity(start, aim, gamma_i, speed, heading_error=0.0):
    """Launch velocity vector: flight-path angle ``γ_i``, heading toward the aim.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Start and aim points (m).
    gamma_i : float
        Flight-path angle (rad).
    speed : float
        Launch speed (m/s).
    heading_error : float, optional
        Added to the heading toward the aim (rad).

    Returns
    -------
    ndarray, shape (3,)
        Velocity (m/s).
    """
    _, _, psi = hop_geometry(start, aim)
    psi += heading_error
    c = np.cos(gamma_i)
    return speed * np.array([c * np.cos(psi), c * np.sin(psi), np.sin(gamma_i)])
