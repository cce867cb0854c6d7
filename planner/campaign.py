"""Dispersion campaigns: Monte Carlo runs of a mission under launch and surface uncertainty.

The mission is planned once, without errors (:func:`hopmission.planner.run.run_mission`): for every
hop its impact angle, aim, launch speed and pre-launch plan. Each *run* then flies that plan with
its own errors, the way the robot would meet them: hop ``k`` launches from wherever hop ``k - 1``
actually settled, toward the planned aim, and the in-flight guidance (the planned law with its GENEX
feedback, :class:`hopmission.guidance.PlannedLaw`) absorbs what it can. So the campaign judges the
plan -- the landing and settle regions it leads to under random errors -- as the hopping literature
does.

Errors (``dispersions:`` of the mission, standard deviations; normal draws):

- ``start_position``: each horizontal coordinate of the first hop's start (m), the height
  put back on the terrain;
- per hop: ``launch_angle_deg`` (elevation), ``launch_heading_deg``, ``launch_speed`` (m/s,
  the speed kept >= 1 % of the planned one), ``thrust_scale`` (the thruster delivers
  ``1 + ε`` of the command, kept >= 0.05), ``restitution`` (added to every patch's μ in the
  hop's bounce chain, clipped to [0, 1]).

Every run ``i`` of a campaign with seed ``S`` has its own seed :func:`run_seed` ``(S, i)``,
and its draws come from ``numpy.random.default_rng(run seed)`` in a fixed layout (2 normals
for the start, then 5 per planned hop, whichever deviations are zero), so
``hopmission plan MISSION.yaml --seed <run seed>`` replays that run alone, and the draws of a
run do not depend on how many runs, workers or chunks there are.

Runs are flown in fixed chunks of :data:`CHUNK` runs, every hop of a chunk at once
(:func:`hopmission.guidance.batch.fly_batch`); the chunks go to a local process pool or a Dask
cluster and come back in order, so a campaign's result is the same for any number of workers.
"""

from __future__ import annotations

import math
import os
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from hopmission.guidance import InfeasibleHop, PlannedLaw, prepare_hop
from hopmission.guidance.batch import LANDED, LEFT_TERRAIN, TIMEOUT, fly_batch

from .bounce import settle
from .errors import MissionError, TerrainExit
from .mission import Dispersions, Mission

__all__ = [
    "CHUNK",
    "Campaign",
    "RunTable",
    "run_seed",
    "run_campaign",
    "replay_run",
    "campaign_summary",
    "DRAWS_PER_HOP",
]

CHUNK = 512
"""Runs per task: flown together hop by hop; fixed, so results do not depend on workers."""
MAX_RUNS = 10_000_000
"""Most runs of one campaign (its per-run table is held in memory)."""
CONNECT_TIMEOUT = 10.0
"""Seconds to reach a Dask scheduler, handshake included (:func:`connect_scheduler`)."""
DRAWS_PER_HOP = 5
"""Normal draws per hop of a run: elevation, heading, speed, restitution, thrust scale."""
CHI2_95_2D = -2.0 * math.log(0.05)
"""χ²(2) quantile of 0.95: the 95 % ellipse of a 2-D normal is ``dᵀΣ⁻¹d = 5.991``."""


def run_seed(seed, index):
    """The seed of run ``index`` of a campaign with seed ``seed`` (an integer < 2**63).

    ``numpy.random.SeedSequence([seed, index])``: independent streams for every run, and a
    plain integer to give ``hopmission plan --seed``.
    """
    a, b = np.random.SeedSequence([int(seed), int(index)]).generate_state(2, dtype=np.uint32)
    return int((int(a) << 31) ^ int(b))


def _draws(seed, n_hops):
    """``(start (2,), per hop (n_hops, 5))`` standard normal draws of one run."""
    rng = np.random.default_rng(int(seed))
    start = rng.standard_normal(2)
    return start, rng.standard_normal((n_hops, DRAWS_PER_HOP))


