"""A plan's settle points checked by the MuJoCo contact engine (``hopmission plan --verify
mujoco``).

Every hop of a planned mission lands with the state its flight delivered; the bounce model
then predicts where the robot comes to rest. Here the same landing states are settled again by
MuJoCo (:mod:`hopmission.planner.world.mujoco_engine`), on the same terrain with the mission's
contact body, friction and rolling resistance, and each hop's two rest points are set side by
side. The hops are settled independently, each from its own planned landing: the difference is
the bounce model's alone, not carried from hop to hop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..world.bounce import STATUS, LandingState

__all__ = ["HopCheck", "Verification", "verify_mujoco"]


@dataclass(frozen=True)
class HopCheck:
    """One hop's rest point by the bounce model and by MuJoCo.

    Attributes
    ----------
    index : int
        Hop index in its run.
    label : str
        ``W3``, ``via``, ``correction`` ... as the plan's table names the hop.
    model : ndarray, shape (3,)
        Settle point of the plan's bounce model (m).
    mujoco : ndarray, shape (3,)
        Settle point MuJoCo gives from the same landing (m); nan when it failed.
    difference : float
        Horizontal distance between them (m); nan when MuJoCo failed.
    model_bounces, mujoco_bounces : int
        Flights after the landing.
    status : str
        MuJoCo's outcome, one of :data:`hopmission.planner.world.bounce.STATUS`.
    reason : str or None
        Why MuJoCo's chain failed.
    """

    index: int
    label: str
    model: np.ndarray
    mujoco: np.ndarray
    difference: float
    model_bounces: int
    mujoco_bounces: int
    status: str
    reason: str | None

    def summary(self) -> dict:
        """The JSON record."""
        fin = math.isfinite(self.difference)
        return {"index": self.index, "hop": self.label,
                "model_settle": [float(v) for v in self.model],
                "mujoco_settle": [float(v) for v in self.mujoco] if fin else None,
                "difference": float(self.difference) if fin else None,
                "model_bounces": self.model_bounces, "mujoco_bounces": self.mujoco_bounces,
                "mujoco_status": self.status, "mujoco_reason": self.reason}


@dataclass(frozen=True)
class Verification:
    """The MuJoCo check of a plan's hops.

    Attributes
    ----------
    model : str
        The plan's bounce model.
    hops : tuple of HopCheck
        One per hop, run after run (variants labelled ``variant:hop``).
    """

    model: str
    hops: tuple

    @property
    def worst(self) -> float:
        """The largest difference (m); inf when MuJoCo failed on a hop."""
        d = [h.difference for h in self.hops]
        return max((x if math.isfinite(x) else math.inf for x in d), default=0.0)

    def summary(self) -> dict:
        """The ``verify`` object of ``plan --json``."""
        w = self.worst
        return {"engine": "mujoco", "model": self.model,
                "worst_difference": w if math.isfinite(w) else None,
                "hops": [h.summary() for h in self.hops]}

    def table(self) -> str:
        """The text table ``plan --verify mujoco`` prints."""
        wl = max([len("hop")] + [len(h.label) for h in self.hops])
        rows = [f"verify: {self.model} against MuJoCo, each hop settled from its planned landing",
                f"{'':>3}  {'hop':<{wl}}  {'model settle (x, y)':^22}  "
                f"{'MuJoCo settle (x, y)':^22}   diff m  bounces  MuJoCo"]
        for h in self.hops:
            mj = (f"({h.mujoco[0]:9.3f}, {h.mujoco[1]:9.3f})" if math.isfinite(h.difference)
                  else f"{'failed':>22}")
            diff = f"{h.difference:7.3f}" if math.isfinite(h.difference) else "    n/a"
            rows.append(f"{h.index:>3}  {h.label:<{wl}}  ({h.model[0]:9.3f}, {h.model[1]:9.3f})  "
                        f"{mj}  {diff}  {h.model_bounces:>3} / {h.mujoco_bounces:<3}"
                        f"  {h.status if h.reason is None else h.reason}")
        w = self.worst
        rows.append(f"worst difference {w:.3f} m" if math.isfinite(w)
                    else "MuJoCo failed on a hop: see above")
        return "\n".join(rows)


def _label(h) -> str:
    """``W3`` for the hop onto waypoint 3, else its kind (``via``, ``correction`` ...)."""
    if h.kind == "waypoint" and h.waypoint is not None:
        return f"W{h.waypoint}"
    return str(h.kind)


def _tilts(hops):
    """The body's tilt at each hop's touchdown (rad, world axes): its attitude knowledge error
    at contact where it flew on its estimate (it meets the ground face-first as it
    believes); None when no hop did."""
    if all(h.navigation is None for h in hops):
        return None
    return np.array([np.zeros(3) if h.navigation is None
                     else np.asarray(h.navigation.knowledge.errors[3:6], float) for h in hops])


def verify_mujoco(result) -> Verification:
    """Settle every hop of ``result`` (a planned mission) again with MuJoCo: from each hop's
    landing state, with the robot's body; a hop flown on its estimate lands turned by its
    attitude knowledge error at contact.

    Parameters
    ----------
    result : hopmission.planner.execute.results.MissionResult
        A plan (``run_mission``), its hops flown.

    Returns
    -------
    Verification

    Raises
    ------
    hopmission.planner.world.mujoco_engine.MujocoMissing
        Without the MuJoCo extra.
    """
    from ..world.mujoco_engine import settle_mujoco

    out = []
    for run in result.runs:
        m = run.mission
        s = m.bounce_settings
        hops = list(run.hops)
        if not hops:
            continue
        r = np.array([np.asarray(h.flight.landing_position, float) for h in hops])
        v = np.array([np.asarray(h.flight.landing_velocity, float) for h in hops])
        # the flight's contact is located to its event tolerance: put it on the surface
        r[:, 2] = m.terrain.height(r[:, 0], r[:, 1])
        sb = settle_mujoco(m.terrain, LandingState(r, v, tilt=_tilts(hops)), float(m.gravity),
                           s, label="hop")
        for i, h in enumerate(hops):
            model = np.asarray(h.bounces.settle, float)
            mj = np.asarray(sb.settle[i], float)
            ok = bool(sb.ok[i])
            diff = float(math.hypot(mj[0] - model[0], mj[1] - model[1])) if ok else math.nan
            reason = sb.reason[i]
            if reason is not None:
                reason = reason.replace("hop: ", f"hop {h.index}: ", 1)
            label = _label(h) if run.label is None else f"{run.label}:{_label(h)}"
            out.append(HopCheck(int(h.index), label, model, mj, diff, int(h.bounces.bounces),
                                int(sb.bounces[i]), STATUS[int(sb.status[i])], reason))
    models = sorted({r.mission.bounce.model for r in result.runs})
    return Verification("/".join(models), tuple(out))
