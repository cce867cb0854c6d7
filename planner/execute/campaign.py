"""Dispersion campaigns: Monte Carlo runs of a mission under launch and surface uncertainty.

The mission is planned once, without errors (:func:`hopmission.planner.execute.run.run_mission`):
for every hop its impact angle, aim, launch speed and pre-launch plan. Each *run* then flies that
plan with its own errors, the way the robot would meet them: hop ``k`` launches from wherever hop
``k - 1`` actually settled, toward the planned aim, and the in-flight guidance (the planned law with
its GENEX feedback, :class:`hopmission.guidance.PlannedLaw`) absorbs what it can. So the campaign
judges the plan -- the landing and settle regions it leads to under random errors -- as the hopping
literature does.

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
(:func:`campaign_summary`) live in :mod:`hopmission.planner.execute.results` and are importable
from here.

Runs are flown in chunks (:func:`chunk_size`: a tenth of the campaign, so that progress is
reported every 10 %, within :data:`CHUNK_MIN` and :data:`CHUNK` runs), every hop of a chunk at
once (:func:`hopmission.guidance.batch.fly_batch`); the chunks go to a local process pool or a Dask
cluster and come back in order. A run's arithmetic does not depend on the other runs of its
chunk, so a campaign's result is the same for any number of workers and any chunking.
"""

from __future__ import annotations

import dataclasses
import gc
import os
from dataclasses import dataclass

import numpy as np

from hopmission.guidance import InfeasibleHop
from hopmission.guidance.batch import LANDED, LEFT_TERRAIN, TIMEOUT
from hopmission.guidance.navigation.flight import (
    NavKnowledge,
    initial_knowledge_batch,
    settle_knowledge_batch,
)

from ..decide.policy import ReAim, cell_centre, correction_cell, correction_choice, redecide
from ..decide.robust import map_raise
from ..decide.workers import die_with, process_pool, stop_pool
from ..errors import MissionError, TerrainExit
from ..mission import Dispersions, Mission
from ..reach import tolerance
from ..timeouts import Stalled, call_with_timeout
from ..world.bounce import rest_point
from ..world.hops import (
    TILT_STREAM,
    BounceShifts,
    HopToFly,
    LaunchErrors,
    Launches,
    Vehicle,
    World,
    fly_rows,
    launch_velocities,
    settle_landed,
    touchdown_tilts,
)
from .results import (
    CHI2_95_2D,
    Campaign,
    HopGoal,
    HopRecord,
    Launch,
    MissionResult,
    RunTable,
    Touchdown,
    VariantRun,
    campaign_summary,
    ellipse_95,
    hop_events,
    hop_figures,
    run_success,
)
from .run import run_mission

__all__ = [
    "CHUNK",
    "CHUNK_MIN",
    "chunk_size",
    "Campaign",
    "RunTable",
    "run_seed",
    "run_campaign",
    "replay_run",
    "campaign_summary",
    "DRAWS_PER_HOP",
    # result types and statistics, defined in hopmission.planner.execute.results
    "CHI2_95_2D",
    "ellipse_95",
    "run_success",
]

CHUNK = 1024
"""Most runs per task, flown together hop by hop (a run's figures do not depend on the others)."""
CHUNK_MIN = 256
"""Fewest runs per task of a campaign that has more: every step of a hop's flight costs a pass of
numpy calls whatever the number of runs, which dominates below a few hundred runs (a campaign
of 200 runs flies several times faster in one chunk than in tenths: bench/RESULTS.md, "Chunks
of a campaign")."""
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


FRICTION_STREAM = 0x667263
"""Second key of a run's friction stream: ``SeedSequence([seed, FRICTION_STREAM])``."""
EXTRA_DRAWS = 3
"""Draws per hop beside :data:`DRAWS_PER_HOP`, each from a stream of its own: the friction,
and the two tilts at touchdown."""


def _draws(seed, n_hops):
    """``(start (2,), per hop (n_hops, 8), terrain height per hop (n_hops,))`` standard normal
    draws of one run: per hop the :data:`DRAWS_PER_HOP` launch and bounce draws, then the
    friction draw and the two tilt draws (each from its own stream, so that the others are as
    without them)."""
    rng = np.random.default_rng(int(seed))
    start = rng.standard_normal(2)
    per_hop = rng.standard_normal((n_hops, DRAWS_PER_HOP))
    zt = rng.standard_normal(n_hops)
    zf = np.random.default_rng(np.random.SeedSequence([int(seed), FRICTION_STREAM]))
    za = np.random.default_rng(np.random.SeedSequence([int(seed), TILT_STREAM]))
    return start, np.column_stack([per_hop, zf.standard_normal(n_hops),
                                   za.standard_normal((n_hops, 2))]), zt