# ------------------------------------------------------------------------------ the nominal


@dataclass(frozen=True, eq=False)
class _Hop:
    """What a run needs of one nominal hop (picklable: sent to the workers)."""

    index: int
    waypoint: int
    intermediate: bool
    start: np.ndarray
    target: np.ndarray
    aim: np.ndarray
    gamma_f: float
    speed: float
    plan: object  # HopPlan or None (GENEX laws)


@dataclass(frozen=True, eq=False)
class _Kit:
    """Everything a worker needs to fly runs (picklable)."""

    name: str
    g: float
    terrain: object
    robot: object
    guidance: object
    bounce: object
    expect: object
    dispersions: Dispersions
    hops: tuple

    def law(self, h: _Hop):
        if h.plan is not None:
            return PlannedLaw(h.plan, self.guidance.order)
        return prepare_hop(h.start, h.aim, self.robot.launch_angle, h.gamma_f, self.g,
                           speed=h.speed, time_to_go=self.guidance.time_to_go,
                           order=self.guidance.order,
                           max_lateral_accel=self.robot.max_lateral_accel)


def _kit(mission: Mission, nominal):
    hops = tuple(
        _Hop(index=h.index, waypoint=h.waypoint, intermediate=h.intermediate,
             start=np.asarray(h.start, float), target=np.asarray(h.target, float),
             aim=np.asarray(h.aim, float), gamma_f=float(h.choice.gamma_f),
             speed=float(h.launch_speed), plan=h.plan)
        for h in nominal.hops
    )
    return _Kit(name=mission.name, g=float(mission.gravity), terrain=mission.terrain,
                robot=mission.robot, guidance=mission.guidance, bounce=mission.bounce,
                expect=mission.expect, dispersions=mission.dispersions or Dispersions(),
                hops=hops)


# ------------------------------------------------------------------------------ flying runs


class _Mu:
    """Restitution of every patch shifted by ``delta``, clipped to [0, 1] (lazy)."""

    __slots__ = ("base", "delta")

    def __init__(self, base, delta):
        self.base, self.delta = base, float(delta)

    def __getitem__(self, p):
        return min(max(float(self.base[p]) + self.delta, 0.0), 1.0)


class _Surface:
    """The terrain with its restitution shifted (what :func:`settle` reads), else the same."""

    def __init__(self, terrain, delta):
        self._terrain = terrain
        self.restitution = _Mu(terrain.restitution, delta) if delta != 0.0 else \
            terrain.restitution

    def __getattr__(self, name):
        return getattr(self._terrain, name)


#: Per (run, hop) figures of a :class:`RunTable`: name → trailing shape.
_FIELDS = {
    "start": (3,),
    "launch_velocity": (3,),
    "landing": (3,),
    "landing_velocity": (3,),
    "settle": (3,),
    "miss": (),
    "impact_angle_deg": (),
    "impact_angle_error_deg": (),
    "drift": (),
    "final_error": (),
    "bounces": (),
    "control_effort": (),
    "delta_v": (),
    "max_lateral_accel": (),
    "flight_time": (),
    "launch_time": (),
    "settle_time": (),
}


