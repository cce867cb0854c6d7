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

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hopmission.guidance.launch import ballistic_launch_speed, hop_geometry

from ..errors import InfeasibleHop, MissionError, TerrainExit
from .body import Body
from .chain import (
    CAPPED,
    INVALID,
    LEFT,
    SETTLED,
    STATUS,
    Bounces,
    LandingState,
    SettleBatch,
    check_g,
    landing_arrays,
)
from .contact import (
    H_MIN,
    SLIP_REBOUND,
    TANGENTIAL_RESTITUTION,
    ContactLaw,
    RollStart,
    impulse,
    roll_out,
)
from .terrain import REASONS, SectionFieldError, Terrain, state3

__all__ = ["BounceModel", "BounceSettings", "Bounces", "MODELS", "SettleBatch", "STATUS",
           "LandingState", "bounce_velocity", "impact_velocity", "settle", "settle_ends",
           "settle_many"]

_VERTICAL = 1e-9  # |v_xy| <= _VERTICAL |v|: a vertical impact
_TINY = 1e-150  # below this |v_xy| (m/s) the horizontal direction is normalised after rescaling
_EDGE_NEAR = 1e-7  # barycentric margin under which an impact point counts as on a patch edge
_TAIL = 8  # settle_many finishes its last few unfinished chains with the scalar chain


# ------------------------------------------------------------------------------ bounce models
#
# Each formula is written once on components, in arithmetic that works on floats and on numpy
# arrays alike; the scalar rules (the settle chain's hot path) and the array rules call it.
# numpy's hypot and arctan2 may differ from the math module's in the last bit, which a long
# chain can amplify: the array rules use the math functions element-wise, so that both forms
# give the same numbers.


def _elementwise(f):
    u = np.frompyfunc(f, 2, 1)

    def g(a, b):
        return np.asarray(u(a, b), dtype=float)

    return g


_hypot = _elementwise(math.hypot)
_atan2 = _elementwise(math.atan2)


def _specular(vx, vy, vz, nx, ny, nz, mu):
    """``μ (v - 2 (v·n̂) n̂)`` on components (unit ``n̂``)."""
    vn2 = 2.0 * (vx * nx + vy * ny + vz * nz)
    return mu * (vx - vn2 * nx), mu * (vy - vn2 * ny), mu * (vz - vn2 * nz)


def _seed_out(vz, vh, speed, dx, dy, nx, ny, nz, mu, atan2, cos, sin):
    """The seed rule's bounce along the unit horizontal direction ``(dx, dy)``:
    ``γ' = -γ + β``, speed ``μ |v|`` (module docstring)."""
    g_out = -atan2(vz, vh) + atan2(-(nx * dx + ny * dy), nz)
    s = mu * speed
    c = s * cos(g_out)
    return c * dx, c * dy, s * sin(g_out)


def _specular_one(v, n, mu, heading):
    return _specular(*v, *n, mu)


def _specular_many(vx, vy, vz, nx, ny, nz, mu, heading):
    return _specular(vx, vy, vz, nx, ny, nz, mu)


def _seed_one(v, n, mu, heading):
    vx, vy, vz = v
    nx, ny, nz = n
    if vz >= 0.0:  # struck while still climbing: outside the seed rule, reflect
        return _specular(vx, vy, vz, nx, ny, nz, mu)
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
    return _seed_out(vz, vh, speed, dx, dy, nx, ny, nz, mu, math.atan2, math.cos, math.sin)


def _seed_many(vx, vy, vz, nx, ny, nz, mu, heading):
    vh = _hypot(vx, vy)
    speed = np.sqrt(vh * vh + vz * vz)
    with np.errstate(invalid="ignore", divide="ignore"):
        dx = vx / vh
        dy = vy / vh
        tiny = (vh > 0.0) & (vh < _TINY)
        if np.any(tiny):  # subnormal v_xy: vx / vh is not a unit direction, rescale first
            sc = np.where(tiny, np.maximum(np.abs(vx), np.abs(vy)), 1.0)
            ux, uy = vx / sc, vy / sc
            un = _hypot(ux, uy)
            dx = np.where(tiny, ux / un, dx)
            dy = np.where(tiny, uy / un, dy)
        vertical = vh == 0.0
        if np.any(vertical):
            nh = _hypot(nx, ny)
            flat = nh <= 1e-12
            fx = np.where(flat, 1.0, nx / nh)
            fy = np.where(flat, 0.0, ny / nh)
            if heading is not None:
                hd = np.broadcast_to(np.asarray(heading, dtype=float), np.shape(vh))
                given = ~np.isnan(hd)
                fx = np.where(given, np.cos(hd), fx)
                fy = np.where(given, np.sin(hd), fy)
            dx = np.where(vertical, fx, dx)
            dy = np.where(vertical, fy, dy)
    out = _seed_out(vz, vh, speed, dx, dy, nx, ny, nz, mu, _atan2, np.cos, np.sin)
    rising = vz >= 0.0  # struck while still climbing: outside the rule, reflect
    if np.any(rising):
        spec = _specular(vx, vy, vz, nx, ny, nz, mu)
        out = tuple(np.where(rising, s, o) for s, o in zip(spec, out, strict=True))
    return out


@dataclass(frozen=True, eq=False)
class BounceModel:
    """One bounce model: an impact rule of section 2.1 in its two forms (the same formulas),
    or a chain of its own (``impulse``, ``mujoco``: ``one`` and ``many`` None).

    Attributes
    ----------
    name : str
        The name in the mission file (``bounce.model``).
    one : callable
        ``one(v, n, mu, heading) -> (vx, vy, vz)``: one impact on tuples of floats (unit
        ``n``, ``heading`` in rad or None), the settle chain's hot path.
    many : callable
        ``many(vx, vy, vz, nx, ny, nz, mu, heading) -> (vx, vy, vz)``: component arrays
        (broadcast; unit normal; ``heading`` an array with nan for none, or None).
    summary : str
        One line for listings.
    chain : {"point", "impulse", "mujoco"}
        ``point``: the settle chain of this module applies ``one``/``many`` to a point robot;
        ``impulse``: the rigid-body impacts, spin and roll-out of
        :mod:`hopmission.planner.world.contact`; ``mujoco``: the MuJoCo engine
        (:mod:`hopmission.planner.world.mujoco_engine`, an optional extra).
    """

    name: str
    one: Callable | None
    many: Callable | None
    summary: str
    chain: str = "point"


