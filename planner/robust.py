"""Robust pinpointing: the final error's quantile under the mission's dispersions.

A campaign (:mod:`hopmission.planner.campaign`) flies every hop from where the previous one
settled, with launch-speed and restitution errors drawn per hop. The guidance takes out the
launch errors in flight (landing misses below a millimetre, impact-angle errors of thousandths of
a degree, measured in the campaigns), so what reaches the settle point is what the guidance cannot
correct:

* the landing **speed**, which energy conservation fixes from the launch speed and the height of
  the actual start (the thrust is lateral): ``V_j² = (V₀ + σ_V z_j)² - 2 g (z_aim - z_start,j)``,
  with the start heights ``z_start,j`` those of the previous hop's predicted settle points (or of
  the first start dispersed by ``dispersions.start_position``);
* the **restitution** of the patches the chain meets, shifted by ``σ_μ z'_j`` (clipped to
  [0, 1]), as the campaign does.

The landing point is the aim and the landing direction the planned ``(γ_f, ψ)``. For a candidate
pair the ``S`` landing states go through the vectorised settle chain
(:func:`hopmission.planner.bounce.settle_many`) and the objective is the ``risk_quantile`` of the
horizontal final errors (failed chains count as infinitely far). The standard normal draws are
common to every candidate of a hop (common random numbers) and come from a fixed planning seed,
so plans are reproducible and candidates are compared on the same outcomes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SEARCH_SAMPLES", "REPORT_SAMPLES", "RobustModel", "quantile"]

SEARCH_SAMPLES = 64
"""Dispersed outcomes per candidate pair during the search."""
REPORT_SAMPLES = 400
"""Dispersed outcomes of the chosen pair: its reported quantile and the next hop's starts."""


def quantile(errors, q):
    """The ``q`` quantile of ``errors`` along the last axis; ``inf`` counts as the largest.

    Parameters
    ----------
    errors : array_like, shape (..., S)
        Final errors (m), ``inf`` for a failed outcome.
    q : float
        Quantile in (0, 1).

    Returns
    -------
    ndarray, shape (...)
        Linear interpolation between order statistics (numpy's default); ``inf`` when the
        quantile falls among the failures.
    """
    e = np.sort(np.asarray(errors, dtype=float), axis=-1)
    n = e.shape[-1]
    pos = q * (n - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, n - 1)
    w = pos - lo
    a, b = e[..., lo], e[..., hi]
    with np.errstate(invalid="ignore"):
        out = np.where(np.isinf(b), np.inf, a + w * (b - a))
    return out


@dataclass(frozen=True, eq=False)
class RobustModel:
    """The dispersed outcomes of one hop's candidate pairs.

    Attributes
    ----------
    q : float
        The quantile minimised, ``planner.risk_quantile``.
    speed_sigma : float
        σ of the launch speed (m/s), ``dispersions.launch_speed``.
    z : ndarray, shape (REPORT_SAMPLES, 2)
        Standard normal draws (launch speed, restitution) of the hop; the search uses the
        first :data:`SEARCH_SAMPLES`.
    mu_shift : ndarray, shape (REPORT_SAMPLES,)
        Restitution shift of each outcome (``dispersions.restitution`` × draw).
    start_z : ndarray, shape (REPORT_SAMPLES,)
        Height of each outcome's start (m).
    """

    q: float
    speed_sigma: float
    z: np.ndarray
    mu_shift: np.ndarray
    start_z: np.ndarray

    @classmethod
    def for_hop(cls, dispersions, q, seed, hop_index, start_z):
        """The model of hop ``hop_index`` with draws from ``(seed, hop_index)``.

        Parameters
        ----------
        dispersions : hopmission.planner.mission.Dispersions
            The mission's standard deviations.
        q : float
            ``planner.risk_quantile``.
        seed : int
            Planning seed (the mission's ``seed``, else 0).
        hop_index : int
            Index of the hop in its run.
        start_z : array_like, shape (REPORT_SAMPLES,)
            Start height of each outcome (m).
        """
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, int(hop_index)]))
        z = rng.standard_normal((REPORT_SAMPLES, 2))
        start_z = np.broadcast_to(np.asarray(start_z, dtype=float), (REPORT_SAMPLES,)).copy()
        return cls(q=float(q), speed_sigma=float(dispersions.launch_speed), z=z,
                   mu_shift=float(dispersions.restitution) * z[:, 1], start_z=start_z)

    def landing_speeds(self, speed, z_aim, g, n):
        """Landing speeds (m/s) of the first ``n`` outcomes for the launch speed ``speed``
        (m/s) toward an aim at height ``z_aim`` (m): energy conservation from each start; nan
        where the robot cannot climb to the aim."""
        v0 = np.maximum(speed + self.speed_sigma * self.z[:n, 0], 0.01 * speed)
        v2 = v0 * v0 - 2.0 * g * (z_aim - self.start_z[:n])
        with np.errstate(invalid="ignore"):
            return np.where(v2 > 0.0, np.sqrt(np.maximum(v2, 0.0)), np.nan)
