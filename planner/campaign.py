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
  hop's bounce chain, clipped to [0, 1]), ``terrain_height`` (m, the elevation map's own
  error: the true ground around hop ``k``'s landing is the map raised by ``ε_k``; over the
  first half of the hop, from its start toward its aim, the raise goes linearly from the
  previous hop's ``ε_{k-1}`` (0 for the first hop) to ``ε_k``, so the ground under the start is
  the one the robot settled on; the bounce chain runs on the map raised by the landing point's
  raise).

Every run ``i`` of a campaign with seed ``S`` has its own seed :func:`run_seed` ``(S, i)``,
and its draws come from ``numpy.random.default_rng(run seed)`` in a fixed layout (2 normals
for the start, 5 per planned hop, then 1 per planned hop for the terrain height, whichever
deviations are zero), so
``hopmission plan MISSION.yaml --seed <run seed>`` replays that run alone, and the draws of a
run do not depend on how many runs, workers or chunks there are.

A mission with ``navigation:`` is planned on the truth the same way, and every run then flies
on its estimated state (:func:`hopmission.guidance.navigation.fly_navigated_runs`): its sensor
errors (power-on biases, attitude error, noise, fixes) are drawn from the navigation settings
from a stream of its own, :func:`nav_rng` of the run seed, beside the dispersion draws (whose
layout is unchanged); each hop launches toward the aim as seen from the *estimated* start, and
the robot's knowledge is carried from hop to hop. Each run's table gains
:data:`NAV_FIGURES` per hop (the navigation error at landing, the landing miss due to
navigation against the same launch flown on the true state, the NEES at launch, apex and
landing), and the summary their statistics.

The result types (:class:`Campaign`, :class:`RunTable`) and the statistics
(:func:`campaign_summary`) live in :mod:`hopmission.planner.results` and are importable from here.

Runs are flown in chunks of at most :data:`CHUNK` runs (a tenth of the campaign when that is
smaller, so that progress is reported every 10 %), every hop of a chunk at once
(:func:`hopmission.guidance.batch.fly_batch`); the chunks go to a local process pool or a Dask
cluster and come back in order. A run's arithmetic does not depend on the other runs of its
chunk, so a campaign's result is the same for any number of workers and any chunking.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from hopmission.guidance import InfeasibleHop, prepare_hop
from hopmission.guidance.batch import LANDED, LEFT_TERRAIN, TIMEOUT, fly_batch
from hopmission.guidance.navigation.flight import (
    NavKnowledge,
    fly_navigated_runs,
    initial_knowledge_batch,
    settle_knowledge_batch,
)

from .bounce import settle, settle_many
from .errors import MissionError, TerrainExit
from .mission import Dispersions, Mission
from .results import (
    CHI2_95_2D,
    Campaign,
    HopRecord,
    MissionResult,
    RunTable,
    VariantRun,
    campaign_summary,
    ellipse_95,
    hop_events,
    hop_figures,
    run_success,
)
from .robust import map_raise
from .run import run_mission
from .workers import die_with, stop_pool

__all__ = [
    "CHUNK",
    "Campaign",
    "RunTable",
    "run_seed",
    "run_campaign",
    "replay_run",
    "campaign_summary",
    "DRAWS_PER_HOP",
    # result types and statistics, defined in hopmission.planner.results
    "CHI2_95_2D",
    "ellipse_95",
    "run_success",
]

CHUNK = 512
"""Most runs per task, flown together hop by hop (a run's figures do not depend on the others)."""
MAX_RUNS = 10_000_000
"""Most runs of one campaign (its per-run table is held in memory)."""
CONNECT_TIMEOUT = 10.0
"""Seconds to reach a Dask scheduler, handshake included (:func:`connect_scheduler`)."""
DRAWS_PER_HOP = 5
"""Normal draws per hop of a run: elevation, heading, speed, restitution, thrust scale."""


def run_seed(seed, index):
    """The seed of run ``index`` of a campaign with seed ``seed`` (an integer < 2**63).

    ``numpy.random.SeedSequence([seed, index])``: independent streams for every run, and a
    plain integer to give ``hopmission plan --seed``.
    """
    a, b = np.random.SeedSequence([int(seed), int(index)]).generate_state(2, dtype=np.uint32)
    return int((int(a) << 31) ^ int(b))