@dataclass(eq=False)
class RunTable:
    """Per-run, per-hop figures of some runs (``nan`` where a run did not get that far).

    Attributes
    ----------
    runs : ndarray of int, shape (R,)
        Run indices.
    seeds : ndarray of int (object), shape (R,)
        Run seeds.
    hops_done : ndarray of int, shape (R,)
        Hops completed (flown, landed and settled).
    failure : list of str
        Why a run stopped early ("" for runs that completed every hop).
    data : dict of ndarray
        :data:`_FIELDS`, each of shape ``(R, H, ...)``.
    records : list or None
        With ``record=True``: each run's hop records (``hopmission.planner.run.HopRecord``).
    """

    runs: np.ndarray
    seeds: np.ndarray
    hops_done: np.ndarray
    failure: list
    data: dict
    records: list | None = None

    @classmethod
    def concat(cls, parts):
        parts = list(parts)
        return cls(
            runs=np.concatenate([p.runs for p in parts]),
            seeds=np.concatenate([p.seeds for p in parts]),
            hops_done=np.concatenate([p.hops_done for p in parts]),
            failure=[f for p in parts for f in p.failure],
            data={k: np.concatenate([p.data[k] for p in parts]) for k in _FIELDS},
        )

    def row(self, i):
        """Run ``i`` of the table as a JSON-able mapping (SI, degrees)."""
        H = int(self.hops_done[i])
        hops = []
        for k in range(H):
            rec = {"index": k}
            for name, shape in _FIELDS.items():
                v = self.data[name][i, k]
                rec[name] = [float(x) for x in v] if shape else (
                    int(v) if name == "bounces" else float(v))
            hops.append(rec)
        return {"run": int(self.runs[i]), "seed": int(self.seeds[i]),
                "completed": H == self.data["miss"].shape[1], "failure": self.failure[i] or None,
                "hops": hops}


def fly_runs(kit: _Kit, runs, seeds, record=False):
    """Fly runs (indices ``runs`` with seeds ``seeds``) of the campaign, hop by hop, batched.

    Returns
    -------
    RunTable
    """
    runs = np.asarray(runs, dtype=np.int64)
    seeds = np.array([int(s) for s in seeds], dtype=object)
    R, H = runs.size, len(kit.hops)
    d = kit.dispersions
    terrain = kit.terrain
    height = terrain.height
    ground = terrain.ground()
    data = {k: np.full((R, H) + s, np.nan) for k, s in _FIELDS.items()}
    Z0 = np.empty((R, 2))
    Z = np.empty((R, H, DRAWS_PER_HOP))
    for j, s in enumerate(seeds.tolist()):
        Z0[j], Z[j] = _draws(s, H)
    hops_done = np.zeros(R, dtype=np.int64)
    failure = [""] * R
    records = [[] for _ in range(R)] if record else None
    alive = np.ones(R, dtype=bool)
    if H == 0:
        return RunTable(runs, seeds, hops_done, failure, data, records)
    # the first start, dispersed horizontally and put back on the terrain
    pos = np.tile(kit.hops[0].start, (R, 1))
    if d.start_position > 0.0:
        pos[:, :2] += d.start_position * Z0
        pos[:, 2] = height(pos[:, 0], pos[:, 1])
        off = ~np.isfinite(pos[:, 2])
        for j in np.flatnonzero(off).tolist():
            failure[j] = (f"hop 0: the dispersed start x={pos[j, 0]:.3f}, y={pos[j, 1]:.3f} "
                          "is off the terrain")
        alive &= ~off
    t_mission = np.zeros(R)
    gi = kit.robot.launch_angle
    a_max = kit.robot.max_lateral_accel
    b = kit.bounce
    for k, h in enumerate(kit.hops):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        law = kit.law(h)
        z = Z[idx, k]
        start = pos[idx]
        psi = np.arctan2(h.aim[1] - start[:, 1], h.aim[0] - start[:, 0])
        psi = psi + d.launch_heading * z[:, 1]
        gam = gi + d.launch_angle * z[:, 0]
        V = np.maximum(h.speed + d.launch_speed * z[:, 2], 0.01 * h.speed)
        c = np.cos(gam)
        v0 = V[:, None] * np.stack([c * np.cos(psi), c * np.sin(psi), np.sin(gam)], axis=1)
        scale = np.maximum(1.0 + d.thrust_scale * z[:, 4], 0.05)
        bf = fly_batch(law, start, v0, kit.g, height, ground=ground, thrust_scale=scale,
                       max_lateral_accel=a_max, thruster_elevation=kit.robot.thruster_elevation,
                       record=record)
        for jj, j in enumerate(idx.tolist()):
            if bf.status[jj] != LANDED:
                why = {TIMEOUT: "did not meet the ground in time",
                       LEFT_TERRAIN: "left the terrain"}.get(
                    int(bf.status[jj]), bf.message(jj))
                failure[j] = f"hop {k}: the flight {why}"
                alive[j] = False
                continue
            rl, vl = bf.landing_position[jj], bf.landing_velocity[jj]
            surface = _Surface(terrain, d.restitution * z[jj, 3])
            try:
                ch = settle(surface, rl, vl, kit.g, b.model, b.stop_speed, b.max_bounces,
                            label=f"hop {k}", heading=float(law.heading))
            except (TerrainExit, ValueError, MissionError) as exc:
                failure[j] = f"hop {k}: {exc}".replace(f"hop {k}: hop {k}: ", f"hop {k}: ")
                alive[j] = False
                continue
            st = ch.settle
            gamma = math.atan2(vl[2], math.hypot(vl[0], vl[1]))
            ft = float(bf.landing_time[jj])
            row = data
            row["start"][j, k] = start[jj]
            row["launch_velocity"][j, k] = v0[jj]
            row["landing"][j, k] = rl
            row["landing_velocity"][j, k] = vl
            row["settle"][j, k] = st
            row["miss"][j, k] = float(np.linalg.norm(rl - h.aim))
            row["impact_angle_deg"][j, k] = math.degrees(gamma)
            row["impact_angle_error_deg"][j, k] = math.degrees(gamma - h.gamma_f)
            row["drift"][j, k] = math.hypot(st[0] - rl[0], st[1] - rl[1])
            row["final_error"][j, k] = math.hypot(st[0] - h.target[0], st[1] - h.target[1])
            row["bounces"][j, k] = ch.bounces
            row["control_effort"][j, k] = bf.control_effort[jj]
            row["delta_v"][j, k] = bf.delta_v[jj]
            row["max_lateral_accel"][j, k] = bf.max_lateral_accel[jj]
            row["flight_time"][j, k] = ft
            row["launch_time"][j, k] = t_mission[j]
            row["settle_time"][j, k] = t_mission[j] + ft + float(ch.times[-1])
            if record:
                records[j].append((h, v0[jj].copy(), t_mission[j], bf.flights[jj], ch))
            t_mission[j] += ft + float(ch.times[-1])
            pos[j] = st
            hops_done[j] = k + 1
    return RunTable(runs, seeds, hops_done, failure, data, records)