def _tilts(kit, heading, z, nb):
    """Each row's tilt of its attitude at touchdown (rad, world axes; None without one): the
    dispersed turn about the hop's along- and cross-track axes (draws ``z[:, 6:8]``) plus,
    flown on the estimate, the attitude knowledge error at contact of the navigated batch
    ``nb`` (the robot meets the ground face-first as it believes). The ``mujoco`` model only.
    The draws come from :data:`~hopmission.planner.world.hops.TILT_STREAM`
    (:func:`_draws`)."""
    if kit.bounce.model != "mujoco":
        return None
    sigma = kit.dispersions.touchdown_tilt
    if sigma == 0.0 and kit.navigation is None:
        return None
    tilt = touchdown_tilts(sigma, heading, z[:, 6:8])
    if kit.navigation is not None:
        tilt = tilt + nb.errors[:, 3:6]
    return tilt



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
    kind: str = "waypoint"
    predicted: np.ndarray | None = None  # the nominal choice's predicted settle point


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
    replan: bool = False  # re-decide every hop from the believed rest (policy.redecide)
    compensate: bool = False  # aim: compensate
    tolerance: float | None = None  # m, a waypoint reached within it
    max_corrections: int = 0
    mission: object = None  # the mission on the truth, for the corrections' choices
    cells: dict = dataclasses.field(default_factory=dict)  # correction choices per cell

    @property
    def world(self):
        return World(self.terrain, self.g, self.bounce)

    @property
    def vehicle(self):
        return Vehicle.of(self.robot, self.navigation)

    def law(self, h: _Hop):
        return HopToFly(h.start, h.aim, h.gamma_f, h.speed, h.plan).law(
            self.vehicle, self.guidance, self.g)


def _kit(mission: Mission, nominal):
    hops = tuple(
        _Hop(index=h.index, waypoint=h.waypoint, intermediate=h.intermediate,
             start=np.asarray(h.start, float), target=np.asarray(h.target, float),
             aim=np.asarray(h.aim, float), gamma_f=float(h.choice.gamma_f),
             speed=float(h.launch_speed), plan=h.plan, kind=h.kind,
             predicted=np.asarray(h.choice.predicted.settle, float))
        for h in nominal.hops
    )
    p = mission.planner
    return _Kit(name=mission.name, g=float(mission.gravity), terrain=mission.terrain,
                robot=mission.robot, guidance=mission.guidance, bounce=mission.bounce_settings,
                expect=mission.expect, dispersions=mission.dispersions or Dispersions(),
                hops=hops, navigation=mission.navigation, replan=bool(p.replan),
                compensate=p.aim == "compensate", tolerance=tolerance(mission),
                max_corrections=int(p.max_corrections),
                mission=dataclasses.replace(mission, navigation=None, variants=()))


CORRECTION_OFFSET = 0.5
"""A correction is re-aimed from a run's own start within this fraction of the hop's length of
its cell's centre (a cell spans about a quarter of the distance to the waypoint)."""
CORRECTION_STREAM = 0x636F72
"""Second key of a run's stream of correction draws (:func:`correction_rng`)."""
CORRECTION_FIGURES = ("corrections", "end_error", "correction_delta_v", "correction_effort",
                      "correction_time")
"""Per-hop figures of a campaign run beside :data:`HOP_FIGURES`: after a hop onto a waypoint,
the corrections flown toward it, the final distance to it after them (m; the hop's own final
error without corrections) and the corrections' Δv (m/s), effort (m²/s³) and time (s)."""