NAV_STREAM = 0x6E6176
"""Second key of a run's navigation stream (:func:`nav_rng`)."""
NAV_FIGURES = ("nav_error_at_landing", "nav_miss", "nees_launch", "nees_apex", "nees_landing")
"""Per-hop figures of a navigated campaign run, beside :data:`HOP_FIGURES`."""


def nav_rng(seed):
    """The generator of run ``seed``'s sensor errors and noise (a mission with navigation).

    ``numpy.random.SeedSequence([seed, NAV_STREAM])``: a stream of its own beside the
    dispersion draws (:func:`_draws`), whose layout it leaves as it is. In order: the power-on
    errors and the first start's position (12 normals), then per hop the launch velocity's
    measurement (3), the flight's noise in blocks of samples and the fixes at rest.
    """
    return np.random.default_rng(np.random.SeedSequence([int(seed), NAV_STREAM]))


def nav_figures(nb, i):
    """The navigation figures (:data:`NAV_FIGURES`) of run ``i`` of a navigated batch."""
    return {"nav_error_at_landing": float(nb.nav_error_at_landing[i]),
            "nav_miss": float(nb.nav_miss[i]), "nees_launch": float(nb.nees[i, 0]),
            "nees_apex": float(nb.nees[i, 1]), "nees_landing": float(nb.nees[i, 2])}


def _draws(seed, n_hops):
    """``(start (2,), per hop (n_hops, 5), terrain height per hop (n_hops,))`` standard normal
    draws of one run."""
    rng = np.random.default_rng(int(seed))
    start = rng.standard_normal(2)
    per_hop = rng.standard_normal((n_hops, DRAWS_PER_HOP))
    return start, per_hop, rng.standard_normal(n_hops)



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
    navigation: object = None  # NavSettings or None

    def law(self, h: _Hop):
        return prepare_hop(h.start, h.aim, self.robot.launch_angle, h.gamma_f, self.g,
                           speed=h.speed, time_to_go=self.guidance.time_to_go,
                           order=self.guidance.order,
                           max_lateral_accel=self.robot.max_lateral_accel, plan=h.plan)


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
                hops=hops, navigation=mission.navigation)