#: The bounce models by name (module docstring); ``bounce.model`` of a mission is one of them.
MODELS: dict[str, BounceModel] = {
    m.name: m for m in (
        BounceModel("specular", _specular_one, _specular_many,
                    "reflection about the patch normal, speed × μ"),
        BounceModel("seed", _seed_one, _seed_many,
                    "the paper's rule: γ' = -γ + β in the vertical plane of the motion"),
        BounceModel("impulse", None, None,
                    "rigid-body impacts with Coulomb friction and spin, then a roll-out to rest",
                    "impulse"),
        BounceModel("mujoco", None, None,
                    "the MuJoCo contact engine on the terrain (the mujoco extra)", "mujoco"),
    )
}


def bounce_model(name) -> BounceModel:
    """The registered :class:`BounceModel` called ``name``.

    Raises
    ------
    SectionFieldError
        ``bounce.model: unknown model ...`` for a name not in :data:`MODELS`.
    """
    m = MODELS.get(name) if isinstance(name, str) else None
    if m is None:
        raise SectionFieldError("model", f"unknown model {name!r}; expected "
                                f"{' or '.join(repr(k) for k in MODELS)}", "bounce")
    return m


@dataclass(frozen=True)
class BounceSettings:
    """The knobs of the settle chain (sections 2.1 and 5), validated once.

    Attributes
    ----------
    model : str
        Bounce model, a key of :data:`MODELS`.
    stop_speed : float
        The robot settles at the first impact that leaves it slower than this (m/s), ``>= 0``.
    max_bounces : int
        At most this many flights after the landing, ``>= 0``.
    friction : float
        Coulomb coefficient of the ground (``impulse``, ``mujoco``), ``>= 0``.
    rolling_resistance : float
        Rolling-resistance torque over ``r N`` (``impulse``, ``mujoco``), ``>= 0``.
    tangential_restitution : float
        ``e_t`` of the ``impulse`` model, in [-1, 1] (:mod:`hopmission.planner.world.contact`).
    body : Body
        The robot as a rigid body (``impulse``: its inertia; ``mujoco``: shape, size, inertia).
    slip_rebound : float
        ``κ`` of the ``impulse`` model, in [0, 1]: normal speed gained at an impact per m/s of
        the contact point's slip (:mod:`hopmission.planner.world.contact`).

    Raises
    ------
    SectionFieldError
        ``bounce.model``, ``bounce.stop_speed``, ``bounce.max_bounces``, ``bounce.friction``,
        ``bounce.rolling_resistance``, ``bounce.tangential_restitution``,
        ``bounce.slip_rebound`` out of range.
    """

    model: str = "specular"
    stop_speed: float = 1.0
    max_bounces: int = 50
    friction: float = 0.5
    rolling_resistance: float = 0.2
    tangential_restitution: float = TANGENTIAL_RESTITUTION
    body: Body = Body()
    slip_rebound: float = SLIP_REBOUND

    def __post_init__(self):
        rule = bounce_model(self.model)
        try:
            stop = float(self.stop_speed)
        except (TypeError, ValueError):
            raise SectionFieldError("stop_speed", f"expected a number, got "
                                    f"{self.stop_speed!r}", "bounce") from None
        if not (math.isfinite(stop) and stop >= 0.0):
            raise SectionFieldError("stop_speed", f"must be a finite number >= 0, got {stop!r}",
                                    "bounce")
        mb = self.max_bounces
        if isinstance(mb, bool) or not isinstance(mb, (int, np.integer)) or mb < 0:
            raise SectionFieldError("max_bounces", f"must be an integer >= 0, got {mb!r}",
                                    "bounce")
        et = self.tangential_restitution
        if isinstance(et, bool) or not isinstance(et, (int, float, np.floating)) or not (
                math.isfinite(et) and -1.0 <= et <= 1.0):
            raise SectionFieldError("tangential_restitution", f"must be a number in [-1, 1], "
                                    f"got {et!r}", "bounce")
        object.__setattr__(self, "tangential_restitution", float(et))
        kr = self.slip_rebound
        if isinstance(kr, bool) or not isinstance(kr, (int, float, np.floating)) or not (
                math.isfinite(kr) and 0.0 <= kr <= 1.0):
            raise SectionFieldError("slip_rebound", f"must be a number in [0, 1], got {kr!r}",
                                    "bounce")
        object.__setattr__(self, "slip_rebound", float(kr))
        for name in ("friction", "rolling_resistance"):
            val = getattr(self, name)
            try:
                val = float(val)
            except (TypeError, ValueError):
                raise SectionFieldError(name, f"expected a number, got {val!r}",
                                        "bounce") from None
            if not (math.isfinite(val) and val >= 0.0):
                raise SectionFieldError(name, f"must be a finite number >= 0, got {val!r}",
                                        "bounce")
            object.__setattr__(self, name, val)
        if not isinstance(self.body, Body):
            raise TypeError(f"body: expected a Body, got {self.body!r}")
        object.__setattr__(self, "stop_speed", stop)
        object.__setattr__(self, "max_bounces", int(mb))
        object.__setattr__(self, "_rule", rule)
        k = self.body.inertia
        object.__setattr__(self, "_contact", ContactLaw(
            self.friction, self.rolling_resistance, 0.0 if k is None else 1.0 / k,
            self.tangential_restitution, self.slip_rebound))

    @property
    def rule(self) -> BounceModel:
        """The :class:`BounceModel` named by :attr:`model`."""
        return self._rule

    @property
    def contact(self) -> ContactLaw:
        """Friction, rolling resistance, inertia, tangential restitution and slip rebound of
        the ``impulse`` model."""
        return self._contact

    @classmethod
    def of(cls, settings, body=None) -> BounceSettings:
        """``settings`` itself, or a :class:`BounceSettings` with the ``model``, ``stop_speed``
        and ``max_bounces`` (and, where it has them, ``friction``, ``rolling_resistance`` and
        ``body``) of any object (a mission's ``bounce`` section); None gives the defaults.
        ``body``, when given, replaces the settings' own."""
        if settings is None:
            settings = cls()
        if isinstance(settings, cls):
            return settings if body is None or body == settings.body else \
                dataclasses.replace(settings, body=body)
        d = cls()
        return cls(settings.model, settings.stop_speed, settings.max_bounces,
                   getattr(settings, "friction", d.friction),
                   getattr(settings, "rolling_resistance", d.rolling_resistance),
                   getattr(settings, "tangential_restitution", d.tangential_restitution),
                   body if body is not None else getattr(settings, "body", d.body),
                   getattr(settings, "slip_rebound", d.slip_rebound))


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
    model : str
        Bounce model, a key of :data:`MODELS` (module docstring).
    heading : float or array_like, optional
        Heading (rad) used by ``seed`` as the hop plane of a vertical impact; default: the
        patch's direction of steepest descent.

    Returns
    -------
    ndarray, shape (..., 3)
        Outgoing velocity (m/s); its speed is ``μ |v_in|``.
    """
    rule = bounce_model(model)
    if rule.chain != "point":
        raise ValueError(f"bounce_velocity: {rule.name!r} is a rigid-body model, its impact "
                         f"needs the body's spin: use hopmission.planner.world.contact.impulse")
    v = np.asarray(v_in, dtype=float)
    n = np.asarray(normal, dtype=float)
    mu = np.asarray(mu, dtype=float)
    if v.shape[-1:] != (3,) or n.shape[-1:] != (3,):
        raise ValueError("v_in, normal: last axis must have length 3")
    if not np.all(np.isfinite(mu) & (mu > 0) & (mu <= 1)):
        raise ValueError("mu: coefficient of restitution must lie in (0, 1]")
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    v, n = np.broadcast_arrays(v, n)
    mu = np.broadcast_to(mu, v.shape[:-1])
    out = rule.many(v[..., 0], v[..., 1], v[..., 2], n[..., 0], n[..., 1], n[..., 2], mu,
                    heading)
    return np.stack(np.broadcast_arrays(*out), axis=-1)


def impact_velocity(start, aim, gamma_i, gamma_f, g, launch_speed=None) -> np.ndarray:
    """Landing velocity of a hop from energy: speed ``√(V0² - 2gΔz)``, angle ``γ_f``.

    Thrust is lateral (no work along the velocity), so the speed at the aim depends only on the
    height gained; the guidance sets the direction: flight-path angle ``γ_f`` (negative),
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