def _fly_chunk(kit, runs, seeds):
    return fly_runs(kit, runs, seeds)


_WORKER_KIT = None


def _init_worker(kit, parent=None):
    global _WORKER_KIT
    _WORKER_KIT = kit
    if parent is not None:
        _die_with(parent)


def _die_with(parent):
    """Make this pool worker end with the process ``parent`` that started the pool.

    Ctrl-C and SIGTERM are the parent's to handle (it stops the pool); on Linux the kernel
    kills the worker when the parent dies (``PR_SET_PDEATHSIG``), and a thread watching the
    parent's pid does it elsewhere, or if the parent died before that was set.
    """
    import signal
    import threading
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    ppid = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread does it
            pass

    def gone():
        if os.getppid() != ppid:
            return True
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            return True
        except OSError:
            pass
        return False

    def watch():
        while not gone():
            time.sleep(0.5)
        os._exit(1)

    if gone():
        os._exit(1)
    threading.Thread(target=watch, name="hopmission-parent-watch", daemon=True).start()


def _stop_pool(ex):
    """Stop a process pool now: cancel what waits, kill the workers (a chunk cannot be
    interrupted any other way) and do not wait for them."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.kill()
        except (OSError, ValueError, AttributeError):
            pass
    for p in procs:
        try:
            p.join(2.0)
        except (OSError, ValueError, AssertionError):
            pass


def _fly_chunk_pooled(runs, seeds):
    return fly_runs(_WORKER_KIT, runs, seeds)


# ------------------------------------------------------------------------------ statistics


def _stats(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "mean": None, "std": None, "p50": None, "p95": None, "max": None}
    return {"n": int(x.size), "mean": float(np.mean(x)), "std": float(np.std(x)),
            "p50": float(np.percentile(x, 50)), "p95": float(np.percentile(x, 95)),
            "max": float(np.max(x))}


def ellipse_95(points):
    """The 95 % ellipse of a 2-D normal fitted to ``points`` (N, 2).

    Returns
    -------
    dict
        ``center`` [x, y] (m), ``semi_major``, ``semi_minor`` (m), ``angle_deg`` (of the major
        axis from +x, in (-90, 90]), ``n``; the axes are ``sqrt(5.991 λ)`` for the eigenvalues
        ``λ`` of the sample covariance (``ddof = 1``). ``None`` values for fewer than 2 points.
    """
    P = np.asarray(points, dtype=float)
    P = P[np.all(np.isfinite(P), axis=1)]
    n = int(P.shape[0])
    if n < 2:
        return {"n": n, "center": None if n == 0 else [float(v) for v in P[0]],
                "semi_major": None, "semi_minor": None, "angle_deg": None}
    c = P.mean(axis=0)
    C = np.cov(P.T, ddof=1)
    lam, vec = np.linalg.eigh(C)
    lam = np.maximum(lam, 0.0)
    major = vec[:, 1]
    ang = math.degrees(math.atan2(major[1], major[0]))
    if ang <= -90.0:
        ang += 180.0
    elif ang > 90.0:
        ang -= 180.0
    return {"n": n, "center": [float(c[0]), float(c[1])],
            "semi_major": float(math.sqrt(CHI2_95_2D * lam[1])),
            "semi_minor": float(math.sqrt(CHI2_95_2D * lam[0])), "angle_deg": float(ang)}


#: expect key → RunTable field (absolute value for the angle error); the pytest plugin's.
_EXPECT = (
    ("max_final_error", "final_error"),
    ("max_miss", "miss"),
    ("max_drift", "drift"),
    ("max_impact_angle_error", "impact_angle_error_deg"),
    ("max_control_effort", "control_effort"),
    ("max_bounces", "bounces"),
)


def run_success(kit_or_expect, table: RunTable):
    """Runs that completed every hop and met every ``expect:`` threshold (bool array)."""
    expect = getattr(kit_or_expect, "expect", kit_or_expect)
    H = table.data["miss"].shape[1]
    ok = table.hops_done == H
    if expect is not None:
        for key, name in _EXPECT:
            limit = getattr(expect, key)
            if limit is None:
                continue
            v = table.data[name]
            if name == "impact_angle_error_deg":
                v = np.abs(v)
            ok &= np.all(np.where(np.isnan(v), True, v <= limit), axis=1)
    return ok


@dataclass(eq=False)
class Campaign:
    """A finished campaign.

    Attributes
    ----------
    mission : Mission
    nominal : hopmission.planner.run.MissionResult
        The plan, flown without errors.
    seed : int
        Campaign seed.
    table : RunTable
        Every run, in run order.
    success : ndarray of bool
        Per run: completed and met the mission's ``expect:``.
    """

    mission: Mission
    nominal: object
    seed: int
    table: RunTable
    success: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def runs(self):
        """Number of runs."""
        return int(self.table.runs.size)

    def summary(self, recording=None, rows=False):
        """The campaign's JSON summary (see :func:`campaign_summary`)."""
        return campaign_summary(self, recording=recording, rows=rows)