def correction_rng(seed):
    """The generator of run ``seed``'s correction draws: ``SeedSequence([seed,
    CORRECTION_STREAM])``, :data:`DRAWS_PER_HOP` normals per correction, in the order the
    corrections are flown (the dispersion draws' layout is unchanged). A correction lands on
    the ground the run rests on: the map's error there is the one of its last landing."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), CORRECTION_STREAM]))


# ------------------------------------------------------------------------------ flying runs


@dataclass(eq=False)
class _Group:
    """What :func:`_fly_group` gives back for the rows it flew."""

    failure: dict  # row -> failure line
    figures: dict  # row -> hop_figures (+ navigation figures)
    rest: dict  # row -> (chain, raise)
    flights: dict  # row -> Flight (record)
    velocities: dict  # row -> launch velocity
    nav: object = None  # (ok rows, Xs, Ps, errors) of the knowledge at rest


def _fly_group(kit, law, rows, pos, know, gens, z, landing_raise, eps, t_mission, *, aim,
               target, gamma_f, speed, label, moves=None, record=False):
    """Launch, fly and settle one hop for the runs ``rows`` (all with ``law``, each moved by
    ``moves``): the dispersions ``z`` (rows, 6), the map error ``landing_raise`` (rows,) (m)
    around each landing and ``eps`` under each start. ``aim`` (rows, 3) is each run's aim."""
    d = kit.dispersions
    nav = kit.navigation
    out = _Group({}, {}, {}, {}, {})
    start = pos[rows]
    believed = start if nav is None else know[0][rows, 0:3]  # launched toward the aim
    errors = LaunchErrors.drawn(d, z[:, 0], z[:, 1], z[:, 2], z[:, 4])
    v0 = launch_velocities(believed, aim, kit.robot.launch_angle, speed, errors)
    lift = None
    if d.terrain_height > 0.0:
        lift = map_raise(start, aim, eps[rows], landing_raise)
    launches = Launches(start, v0, thrust=errors.thrust, lift=lift, moves=moves,
                        knowledge=None if nav is None else tuple(a[rows] for a in know),
                        rngs=None if nav is None else [gens[j] for j in rows.tolist()])
    bf = fly_rows(law, launches, kit.world, kit.vehicle, record=record, reference=True)
    heading = float(law.heading) if moves is None else float(law.heading) + moves.rotation
    # every landed run's chain at once (recorded: each traced, with its arcs)
    chains = _settle_landed(kit.world, bf, lift, label, heading, BounceShifts(
        d.restitution * z[:, 3], d.friction * z[:, 5], _tilts(kit, heading, z, bf)))
    settled = []
    for jj, j in enumerate(rows.tolist()):
        if bf.status[jj] != LANDED:
            why = {TIMEOUT: "did not meet the ground in time",
                   LEFT_TERRAIN: "left the terrain"}.get(int(bf.status[jj]), bf.message(jj))
            out.failure[j] = f"{label}: the flight {why}"
            continue
        ch, raise_ = chains[jj]
        if isinstance(ch, str):
            out.failure[j] = ch
            continue
        fig = hop_figures(Launch(start[jj], v0[jj], t_mission[j]),
                          HopGoal(aim[jj], target, gamma_f), Touchdown.of_row(bf, jj), ch)
        if nav is not None:
            fig.update(nav_figures(bf, jj))
            settled.append(jj)
        out.figures[j], out.rest[j] = fig, (ch, raise_)
        out.velocities[j] = v0[jj].copy()
        if record:
            out.flights[j] = bf.flights[jj]
    if nav is not None and settled:  # the knowledge at rest of the runs that settled
        ok = np.array(settled)
        sel = rows[ok]
        rest = np.array([out.rest[j][0].settle for j in sel.tolist()])
        Xs, Ps = settle_knowledge_batch(bf.estimate[ok], bf.covariance[ok],
                                        bf.landing_position[ok], rest, nav,
                                        [gens[j] for j in sel.tolist()])
        out.nav = (sel, Xs, Ps, bf.errors[ok])
    return out