# ------------------------------------------------------------------------------ the settle chain


def _shifted(mu, shift):
    """Restitution ``μ + shift`` clipped to [0, 1] (a dispersed run's), ``μ`` when 0."""
    return mu if shift == 0.0 else min(max(mu + shift, 0.0), 1.0)


def _shift_of(value) -> float:
    """A scalar shift of :class:`LandingState` as a float, 0 for None."""
    return 0.0 if value is None else float(value)


def settle(terrain: Terrain, touchdown: LandingState, g, settings=None, *, label="hop",
           samples=24) -> Bounces:
    """Bounce chain from the landing state until the robot settles (sections 2.1 and 5).

    At every impact the bounce rule (:data:`MODELS`) gives the outgoing velocity on the
    impact patch, with that patch's restitution. If its speed is below ``stop_speed`` the robot
    stays at the impact point; otherwise it flies the ballistic arc (eq. (1), ``u_v = 0``) to
    the exact next contact (:meth:`Terrain.hit_arc`).

    A bounce that starts on a shared edge or vertex and heads into a neighbouring patch that
    rises above its path (a concave corner) strikes that patch at once: this is recorded as a
    further impact at the same point (an arc of zero duration).

    Parameters
    ----------
    terrain : Terrain
        The surface.
    touchdown : LandingState
        One landing: ``position`` and ``velocity`` of shape (3,), a scalar ``heading``
        (rad, the hop plane of a vertical landing under ``seed``, see
        :func:`bounce_velocity`), scalar restitution and friction shifts (a dispersed Monte
        Carlo run; ``friction_shift`` for ``impulse``); ``attitude`` and ``spin`` for the
        ``mujoco`` model only.
    g : float
        Gravity (m/s²), > 0.
    settings : BounceSettings, optional
        Model, stop speed and bounce cap (or any object with those three attributes, e.g. a
        mission's ``bounce``); default ``BounceSettings()``.
    label : str, optional
        Names the hop in error messages.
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
    SectionFieldError
        ``bounce.model``, ``bounce.stop_speed``, ``bounce.max_bounces`` out of range.
    ValueError
        Non-finite inputs, a landing point off the surface, a landing velocity not pointing
        into the terrain, an attitude or spin for an analytic model.
    """
    s = BounceSettings.of(settings)
    g = check_g(g)
    r = state3(touchdown.position, f"{label}: r_land")
    v = state3(touchdown.velocity, f"{label}: v_land")
    samples = int(samples)
    if samples < 2:
        raise ValueError(f"samples: must be >= 2, got {samples}")
    shift = _shift_of(touchdown.restitution_shift)
    if s.rule.chain == "mujoco":
        from . import mujoco_engine

        return mujoco_engine.trace_mujoco(
            terrain, dataclasses.replace(touchdown, position=r, velocity=v,
                                         restitution_shift=shift), g, s, label=label,
            engine=mujoco_engine.MujocoSettings(samples=samples))
    touchdown.check_point(s.model)
    heading = touchdown.heading
    if s.rule.chain == "impulse":
        return _impulse_record(terrain, r, v, g, s, label, heading, shift,
                               _shift_of(touchdown.friction_shift), samples)
    x, y, z = r.tolist()
    vx, vy, vz = v.tolist()
    chain = _chain(terrain, x, y, z, vx, vy, vz, g, s, label, heading, shift, True)
    return _record(chain, g, s, samples)