def campaign_summary(c: Campaign, recording=None, rows=False):
    """``{"mission", "runs", "seed", "hops": [...], "success_rate", ...}`` of a campaign.

    Per hop: how many runs reached and completed it, and the ``miss``, ``drift``,
    ``final_error``, ``impact_angle_error_deg``, ``control_effort`` distributions (n, mean, std,
    p50, p95, max), the 95 % ``landing_ellipse_95`` and ``settle_ellipse_95``; the mission
    level adds the completion and success rates, the last hop's final error, ``mission_stats``
    (miss, drift and final error over every hop of every run; the control effort and the
    mission time of each completed run) and the worst run (with its seed, to replay it).
    Nothing in it depends on the number of workers.
    """
    t = c.table
    d = t.data
    R = t.runs.size
    hops = []
    for k, h in enumerate(c.nominal.hops):
        done = t.hops_done > k
        reached = t.hops_done >= k  # at the start of hop k
        hops.append({
            "index": k,
            "waypoint": int(h.waypoint),
            "intermediate": bool(h.intermediate),
            "target": [float(v) for v in h.target],
            "aim": [float(v) for v in h.aim],
            "impact_angle_cmd_deg": math.degrees(h.choice.gamma_f),
            "reached": int(np.count_nonzero(reached)),
            "completed": int(np.count_nonzero(done)),
            "miss": _stats(d["miss"][:, k]),
            "drift": _stats(d["drift"][:, k]),
            "final_error": _stats(d["final_error"][:, k]),
            "impact_angle_error_deg": _stats(np.abs(d["impact_angle_error_deg"][:, k])),
            "control_effort": _stats(d["control_effort"][:, k]),
            "landing_ellipse_95": ellipse_95(d["landing"][:, k, :2]),
            "settle_ellipse_95": ellipse_95(d["settle"][:, k, :2]),
            "nominal": {"miss": float(h.flight.miss), "drift": float(h.drift),
                        "final_error": float(h.final_error),
                        "settle": [float(v) for v in h.settle]},
        })
    H = len(c.nominal.hops)
    completed = t.hops_done == H
    last = d["final_error"][:, H - 1] if H else np.zeros(0)
    worst = None
    if R and H:
        score = np.where(completed, last, np.inf)
        j = int(np.argmax(score))
        worst = {"run": int(t.runs[j]), "seed": int(t.seeds[j]),
                 "completed": bool(completed[j]),
                 "final_error": None if not completed[j] else float(last[j]),
                 "failure": t.failure[j] or None}
    disp = c.mission.dispersions or Dispersions()
    out = {
        "mission": c.mission.name,
        "runs": int(R),
        "seed": int(c.seed),
        "recording": None if recording is None else str(recording),
        "dispersions": {
            "launch_angle_deg": math.degrees(disp.launch_angle),
            "launch_heading_deg": math.degrees(disp.launch_heading),
            "launch_speed": disp.launch_speed,
            "restitution": disp.restitution,
            "start_position": disp.start_position,
            "thrust_scale": disp.thrust_scale,
        },
        "hops": hops,
        "success_rate": float(np.mean(c.success)) if R else 0.0,
        "completed_rate": float(np.mean(completed)) if R else 0.0,
        "final_error": _stats(last),
        "mission_stats": {
            # over every hop of every run, and per completed run
            "miss": _stats(d["miss"].ravel()),
            "drift": _stats(d["drift"].ravel()),
            "final_error": _stats(d["final_error"].ravel()),
            "control_effort_per_run": _stats(
                np.where(completed, np.nansum(d["control_effort"], axis=1), np.nan)),
            "mission_time": _stats(d["settle_time"][:, H - 1] if H else np.zeros(0)),
        },
        "worst_run": worst,
        "failures": _failure_counts(t.failure),
    }
    if rows:
        out["rows"] = [t.row(i) for i in range(R)]
    return out