def fly_runs(kit: _Kit, runs, seeds, record=False):
    """Fly runs (indices ``runs`` with seeds ``seeds``) of the campaign, hop by hop, batched.

    With ``kit.replan`` every hop is re-decided per run from where it believes it rests
    (:func:`hopmission.planner.decide.policy.redecide`); after a hop onto a waypoint, a run resting
    farther than the tolerance from it (as far as it knows) hops again toward it, up to
    ``kit.max_corrections`` times (:func:`_correct`).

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
    extra = CORRECTION_FIGURES + (() if kit.navigation is None else NAV_FIGURES)
    table = RunTable.empty(runs, seeds, H, record=record, extra=extra)
    failure, records = table.failure, table.records
    table.data["corrections"][:] = 0.0
    for k in CORRECTION_FIGURES[2:]:
        table.data[k][:] = 0.0
    Z0 = np.empty((R, 2))
    Z = np.empty((R, H, DRAWS_PER_HOP + EXTRA_DRAWS))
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
    nav = kit.navigation
    gens = know = None
    if nav is not None:  # power-on errors and the first start's knowledge, per run
        gens = [nav_rng(s) for s in seeds.tolist()]
        know = list(initial_knowledge_batch(pos, nav, gens))
    corr = None
    if kit.max_corrections > 0 and kit.tolerance is not None:
        corr = [correction_rng(s) for s in seeds.tolist()]
    for k, h in enumerate(kit.hops):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        law = kit.law(h)
        label = f"hop {k}"
        moves, aim = None, np.tile(h.aim, (idx.size, 1))
        if kit.replan:
            believed = pos[idx] if nav is None else know[0][idx, 0:3]
            rd = redecide(believed, HopToFly(h.start, h.aim, h.gamma_f, h.speed), kit.world,
                          ReAim(h.predicted, compensate=kit.compensate), label=label)
            moves, aim = rd.moves, rd.aim
        grp = _fly_group(kit, law, idx, pos, know, gens, Z[idx, k],
                         d.terrain_height * ZT[idx, k], eps,
                         t_mission, aim=aim, target=h.target, gamma_f=h.gamma_f,
                         speed=h.speed, label=label, moves=moves, record=record)
        _keep(kit, table, grp, k, pos, eps, know, t_mission, alive)
        if record:
            for jj, j in enumerate(idx.tolist()):
                if j in grp.figures:
                    mv = None if moves is None else moves.one(jj)
                    records[j].append(_record(grp, j, h, mv))
        if corr is not None and h.kind == "waypoint":
            _correct(kit, table, k, h, pos, eps, know, gens, corr, t_mission, alive, record)
    return table


def _knowledge_of(grp, j):
    """The :class:`NavKnowledge` of row ``j`` at rest in a navigated group, else None."""
    if grp.nav is None:
        return None
    sel, Xs, Ps, E = grp.nav
    n = np.flatnonzero(sel == j)
    if n.size == 0:
        return None
    n = int(n[0])
    return NavKnowledge(Xs[n], Ps[n], E[n].copy())


def _keep(kit, table, grp, k, pos, eps, know, t_mission, alive, correction=False):
    """Store what a group flew -- hop ``k``, or a correction after it -- and carry its runs on:
    the failures, the figures (a correction's into the hop's correction figures), where each
    run rests and on what ground, the mission time, the knowledge at rest."""
    data = table.data
    for j, why in grp.failure.items():
        table.failure[j] = why
        alive[j] = False
    for j, fig in grp.figures.items():
        ch, raise_ = grp.rest[j]
        span = fig["flight_time"] + float(ch.duration)
        if correction:
            data["corrections"][j, k] += 1
            data["correction_delta_v"][j, k] += fig["delta_v"]
            data["correction_effort"][j, k] += fig["control_effort"]
            data["correction_time"][j, k] += span
        else:
            table.put(j, k, fig)
        data["end_error"][j, k] = fig["final_error"]
        t_mission[j] += span
        pos[j] = rest_point(kit.terrain, ch, raise_)
        eps[j] = raise_
    if grp.nav is not None:
        sel, Xs, Ps, E = grp.nav
        know[0][sel], know[1][sel], know[2][sel] = Xs, Ps, E


@dataclass(frozen=True, eq=False)
class _Record:
    """One hop of a run flown with ``record=True`` (what :func:`replay_run` rebuilds)."""

    hop: _Hop
    launch_velocity: np.ndarray
    launch_time: float
    flight: object  # Flight, or NavFlight with navigation
    chain: object  # Bounces
    move: tuple | None  # (rotation, shift) of a re-decided hop, None for the nominal one
    choice: object = None  # a correction's ImpactChoice (a nominal hop's is the plan's)
    knowledge: object = None  # NavKnowledge at rest, with navigation


def _record(grp, j, hop, move, choice=None):
    """Run ``j``'s :class:`_Record` of a group it flew."""
    return _Record(hop, grp.velocities[j], grp.figures[j]["launch_time"], grp.flights[j],
                   grp.rest[j][0], move, choice, _knowledge_of(grp, j))