def _impulse_record(terrain, r, v, g, s, label, heading, shift, friction_shift, samples):
    """:func:`settle` of the ``impulse`` model: the batch chain of one run, traced."""
    tr: dict = {}
    sb = _settle_rows(terrain, r[None], v[None], g, s, label, heading, shift, friction_shift,
                      tr)
    err = sb.error(0)
    if err is not None:
        raise err
    chain = tuple(tr[k] for k in ("points", "patches", "v_in", "v_out", "times", "flights"))
    rollout = rollout_times = None
    if tr.get("rollout") is not None:
        rollout, rollout_times = tr["rollout"], tr["rollout_times"]
        rollout.setflags(write=False)
        rollout_times.setflags(write=False)
    return _record((*chain, bool(sb.settled[0])), g, s, samples, rollout, rollout_times)


def _record(chain, g, s, samples, rollout=None, rollout_times=None) -> Bounces:
    """The :class:`Bounces` of a traced chain ``(points, patches, v_in, v_out, times, flights,
    settled)`` (:func:`_chain`), its flights drawn with ``samples`` points each."""
    pts, pids, vins, vouts, times, flights, settled = chain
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
    impacts = np.array(pts, dtype=float)
    rest = impacts[-1].copy() if rollout is None else np.array(rollout[-1], dtype=float)
    arrays = (impacts, np.array(pids, dtype=np.int64), np.array(vins, dtype=float),
              np.array(vouts, dtype=float), np.array(times, dtype=float), rest, *arcs)
    for a in arrays:
        a.setflags(write=False)
    return Bounces(
        impacts=arrays[0], patches=arrays[1], v_in=arrays[2], v_out=arrays[3], times=arrays[4],
        arcs=tuple(arcs), settle=arrays[5], settled=settled, model=s.model, rollout=rollout,
        rollout_times=rollout_times,
    )


def rest_point(terrain: Terrain, chain, raise_=0.0) -> np.ndarray:
    """Where the robot rests after ``chain`` (a :class:`Bounces` or a row of
    :class:`SettleBatch`): its settle point, put on the ground (``terrain`` raised by
    ``raise_``, m) when it settled at its landing point without bouncing -- the flight's contact
    is located to its event tolerance, a nanometre above or below, and the next hop must start
    on the ground; a bounced chain's contact is exact and kept as it is."""
    st = np.asarray(chain.settle, dtype=float)
    if int(chain.bounces) == 0:
        z = float(terrain.height(st[:1], st[1:2])[0]) + float(raise_)
        st = np.array([st[0], st[1], z])
    return st


def settle_ends(terrain: Terrain, touchdown: LandingState, g, settings: BounceSettings, *,
                label="hop"):
    """``(landing point, settle point)`` of :func:`settle` as tuples of floats, without the
    record: the same arithmetic, so the same numbers, for scans over many landings.

    Arguments as :func:`settle` (``touchdown.position``, ``touchdown.velocity`` sequences of 3
    finite floats, ``g > 0`` and ``settings`` a :class:`BounceSettings`, not checked again).
    Raises as :func:`settle`.
    """
    shift = _shift_of(touchdown.restitution_shift)
    if settings.rule.chain != "point":
        one = dataclasses.replace(
            touchdown, position=[touchdown.position], velocity=[touchdown.velocity],
            restitution_shift=shift, friction_shift=_shift_of(touchdown.friction_shift),
            attitude=None if touchdown.attitude is None else [touchdown.attitude],
            spin=None if touchdown.spin is None else [touchdown.spin],
            tilt=None if touchdown.tilt is None else [touchdown.tilt])
        sb = settle_many(terrain, one, g, settings, label=label)
        err = sb.error(0)
        if err is not None:
            raise err
        return tuple(sb.landing[0].tolist()), tuple(sb.settle[0].tolist())
    touchdown.check_point(settings.model)
    x, y, z = touchdown.position
    vx, vy, vz = touchdown.velocity
    return _chain(terrain, x, y, z, vx, vy, vz, g, settings, label, touchdown.heading, shift,
                  False)


def _landing_patch(terrain, x, y, vx, vy, vh, speed):
    """Impact patch of a landing: the one the arc is over just before touching down (the
    approach side of a shared edge); -1 outside the terrain."""
    p = terrain.patch_id(x, y)
    if p >= 0 and vh > _VERTICAL * speed and terrain.edge_margin(p, x, y) < _EDGE_NEAR:
        step = 1e-7 * terrain.feature_size / vh
        q = terrain.patch_id(x - vx * step, y - vy * step)
        if q >= 0:
            p = q
    return p


def _exit_message(label, k, reason, ox, oy, vox, voy, t_end):
    if reason == "exit":
        return (f"{label}: bounce {k} leaves the terrain at x={ox + vox * t_end:.3f}, "
                f"y={oy + voy * t_end:.3f}")
    return f"{label}: bounce {k} from x={ox:.3f}, y={oy:.3f} finds no contact with the terrain"


def _chain_landing(terrain, x, y, z, vx, vy, vz, label):
    """The checked landing of :func:`_chain`: ``(patch, z on it, its normal, |v_xy|)``."""
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed == 0.0:
        raise ValueError(f"{label}: v_land is zero")
    vh = math.hypot(vx, vy)
    p = _landing_patch(terrain, x, y, vx, vy, vh, speed)
    if p < 0:
        raise TerrainExit(f"{label}: the landing point x={x:.3f}, y={y:.3f} is outside the terrain")
    zt = terrain.plane_height(p, x, y)
    if abs(z - zt) > 1e-6 * (1.0 + abs(zt)):
        raise ValueError(f"{label}: r_land is {z - zt:+.3g} m from the terrain surface "
                         f"(z = {zt:.6f} at x={x:.3f}, y={y:.3f})")
    n = tuple(terrain.normals[p].tolist())
    if vx * n[0] + vy * n[1] + vz * n[2] >= 0.0:
        raise ValueError(f"{label}: v_land does not point into the terrain at the landing point")
    return p, zt, n, vh


