"""Predictions that hold under the guidance's own landing accuracy.

A predicted bounce chain starts from the landing state the plan expects: the aim, the commanded
``γ_f``, the hop's heading and the speed from energy. The guidance delivers that state only to
its accuracy -- over random hops the planned law lands within 5e-5 m of the aim and 0.003° of
``γ_f`` (bench/RESULTS.md). On most patches that changes the rest point by as little. But a
chain whose landing point sits on an edge of the terrain's mesh, or whose later bounces graze
one, forks there: a landing a few micrometres to one side of the edge settles metres from one on
the other side. A choice made on the nominal chain alone can then promise a rest point that no
flight holds.

So each candidate is also settled from a small set of perturbed landing states
(:data:`PERTURBATIONS`: the impact angle, the heading and the speed each moved both ways, the
landing point moved along and across the hop), a few times the measured accuracy: a chain that
holds under them holds under the flight. Its *worst* final error over the set is what a choice
minimises, and its *spread* (the largest distance of a perturbed rest point from the nominal
one) is reported with the plan. The perturbed chains are one batch
(:func:`hopmission.planner.world.bounce.settle_many`) per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..world.bounce import settle_many

__all__ = ["ANGLE", "HEADING", "SPEED", "POSITION", "PERTURBATIONS", "MODEL_ANGLE",
           "MODEL_POSITION", "NEIGHBOURHOOD", "Steadiness", "steadiness"]

ANGLE = math.radians(0.01)
"""Impact-angle perturbation (rad): about 3× the planned law's largest γ_f error."""
HEADING = math.radians(0.01)
"""Heading perturbation of the landing velocity (rad)."""
SPEED = 5e-4
"""Relative landing-speed perturbation."""
POSITION = 5e-4
"""Landing-point perturbation along and across the hop (m): 10× the planned law's largest
miss."""

PERTURBATIONS = (
    (ANGLE, 0.0, 0.0, 0.0, 0.0),
    (-ANGLE, 0.0, 0.0, 0.0, 0.0),
    (0.0, HEADING, 0.0, 0.0, 0.0),
    (0.0, -HEADING, 0.0, 0.0, 0.0),
    (0.0, 0.0, SPEED, 0.0, 0.0),
    (0.0, 0.0, -SPEED, 0.0, 0.0),
    (0.0, 0.0, 0.0, POSITION, 0.0),
    (0.0, 0.0, 0.0, -POSITION, 0.0),
    (0.0, 0.0, 0.0, 0.0, POSITION),
    (0.0, 0.0, 0.0, 0.0, -POSITION),
)
"""The perturbed landings of each candidate: ``(Δγ_f rad, Δheading rad, ΔV/V, along m,
across m)``, one component at a time, each way."""

MODEL_ANGLE = math.radians(0.5)
"""Impact-angle neighbourhood of a fitted bounce model (rad)."""
MODEL_POSITION = 0.1
"""Landing-point neighbourhood of a fitted bounce model, along and across the hop (m)."""

NEIGHBOURHOOD = (
    (MODEL_ANGLE, 0.0, 0.0, 0.0, 0.0),
    (-MODEL_ANGLE, 0.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 0.0, MODEL_POSITION, 0.0),
    (0.0, 0.0, 0.0, -MODEL_POSITION, 0.0),
    (0.0, 0.0, 0.0, 0.0, MODEL_POSITION),
    (0.0, 0.0, 0.0, 0.0, -MODEL_POSITION),
)
"""With a bounce model that is itself a fit (``impulse``, ``mujoco``: its friction constants
are fitted or soft), the candidates are also settled from this wider neighbourhood, as wide as
the model's own uncertainty: a pair whose rest point holds only in a narrow dip of the model's
drift, beside a jump, is not chosen when a steadier pair exists."""