def _correct(kit, table, k, h, pos, eps, know, gens, corr, t_mission, alive, record):
    """Correction hops after hop ``k`` onto waypoint ``h.target``: every run resting (as far as
    it believes) farther than the tolerance hops toward it again, at most
    ``kit.max_corrections`` times; each correction chosen per cell of the correction grid
    (:mod:`hopmission.planner.decide.policy`) and re-decided from the run's own start."""
    w = h.target
    tol = kit.tolerance
    nav = kit.navigation
    for c in range(kit.max_corrections):
        idx = np.flatnonzero(alive)
        believed = pos[idx] if nav is None else know[0][idx, 0:3]
        off = np.hypot(believed[:, 0] - w[0], believed[:, 1] - w[1]) > tol
        idx, believed = idx[off], believed[off]
        if idx.size == 0:
            return
        # the friction and tilt draws only where they are dispersed: the other draws stay as
        # they were
        draws = {j: np.concatenate([
            corr[j].standard_normal(DRAWS_PER_HOP),
            [corr[j].standard_normal() if kit.dispersions.friction > 0.0 else 0.0],
            corr[j].standard_normal(2) if kit.dispersions.touchdown_tilt > 0.0 else (0.0, 0.0)])
            for j in idx.tolist()}
        ring, sector = correction_cell(believed, w)
        label = f"hop {k} correction {c + 1}"
        cells = {}
        for n, key in enumerate(zip(ring.tolist(), sector.tolist(), strict=True)):
            cells.setdefault(key, []).append(n)
        for key, members in sorted(cells.items()):
            rows = idx[members]
            ch = _cell_choice(kit, k, h, key)
            if isinstance(ch, str):  # no correction from this cell: the runs go on
                continue
            centre, choice = ch
            law = HopToFly(centre, choice.aim, choice.gamma_f, choice.launch_speed,
                           choice.plan).law(kit.vehicle, kit.guidance, kit.g)
            b = believed[members]
            rd = redecide(b, HopToFly(centre, choice.aim, choice.gamma_f, choice.launch_speed),
                          kit.world, ReAim(choice.predicted.settle, compensate=True,
                                           max_offset=CORRECTION_OFFSET),
                          offset=b[:, 2] - kit.terrain.height(b[:, 0], b[:, 1]), label=label)
            z = np.array([draws[j] for j in rows.tolist()])
            # a correction lands on the ground the run rests on: the map's error there
            grp = _fly_group(kit, law, rows, pos, know, gens, z, eps[rows], eps, t_mission,
                             aim=rd.aim, target=w, gamma_f=choice.gamma_f,
                             speed=choice.launch_speed, label=label, moves=rd.moves,
                             record=record)
            _keep(kit, table, grp, k, pos, eps, know, t_mission, alive, correction=True)
            if record:
                hop = _Hop(index=-1, waypoint=h.waypoint, intermediate=False, start=centre,
                           target=w, aim=choice.aim, gamma_f=choice.gamma_f,
                           speed=choice.launch_speed, plan=choice.plan, kind="correction")
                for jj, j in enumerate(rows.tolist()):
                    if j in grp.figures:
                        table.records[j].append(_record(grp, j, hop, rd.moves.one(jj), choice))


def _cell_choice(kit, k, h, key):
    """``(centre, ImpactChoice)`` of the correction from cell ``key`` toward hop ``k``'s
    waypoint (memoised per worker), or the reason there is none."""
    memo = kit.cells
    if (k, key) not in memo:
        centre = cell_centre(key[0], key[1], h.target, kit.terrain)
        if not np.isfinite(centre[2]):
            memo[(k, key)] = "the cell is off the terrain"
        else:
            try:
                memo[(k, key)] = (centre, correction_choice(kit.mission, centre, h.target,
                                                            f"hop {k} correction"))
            except (InfeasibleHop, TerrainExit, MissionError) as exc:
                memo[(k, key)] = str(exc)
    return memo[(k, key)]


@dataclass(frozen=True)
class _Rest:
    """One run's settle chain as the campaign keeps it: where and when it came to rest."""

    settle: np.ndarray
    bounces: int
    duration: float


def _chain_failure(label, exc):
    """The run's failure line for a settle chain that failed on the hop ``label``."""
    return f"{label}: {exc}".replace(f"{label}: {label}: ", f"{label}: ")