def _corner(terrain, size, p, ox, oy, vo, oh, so):
    """The neighbouring patch a departure from ``(ox, oy)`` on patch ``p`` with velocity
    ``vo`` (horizontal speed ``oh``, speed ``so``) strikes at once (a concave corner), or -1;
    ``size`` is the terrain's feature size (m)."""
    if oh > _VERTICAL * so and terrain.edge_margin(p, ox, oy) < _EDGE_NEAR:
        # concave corner: does the departure head under a neighbouring patch?
        step = 1e-6 * size / oh
        q = terrain.patch_id(ox + vo[0] * step, oy + vo[1] * step)
        if q >= 0 and q != p:
            nq = terrain.normals[q]
            if vo[0] * nq[0] + vo[1] * nq[1] + vo[2] * nq[2] < 0.0:
                return q
    return -1


def _chain(terrain, x, y, z, vx, vy, vz, g, s, label, heading, shift, keep):
    """The settle chain of :func:`settle` on plain floats (arguments already validated).

    ``keep=True``: returns ``(points, patches, v_in, v_out, times, flights, settled)``, lists of
    tuples, ``flights`` holding ``(start, v_out, duration, end)`` of each bounce flight.
    ``keep=False``: returns ``(landing point, settle point)`` only (:func:`settle_ends`).
    """
    p, z, n, vh = _chain_landing(terrain, x, y, z, vx, vy, vz, label)
    stop = s.stop_speed
    max_bounces = s.max_bounces
    bounce = s.rule.one
    size = terrain.feature_size
    normals = terrain.normals
    mus = terrain.restitution
    hd = math.atan2(vy, vx) if vh > 0.0 else (None if heading is None else float(heading))
    here = (x, y, z)
    v_in = (vx, vy, vz)
    if keep:
        pts, pids, vins, vouts, times, flights = [here], [p], [v_in], [], [0.0], []
    t_now = 0.0
    settled = False
    n_flights = 0
    contact_arc = terrain.hit_arc
    while True:
        vo = bounce(v_in, n, _shifted(float(mus[p]), shift), hd)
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
        corner = _corner(terrain, size, p, ox, oy, vo, oh, so)
        if corner >= 0:  # it strikes that patch at once, at the same point
            t, p = 0.0, corner
            v_in = vo
        else:
            hit, t_end, reason = contact_arc((ox, oy, oz, *vo, g), 0.0, None, p)
            if hit is None:
                raise TerrainExit(_exit_message(label, n_flights + 1, reason, ox, oy, vo[0],
                                                vo[1], t_end))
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


# ------------------------------------------------------------------------------ many at once

def _corners(terrain, p, x, y, ox, oy, oz, so):
    """Per departure from ``(x, y)`` on patch ``p`` with velocity ``(ox, oy, oz)`` (speed
    ``so``): the neighbouring patch it strikes at once (a concave corner: it starts on a shared
    edge and heads under that patch), or -1."""
    corner = np.full(len(p), -1, dtype=np.int64)
    cand = (terrain.edge_margins(p, x, y) < _EDGE_NEAR).nonzero()[0]
    if cand.size:
        oh = _hypot(ox[cand], oy[cand])
        up = oh > _VERTICAL * so[cand]
        cand, oh = cand[up], oh[up]
    if cand.size:
        step = 1e-6 * terrain.feature_size / oh
        q = terrain.patch_at(x[cand] + ox[cand] * step, y[cand] + oy[cand] * step)
        nq = terrain.normals[np.maximum(q, 0)]
        strike = (q >= 0) & (q != p[cand]) & (
            ox[cand] * nq[:, 0] + oy[cand] * nq[:, 1] + oz[cand] * nq[:, 2] < 0.0)
        corner[cand[strike]] = q[strike]
    return corner


def _flights(terrain, idx, x, y, z, p, o, g, corner, number, label, fail):
    """One bounce flight of every run from ``(x, y, z)`` on patch ``p`` with velocity ``o``
    (three component arrays), to its exact next contact (:meth:`Terrain.hit_arcs`), or, where
    ``corner >= 0``, a strike on that neighbouring patch at once. ``x, y, z, p`` are updated
    in place; a run whose flight leaves the terrain fails (``number``: each run's bounce
    number, for the message). Returns ``(t, vz, alive)``: flight times (s), vertical
    velocities at the contact (m/s), and the runs still going."""
    ox, oy, oz = o
    fly = corner < 0
    t = np.zeros(idx.size)
    vz = np.array(oz, dtype=float)
    alive = np.ones(idx.size, dtype=bool)
    f = fly.nonzero()[0]
    if f.size:
        h = terrain.hit_arcs((x[f], y[f], z[f]), (ox[f], oy[f], oz[f]), g, p[f])
        miss = h.patch < 0
        if miss.any():
            m = f[miss]
            fail(idx[m], LEFT, [
                _exit_message(label, int(k), REASONS[rr], a, b, c, d, te)
                for k, a, b, c, d, te, rr in zip(number[m], x[m], y[m], ox[m], oy[m],
                                                 h.t_end[miss], h.reason[miss], strict=True)])
            alive[m] = False
        th = np.where(miss, 0.0, h.t)
        t[f] = th
        x[f] = x[f] + ox[f] * th
        y[f] = y[f] + oy[f] * th
        z[f] = z[f] + oz[f] * th - 0.5 * g * th * th
        vz[f] = oz[f] - g * th
        p[f] = np.where(miss, p[f], h.patch)
    p[~fly] = corner[~fly]
    return t, vz, alive


class _Rows:
    """The result arrays of a batch of ``N`` settle chains, filled as the chains end."""

    def __init__(self, r):
        n = len(r)
        self.status = np.full(n, SETTLED, dtype=np.int8)
        self.reason: list = [None] * n
        self.bounces = np.zeros(n, dtype=np.int64)
        self.out = np.full((n, 3), np.nan)
        self.duration = np.full(n, np.nan)
        self.landing = r.copy()

    def fail(self, rows, code, messages):
        """Runs ``rows`` fail with status ``code`` and one message each."""
        for i, msg in zip(rows.tolist(), messages, strict=True):
            self.status[i] = code
            self.reason[i] = msg

    def end(self, rows, points, bounces, duration):
        """Runs ``rows`` end at ``points`` after ``bounces`` flights and ``duration`` (s)."""
        self.out[rows] = points
        self.bounces[rows] = bounces
        self.duration[rows] = duration

    def batch(self) -> SettleBatch:
        """The finished :class:`SettleBatch` (its arrays read-only)."""
        for a in (self.landing, self.out, self.bounces, self.duration, self.status):
            a.setflags(write=False)
        return SettleBatch(landing=self.landing, settle=self.out, bounces=self.bounces,
                           duration=self.duration, status=self.status,
                           reason=tuple(self.reason))


