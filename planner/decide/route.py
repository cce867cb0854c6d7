"""Routing through intermediate landing sites when a hop cannot be flown directly.

A hop toward a waypoint is *direct-feasible* when its aim lies on a patch no steeper than
``planner.max_landing_slope_deg``, its launch speed is within ``robot.max_launch_speed``, and the
impact-angle choice finds a planned arc that clears the terrain
(:mod:`hopmission.planner.decide.choose`). Otherwise, with ``planner.routing: auto``, the hop
becomes a path in a graph (:mod:`networkx`):

* **nodes**: the start, the waypoint, and candidate landing sites on a regular grid over the
  corridor around them, kept where the terrain exists and its patch is acceptable for landing;
* **edges**: hops between nodes flown on the *unguided* arc at the mission's launch angle (the arc
  through the next site at the ballistic launch speed). For such a hop everything is exact and
  cheap: its launch speed, whether it clears the terrain (the exact first contact of the arc,
  :meth:`hopmission.planner.world.terrain.Terrain.first_contact`, must be the site itself), its
  thrust effort (zero) and its predicted drift (the bounce chain from the arc's landing state).
  Edges needing more than ``max_launch_speed``, meeting the terrain early, landing at an angle
  outside ``planner.impact_angle_range_deg`` or grazing the ground, or whose chain leaves the
  terrain are left out;
* **weights**: ``effort + DRIFT_WEIGHT × drift + HOP_WEIGHT`` (m²/s³), so the route trades
  thruster effort, predicted drift and the number of hops; kept as integers in steps of
  :data:`~hopmission.planner.resolution.ERROR_RESOLUTION`, so that the shortest path is exact
  arithmetic and the same on every CPU;
* the **route** is the shortest weighted path (Dijkstra). Every hop of it is then flown like
  any other, with its own impact-angle choice: that choice can only lower the drift, and the
  unguided angle the edge was judged on stays available to it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hopmission.guidance import (
    InfeasibleHop,
    ballistic_launch_speed,
    launch_speed_for,
    launch_velocity,
)
from hopmission.guidance.flight import MIN_SURFACE_ANGLE, surface_angle

from ..events import Event
from ..resolution import ERROR_RESOLUTION, error_key
from ..world.bounce import LandingState, settle
from .approach import plan_approach, start_ahead
from .choose import choose_impact_angle

if TYPE_CHECKING:  # networkx is imported when a hop is routed
    import networkx as nx

__all__ = [
    "RouteGraph",
    "build_graph",
    "plan_route",
    "direct_problem",
    "DRIFT_WEIGHT",
    "HOP_WEIGHT",
]

DRIFT_WEIGHT = 10.0
"""Weight of one metre of predicted drift, in effort units (m²/s³ per m)."""
HOP_WEIGHT = 10.0
"""Weight of one extra hop, in effort units (m²/s³)."""
_MAX_SITES = 160


@dataclass(frozen=True, eq=False)
class RouteGraph:
    """The routing graph of one hop.

    Attributes
    ----------
    graph : networkx.DiGraph
        Nodes are ints with attribute ``pos`` (3,); edges carry ``weight`` (an int, in steps of
        :data:`~hopmission.planner.resolution.ERROR_RESOLUTION`), ``effort``, ``drift``,
        ``speed`` and ``gamma_f`` (the unguided arc's impact angle, rad).
    start, target : int
        Node ids of the hop's start and its waypoint.
    """

    graph: nx.DiGraph
    start: int
    target: int

    def path_cost(self, path):
        """Total weight of a node path (m²/s³)."""
        edges = zip(path, path[1:], strict=False)
        return ERROR_RESOLUTION * sum(self.graph.edges[a, b]["weight"] for a, b in edges)


def direct_problem(m, start, target):
    """Why the direct hop toward ``target`` cannot be flown, or None when it can be tried.

    Cheap checks only (landing slope, launch speed); the arc's clearance is checked by the
    impact-angle choice.
    """
    slope = float(m.terrain.slope_at(target[0], target[1]))
    if slope > m.planner.max_landing_slope:
        return (
            f"it lands on a patch sloping {math.degrees(slope):.1f}°, steeper than "
            f"planner.max_landing_slope_deg = {math.degrees(m.planner.max_landing_slope):.1f}°"
        )
    try:
        # the launch rule the flight will use (hopmission.planner.decide.choose does the same)
        speed = launch_speed_for(m.robot.launch_speed, start, target, m.robot.launch_angle,
                                 m.gravity, slope)
    except InfeasibleHop as exc:
        return str(exc)
    vmax = m.robot.max_launch_speed
    if vmax is not None and speed > vmax:
        return (
            f"it needs a launch speed of {speed:.2f} m/s, more than robot.max_launch_speed "
            f"= {vmax:.2f} m/s"
        )
    return None


def _reach(m, start, target):
    """Longest hop worth considering (m)."""
    d = float(np.hypot(*(np.asarray(target[:2]) - np.asarray(start[:2]))))
    vmax = m.robot.max_launch_speed
    if vmax is None:
        return 1.2 * d
    return min(1.2 * d, vmax**2 * math.sin(2.0 * m.robot.launch_angle) / m.gravity)


def _sites(m, start, target, reach):
    """Grid of acceptable landing sites over the corridor around start and target."""
    terrain = m.terrain
    s0, s1 = np.asarray(start[:2], float), np.asarray(target[:2], float)
    margin = 0.6 * reach
    lo = np.minimum(s0, s1) - margin
    hi = np.maximum(s0, s1) + margin
    area = float(np.prod(hi - lo))
    spacing = max(reach / 5.0, math.sqrt(area / _MAX_SITES), 0.5)
    xs = np.arange(lo[0], hi[0] + 1e-9, spacing)
    ys = np.arange(lo[1], hi[1] + 1e-9, spacing)
    X, Y = np.meshgrid(xs, ys)
    X, Y = X.ravel(), Y.ravel()
    inside = terrain.contains(X, Y)
    X, Y = X[inside], Y[inside]
    ok = (terrain.slope_at(X, Y) <= m.planner.max_landing_slope) & _off_creases(terrain, X, Y)
    X, Y = X[ok], Y[ok]
    return np.column_stack([X, Y, terrain.height(X, Y)])


SITE_CLEARANCE = 0.02
"""A routed site lies at least this far (m) inside one plane of the terrain: a landing on a
crease (an edge between patches of different slope) bounces one way or the other with the
guidance's last millimetre (:mod:`hopmission.planner.decide.steady`)."""


def _off_creases(terrain, X, Y, h=SITE_CLEARANCE):
    """Whether the terrain is one plane within ``h`` of each point (its second differences
    along x, y and both diagonals vanish, to 1e-9 m)."""
    z = np.asarray(terrain.height(X, Y), float)
    ok = np.isfinite(z)
    for dx, dy in ((h, 0.0), (0.0, h), (h, h), (h, -h)):
        zp = np.asarray(terrain.height(X + dx, Y + dy), float)
        zm = np.asarray(terrain.height(X - dx, Y - dy), float)
        ok &= np.isfinite(zp) & np.isfinite(zm) & (np.abs(zp + zm - 2.0 * z) <= 1e-9)
    return ok


def _edge(m, a, b, label):
    """Unguided hop a → b: (effort, drift, speed, gamma_f), or None when infeasible."""
    try:
        speed = ballistic_launch_speed(a, b, m.robot.launch_angle, m.gravity)
    except InfeasibleHop:
        return None
    vmax = m.robot.max_launch_speed
    if vmax is not None and speed > vmax:
        return None
    v0 = launch_velocity(a, b, m.robot.launch_angle, speed)
    c = m.terrain.first_contact(a, v0, m.gravity)
    if c is None or float(np.linalg.norm(c.point - b)) > 1e-6 * (1.0 + np.linalg.norm(b - a)):
        return None  # meets the terrain before the site, or leaves it
    gamma_f = math.atan2(c.velocity[2], math.hypot(c.velocity[0], c.velocity[1]))
    lo, hi = m.planner.impact_angle_range
    if not lo <= gamma_f <= hi:
        return None  # the hop's own γ_f choice could not use this arc
    heading = math.atan2(b[1] - a[1], b[0] - a[0])
    if surface_angle(m.terrain.ground(), b, heading) - gamma_f < MIN_SURFACE_ANGLE:
        return None  # grazing landing
    bc = m.bounce_settings
    try:
        chain = settle(
            m.terrain,
            LandingState(c.point, c.velocity),
            m.gravity,
            bc,
            label=label,
        )
    except (InfeasibleHop, ValueError):
        return None
    return 0.0, chain.drift_horizontal, speed, gamma_f


def build_graph(m, start, target, label="hop"):
    """Build the routing graph for the hop from ``start`` to the waypoint ``target``.

    Parameters
    ----------
    m : hopmission.planner.mission.Mission
        The mission.
    start, target : array_like, shape (3,)
        Start (on the terrain) and waypoint (m).
    label : str, optional
        Names the hop in messages.

    Returns
    -------
    RouteGraph
    """
    start = np.asarray(start, float)
    target = np.asarray(target, float)
    reach = _reach(m, start, target)
    sites = _sites(m, start, target, reach)
    # drop sites on top of the start or the target
    far = (np.hypot(*(sites[:, :2] - start[:2]).T) > 1e-6) & (
        np.hypot(*(sites[:, :2] - target[:2]).T) > 1e-6
    )
    P = np.vstack([start, target, sites[far]])
    import networkx as nx

    G = nx.DiGraph()
    for i, p in enumerate(P):
        G.add_node(i, pos=p)
    d = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    src, dst = np.nonzero((d > 1e-6) & (d <= reach))
    for i, j in zip(src.tolist(), dst.tolist(), strict=True):
        if j == 0 or i == 1:
            continue  # never back to the start, never on from the target
        e = _edge(m, P[i], P[j], label)
        if e is None:
            continue
        effort, drift, speed, gamma_f = e
        G.add_edge(
            i,
            j,
            # in whole steps of the planner's resolution: integer path lengths, so that the
            # shortest path does not depend on the last bits of the drifts
            weight=error_key(effort + DRIFT_WEIGHT * drift + HOP_WEIGHT),
            effort=effort,
            drift=drift,
            speed=speed,
            gamma_f=gamma_f,
        )
    return RouteGraph(graph=G, start=0, target=1)


def plan_route(context, hop, w, t):
    """Legs toward waypoint ``w``: direct when possible (through a via site with
    ``planner.approach: auto``, :mod:`hopmission.planner.decide.approach`), else routed.

    Parameters
    ----------
    context : hopmission.planner.decide.choose.ChoiceContext
        The mission run.
    hop : hopmission.planner.decide.choose.HopToChoose
        The direct hop: from the current position (m) to the waypoint's position with its own
        impact angle, the index the first hop of the leg will get, what the robot knows and
        where the dispersed runs start (robust mode).
    w : int
        The waypoint's index.
    t : float
        Mission time (s), for the events.

    Returns
    -------
    legs : list of (ndarray, bool, ImpactChoice or None)
        Targets in order, each with ``intermediate`` and, for a direct hop, the impact-angle
        choice already made while checking it.
    events : list of hopmission.planner.events.Event
    """
    m = context.mission
    target = np.asarray(hop.target, float)
    problem = direct_problem(m, hop.start, target)
    # with workers, the first via sites are planned while the direct hop is chosen (the
    # choice says whether they are wanted; the plan is the same either way)
    ahead = start_ahead(context, hop) if problem is None and m.planner.approach == "auto" \
        else None
    try:
        problem, choice = _direct(context, hop, target, problem)
        if problem is None:
            if m.planner.approach == "auto" and choice is not None:
                through = _through_via_site(context, hop, choice, w, t, ahead)
                ahead = None  # plan_approach took it or cancelled it
                if through is not None:
                    return through
            return [(target, False, choice)], []
    finally:
        if ahead is not None:
            ahead.cancel()
    return _routed(m, hop, target, w, t, problem)


def _direct(context, hop, target, problem):
    """``(problem, choice)`` of the direct hop: why it cannot be flown (None when it can;
    ``problem`` the geometric one, :func:`direct_problem`) and its impact-angle choice (None
    when it cannot)."""
    choice = None
    if problem is None:
        try:
            choice = choose_impact_angle(context, dataclasses.replace(hop, target=target))
        except InfeasibleHop as exc:
            problem = str(exc)
    return problem, choice


def _through_via_site(context, hop, choice, w, t, ahead=None):
    """The legs and event of the approach through a via site (``planner.approach: auto``),
    or None when the direct hop is kept; ``ahead`` the sites started early
    (:func:`~hopmission.planner.decide.approach.start_ahead`)."""
    m = context.mission
    first_index = hop.index
    a = plan_approach(context, hop, choice, ahead)
    if a is None:
        return None
    p = a.site
    what, d = ((f"p{100 * choice.risk_quantile:g} final error", 2) if a.robust
               else ("final error", 3))
    text = (f"hop {first_index}: approach to waypoints[{w}] through the via site "
            f"({p[0]:.1f}, {p[1]:.1f}): predicted {what} {a.q:.{d}f} m against "
            f"{a.direct_q:.{d}f} m direct ({len(a.candidates)} sites tried)")
    # the last hop as planned from the via hop's predicted settle point; with
    # navigation it is chosen again from what the robot knows there
    last = a.last if m.navigation is None and context.navigation is None else None
    return [(a.site.copy(), True, a.via), (np.asarray(hop.target, float), False, last)], [
        Event(t, first_index, "approach", text)]


def _routed(m, hop, target, w, t, problem):
    """The legs and event of the hop routed through intermediate sites (the shortest path
    of :func:`build_graph`).

    Raises
    ------
    InfeasibleHop
        Routing is off, cannot change the final landing, or finds no route.
    """
    first_index = hop.index
    where = m.where(f"waypoints[{w}]")
    slope = float(m.terrain.slope_at(target[0], target[1]))
    if slope > m.planner.max_landing_slope or m.planner.routing == "off":
        hint = "" if m.planner.routing == "off" else " (routing cannot change the final landing)"
        raise InfeasibleHop(
            f"{where}: hop {first_index} cannot be flown directly: {problem}"
            + (" (planner.routing is off)" if m.planner.routing == "off" else hint)
        )
    import networkx as nx

    rg = build_graph(m, hop.start, target, label=f"hop {first_index}")
    try:
        path = nx.dijkstra_path(rg.graph, rg.start, rg.target, weight="weight")
    except nx.NetworkXNoPath:
        raise InfeasibleHop(
            f"{where}: hop {first_index} cannot be flown directly ({problem}) and no route "
            f"through the {rg.graph.number_of_nodes() - 2} candidate sites reaches it"
        ) from None
    legs = [(rg.graph.nodes[n]["pos"].copy(), True, None) for n in path[1:-1]]
    legs.append((target, False, None))
    cost = rg.path_cost(path)
    text = (
        f"hop {first_index}: direct hop to waypoints[{w}] not possible ({problem}); routed "
        f"through {len(path) - 2} site(s) "
        + ", ".join(f"({p[0]:.1f}, {p[1]:.1f})" for p, _, _ in legs[:-1])
        + f"; route weight {cost:.2f} over {rg.graph.number_of_nodes()} nodes, "
        f"{rg.graph.number_of_edges()} edges"
    )
    return legs, [Event(t, first_index, "route", text, "WARN")]
