"""After-landing bounce: bounce models and the settle chain (section 2.1).

Section 2.1 of Mondal & Upadhyay (2024): after landing, the robot flies again on an unguided
ballistic arc (eq. (1) with ``u_v = 0``) with the reduced speed ``V' = μ V``; on level ground the
bounce angle is the impact angle with its sign changed, and on an inclined patch "with a
positive (negative) slope" the slope is added to (subtracted from) it. Section 5 stops the
bouncing when the robot is slower than 1 m/s. Two models of one impact are provided:

``specular`` (3-D)
    Reflection about the unit normal of the impact patch, scaled by its restitution:

    .. math:: \\mathbf{v}' = \\mu\\,(\\mathbf{v}
              - 2(\\mathbf{v}\\cdot\\hat{\\mathbf{n}})\\hat{\\mathbf{n}}).

    On a patch tilted sideways the bounce leaves the hop's vertical plane. In the hop plane of
    a patch rising at ``β`` along the motion it gives ``γ' = 2β - γ``.

``seed`` (the paper's rule, in the vertical plane of the motion)
    With ``d̂ = v_xy/|v_xy|`` the horizontal direction of the incoming velocity, ``γ`` its
    flight-path angle and ``β = atan(-(n̂·d̂)/n_z)`` the patch's signed slope along ``d̂``
    (``β > 0`` when the ground rises along the motion):

    .. math:: |\\mathbf{v}'| = \\mu |\\mathbf{v}|, \\qquad \\gamma' = -\\gamma + \\beta,
              \\qquad \\mathbf{v}' = \\mu|\\mathbf{v}|\\,(\\cos\\gamma'\\,\\hat{\\mathbf{d}}
              + \\sin\\gamma'\\,\\hat{\\mathbf{z}}).

    The heading is kept; ``γ' > 90°`` means the horizontal direction reverses (the robot goes
    back). This is the reading "the sign-changed impact angle, plus the slope": the bounce
    leaves the patch at the angle ``-γ`` measured from the patch's own trace in the hop plane.
    It is the reading that matches section 5.4: on the case-4 slope (15°) a vertical landing
    (``γ_f = -90°``) gives ``γ' = 105° > 90°``, the robot bounces back down the slope, and
    ``γ_f = -70°`` gives ``γ' = 85°``, "almost near 90°", while ``γ_f = -50°, -30°`` bounce
    forward (65°, 45°). The specular law gives 120°, 100°, 80°, 60°, so its ``-70°`` bounce
    already goes back, unlike the text. The other reading of the sentence, "add the slope to the
    impact angle, then change the sign" (``γ' = -(γ + β)``), sends a vertical landing forward
    (75°) and contradicts section 5.4 outright.

    A vertical impact (``v_xy = 0`` exactly) has no horizontal direction: ``d̂`` is then the
    ``heading`` passed in (the hop's heading), or else the patch's direction of steepest descent
    (on level ground any direction: the bounce is straight up). Along the fall line the sign
    does not matter: ``d̂`` and ``-d̂`` give the same bounce, ``90° - |β|`` downhill. The rule is
    discontinuous at the vertical on a patch tilted across the hop plane (a near-vertical impact
    takes ``d̂`` from its tiny ``v_xy``); the specular law is continuous everywhere.

Section 2.1 states the seed rule for a robot coming down onto the patch (``γ < 0``). On rough
ground a bounce can strike a rising patch while still climbing (``γ >= 0``); mirroring that
angle would send it into the ground (``γ' <= β``), so the seed model reflects such an impact
specularly. For every descending impact the seed bounce leaves the patch
(``γ' - β = -γ ∈ (0°, 90°]`` above the patch's trace in the hop plane).

On level ground both models give ``v' = μ (v_x, v_y, -v_z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hopmission.guidance.launch import ballistic_launch_speed, hop_geometry

from .errors import InfeasibleHop, MissionError, TerrainExit
from .terrain import Terrain

__all__ = ["Bounces", "MODELS", "bounce_velocity", "settle", "impact_velocity"]

MODELS = ("specular", "seed")
_VERTICAL = 1e-9  # |v_xy| <= _VERTICAL |v|: a vertical impact
_TINY = 1e-150  # below this |v_xy| (m/s) the horizontal direction is normalised after rescaling


def _check_model(model):
    if model not in MODELS:
        raise MissionError(f"bounce.model: unknown model {model!r}; expected 'specular' or 'seed'")


@dataclass(frozen=True, eq=False)
class Bounces:
    """The after-landing bounce chain of one hop (section 2.1).

    Impact 0 is the landing; every later impact ends one bounce flight. The chain stops at the
    first impact that leaves the robot slower than ``stop_speed`` (it settles there), or after
    ``max_bounces`` flights.

    Attributes
    ----------
    impacts : ndarray, shape (K, 3)
        Impact points (m), on the terrain; ``impacts[0]`` is the landing point.
    patches : ndarray of int, shape (K,)
        Patch of each impact.
    v_in : ndarray, shape (K, 3)
        Incoming velocity at each impact (m/s).
    v_out : ndarray, shape (K, 3)
        Outgoing velocity given by the bounce rule (m/s), μ-scaled; for the settling impact its
        speed is below ``stop_speed`` and it is not flown.
    times : ndarray, shape (K,)
        Time of each impact after the landing (s); ``times[0] = 0``.
    arcs : tuple of ndarray
        ``K - 1`` arrays of shape (S, 3): sampled points of each bounce flight (m), endpoints
        included, for drawing.
    settle : ndarray, shape (3,)
        Where the robot comes to rest (m): the last impact point.
    settled : bool
        False when ``max_bounces`` stopped the chain before the robot was slow enough.
    model : str
        Bounce model used.
    """

    impacts: np.ndarray
    patches: np.ndarray
    v_in: np.ndarray
    v_out: np.ndarray
    times: np.ndarray
    arcs: tuple
    settle: np.ndarray
    settled: bool
    model: str

    @property
    def bounces(self) -> int:
        """Number of flights after the landing (CONTRACTS §3), ``K - 1``."""
        return len(self.arcs)

    @property
    def drift(self) -> np.ndarray:
        """``settle - impacts[0]`` (m), z component kept."""
        return self.settle - self.impacts[0]

    @property
    def drift_horizontal(self) -> float:
        """Horizontal distance from the landing point to the settle point (m)."""
        d = self.drift
        return float(math.hypot(d[0], d[1]))

    @property
    def duration(self) -> float:
        """Time from landing to the last impact (s)."""
        return float(self.times[-1])


def bounce_velocity(v_in, normal, mu, model="specular", heading=None) -> np.ndarray:
    """Outgoing velocity of one impact (section 2.1), vectorized over leading axes.

    Parameters
    ----------
    v_in : array_like, shape (..., 3)
        Incoming velocity (m/s).
    normal : array_like, shape (..., 3)
        Upward normal of the impact patch (normalised here).
    mu : float or array_like, shape (...)
        Coefficient of restitution, in (0, 1].
    model : {"specular", "seed"}
        Bounce model (module docstring).
    heading : float or array_like, optional
        Heading (rad) used by ``seed`` as the hop plane of a vertical impact; default: the
        patch's direction of steepest descent.

    Returns
    -------
    ndarray, shape (..., 3)
        Outgoing velocity (m/s); its speed is ``μ |v_in|``.
    """
    _check_model(model)
    v = np.asarray(v_in, dtype=float)
    n = np.asarray(normal, dtype=float)
    mu = np.asarray(mu, dtype=float)
    if v.shape[-1:] != (3,) or n.shape[-1:] != (3,):
        raise ValueError("v_in, normal: last axis must have length 3")
    if not np.all(np.isfinite(mu) & (mu > 0) & (mu <= 1)):
        raise ValueError("mu: coefficient of restitution must lie in (0, 1]")
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    v, n = np.broadcast_arrays(v, n)
    mu = mu[..., None]
    if model == "specular":
        vn = np.sum(v * n, axis=-1, keepdims=True)
        return mu * (v - 2.0 * vn * n)
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    vh = np.hypot(vx, vy)
    speed = np.sqrt(vh * vh + vz * vz)
    vertical = vh == 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        dx = vx / vh
        dy = vy / vh
        tiny = (vh > 0.0) & (vh < _TINY)
        if np.any(tiny):  # subnormal v_xy: vx / vh is not a unit direction, rescale first
            sc = np.maximum(np.abs(vx), np.abs(vy))
            ux, uy = vx / sc, vy / sc
            un = np.hypot(ux, uy)
            dx = np.where(tiny, ux / un, dx)
            dy = np.where(tiny, uy / un, dy)
    nh = np.hypot(n[..., 0], n[..., 1])
    if heading is not None:
        hd = np.broadcast_to(np.asarray(heading, dtype=float), vh.shape)
        fx, fy = np.cos(hd), np.sin(hd)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            flat = nh <= 1e-12
            fx = np.where(flat, 1.0, n[..., 0] / nh)
            fy = np.where(flat, 0.0, n[..., 1] / nh)
    dx = np.where(vertical, fx, dx)
    dy = np.where(vertical, fy, dy)
    gamma = np.arctan2(vz, vh)
    beta = np.arctan2(-(n[..., 0] * dx + n[..., 1] * dy), n[..., 2])
    g_out = -gamma + beta
    out_h = np.cos(g_out)
    res = mu * speed[..., None] * np.stack([out_h * dx, out_h * dy, np.sin(g_out)], axis=-1)
    rising = vz >= 0.0  # struck while still climbing: outside the rule, reflect
    if np.any(rising):
        vn = np.sum(v * n, axis=-1, keepdims=True)
        res = np.where(rising[..., None], mu * (v - 2.0 * vn * n), res)
    return res


def _bounce_one(v, n, mu, model, heading):
    """Scalar fast path of :func:`bounce_velocity` (tuples of floats, unit ``n``)."""
    vx, vy, vz = v
    nx, ny, nz = n
    if model == "specular":
        vn2 = 2.0 * (vx * nx + vy * ny + vz * nz)
        return (mu * (vx - vn2 * nx), mu * (vy - vn2 * ny), mu * (vz - vn2 * nz))
    if vz >= 0.0:  # struck while still climbing: outside the seed rule, reflect
        return _bounce_one(v, n, mu, "specular", heading)
    vh = math.hypot(vx, vy)
    speed = math.sqrt(vh * vh + vz * vz)
    if vh >= _TINY:
        dx, dy = vx / vh, vy / vh
    elif vh > 0.0:  # subnormal v_xy: rescale before normalising
        sc = max(abs(vx), abs(vy))
        un = math.hypot(vx / sc, vy / sc)
        dx, dy = vx / sc / un, vy / sc / un
    elif heading is not None:
        dx, dy = math.cos(heading), math.sin(heading)
    else:
        nh = math.hypot(nx, ny)
        dx, dy = (nx / nh, ny / nh) if nh > 1e-12 else (1.0, 0.0)
    g_out = -math.atan2(vz, vh) + math.atan2(-(nx * dx + ny * dy), nz)
    s = mu * speed
    c = s * math.cos(g_out)
    return (c * dx, c * dy, s * math.sin(g_out))


def impact_velocity(start, aim, gamma_i, gamma_f, g, launch_speed=None) -> np.ndarray:
    """Landing velocity of a hop from energy: speed ``√(V0² - 2gΔz)``, angle ``γ_f``.

    Thrust is lateral (ARCHITECTURE, physics conventions), so the speed at the aim depends only
    on the height gained; the guidance sets the direction: flight-path angle ``γ_f`` (negative),
    heading from ``start`` toward ``aim``.

    Parameters
    ----------
    start, aim : array_like, shape (3,)
        Launch and landing points (m).
    gamma_i : float
        Launch flight-path angle (rad); used for the default launch speed.
    gamma_f : float
        Impact flight-path angle (rad), negative.
    g : float
        Gravity (m/s²).
    launch_speed : float, optional
        Launch speed ``V0`` (m/s). Default: the exact ballistic speed
        :func:`hopmission.guidance.launch.ballistic_launch_speed`.

    Returns
    -------
    ndarray, shape (3,)
        Velocity at the aim point (m/s).

    Raises
    ------
    InfeasibleHop
        If the launch speed cannot climb to the aim.
    """
    _, dz, psi = hop_geometry(start, aim)
    v0 = ballistic_launch_speed(start, aim, gamma_i, g) if launch_speed is None else launch_speed
    v2 = float(v0) ** 2 - 2.0 * g * dz
    if v2 <= 0.0:
        raise InfeasibleHop(f"launch speed {float(v0):.3f} m/s cannot climb {dz:.3f} m to the aim")
    v = math.sqrt(v2)
    c = math.cos(gamma_f)
    return v * np.array([c * math.cos(psi), c * math.sin(psi), math.sin(gamma_f)])


def settle(terrain: Terrain, r_land, v_land, g, model="specular", stop_speed=1.0,
           max_bounces=50, label="hop", heading=None, samples=24) -> Bounces:
    """Bounce chain from the landing state until the robot settles (sections 2.1 and 5).

    At every impact the bounce rule (:func:`bounce_velocity`) gives the outgoing velocity on the
    impact patch, with that patch's restitution. If its speed is below ``stop_speed`` the robot
    stays at the impact point; otherwise it flies the ballistic arc (eq. (1), ``u_v = 0``) to
    the exact next contact (:meth:`Terrain.first_contact`).

    A bounce that starts on a shared edge or vertex and heads into a neighbouring patch that
    rises above its path (a concave corner) strikes that patch at once: this is recorded as a
    further impact at the same point (an arc of zero duration).

    Parameters
    ----------
    terrain : Terrain
        The surface.
    r_land : array_like, shape (3,)
        Landing point (m), on the terrain (within 1e-6 m; its height is snapped to the surface).
    v_land : array_like, shape (3,)
        Incoming velocity at landing (m/s), pointing into the terrain.
    g : float
        Gravity (m/s²), > 0.
    model : {"specular", "seed"}, optional
        Bounce model.
    stop_speed : float, optional
        The robot settles at the first impact that leaves it slower than this (m/s), ``>= 0``.
    max_bounces : int, optional
        At most this many flights after the landing, ``>= 0``.
    label : str, optional
        Names the hop in error messages.
    heading : float, optional
        Hop heading (rad) for a vertical landing under ``seed`` (see :func:`bounce_velocity`).
    samples : int, optional
        Points per drawn arc, ``>= 2``.

    Returns
    -------
    Bounces

    Raises
    ------
    TerrainExit
        ``"{label}: bounce {k} leaves the terrain at x=..., y=..."`` when the ``k``-th flight
        (k = 1 is the first bounce) leaves the terrain's horizontal extent, or the landing
        point is outside it.
    MissionError
        ``bounce.model``, ``bounce.stop_speed``, ``bounce.max_bounces`` out of range.
    ValueError
        Non-finite inputs, a landing point off the surface, a landing velocity not pointing
        into the terrain.
    """
    _check_model(model)
    try:
        stop = float(stop_speed)
    except (TypeError, ValueError):
        raise MissionError(f"bounce.stop_speed: expected a number, got {stop_speed!r}") from None
    if not (math.isfinite(stop) and stop >= 0.0):
        raise MissionError(f"bounce.stop_speed: must be a finite number >= 0, got {stop!r}")
    if isinstance(max_bounces, bool) or not isinstance(max_bounces, (int, np.integer)) \
            or max_bounces < 0:
        raise MissionError(f"bounce.max_bounces: must be an integer >= 0, got {max_bounces!r}")
    g = float(g)
    if not (math.isfinite(g) and g > 0.0):
        raise ValueError(f"g: must be a finite number > 0, got {g!r}")
    r = np.asarray(r_land, dtype=float)
    v = np.asarray(v_land, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise ValueError(f"{label}: r_land must be 3 finite numbers, got {r.tolist()}")
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{label}: v_land must be 3 finite numbers, got {v.tolist()}")
    samples = int(samples)
    if samples < 2:
        raise ValueError(f"samples: must be >= 2, got {samples}")
    x, y, z = r.tolist()
    vx, vy, vz = v.tolist()
    pts, pids, vins, vouts, times, flights, settled = _chain(
        terrain, x, y, z, vx, vy, vz, g, model, stop, max_bounces, label, heading, True
    )
    ts_unit = np.linspace(0.0, 1.0, samples)
    arcs = []
    for (ox, oy, oz), vo, t, end in flights:
        ts = ts_unit * t
        arc = np.empty((samples, 3))
        arc[:, 0] = ox + vo[0] * ts
        arc[:, 1] = oy + vo[1] * ts
        arc[:, 2] = oz + vo[2] * ts - 0.5 * g * ts * ts
        arc[-1] = end
        arcs.append(arc)
    impacts = np.array(pts)
    arrays = (impacts, np.array(pids, dtype=np.int64), np.array(vins), np.array(vouts),
              np.array(times), impacts[-1].copy(), *arcs)
    for a in arrays:
        a.setflags(write=False)
    return Bounces(
        impacts=arrays[0], patches=arrays[1], v_in=arrays[2], v_out=arrays[3], times=arrays[4],
        arcs=tuple(arcs), settle=arrays[5], settled=settled, model=model,
    )


def _chain(terrain, x, y, z, vx, vy, vz, g, model, stop, max_bounces, label, heading, keep):
    """The settle chain of :func:`settle` on plain floats (arguments already validated).

    ``keep=True``: returns ``(points, patches, v_in, v_out, times, flights, settled)``, lists of
    tuples, ``flights`` holding ``(start, v_out, duration, end)`` of each bounce flight.
    ``keep=False``: returns ``(landing point, settle point)`` only, for the drift scans of
    :mod:`hopmission.planner.choose` (the same arithmetic, so the same numbers).
    """
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed == 0.0:
        raise ValueError(f"{label}: v_land is zero")
    size = terrain._feature_size()
    # impact patch: the one the arc is over just before touching down (the approach side)
    vh = math.hypot(vx, vy)
    p = terrain._patch_xy(x, y)
    if p < 0:
        raise TerrainExit(f"{label}: the landing point x={x:.3f}, y={y:.3f} is outside the terrain")
    if vh > _VERTICAL * speed and terrain._edge_margin(p, x, y) < 1e-7:
        step = 1e-7 * size / vh
        q = terrain._patch_xy(x - vx * step, y - vy * step)
        if q >= 0:
            p = q
    zt = terrain._plane_z1(p, x, y)
    if abs(z - zt) > 1e-6 * (1.0 + abs(zt)):
        raise ValueError(f"{label}: r_land is {z - zt:+.3g} m from the terrain surface "
                         f"(z = {zt:.6f} at x={x:.3f}, y={y:.3f})")
    z = zt
    normals = terrain.normals
    mus = terrain.restitution
    n = tuple(normals[p].tolist())
    if vx * n[0] + vy * n[1] + vz * n[2] >= 0.0:
        raise ValueError(f"{label}: v_land does not point into the terrain at the landing point")
    hd = math.atan2(vy, vx) if vh > 0.0 else (None if heading is None else float(heading))
    here = (x, y, z)
    v_in = (vx, vy, vz)
    if keep:
        pts = [here]
        pids = [p]
        vins = [v_in]
        vouts = []
        times = [0.0]
        flights = []
    t_now = 0.0
    settled = False
    n_flights = 0
    contact_arc = terrain._hit_arc
    while True:
        vo = _bounce_one(v_in, n, float(mus[p]), model, hd)
        if keep:
            vouts.append(vo)
        so = math.sqrt(vo[0] * vo[0] + vo[1] * vo[1] + vo[2] * vo[2])
        if so < stop:
            settled = True
            break
        if n_flights >= max_bounces:
            break
        ox, oy, oz = here
        oh = math.hypot(vo[0], vo[1])
        if oh > 0.0:
            hd = math.atan2(vo[1], vo[0])
        corner = -1
        if oh > _VERTICAL * so and terrain._edge_margin(p, ox, oy) < 1e-7:
            # concave corner: does the departure head under a neighbouring patch?
            step = 1e-6 * size / oh
            q = terrain._patch_xy(ox + vo[0] * step, oy + vo[1] * step)
            if q >= 0 and q != p:
                nq = normals[q]
                if vo[0] * nq[0] + vo[1] * nq[1] + vo[2] * nq[2] < 0.0:
                    corner = q
        if corner >= 0:  # it strikes that patch at once, at the same point
            t, p = 0.0, corner
            v_in = vo
        else:
            hit, t_end, reason = contact_arc((ox, oy, oz, *vo, g), 0.0, None, p)
            if hit is None:
                k = n_flights + 1
                if reason == "exit":
                    ex, ey = ox + vo[0] * t_end, oy + vo[1] * t_end
                    raise TerrainExit(f"{label}: bounce {k} leaves the terrain at "
                                      f"x={ex:.3f}, y={ey:.3f}")
                raise TerrainExit(f"{label}: bounce {k} from x={ox:.3f}, y={oy:.3f} finds no "
                                  f"contact with the terrain")  # pragma: no cover
            t, p = hit
            here = (ox + vo[0] * t, oy + vo[1] * t, oz + vo[2] * t - 0.5 * g * t * t)
            v_in = (vo[0], vo[1], vo[2] - g * t)
        n_flights += 1
        t_now += t
        if keep:
            flights.append(((ox, oy, oz), vo, t, here))
            pts.append(here)
            pids.append(p)
            vins.append(v_in)
            times.append(t_now)
        n = tuple(normals[p].tolist())
    if keep:
        return pts, pids, vins, vouts, times, flights, settled
    return (x, y, z), here