def _impact(v, w, nrm, e, c, fr, g, stop):
    """One ``impulse`` impact of every run: ``(v', w', |v'|, rest, low)``, ``rest`` where the
    run settles, ``low`` where the bounce would rise less than :data:`.contact.H_MIN` (its
    decaying bounces then end in one plastic impact, and the run rolls out)."""
    vo, wo = impulse(v.T, w.T, nrm.T, e, c, fr)
    vo = np.stack(vo, axis=1)
    wo = np.stack(wo, axis=1)
    so = np.linalg.norm(vo, axis=1)
    vn = np.sum(vo * nrm, axis=1)
    rest = so < stop
    low = ~rest & (vn * vn < 2.0 * g * nrm[:, 2] * H_MIN)
    if low.any():  # the decaying bounces that follow: one plastic impact, then the ground
        vl = vo[low] - 2.0 * vn[low, None] * nrm[low]
        vp, wp = impulse(vl.T, wo[low].T, nrm[low].T, 0.0, c, fr[low])
        vo[low] = np.stack(vp, axis=1)
        wo[low] = np.stack(wp, axis=1)
    return vo, wo, so, rest, low


def _impulse_rows(terrain, idx, x, y, z, v, p, g, s, shifts, label, rows, trace):
    """The ``impulse`` chains of the validated landings ``idx`` (:mod:`.contact`), all at once:
    one impact of every unfinished run per step, then every roll-out together. ``shifts`` are
    the runs' restitution shifts and friction coefficients; fills ``rows`` (:class:`_Rows`)."""
    sh, fr = shifts
    c = s.contact
    mus = terrain.restitution
    normals = terrain.normals
    stop = s.stop_speed
    w = np.zeros_like(v)
    t_now = np.zeros(idx.size)
    flights = np.zeros(idx.size, dtype=np.int64)
    rolls = []
    shifted = bool(np.any(sh != 0.0))
    if trace is not None:
        trace.update(points=[], patches=[], v_in=[], v_out=[], times=[], flights=[])
    for k in range(s.max_bounces + 1):
        if not idx.size:
            break
        nrm = normals[p]
        e = mus[p]
        if shifted:
            e = np.where(sh == 0.0, e, np.clip(e + sh, 0.0, 1.0))
        vo, wo, so, rest, low = _impact(v, w, nrm, e, c, fr, g, stop)
        if low.any():
            rolls.append((idx[low], x[low], y[low], vo[low], wo[low], p[low], t_now[low],
                          flights[low], fr[low]))
        if trace is not None:
            trace["points"].append((x[0], y[0], z[0]))
            trace["patches"].append(int(p[0]))
            trace["v_in"].append(tuple(v[0]))
            trace["times"].append(float(t_now[0]))
            trace["v_out"].append(tuple(vo[0]))
        capped = ~rest & ~low & (k == s.max_bounces)
        if capped.any():
            rows.status[idx[capped]] = CAPPED
        end = rest | capped
        if end.any():
            rows.end(idx[end], np.stack([x[end], y[end], z[end]], axis=1), flights[end],
                     t_now[end])
        go = ~(end | low)
        if not go.all():
            idx, x, y, z, p, w, t_now, flights, vo, wo, so, sh, fr = (
                a[go] for a in (idx, x, y, z, p, w, t_now, flights, vo, wo, so, sh, fr))
        if not idx.size:
            break
        ox_, oy_, oz_ = vo[:, 0], vo[:, 1], vo[:, 2]
        corner = _corners(terrain, p, x, y, ox_, oy_, oz_, so)
        start = (x[0], y[0], z[0]) if trace is not None else None
        t, vz, alive = _flights(terrain, idx, x, y, z, p, vo.T, g, corner, flights + 1, label,
                                rows.fail)
        v = vo.copy()
        v[:, 2] = vz
        if trace is not None and alive[0]:
            trace["flights"].append((start, tuple(vo[0]), float(t[0]), (x[0], y[0], z[0])))
        t_now = t_now + t
        flights = flights + 1
        w = wo
        if not alive.all():
            idx, x, y, z, v, w, p, t_now, flights, sh, fr = (
                a[alive] for a in (idx, x, y, z, v, w, p, t_now, flights, sh, fr))
    if rolls:
        _roll_rows(terrain, rolls, g, s, label, rows, trace)


def _roll_rows(terrain, rolls, g, s, label, rows, trace):
    """Every roll-out of :func:`_impulse_rows` at once (:func:`.contact.roll_out`): ``rolls``
    holds, per impact step, the runs that went to the ground there."""
    ri, rx, ry, rv, rw, rp, rt, rf, rfr = (np.concatenate(a) for a in zip(*rolls, strict=True))
    ro = roll_out(terrain, RollStart(rx, ry, rv, rw, rp, friction=rfr), g, s.contact,
                  s.stop_speed, path=trace is not None)
    rows.end(ri, ro.point, rf, rt + ro.time)
    rows.status[ri[ro.code == 1]] = CAPPED
    gone = (ro.code == 2).nonzero()[0]
    if gone.size:
        rows.end(ri[gone], np.nan, 0, np.nan)
        rows.fail(ri[gone], LEFT, [f"{label}: the roll-out after bounce {int(rf[i])} leaves "
                                   f"the terrain at x={ro.point[i, 0]:.3f}, "
                                   f"y={ro.point[i, 1]:.3f}" for i in gone.tolist()])
    if trace is not None:
        trace["rollout"] = ro.path
        trace["rollout_times"] = ro.path_times