def _settle_landed(world, bf, lift, label, heading, shifts):
    """The settle chains of the landed runs of ``bf`` at once
    (:func:`~hopmission.planner.world.hops.settle_landed`): per run, ``(_Rest, raise)`` or
    ``(failure line, raise)``; ``None`` for the runs that did not land."""
    out = [None] * bf.status.size
    got = settle_landed(world, bf, heading=heading, label=label, lift=lift, shifts=shifts)
    sb, records = got.chains, got.records
    ok = sb.ok
    for m, jj in enumerate(got.rows.tolist()):
        dz = float(got.raise_[m])
        if not ok[m]:
            out[jj] = (_chain_failure(label, sb.reason[m]), dz)
            continue
        if records is not None:
            out[jj] = (records[m], dz)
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
    """The campaign's nominal plan: flown without errors, and without corrections (every run
    makes its own, :func:`_correct`)."""
    mission = dataclasses.replace(mission, planner=dataclasses.replace(
        mission.planner, max_corrections=0))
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
                 progress=None) -> Campaign:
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
    return _run_campaign(mission, runs, seed, workers, scheduler, progress)


def _run_campaign(mission, runs, seed=None, workers=None, scheduler=None, progress=None,
                  nominal=None):
    """:func:`run_campaign`, from the nominal run ``nominal`` when it is already flown (a
    :class:`~hopmission.planner.execute.run.MissionResult`; flown here when None or when it has
    corrections)."""
    seed, workers = _checked(mission, runs, seed, workers)
    if isinstance(scheduler, str):  # reach the cluster before flying anything
        client = connect_scheduler(scheduler)
        try:
            return _run_campaign(mission, runs, seed, workers, client, progress, nominal)
        finally:
            client.close(timeout=CONNECT_TIMEOUT)
    if nominal is None or any(h.kind == "correction" for h in nominal.hops):
        nominal = _nominal(mission)
    kit = _kit(mission, nominal)
    idx = np.arange(int(runs))
    seeds = [run_seed(seed, i) for i in idx.tolist()]
    if scheduler is not None:  # a cluster's share per worker is per thread it runs tasks on
        workers = _cluster_threads(scheduler, workers)
    size = chunk_size(int(runs), workers)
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
        _run_pool(workers, kit, chunks, finished)
    table = RunTable.concat(parts)
    return Campaign(mission=mission, nominal=nominal, seed=int(seed), table=table,
                    success=run_success(kit, table),
                    meta={"tolerance": kit.tolerance, "max_corrections": kit.max_corrections})