def _failure_counts(failures):
    """Failed runs per reason: ``{"hop 3: bounce n leaves the terrain": 12, ...}``.

    The reason is the failure text without its coordinates, other numbers as ``n``.
    """
    out = {}
    for f in failures:
        if f:
            head, _, rest = f.partition(":")
            rest = re.sub(r"\s*(at )?x=[-+\d.e]+, y=[-+\d.e]+", "", rest)
            rest = re.sub(r"(?<![\w.])[-+]?\d+(\.\d+)?(e[-+]?\d+)?(?![\w.])", "n", rest)
            key = f"{head}: {' '.join(rest.split())}"
            out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))


# ------------------------------------------------------------------------------ running


def _nominal(mission):
    from .run import run_mission

    if mission.variants:
        raise MissionError(
            f"{mission.where('variants')}: a campaign flies one mission; this one has "
            f"{len(mission.variants)} variants (run montecarlo on a mission without variants)")
    if mission.robot.launch_dispersion is not None:
        raise MissionError(
            f"{mission.where('robot.launch_dispersion')}: a campaign draws its errors from "
            "dispersions:; remove robot.launch_dispersion (or move it to dispersions:)")
    return run_mission(mission, seed=0)


def run_campaign(mission: Mission, runs, seed=None, workers=None, scheduler=None,
                 progress=None, nominal=None) -> Campaign:
    """Fly ``runs`` dispersed runs of a mission.

    Parameters
    ----------
    mission : Mission
        The mission; its ``dispersions`` (all zero when absent) are the errors.
    runs : int
        Number of runs, >= 1.
    seed : int, optional
        Campaign seed; default the mission's ``seed``, else 0.
    workers : int, optional
        Local worker processes (default: all cores); 1 flies in this process.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:port``), or a
        ``distributed.Client``; the chunks then run on that cluster (extra
        ``hopmission[cluster]``).
    progress : callable, optional
        ``progress(done_runs, total_runs)`` after every chunk.
    nominal : hopmission.planner.run.MissionResult, optional
        The nominal run, when already flown.

    Returns
    -------
    Campaign

    Raises
    ------
    MissionError
        Bad ``runs``/``workers``, a mission with variants or ``robot.launch_dispersion``, Dask
        missing or its scheduler unreachable.
    InfeasibleHop
        The nominal mission cannot be flown.
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise MissionError(f"--runs: must be an integer >= 1, got {runs!r}")
    if runs > MAX_RUNS:
        raise MissionError(f"--runs: at most {MAX_RUNS} runs, got {runs}")
    if seed is None:
        seed = mission.seed if mission.seed is not None else 0
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise MissionError(f"--seed: must be an integer >= 0, got {seed!r}")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise MissionError(f"--workers: must be an integer >= 1, got {workers!r}")
    if isinstance(scheduler, str):  # reach the cluster before flying anything
        client = connect_scheduler(scheduler)
        try:
            return run_campaign(mission, runs, seed, workers, client, progress, nominal)
        finally:
            client.close(timeout=CONNECT_TIMEOUT)
    if nominal is None:
        nominal = _nominal(mission)
    kit = _kit(mission, nominal)
    idx = np.arange(int(runs))
    seeds = [run_seed(seed, i) for i in idx.tolist()]
    chunks = [(idx[a:a + CHUNK], seeds[a:a + CHUNK]) for a in range(0, int(runs), CHUNK)]
    parts = [None] * len(chunks)
    done = 0

    def finished(i, part):
        nonlocal done
        parts[i] = part
        done += part.runs.size
        if progress is not None:
            progress(done, int(runs))

    if scheduler is not None:
        _run_dask(scheduler, kit, chunks, finished)
    elif workers == 1 or len(chunks) == 1:
        for i, (r, s) in enumerate(chunks):
            finished(i, fly_runs(kit, r, s))
    else:
        from concurrent.futures import as_completed

        ex = ProcessPoolExecutor(max_workers=min(workers, len(chunks)), initializer=_init_worker,
                                 initargs=(kit, os.getpid()))
        try:
            futs = {ex.submit(_fly_chunk_pooled, r, s): i for i, (r, s) in enumerate(chunks)}
            for f in as_completed(futs):
                finished(futs[f], f.result())
        except BaseException:  # Ctrl-C, SIGTERM, a failed chunk: stop at once
            _stop_pool(ex)
            raise
        ex.shutdown()
    table = RunTable.concat(parts)
    return Campaign(mission=mission, nominal=nominal, seed=int(seed), table=table,
                    success=run_success(kit, table))


def _run_dask(scheduler, kit, chunks, finished):
    try:
        from distributed import as_completed
    except ImportError:
        raise MissionError("--scheduler: Dask is not installed; install the cluster extra: "
                           "pip install 'hopmission[cluster]'") from None
    own = not hasattr(scheduler, "submit")
    client = connect_scheduler(scheduler) if own else scheduler
    try:
        kf = client.scatter(kit, broadcast=True)
        futs = [client.submit(_fly_chunk, kf, r, s, pure=False) for r, s in chunks]
        pos = {f.key: i for i, f in enumerate(futs)}
        for f in as_completed(futs):
            finished(pos[f.key], f.result())
    finally:
        if own:
            client.close()


def connect_scheduler(address, timeout=None):
    """A ``distributed.Client`` of the Dask scheduler at ``address``, within ``timeout`` s.

    Parameters
    ----------
    address : str
        ``tcp://host:port`` (or ``tls://``, ...).
    timeout : float, optional
        Seconds for the whole connection, handshake included (:data:`CONNECT_TIMEOUT`): a
        server that accepts the connection but never answers is given up too.

    Raises
    ------
    MissionError
        ``--scheduler: ...``: Dask missing, the scheduler refused, silent, or not a Dask
        scheduler.
    """
    import threading

    try:
        from distributed import Client
    except ImportError:
        raise MissionError("--scheduler: Dask is not installed; install the cluster extra: "
                           "pip install 'hopmission[cluster]'") from None
    timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
    box = {}

    def go():
        try:
            box["client"] = Client(address, timeout=f"{timeout:g}s")
        except BaseException as exc:  # noqa: BLE001 - handed to the calling thread
            box["exc"] = exc

    th = threading.Thread(target=go, name="hopmission-dask-connect", daemon=True)
    th.start()
    th.join(timeout + 2.0)
    if th.is_alive():
        raise MissionError(f"--scheduler: no answer from the Dask scheduler at {address} "
                           f"within {timeout:g} s")
    if "exc" in box:
        exc = box["exc"]
        why = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise MissionError(f"--scheduler: cannot reach the Dask scheduler at {address}: "
                           f"{why}") from None
    return box["client"]


def replay_run(mission: Mission, seed, nominal=None):
    """Fly one run of a campaign alone, with full histories: what ``plan --seed`` shows.

    Parameters
    ----------
    mission : Mission
    seed : int
        The run's seed (:func:`run_seed`, as a campaign reports it).
    nominal : hopmission.planner.run.MissionResult, optional

    Returns
    -------
    hopmission.planner.run.MissionResult
        The run's hops (the nominal choices and plans, the dispersed flights and chains).

    Raises
    ------
    InfeasibleHop
        The nominal mission cannot be flown, or the run fails (a flight that does not land,
        a chain that leaves the terrain), naming the hop.
    """
    from .run import HopRecord, MissionResult, VariantRun, _events

    if nominal is None:
        nominal = _nominal(mission)
    kit = _kit(mission, nominal)
    table = fly_runs(kit, [0], [seed], record=True)
    if table.failure[0]:
        raise InfeasibleHop(f"run with seed {seed}: {table.failure[0]}")
    hops, events = [], []
    for (_, v0, t_launch, f, ch), nh in zip(table.records[0], nominal.hops, strict=True):
        rec = HopRecord(
            index=nh.index, variant=None, waypoint=nh.waypoint, intermediate=nh.intermediate,
            start=table.data["start"][0, nh.index].copy(), target=nh.target.copy(),
            launch_angle=nh.launch_angle, launch_speed=nh.launch_speed, launch_velocity=v0,
            launch_time=float(t_launch), choice=nh.choice, flight=f, bounces=ch, plan=nh.plan)
        hops.append(rec)
        events.extend(_events(rec))
    run = VariantRun(label=None, mission=mission, hops=tuple(hops), events=tuple(events))
    return MissionResult(mission=mission, runs=(run,), seed=int(seed),
                         meta={"replay": True})