def settle_many(terrain: Terrain, touchdown: LandingState, g, settings=None, *,
                label="hop", record=False) -> SettleBatch:
    """:func:`settle` for ``N`` landing states at once, with numpy over the runs.

    The chains advance together, one impact of every unfinished run per step (a loop over the
    bounce index, not over the runs): the same bounce rule (:data:`MODELS`, the array form),
    the same landing-patch, concave-corner and stop tests, and the batched exact contact search
    :meth:`Terrain.hit_arcs`; settle points agree with :func:`settle` to rounding.

    Parameters
    ----------
    terrain : Terrain
        The surface.
    touchdown : LandingState
        ``N`` landings: ``position`` (m) and ``velocity`` (m/s) of shape (N, 3), as in
        :func:`settle`; ``heading`` (rad, float or shape (N,)) of a vertical landing under
        ``seed``; per-run ``restitution_shift`` (every patch's μ, clipped to [0, 1]) and
        ``friction_shift`` (kept >= 0; ``impulse``, ``mujoco`` runs every chain with
        ``settings.friction``), floats or shape (N,); ``attitude``, ``spin`` for ``mujoco``.
    g : float
        Gravity (m/s²), > 0.
    settings : BounceSettings, optional
        As in :func:`settle`.
    label : str, optional
        Names the hop in the failure messages.
    record : bool, optional
        Also keep every run's whole chain (:attr:`SettleBatch.records`, for a recording): each
        run is then traced by :func:`settle` (the same chain, its flights drawn), one after
        another.

    Returns
    -------
    SettleBatch
        A run that :func:`settle` would fail on has status ``left_terrain`` / ``invalid`` and
        the same message in ``reason``; the other runs are unaffected.

    Raises
    ------
    SectionFieldError
        Bad ``settings``.
    ValueError
        ``g``, arrays not of shape (N, 3), an attitude or spin for an analytic model.
    """
    s = BounceSettings.of(settings)
    g = check_g(g)
    r, v = landing_arrays(touchdown.position, touchdown.velocity)
    if record:
        return _traced_rows(terrain, dataclasses.replace(touchdown, position=r, velocity=v), g,
                            s, label)
    if s.rule.chain == "mujoco":
        from . import mujoco_engine

        return mujoco_engine.settle_mujoco(
            terrain, dataclasses.replace(touchdown, position=r, velocity=v), g, s, label=label)
    touchdown.check_point(s.model)
    return _settle_rows(terrain, r, v, g, s, label, touchdown.heading,
                        touchdown.restitution_shift, touchdown.friction_shift, None)


def _traced_rows(terrain, touchdown, g, s, label):
    """:func:`settle_many` with ``record``: every run's chain by :func:`settle`, a failure
    (:class:`TerrainExit`, a bad landing state) kept in its row as :func:`settle_many` keeps
    it; a :class:`MissionError` (the settings, or the engine missing) is raised."""
    r = touchdown.position
    rows = _Rows(r)
    records = [None] * len(r)
    for i in range(len(r)):
        try:
            b = settle(terrain, touchdown.row(i), g, s, label=label)
        except TerrainExit as exc:
            rows.fail(np.array([i]), LEFT, [str(exc)])
            continue
        except MissionError:  # the settings, not the run: as settle_many raises it
            raise
        except ValueError as exc:
            rows.fail(np.array([i]), INVALID, [str(exc)])
            continue
        records[i] = b
        rows.landing[i] = b.impacts[0]
        rows.end(i, b.settle, b.bounces, b.duration)
        rows.status[i] = SETTLED if b.settled else CAPPED
    return dataclasses.replace(rows.batch(), records=tuple(records))


def _valid_landings(terrain, r, v, label, rows):
    """The landings of a batch that :func:`settle` would accept: ``(idx, x, y, z, vx, vy, vz,
    vh, p, nrm)``, their rows, points snapped onto their impact patches ``p``, velocities,
    horizontal speeds and patch normals; the others fail in ``rows``, with the messages of
    :func:`settle`, and ``rows.landing`` takes the snapped heights."""
    fail = rows.fail
    fin_r = np.isfinite(r).all(axis=1)
    fin_v = np.isfinite(v).all(axis=1)
    bad = (~fin_r).nonzero()[0]
    fail(bad, INVALID, [f"{label}: r_land must be 3 finite numbers, got {r[i].tolist()}"
                        for i in bad])
    bad = (fin_r & ~fin_v).nonzero()[0]
    fail(bad, INVALID, [f"{label}: v_land must be 3 finite numbers, got {v[i].tolist()}"
                        for i in bad])
    idx = (fin_r & fin_v).nonzero()[0]
    x, y, z = (r[idx, q] for q in range(3))
    vx, vy, vz = (v[idx, q] for q in range(3))
    speed = np.sqrt(vx * vx + vy * vy + vz * vz)
    zero = speed == 0.0
    fail(idx[zero], INVALID, [f"{label}: v_land is zero"] * int(zero.sum()))
    keep = ~zero
    idx, x, y, z, vx, vy, vz, speed = (a[keep] for a in (idx, x, y, z, vx, vy, vz, speed))
    size = terrain.feature_size
    # impact patch: the one the arc is over just before touching down (the approach side)
    vh = _hypot(vx, vy)
    p = terrain.patch_at(x, y)
    outside = p < 0
    fail(idx[outside], LEFT, [f"{label}: the landing point x={a:.3f}, y={b:.3f} is outside the "
                              f"terrain" for a, b in zip(x[outside], y[outside], strict=True)])
    keep = ~outside
    idx, x, y, z, vx, vy, vz, speed, vh, p = (a[keep] for a in
                                              (idx, x, y, z, vx, vy, vz, speed, vh, p))
    edge = vh > _VERTICAL * speed
    if edge.any():
        e = edge.nonzero()[0]
        e = e[terrain.edge_margins(p[e], x[e], y[e]) < _EDGE_NEAR]
        if e.size:
            step = 1e-7 * size / vh[e]
            q = terrain.patch_at(x[e] - vx[e] * step, y[e] - vy[e] * step)
            p[e] = np.where(q >= 0, q, p[e])
    zt = terrain.plane_heights(p, x, y)
    off = np.abs(z - zt) > 1e-6 * (1.0 + np.abs(zt))
    fail(idx[off], INVALID, [f"{label}: r_land is {a - b:+.3g} m from the terrain surface "
                             f"(z = {b:.6f} at x={c:.3f}, y={d:.3f})"
                             for a, b, c, d in zip(z[off], zt[off], x[off], y[off], strict=True)])
    nrm = terrain.normals[p]
    into = vx * nrm[:, 0] + vy * nrm[:, 1] + vz * nrm[:, 2] < 0.0
    away = ~off & ~into
    fail(idx[away], INVALID, [f"{label}: v_land does not point into the terrain at the landing "
                              f"point"] * int(away.sum()))
    keep = ~off & into
    idx, x, y, vx, vy, vz, vh, p, nrm = (a[keep] for a in (idx, x, y, vx, vy, vz, vh, p, nrm))
    z = zt[keep]
    rows.landing[idx, 2] = z
    return idx, x, y, z, vx, vy, vz, vh, p, nrm