# ------------------------------------------------------------------------------ flying runs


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
    table = RunTable.empty(runs, seeds, H, record=record,
                           extra=() if kit.navigation is None else NAV_FIGURES)
    failure, records = table.failure, table.records
    Z0 = np.empty((R, 2))
    Z = np.empty((R, H, DRAWS_PER_HOP))
    ZT = np.empty((R, H))
    for j, s in enumerate(seeds.tolist()):
        Z0[j], Z[j], ZT[j] = _draws(s, H)
    eps = np.zeros(R)  # the map's error under each run's start (m)
    alive = np.ones(R, dtype=bool)
    if H == 0:
        return table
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
    nav = kit.navigation
    if nav is not None:  # power-on errors and the first start's knowledge, per run
        gens = [nav_rng(s) for s in seeds.tolist()]
        know = list(initial_knowledge_batch(pos, nav, gens))
    for k, h in enumerate(kit.hops):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        law = kit.law(h)
        z = Z[idx, k]
        start = pos[idx]
        believed = start if nav is None else know[0][idx, 0:3]  # launched toward the aim
        psi = np.arctan2(h.aim[1] - believed[:, 1], h.aim[0] - believed[:, 0])
        psi = psi + d.launch_heading * z[:, 1]
        gam = gi + d.launch_angle * z[:, 0]
        V = np.maximum(h.speed + d.launch_speed * z[:, 2], 0.01 * h.speed)
        c = np.cos(gam)
        v0 = V[:, None] * np.stack([c * np.cos(psi), c * np.sin(psi), np.sin(gam)], axis=1)
        scale = np.maximum(1.0 + d.thrust_scale * z[:, 4], 0.05)
        lift = None
        if d.terrain_height > 0.0:
            lift = map_raise(start, h.aim, eps[idx], d.terrain_height * ZT[idx, k])
        if nav is None:
            bf = fly_batch(law, start, v0, kit.g, height, ground=ground, ground_offset=lift,
                           thrust_scale=scale, max_lateral_accel=a_max,
                           thruster_elevation=kit.robot.thruster_elevation, record=record)
        else:  # flown on the estimate, from the true start; the reference on the truth
            bf = fly_navigated_runs(
                law, start, v0, kit.g, ground, nav, [gens[j] for j in idx.tolist()],
                knowledge=tuple(a[idx] for a in know), height=height, ground_offset=lift,
                thrust_scale=scale, max_lateral_accel=a_max,
                thruster_elevation=kit.robot.thruster_elevation, reference=True, record=record)
            settled = np.zeros(idx.size, dtype=bool)
            rest = np.zeros((idx.size, 3))
        chains = None
        if not record:  # every landed run's chain at once (the same settle points as settle())
            chains = _settle_landed(terrain, bf, lift, kit.g, b, k, float(law.heading),
                                    d.restitution * z[:, 3])
        for jj, j in enumerate(idx.tolist()):
            if bf.status[jj] != LANDED:
                why = {TIMEOUT: "did not meet the ground in time",
                       LEFT_TERRAIN: "left the terrain"}.get(
                    int(bf.status[jj]), bf.message(jj))
                failure[j] = f"hop {k}: the flight {why}"
                alive[j] = False
                continue
            rl, vl = bf.landing_position[jj], bf.landing_velocity[jj]
            if chains is not None:
                ch, raise_ = chains[jj]
                if isinstance(ch, str):
                    failure[j] = ch
                    alive[j] = False
                    continue
            else:
                raise_ = 0.0 if lift is None else float(
                    lift(np.array([jj]), rl[:1], rl[1:2])[0])
                try:
                    ch = settle(terrain, rl - (0.0, 0.0, raise_), vl, kit.g, b,
                                label=f"hop {k}", heading=float(law.heading),
                                restitution_shift=float(d.restitution * z[jj, 3])
                                ).raised(raise_)
                except (TerrainExit, ValueError, MissionError) as exc:
                    failure[j] = _chain_failure(k, exc)
                    alive[j] = False
                    continue
            fig = hop_figures(start=start[jj], launch_velocity=v0[jj], aim=h.aim, target=h.target,
                              gamma_f=h.gamma_f, launch_time=t_mission[j], landing=rl,
                              landing_velocity=vl, flight_time=bf.landing_time[jj],
                              control_effort=bf.control_effort[jj], delta_v=bf.delta_v[jj],
                              max_lateral_accel=bf.max_lateral_accel[jj], chain=ch)
            if nav is not None:
                fig.update(nav_figures(bf, jj))
                settled[jj], rest[jj] = True, ch.settle
            table.put(j, k, fig)
            if record:
                records[j].append((h, v0[jj].copy(), t_mission[j], bf.flights[jj], ch))
            t_mission[j] += fig["flight_time"] + float(ch.duration)
            pos[j] = ch.settle
            eps[j] = raise_
        if nav is not None:  # the knowledge at rest of the runs that settled
            ok = np.flatnonzero(settled)
            rows = idx[ok]
            Xs, Ps = settle_knowledge_batch(bf.estimate[ok], bf.covariance[ok],
                                            bf.landing_position[ok], rest[ok], nav,
                                            [gens[j] for j in rows.tolist()])
            know[0][rows], know[1][rows], know[2][rows] = Xs, Ps, bf.errors[ok]
            if record:  # each record ends with the knowledge at rest
                for n, (jj, j) in enumerate(zip(ok.tolist(), rows.tolist(), strict=True)):
                    records[j][-1] += (NavKnowledge(Xs[n], Ps[n], bf.errors[jj].copy()),)
    return table


@dataclass(frozen=True)
class _Rest:
    """One run's settle chain as the campaign keeps it: where and when it came to rest."""

    settle: np.ndarray
    bounces: int
    duration: float


def _chain_failure(k, exc):
    """The run's failure line for a settle chain that failed on hop ``k``."""
    return f"hop {k}: {exc}".replace(f"hop {k}: hop {k}: ", f"hop {k}: ")


def _settle_landed(terrain, bf, lift, g, bounce, k, heading, shift):
    """The settle chains of the landed runs of ``bf`` at once (:func:`settle_many`): per run,
    ``(_Rest, raise)`` or ``(failure line, raise)``; ``None`` for the runs that did not land.
    ``lift`` raises the ground under each run (the map error), as :func:`settle` on the
    lowered landing, raised back."""
    n = bf.status.size
    out = [None] * n
    rows = np.flatnonzero(bf.status == LANDED)
    if rows.size == 0:
        return out
    rl, vl = bf.landing_position[rows], bf.landing_velocity[rows]
    raise_ = np.zeros(rows.size) if lift is None else np.asarray(
        lift(rows, rl[:, 0], rl[:, 1]), dtype=float)
    low = rl - np.stack([np.zeros(rows.size), np.zeros(rows.size), raise_], axis=1)
    sb = settle_many(terrain, low, vl, g, bounce, label=f"hop {k}", heading=heading,
                     restitution_shift=shift[rows])
    ok = sb.ok
    for m, jj in enumerate(rows.tolist()):
        dz = float(raise_[m])
        if not ok[m]:
            out[jj] = (_chain_failure(k, sb.reason[m]), dz)
            continue
        st = sb.settle[m] + (0.0, 0.0, dz) if dz != 0.0 else sb.settle[m]
        out[jj] = (_Rest(st, int(sb.bounces[m]), float(sb.duration[m])), dz)
    return out