@dataclass(frozen=True)
class Steadiness:
    """Final errors of candidates under :data:`PERTURBATIONS`.

    Attributes
    ----------
    nominal : ndarray, shape (N,)
        Final error of the nominal landing (m), ``inf`` where it is not a valid landing.
    worst : ndarray, shape (N,)
        The largest final error over the nominal and the perturbed landings (m); ``inf``
        where any of them is not a valid landing.
    spread : ndarray, shape (N,)
        The largest horizontal distance of a perturbed rest point from the nominal one (m);
        ``inf`` where any landing is not valid.
    """

    nominal: np.ndarray
    worst: np.ndarray
    spread: np.ndarray


def steadiness(terrain, g, settings, landings, target, *, label="hop",
               wide=False) -> Steadiness:
    """Settle each candidate landing and its :data:`PERTURBATIONS` in one batch.

    Parameters
    ----------
    terrain : hopmission.planner.world.terrain.Terrain
    g : float
        Gravity (m/s²).
    settings : hopmission.planner.world.bounce.BounceSettings
    landings : sequence of (aim, gamma_f, heading, speed)
        Each candidate's landing point ``(x, y, z)`` (m), impact angle (rad), hop heading
        (rad) and landing speed (m/s).
    target : array_like
        The point the final error is measured from (m; its first two coordinates).
    label : str, optional
        Names the hop in messages.
    wide : bool, optional
        Also the :data:`NEIGHBOURHOOD` landings (in ``worst``; ``spread`` stays the
        guidance's).

    Returns
    -------
    Steadiness
    """
    pert = PERTURBATIONS + (NEIGHBOURHOOD if wide else ())
    n, k = len(landings), len(pert) + 1
    if n == 0:
        e = np.zeros(0)
        return Steadiness(e, e, e)
    aim = np.array([a for a, _, _, _ in landings], float)
    gam = np.array([x for _, x, _, _ in landings], float)
    psi = np.array([x for _, _, x, _ in landings], float)
    v = np.array([x for _, _, _, x in landings], float)
    d = np.array([(0.0, 0.0, 0.0, 0.0, 0.0), *pert])  # (k, 5)
    G = gam[:, None] + d[None, :, 0]
    P = psi[:, None] + d[None, :, 1]
    V = v[:, None] * (1.0 + d[None, :, 2])
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    x = aim[:, None, 0] + d[None, :, 3] * c - d[None, :, 4] * s
    y = aim[:, None, 1] + d[None, :, 3] * s + d[None, :, 4] * c
    moved = (d[:, 3] != 0.0) | (d[:, 4] != 0.0)
    z = np.repeat(aim[:, None, 2], k, axis=1)
    if moved.any():
        z[:, moved] = np.asarray(terrain.height(x[:, moved].ravel(), y[:, moved].ravel()),
                                 float).reshape(n, int(moved.sum()))
    r = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    vel = np.stack([V * np.cos(G) * np.cos(P), V * np.cos(G) * np.sin(P), V * np.sin(G)],
                   axis=-1).reshape(-1, 3)
    ok = np.isfinite(r[:, 2])
    r = np.where(ok[:, None], r, np.repeat(aim, k, axis=0))
    b = settle_many(terrain, r, vel, g, settings, label=label, heading=P.ravel())
    ok = (ok & b.ok).reshape(n, k)
    S = b.settle[:, :2].reshape(n, k, 2)
    t = np.asarray(target, float)[:2]
    err = np.where(ok, np.hypot(S[..., 0] - t[0], S[..., 1] - t[1]), np.inf)
    g_rows = len(PERTURBATIONS) + 1  # the guidance's own: the spread reported
    far = np.where(ok[:, :g_rows], np.hypot(S[:, :g_rows, 0] - S[:, :1, 0],
                                            S[:, :g_rows, 1] - S[:, :1, 1]), np.inf)
    nominal = err[:, 0]
    all_ok = ok.all(axis=1)
    return Steadiness(nominal=nominal,
                      worst=np.where(all_ok, err.max(axis=1), np.inf),
                      spread=np.where(ok[:, :g_rows].all(axis=1), far.max(axis=1), np.inf))