def _settle_rows(terrain, r, v, g, s, label, heading, restitution_shift, friction_shift,
                 trace):
    """The body of :func:`settle_many` (arguments checked); ``trace``, a dict for one run of
    the ``impulse`` model, is filled with its impacts and roll-out for :func:`settle`."""
    n = len(r)
    shift = np.zeros(n) if restitution_shift is None else \
        np.broadcast_to(np.asarray(restitution_shift, dtype=float), (n,))
    hd0 = np.full(n, np.nan) if heading is None else \
        np.broadcast_to(np.asarray(heading, dtype=float), (n,)).copy()
    rows = _Rows(r)
    idx, x, y, z, vx, vy, vz, vh, p, nrm = _valid_landings(terrain, r, v, label, rows)
    if s.rule.chain == "impulse":
        fr = np.full(idx.size, s.friction) if friction_shift is None else np.maximum(
            s.friction + np.broadcast_to(np.asarray(friction_shift, dtype=float), (n,))[idx],
            0.0)
        _impulse_rows(terrain, idx, x, y, z, np.stack([vx, vy, vz], axis=1), p, g, s,
                      (shift[idx], fr), label, rows, trace)
        return rows.batch()
    idx = _point_rows(terrain, (idx, x, y, z, vx, vy, vz, vh, p, nrm), g, s, label,
                      (hd0, shift), rows)
    for i in idx.tolist():  # the last few chains: the scalar chain (the same numbers), from the
        # landing, is cheaper than numpy steps over a handful of runs
        hd_i = None if math.isnan(hd0[i]) else float(hd0[i])
        try:
            c = _chain(terrain, *r[i].tolist(), *v[i].tolist(), g, s, label, hd_i,
                       float(shift[i]), True)
        except TerrainExit as exc:
            rows.fail(np.array([i]), LEFT, [str(exc)])
            continue
        pts, _, _, _, times, flights, settled = c
        rows.end(i, pts[-1], len(flights), times[-1])
        rows.status[i] = SETTLED if settled else CAPPED
    return rows.batch()


def _point_rows(terrain, landings, g, s, label, given, rows):
    """The chains of a point-robot model (``specular``, ``seed``) from the validated
    ``landings`` of :func:`_valid_landings`, all at once, until at most :data:`_TAIL` are left;
    ``given`` holds every run's heading (nan: none) and restitution shift. Returns the rows
    left, to be finished by the scalar chain from their landings."""
    idx, x, y, z, vx, vy, vz, vh, p, nrm = landings
    hd0, shift = given
    normals = terrain.normals
    mus = terrain.restitution
    # the horizontal velocity of the last flight that had one: its direction is the heading
    # of a vertical impact (seed); nan until there is one (then the ``heading`` given)
    hx = np.where(vh > 0.0, vx, np.nan)
    hy = np.where(vh > 0.0, vy, np.nan)
    sh = shift[idx]
    shifted = bool(np.any(sh != 0.0))
    t_now = np.zeros(idx.size)
    stop = s.stop_speed
    many = s.rule.many
    for k in range(s.max_bounces + 1):
        if idx.size <= _TAIL:
            break
        mu = mus[p]
        if shifted:
            mu = np.where(sh == 0.0, mu, np.clip(mu + sh, 0.0, 1.0))
        hd = None
        vert = ((vx == 0.0) & (vy == 0.0)).nonzero()[0]
        if vert.size:
            hd = np.full(idx.size, np.nan)
            known = ~np.isnan(hx[vert])
            w = vert[known]
            hd[w] = _atan2(hy[w], hx[w])
            w = vert[~known]
            hd[w] = hd0[idx[w]]
        ox_, oy_, oz_ = many(vx, vy, vz, nrm[:, 0], nrm[:, 1], nrm[:, 2], mu, hd)
        so = np.sqrt(ox_ * ox_ + oy_ * oy_ + oz_ * oz_)
        done = so < stop
        if k == s.max_bounces:
            rows.status[idx[~done]] = CAPPED
            done[:] = True
        if done.any():
            rows.end(idx[done], np.stack([x[done], y[done], z[done]], axis=1), k, t_now[done])
            go = ~done
            idx, x, y, z, p, hx, hy, sh, t_now = (a[go] for a in
                                                  (idx, x, y, z, p, hx, hy, sh, t_now))
            ox_, oy_, oz_, so = ox_[go], oy_[go], oz_[go], so[go]
            if idx.size == 0:
                break
        moving = (ox_ != 0.0) | (oy_ != 0.0)
        hx = np.where(moving, ox_, hx)
        hy = np.where(moving, oy_, hy)
        corner = _corners(terrain, p, x, y, ox_, oy_, oz_, so)
        t, vz, alive = _flights(terrain, idx, x, y, z, p, (ox_, oy_, oz_), g, corner,
                                np.full(idx.size, k + 1), label, rows.fail)
        vx, vy = ox_, oy_
        t_now = t_now + t
        if not alive.all():
            idx, x, y, z, vx, vy, vz, p, hx, hy, sh, t_now = (
                a[alive] for a in (idx, x, y, z, vx, vy, vz, p, hx, hy, sh, t_now))
        nrm = normals[p]
    return idx