def _fly_chunk(kit, runs, seeds):
    return fly_runs(kit, runs, seeds)


_WORKER_KIT = None


def _init_worker(kit, parent=None):
    global _WORKER_KIT
    _WORKER_KIT = kit
    if parent is not None:
        die_with(parent)


def _fly_chunk_pooled(runs, seeds):
    return fly_runs(_WORKER_KIT, runs, seeds)


# ------------------------------------------------------------------------------ running


def _nominal(mission):
    if mission.variants:
        raise MissionError(
            f"{mission.where('variants')}: a campaign flies one mission; this one has "
            f"{len(mission.variants)} variants (run montecarlo on a mission without variants)")
    if mission.robot.launch_dispersion is not None:
        raise MissionError(
            f"{mission.where('robot.launch_dispersion')}: a campaign draws its errors from "
            "dispersions:; remove robot.launch_dispersion (or move it to dispersions:)")
    if mission.navigation is not None:  # the plan is made without errors, on the truth
        # (robust mode still weighs the navigation errors the runs will fly with)
        return run_mission(dataclasses.replace(mission, navigation=None), seed=0,
                           plan_navigation=mission.navigation)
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
            return run_campaign(mission, runs, seed=seed, workers=workers, scheduler=client,
                                progress=progress, nominal=nominal)
        finally:
            client.close(timeout=CONNECT_TIMEOUT)
    if nominal is None:
        nominal = _nominal(mission)
    kit = _kit(mission, nominal)
    idx = np.arange(int(runs))
    seeds = [run_seed(seed, i) for i in idx.tolist()]
    # about a tenth of the campaign per chunk (for the progress report), at most CHUNK runs
    size = min(CHUNK, max(16, -(-int(runs) // 10)))
    chunks = [(idx[a:a + size], seeds[a:a + size]) for a in range(0, int(runs), size)]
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
            stop_pool(ex)
            raise
        ex.shutdown()
    table = RunTable.concat(parts)
    return Campaign(mission=mission, nominal=nominal, seed=int(seed), table=table,
                    success=run_success(kit, table))


def _run_dask(scheduler, kit, chunks, finished):
    try:
        from distributed import as_completed
    except ImportError:
        raise MissionError("--scheduler: Dask is not installed (the extra hopmission[cluster]): "
                           "pip install 'dask[distributed]'") from None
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
        raise MissionError("--scheduler: Dask is not installed (the extra hopmission[cluster]): "
                           "pip install 'dask[distributed]'") from None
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
    if nominal is None:
        nominal = _nominal(mission)
    kit = _kit(mission, nominal)
    table = fly_runs(kit, [0], [seed], record=True)
    if table.failure[0]:
        raise InfeasibleHop(f"run with seed {seed}: {table.failure[0]}")
    hops, events = [], []
    for (_, v0, t_launch, f, ch, *rest), nh in zip(table.records[0], nominal.hops, strict=True):
        nav = f if rest else None  # a navigated hop: its NavFlight and the knowledge at rest
        rec = HopRecord(
            index=nh.index, variant=None, waypoint=nh.waypoint, intermediate=nh.intermediate,
            kind=nh.kind, waypoint_label=nh.waypoint_label,
            start=table.data["start"][0, nh.index].copy(), target=nh.target.copy(),
            launch_angle=nh.launch_angle, launch_speed=nh.launch_speed, launch_velocity=v0,
            launch_time=float(t_launch), choice=nh.choice, flight=f if nav is None else nav.flight,
            bounces=ch, plan=nh.plan, navigation=nav, knowledge=rest[0] if rest else None)
        hops.append(rec)
        events.extend(hop_events(rec))
    run = VariantRun(label=None, mission=mission, hops=tuple(hops), events=tuple(events))
    return MissionResult(mission=mission, runs=(run,), seed=int(seed),
                         meta={"replay": True})