def chunk_size(runs, workers=1):
    """Runs per task of a campaign of ``runs`` on ``workers`` processes: a tenth of the runs
    (progress is reported per task), but at least :data:`CHUNK_MIN` and at most :data:`CHUNK`,
    and at most an equal share of each worker when there are several (at least 16 runs)."""
    size = min(CHUNK, max(CHUNK_MIN, -(-runs // 10)))
    if workers > 1:
        size = min(size, max(16, -(-runs // workers)))
    return max(1, min(size, runs))


def _cluster_threads(client, default):
    """The threads a Dask ``client``'s cluster runs tasks on (``client.nthreads()``, summed
    over its workers), or ``default`` when it does not say (an empty cluster, another client)."""
    try:
        n = int(sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 - not a distributed.Client, or the scheduler is gone
        return default
    return n if n >= 1 else default


def _checked(mission, runs, seed, workers):
    """``(seed, workers)`` of a campaign, their defaults filled in, once ``runs``, ``seed``
    and ``workers`` are checked.

    Raises
    ------
    MissionError
        Naming the bad argument.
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
    return seed, workers


def _run_pool(workers, kit, chunks, finished):
    """Fly the chunks on a local pool of ``workers`` processes, ``finished(i, part)`` as each
    comes back; stopped at once on Ctrl-C, SIGTERM or a failed chunk."""
    from concurrent.futures import as_completed

    ex = process_pool(min(workers, len(chunks)), initializer=_init_worker,
                      initargs=(kit, os.getpid()))
    try:
        futs = {ex.submit(_fly_chunk_pooled, r, s): i for i, (r, s) in enumerate(chunks)}
        for f in as_completed(futs):
            finished(futs[f], f.result())
    except BaseException:  # Ctrl-C, SIGTERM, a failed chunk: stop at once
        stop_pool(ex)
        raise
    ex.shutdown()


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
    try:
        from distributed import Client
    except ImportError:
        raise MissionError("--scheduler: Dask is not installed (the extra hopmission[cluster]): "
                           "pip install 'dask[distributed]'") from None
    timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
    try:
        return call_with_timeout(lambda: _client(Client, address, timeout), timeout + 2.0,
                                 name="dask-connect")
    except Stalled:
        raise MissionError(f"--scheduler: no answer from the Dask scheduler at {address} "
                           f"within {timeout:g} s") from None
    except _NotConnected as exc:
        raise MissionError(f"--scheduler: cannot reach the Dask scheduler at {address}: "
                           f"{exc}") from None


class _NotConnected(Exception):
    """Why ``distributed.Client`` could not connect: what it raised, on one line of at most
    200 characters (its message, else its type), without its traceback."""


def _client(Client, address, timeout):
    """``Client(address)`` within ``timeout`` s; if it fails, the half-started client is
    collected before the error is raised.

    A client that fails to connect is left in reference cycles, so the garbage collector
    finalises it later, at whatever allocation it runs. Its ``__del__`` closes it, which takes
    the lock that every ``distributed`` client's loop runner shares (a class attribute, not
    re-entrant): run inside another client's or cluster's start, which holds that lock, it
    waits for it for ever, and so does every later client or ``LocalCluster`` of the process.
    Collected here, outside the lock, it cannot; so is any such client already waiting to be
    collected when this one starts."""
    gc.collect()
    try:
        return Client(address, timeout=f"{timeout:g}s")
    except Exception as exc:  # noqa: BLE001 - whatever Dask raised: it is not reachable
        failure = _NotConnected(" ".join(str(exc).split())[:200] or type(exc).__name__)
    gc.collect()  # (the error's traceback, which held the client, is gone)
    raise failure


def replay_run(mission: Mission, seed, nominal=None):
    """Fly one run of a campaign alone, with full histories: what ``plan --seed`` shows.

    Parameters
    ----------
    mission : Mission
    seed : int
        The run's seed (:func:`run_seed`, as a campaign reports it).
    nominal : hopmission.planner.execute.run.MissionResult, optional

    Returns
    -------
    hopmission.planner.execute.run.MissionResult
        The run's hops (the nominal choices and plans, the dispersed flights and chains).

    Raises
    ------
    InfeasibleHop
        The nominal mission cannot be flown, or the run fails (a flight that does not land,
        a chain that leaves the terrain), naming the hop.
    """
    if nominal is None or any(h.kind == "correction" for h in nominal.hops):
        nominal = _nominal(mission)
    kit = _kit(mission, nominal)
    table = fly_runs(kit, [0], [seed], record=True)
    if table.failure[0]:
        raise InfeasibleHop(f"run with seed {seed}: {table.failure[0]}")
    hops, events = [], []
    by_index = {nh.index: nh for nh in nominal.hops}
    for rec in table.records[0]:
        h, v0, t_launch, f, ch, mv = (rec.hop, rec.launch_velocity, rec.launch_time,
                                      rec.flight, rec.chain, rec.move)
        correction = h.kind == "correction"
        choice = rec.choice if correction else by_index[h.index].choice
        know = rec.knowledge
        nav = f if know is not None else None  # a navigated hop: its NavFlight
        law = kit.law(h)
        plan = getattr(law, "plan", None)
        if mv is not None:  # re-decided: the run's own aim and plan
            moved = law.moved(*mv)
            plan = getattr(moved, "plan", None)
            choice = dataclasses.replace(choice, aim=np.asarray(moved.aim, float).copy(),
                                         plan=plan)
        nh = by_index.get(h.index)
        i = len(hops)
        record = HopRecord(
            index=i, variant=None, waypoint=h.waypoint, intermediate=h.intermediate,
            kind=h.kind, waypoint_label=None if nh is None else nh.waypoint_label,
            start=np.asarray((nav.flight if nav is not None else f).r[0], float).copy(),
            target=h.target.copy(), launch_angle=kit.robot.launch_angle,
            launch_speed=h.speed, launch_velocity=v0, launch_time=float(t_launch),
            choice=choice, flight=f if nav is None else nav.flight, bounces=ch, plan=plan,
            navigation=nav, knowledge=know)
        if correction:
            label = next((x.waypoint_label for x in nominal.hops
                          if x.waypoint == h.waypoint), None)
            record = dataclasses.replace(record, waypoint_label=label)
        hops.append(record)
        events.extend(hop_events(record))
    run = VariantRun(label=None, mission=mission, hops=tuple(hops), events=tuple(events))
    return MissionResult(mission=mission, runs=(run,), seed=int(seed),
                         meta={"replay": True})
