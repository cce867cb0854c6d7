"""High-fidelity settle chains: the bouncing, sliding and rolling of a rigid body in MuJoCo.

The analytic bounce models of :mod:`.bounce` treat an impact as instantaneous. This module
simulates the robot as a rigid sphere or cube (:class:`~.body.Body`) on the terrain with MuJoCo's
soft-contact solver, from the landing state until the robot comes to rest by the paper's stop
rule, and reports where. It serves as the ``mujoco`` bounce model, as the verification of a
plan's predicted settle points, and as an oracle for the analytic models.

MuJoCo is an optional dependency: importing this module never needs it; :func:`available` tells
whether it is installed, and every function that simulates raises :class:`MujocoMissing`
without it.

Contact model and restitution calibration
-----------------------------------------
A contact is MuJoCo's soft constraint: a spring-damper acting on the penetration ``x``,
``ẍ = -K x - B ẋ``, with a constant impedance ``solimp = (0.99, 0.99, 0.001, 0.5, 2)`` so the
law is linear (the rebound ratio does not depend on the impact speed) and the reference
acceleration is followed to 1 %. The time step is fixed at ``TIMESTEP = 1e-4`` s and the
contact's natural time constant at ``TIMECONST = 1/ω₀ = 5e-4`` s (``K = ω₀²``, ``ω₀ = 2000``
rad/s, five time steps): an impact lasts about ``π/ω₀ ≈ 1.6`` ms (16 steps) whatever the
restitution, and penetrates ``≈ v/ω₀`` (7 mm at 13.4 m/s). The damping ratio ``ζ`` (``B = 2 ζ
ω₀``) is the one free parameter, found by bisection for each restitution target ``e``:

1. a body of the given shape resting face-down on a level plane is given a vertical impact
   speed ``v`` at the instant of touching (its lowest point ``DELTA0 = 1e-6`` m into the
   plane, the state every simulated impact starts from, below);
2. it is stepped until the contact is released, and the rebound speed at the touching height
   ``√(v_z² + 2 g Δz)`` divided by ``v`` is the measured restitution (the ratio of the apex
   height to ``v²/2g``, square-rooted);
3. ``ζ`` is bisected on ``[0, 2.4]`` (beyond, ``B · TIMESTEP > 1`` and the damper reverses the
   velocity within a step) until the mean of the restitution measured at 1 and 20 m/s
   equals ``e`` (``ζ = 0`` is undamped; a body still in contact after 30 contact times counts
   as ``e = 0``);
4. the restitution is then measured at 1, 5, 13.39 and 20 m/s; the calibration fails with a
   :class:`RuntimeError` naming the numbers unless each is within 0.01 of ``e``.

MuJoCo's positive ``solref = (timeconst, dampratio)`` form is not used, although it describes
the same spring-damper: at a fixed ``timeconst`` its ``dampratio`` sets the stiffness, not the
damping (``K ∝ 1/(timeconst · dampratio)²``), so one time constant cannot give both short
contacts at low restitution (the gravity impulse during a long contact biases a slow impact's
rebound by several hundredths) and stable ones at high restitution (``e = 0.9`` needs a spring
too stiff for the step). The direct form ``solref = (-K, -B)`` is used with ``K`` fixed:
:class:`Calibration` reports ``timeconst = 1/ω₀`` and ``dampratio = ζ``.

Every simulated impact from a flight starts like the calibration's: a contact that will begin
within the next step is met exactly, by advancing the free flight analytically to the instant
the body's lowest point is ``DELTA0`` into the surface. (Without this, the fraction of a step
at which the contact begins raises the restitution by up to 0.03 at ``e = 0.6``, 0.045 at
``e = 0.3``.) Contacts that begin while another is active (a cube's second corner), and the
hops of the soft contact (below), keep that sub-step error.

Friction
--------
Coulomb friction ``friction`` (MuJoCo's sliding friction) uses the elliptic cone,
``impratio = 1``, no NoSlip pass, and MuJoCo's default reference for the friction rows (the
contact's own ``solref``). Nothing here is tuned to the analytic models: the engine is their
independent check. MuJoCo's friction is soft: a rigid Coulomb impact stops the slip within the
impact when friction suffices, MuJoCo's leaves part of it (at ``e = 0.6``, a locked sphere keeps
about a third of its tangential speed after a steep impact where a rigid stick keeps none);
the analytic ``impulse`` model's tangential restitution is fitted to that once
(docs/bounce.md). Larger ``impratio`` and NoSlip change little: the slip left is set by the
friction rows' reference rate, not by the cone's softness. Rolling
resistance is a dimensionless ``c_rr``: MuJoCo's rolling friction (a length) is ``c_rr × radius``
(a rolling sphere decelerates at ``c_rr g/(1 + k)``), with the same value for torsional friction,
and ``condim = 6``; without it ``condim = 3``, without friction ``condim = 1``.

Stop rule
---------
The paper's rule, "the robot settles at the first impact that leaves it slower than
``stop_speed``", adapted to contacts of finite duration: a run settles at the end of an impact
(the first step after the contact is released) if the body's centre is then slower than
``stop_speed``, or, in continuous contact (rolling, sliding), once it has been slower than
``stop_speed`` for three impact durations (the calibration's contact time). A contact is
released when the body is ``RELEASE = 1e-5`` m off the surface; a release is a flight only if
the body's lowest point then rises more than ``CHATTER = 1 %`` of the radius off the surface
(lower hops are chatter of the soft contact, and are not met exactly either): ``bounces``
counts the flights after the landing, ``duration`` is the time of settling after the landing.
The settle point is the contact-point equivalent ``centre - radius · n̂`` (``n̂`` the unit
normal of the patch under the centre) put on the surface (``terrain.height``). A run is
``max_bounces`` (:data:`~.bounce.CAPPED`) at ``max_time``, ``left_terrain`` when the centre
leaves the terrain (checked every few steps in contact, exactly in flight).

On a slope that rolling resistance should hold (``c_rr cos β > sin β``) MuJoCo's rolling
friction, which shares one elliptic cone with the normal and sliding forces, keeps a sphere
hopping at a few cm/s instead of rolling to rest, and it decelerates at about half the rigid
rate; the hops below ``CHATTER`` are not counted as bounces.

The scene
---------
Restitution is the landing patch's (plus the run's shift) for the whole chain: one contact
law per run. The terrain is

* ``flat``, or any terrain whose patches lie in one plane: an (exact, unbounded) MuJoCo plane;
* ``heightmap``: a MuJoCo height field on the same grid. MuJoCo's height field rows run along +y
  from the south edge (``hfield_data[j, i]`` is the grid's ``z[j, i]``), and its collision
  prisms cut each cell along the south-west to north-east diagonal, as :mod:`.terrain.grid`
  does, so the surface is the terrain's exactly (to float32 heights);
* ``profile`` and ``points``: :meth:`Terrain.height` resampled on a regular grid (spacing
  ``min(0.25 m, feature_size / 2)``, coarsened to at most 4·10⁶ points) as a height field, areas
  outside the terrain filled with the nearest height. Meshes are not used: MuJoCo collides
  with the convex hull of a mesh.

Between contacts the body flies ballistically and its isotropic inertia (sphere, cube) keeps
its angular velocity: such stretches are advanced in closed form, down to a clearance that
bounds the body off the surface (its bounding radius times ``√(1 + tan² slope_max)``, plus a
margin), found with the exact arc search :meth:`Terrain.hit_arcs`; MuJoCo steps the rest. The
runs of a batch are stepped together in MuJoCo's thread-pooled batch (``mujoco.batch``), or
one by one where it is missing.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from .body import Body
from .chain import CAPPED, INVALID, LEFT, SETTLED, Bounces, SettleBatch, check_g, landing_arrays
from .contact import H_MIN
from .terrain import Terrain

__all__ = ["MISSING", "MujocoMissing", "MujocoSettings", "Calibration", "available", "calibrate",
           "settle_mujoco", "trace_mujoco", "TIMESTEP", "TIMECONST",
           "SOLIMP", "DELTA0", "CHATTER", "RELEASE", "SPEEDS"]

#: The message of :class:`MujocoMissing`.
MISSING = "bounce.model: mujoco needs the MuJoCo extra: pip install 'hopmission[mujoco]'"

#: Simulation time step (s).
TIMESTEP = 1e-4
#: The contact spring's time constant ``1/ω₀`` (s): stiffness ``K = 1/TIMECONST²`` per unit mass.
TIMECONST = 5e-4
#: Constant impedance of every contact (MuJoCo ``solimp``).
SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
#: Penetration (m) at which every impact starts: the landing state and the aligned impacts.
DELTA0 = 1e-6
#: A release is a flight (a bounce) only when the body's lowest point then rises more than
#: ``CHATTER × radius`` off the surface; lower hops are chatter of the soft contact.
CHATTER = 0.01
#: A contact is released when the body is this far off the surface (m): a resting contact's
#: penetration, ``g (1 - d) / K`` at most 3e-8 m, does not make it flicker.
RELEASE = 1e-5
#: Impact speeds (m/s) at which a calibration is checked.
SPEEDS = (1.0, 5.0, 13.39, 20.0)

_TOL = 0.01  # worst allowed |e_measured - e|
_ZETA_MAX = 2.4  # B·dt = 0.96: a larger damping reverses the velocity within one step
_E_GRID = 1e-3  # restitutions are calibrated on this grid (rounding error <= 5e-4)
_HOLD = 3.0  # continuous contact: settle after this many contact times slower than stop_speed
_SLOTS = 128  # simulations stepped together at most (finished runs free their slot)
_CHUNK = 8  # steps taken at once where no event can fall between them
_MAX_POINTS = 4_000_000  # height-field points at most for a resampled terrain
_CAP_CONTACTS = 30.0  # calibration: a contact held this many contact times rebounds with e = 0


class MujocoMissing(ImportError):
    """MuJoCo is not installed; the message says how to install it (:data:`MISSING`)."""

    def __init__(self, msg: str = MISSING):
        super().__init__(msg)


def _mujoco():
    """The ``mujoco`` module, or :class:`MujocoMissing`."""
    try:
        import mujoco
    except ImportError:
        raise MujocoMissing() from None
    return mujoco


def available() -> bool:
    """True when MuJoCo can be imported (the ``mujoco`` extra is installed)."""
    try:
        _mujoco()
    except MujocoMissing:
        return False
    return True


# ------------------------------------------------------------------------------ small maths


def _quat_mul(a, b):
    """Hamilton products of quaternions (w, x, y, z), arrays (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _quat_rotvec(w):
    """Quaternions of the rotations by the rotation vectors ``w`` (..., 3) (rad)."""
    ang = np.linalg.norm(w, axis=-1)
    half = 0.5 * ang
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(ang > 1e-12, np.sin(half) / np.where(ang > 0, ang, 1.0), 0.5)
    return np.concatenate([np.cos(half)[..., None], w * s[..., None]], axis=-1)


def _quat_mat(q):
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) (body to world)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def _mat_quat(m):
    """Unit quaternions (N, 4) of rotation matrices (N, 3, 3)."""
    out = np.empty((len(m), 4))
    for k, r in enumerate(m):
        tr = r[0, 0] + r[1, 1] + r[2, 2]
        if tr > 0:
            s = 2.0 * math.sqrt(tr + 1.0)
            q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                 (r[1, 0] - r[0, 1]) / s)
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s,
                 (r[0, 2] + r[2, 0]) / s)
        elif r[1, 1] > r[2, 2]:
            s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s,
                 (r[1, 2] + r[2, 1]) / s)
        else:
            s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s,
                 0.25 * s)
        out[k] = q
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _fmt(x):
    return repr(float(x))


# ------------------------------------------------------------------------------ the scene


@dataclass(frozen=True, eq=False)
class _Scene:
    """The terrain as MuJoCo geometry, independent of the body.

    ``kind`` is ``"plane"`` (``pos``, ``quat``) or ``"hfield"`` (``data`` (nrow, ncol) heights
    above ``zmin``, ``centre``, ``half`` extents, ``relief``). ``slope_max`` is the steepest patch
    (rad); ``error`` bounds ``|MuJoCo surface - terrain.height|`` (m); ``bounded`` is False for
    an unbounded flat terrain.
    """

    kind: str
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    data: np.ndarray | None = None
    centre: tuple = (0.0, 0.0, 0.0)
    half: tuple = (0.0, 0.0)
    relief: float = 0.0
    slope_max: float = 0.0
    error: float = 0.0
    bounded: bool = True


def _plane_of(terrain: Terrain):
    """``(point, normal)`` when every patch lies in one plane, else None."""
    n = terrain.normals
    if np.ptp(n, axis=0).max() > 1e-12:
        return None
    n0 = n[0]
    v = terrain.vertices
    p0 = v[terrain.triangles[0, 0]]
    scale = 1.0 + float(np.abs(v).max())
    if np.abs((v - p0) @ n0).max() > 1e-9 * scale:
        return None
    return p0, n0


def _grid_of(terrain: Terrain):
    """``(z (ny, nx), ox, oy, dx, dy)`` of a heightmap's regular grid, read from its vertices."""
    v = terrain.vertices
    y0 = v[0, 1]
    nx = int(np.argmax(v[:, 1] != y0)) if np.any(v[:, 1] != y0) else len(v)
    ny = len(v) // nx
    if nx < 2 or ny < 2 or nx * ny != len(v):
        return None
    g = v.reshape(ny, nx, 3)
    ox, oy = float(g[0, 0, 0]), float(g[0, 0, 1])
    dx, dy = float(g[0, 1, 0] - ox), float(g[1, 0, 1] - oy)
    ok = (np.allclose(g[:, :, 0], ox + dx * np.arange(nx)[None, :], rtol=0,
                      atol=1e-9 * (1 + abs(ox) + nx * dx))
          and np.allclose(g[:, :, 1], oy + dy * np.arange(ny)[:, None], rtol=0,
                          atol=1e-9 * (1 + abs(oy) + ny * dy)))
    return (g[:, :, 2].copy(), ox, oy, dx, dy) if ok else None


def _hfield_height(z, ox, oy, dx, dy, x, y):
    """Heights of the grid ``z`` triangulated along each cell's SW-NE diagonal (MuJoCo's and
    :mod:`.terrain.grid`'s convention) at ``x, y`` inside the grid."""
    ny, nx = z.shape
    gx = np.clip((x - ox) / dx, 0.0, nx - 1)
    gy = np.clip((y - oy) / dy, 0.0, ny - 1)
    i = np.minimum(np.floor(gx).astype(np.int64), nx - 2)
    j = np.minimum(np.floor(gy).astype(np.int64), ny - 2)
    fx, fy = gx - i, gy - j
    z00, z10, z11, z01 = z[j, i], z[j, i + 1], z[j + 1, i + 1], z[j + 1, i]
    se = z00 + fx * (z10 - z00) + fy * (z11 - z10)
    nw = z00 + fx * (z11 - z01) + fy * (z01 - z00)
    return np.where(fy <= fx, se, nw)


def _hfield_scene(z, ox, oy, dx, dy, slope_max, error):
    zmin, zmax = float(np.min(z)), float(np.max(z))
    ny, nx = z.shape
    hx, hy = 0.5 * (nx - 1) * dx, 0.5 * (ny - 1) * dy
    data = (z - zmin).astype(np.float64)
    data.setflags(write=False)
    return _Scene("hfield", data=data, centre=(ox + hx, oy + hy, zmin), half=(hx, hy),
                  relief=zmax - zmin, slope_max=slope_max, error=error)


@functools.lru_cache(maxsize=8)
def _scene(terrain: Terrain) -> _Scene:
    """The MuJoCo geometry of ``terrain`` (module docstring, "The scene"); cached per terrain."""
    slope_max = float(np.max(terrain.slopes))
    plane = _plane_of(terrain)
    if plane is not None:
        p0, n0 = plane
        axis = np.cross([0.0, 0.0, 1.0], n0)
        s = float(np.linalg.norm(axis))
        ang = math.atan2(s, float(n0[2]))
        q = (1.0, 0.0, 0.0, 0.0) if s < 1e-15 else \
            tuple(_quat_rotvec(axis / s * ang).tolist())
        return _Scene("plane", pos=tuple(float(c) for c in p0), quat=q, slope_max=slope_max,
                      bounded=terrain.kind != "flat")
    if terrain.kind == "heightmap":
        grid = _grid_of(terrain)
        if grid is not None:
            return _hfield_scene(*grid, slope_max, 0.0)
    # profile, points (or an irregular grid): resample the height on a regular grid
    xmin, xmax, ymin, ymax = terrain.bounds
    h = min(0.25, 0.5 * float(terrain.feature_size))
    while (math.ceil((xmax - xmin) / h) + 1) * (math.ceil((ymax - ymin) / h) + 1) > _MAX_POINTS:
        h *= 1.25
    nx = max(2, math.ceil((xmax - xmin) / h) + 1)
    ny = max(2, math.ceil((ymax - ymin) / h) + 1)
    dx, dy = (xmax - xmin) / (nx - 1), (ymax - ymin) / (ny - 1)
    xs = xmin + dx * np.arange(nx)
    ys = ymin + dy * np.arange(ny)
    z = terrain.height(xs[None, :], ys[:, None])
    hole = ~np.isfinite(z)
    if hole.any():
        from scipy import ndimage

        idx = ndimage.distance_transform_edt(hole, return_distances=False, return_indices=True)
        z = z[tuple(idx)]
    # how far the triangulated resampling departs from the terrain, on sample points
    rng = np.random.default_rng(0)
    m = min(200_000, 16 * nx * ny)
    px = rng.uniform(xmin, xmax, m)
    py = rng.uniform(ymin, ymax, m)
    zt = terrain.height(px, py)
    # cells with a filled corner (outside the terrain) are off the terrain's surface anyway
    i = np.minimum(((px - xmin) / dx).astype(np.int64), nx - 2)
    j = np.minimum(((py - ymin) / dy).astype(np.int64), ny - 2)
    whole = ~(hole[j, i] | hole[j, i + 1] | hole[j + 1, i] | hole[j + 1, i + 1])
    ok = np.isfinite(zt) & whole
    err = float(np.max(np.abs(_hfield_height(z, xmin, ymin, dx, dy, px[ok], py[ok]) - zt[ok]),
                       initial=0.0))
    return _hfield_scene(z, xmin, ymin, dx, dy, slope_max, err)


@functools.lru_cache(maxsize=1)
def _flat_scene() -> _Scene:
    """The calibration plane ``z = 0``."""
    return _Scene("plane", bounded=False)


def _gap(body: Body) -> float:
    """Contact detection distance beyond touching (m): three steps at 40 m/s, or 5 % of r."""
    return max(0.05 * body.radius, 3.0 * 40.0 * TIMESTEP)


def _bounding(body: Body) -> float:
    return body.radius * (math.sqrt(3.0) if body.shape == "box" else 1.0)


@functools.lru_cache(maxsize=16)
def _model(scene: _Scene, body: Body, friction: float, rolling: float, g: float):
    """The compiled MjModel: terrain geom, the body (mass 1 kg), one contact pair, one contact
    sensor (``found, dist, pos(3), normal(3)`` of the deepest contact). The pair's ``solref``
    is set per run."""
    mj = _mujoco()
    r = body.radius
    k = 0.4 if body.inertia is None else body.inertia
    inertia = k * r * r
    if body.locked:
        joints = "".join(f'<joint name="{a}" type="slide" axis="{ax}"/>'
                         for a, ax in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))
    else:
        joints = '<freejoint name="free"/>'
    shape = "sphere" if body.shape == "sphere" else "box"
    size = _fmt(r) if shape == "sphere" else " ".join([_fmt(r)] * 3)
    if scene.kind == "plane":
        asset = ""
        terrain_geom = (f'<geom name="terrain" type="plane" size="0 0 1" '
                        f'pos="{" ".join(map(_fmt, scene.pos))}" '
                        f'quat="{" ".join(map(_fmt, scene.quat))}" contype="0" conaffinity="0"/>')
    else:
        nrow, ncol = scene.data.shape
        elev = max(scene.relief, 1e-9)
        base = max(1.0, scene.relief, 10.0 * r)
        asset = (f'<asset><hfield name="terrain" nrow="{nrow}" ncol="{ncol}" '
                 f'size="{_fmt(scene.half[0])} {_fmt(scene.half[1])} {_fmt(elev)} {_fmt(base)}"/>'
                 f'</asset>')
        terrain_geom = (f'<geom name="terrain" type="hfield" hfield="terrain" '
                        f'pos="{" ".join(map(_fmt, scene.centre))}" contype="0" conaffinity="0"/>')
    condim = 1 if friction == 0.0 else (3 if rolling == 0.0 else 6)
    mu = _fmt(max(friction, 1e-5))
    roll = _fmt(max(rolling * r, 1e-9))
    xml = f"""<mujoco model="hopmission-settle">
  <option timestep="{_fmt(TIMESTEP)}" gravity="0 0 {_fmt(-g)}" integrator="implicitfast"
          cone="elliptic" impratio="1" noslip_iterations="0" ccd_tolerance="1e-10"/>
  <size memory="1M"/>
  {asset}
  <worldbody>
    {terrain_geom}
    <body name="robot" pos="0 0 0">
      {joints}
      <inertial pos="0 0 0" mass="1" diaginertia="{_fmt(inertia)} {_fmt(inertia)} {_fmt(inertia)}"/>
      <geom name="robot" type="{shape}" size="{size}" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <contact>
    <pair name="contact" geom1="terrain" geom2="robot" condim="{condim}"
          friction="{mu} {mu} {roll} {roll} {roll}"
          solref="{_fmt(-1.0 / TIMECONST ** 2)} 0"
          solimp="{' '.join(map(_fmt, SOLIMP))}" margin="0" gap="{_fmt(_gap(body))}"/>
  </contact>
  <sensor>
    <contact name="contact" geom1="terrain" geom2="robot" data="found dist pos normal"
             reduce="mindist" num="1"/>
  </sensor>
</mujoco>"""
    model = mj.MjModel.from_xml_string(xml)
    if scene.kind == "hfield":
        d = scene.data
        model.hfield_data[:] = (d / max(scene.relief, 1e-300)).ravel() if scene.relief > 0 \
            else 0.0
    return model


def _solref(zeta: float):
    """The pair's direct ``solref = (-K, -B)`` for damping ratio ``zeta``."""
    w0 = 1.0 / TIMECONST
    return (-w0 * w0, -2.0 * zeta * w0)


# ------------------------------------------------------------------------------ calibration


@dataclass(frozen=True)
class Calibration:
    """The contact law that gives restitution ``restitution`` (module docstring).

    Attributes
    ----------
    restitution : float
        Target coefficient of restitution ``e`` (ratio of rebound to impact normal speed).
    g : float
        Gravity (m/s²) of the calibrating drops.
    body : Body
        The body dropped (face down for a cube).
    timestep : float
        Simulation time step (s), :data:`TIMESTEP`.
    timeconst : float
        The contact spring's time constant ``1/ω₀`` (s), :data:`TIMECONST`.
    dampratio : float
        The damping ratio ``ζ`` found by bisection.
    solref : tuple of float
        MuJoCo's direct ``(-stiffness, -damping)`` = ``(-ω₀², -2 ζ ω₀)`` (1/s², 1/s).
    contact_time : float
        Duration of the calibrating impact at 13.39 m/s (s).
    speeds : tuple of float
        Impact speeds of the check (m/s), :data:`SPEEDS`.
    measured : tuple of float
        Restitution measured at each of ``speeds``.
    worst_error : float
        ``max |measured - restitution|``, at most 0.01.
    """

    restitution: float
    g: float
    body: Body
    timestep: float
    timeconst: float
    dampratio: float
    solref: tuple
    contact_time: float
    speeds: tuple
    measured: tuple
    worst_error: float


def _drop(model, data, body: Body, v: float, g: float):
    """One vertical impact at ``v`` (m/s) on the calibration plane ``z = 0``: ``(e, steps in
    contact)``."""
    mj = _mujoco()
    mj.mj_resetData(model, data)
    r = body.radius
    data.qpos[2] = r - DELTA0
    if not body.locked:
        data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    data.qvel[2] = -v
    mj.mj_forward(model, data)
    cap = int(_CAP_CONTACTS * math.pi * TIMECONST / TIMESTEP) + 50
    steps = 0
    sd = data.sensordata
    while True:
        mj.mj_step2(model, data)
        mj.mj_step1(model, data)
        if sd[0] > 0 and sd[1] < 0.0:
            steps += 1
            if steps > cap:
                return 0.0, steps
        else:
            break
    vz = float(data.qvel[2])
    up2 = vz * vz + 2.0 * g * (float(data.qpos[2]) - r)
    if vz <= 0.0 or up2 <= 0.0:
        return 0.0, steps
    return math.sqrt(up2) / v, steps


@functools.cache
def _calibrated(e: float, g: float, body: Body) -> Calibration:
    model = _model(_flat_scene(), body, 0.0, 0.0, g)
    data = _mujoco().MjData(model)

    def measure(zeta, v):
        model.pair_solref[0] = _solref(zeta)
        return _drop(model, data, body, v, g)

    def level(zeta):
        return 0.5 * (measure(zeta, SPEEDS[0])[0] + measure(zeta, SPEEDS[-1])[0])

    lo, hi = 0.0, _ZETA_MAX
    if level(lo) <= e:
        zeta = lo
    elif level(hi) >= e:
        zeta = hi
    else:
        for _ in range(44):
            mid = 0.5 * (lo + hi)
            if level(mid) > e:
                lo = mid
            else:
                hi = mid
        zeta = 0.5 * (lo + hi)
    runs = [measure(zeta, v) for v in SPEEDS]
    measured = tuple(float(x[0]) for x in runs)
    worst = max(abs(x - e) for x in measured)
    steps = runs[SPEEDS.index(13.39)][1]
    if not worst <= _TOL:
        got = ", ".join(f"{x:.4f}" for x in measured)
        at = ", ".join(f"{v:g}" for v in SPEEDS)
        raise RuntimeError(
            f"MuJoCo restitution calibration failed for e = {e:.4f} (g = {g:g} m/s², "
            f"{body.shape}): measured {got} at impact speeds {at} m/s, worst error {worst:.4f} "
            f"> {_TOL} (damping ratio {zeta:.6g}, time step {TIMESTEP:g} s, time constant "
            f"{TIMECONST:g} s)")
    return Calibration(restitution=e, g=g, body=body, timestep=TIMESTEP, timeconst=TIMECONST,
                       dampratio=float(zeta), solref=_solref(zeta),
                       contact_time=max(steps, 1) * TIMESTEP, speeds=SPEEDS, measured=measured,
                       worst_error=float(worst))


def calibrate(restitution, g, body=None) -> Calibration:
    """The MuJoCo contact law whose vertical impact has coefficient of restitution
    ``restitution`` (module docstring, "Contact model and restitution calibration").

    Parameters
    ----------
    restitution : float
        Target ``e`` in [0, 1] (ratio of rebound to impact normal speed).
    g : float
        Gravity (m/s²), > 0.
    body : Body, optional
        The body (default ``Body()``: a solid sphere of radius 0.1 m); a cube is dropped face
        down.

    Returns
    -------
    Calibration
        Cached: the same arguments return the same object.

    Raises
    ------
    MujocoMissing
        MuJoCo is not installed.
    RuntimeError
        The restitution measured at :data:`SPEEDS` is not within 0.01 of the target (the
        message gives the numbers).
    ValueError
        ``restitution`` outside [0, 1], bad ``g``.
    """
    _mujoco()
    e = float(restitution)
    if not (math.isfinite(e) and 0.0 <= e <= 1.0):
        raise ValueError(f"restitution: must lie in [0, 1], got {restitution!r}")
    body = Body() if body is None else body
    return _calibrated(e, check_g(g), body)


def _calibration_for(e: float, g: float, body: Body) -> Calibration:
    """:func:`calibrate` at ``e`` rounded to the calibration grid (within 5e-4)."""
    return calibrate(min(1.0, max(0.0, round(e / _E_GRID) * _E_GRID)), g, body)


# ------------------------------------------------------------------------------ simulations


class _BatchSims:
    """``nsim`` simulations of one model in ``mujoco.batch.Batch`` (persistent, each step
    followed by the position and velocity stages, so the contact sensor describes the state
    reached)."""

    def __init__(self, mj, model, nsim, nthread, locked_box):
        import mujoco.batch as mb

        self.mj = mj
        self.b = mb.Batch(model, nsim, nthread=nthread, persistent=True)
        self.qpos = self.b.bind("qpos")
        self.qvel = self.b.bind("qvel")
        self.warm = self.b.bind("qacc_warmstart")
        self.sensor = self.b.bind("sensordata")
        self.solref = self.b.expand("pair_solref")
        self.bquat = self.b.expand("body_quat") if locked_box else None
        self._vel = int(mj.mjtStage.mjSTAGE_VEL)

    def step(self, ids, nstep=1):
        self.b.step(ids, nstep, self._vel)

    def forward(self, ids):
        self.b.forward(ids, self._vel)


class _LoopSims:
    """The same interface over one MjData per simulation and ``mj_step2``/``mj_step1``, where
    ``mujoco.batch`` is missing."""

    def __init__(self, mj, model, nsim, nthread, locked_box):
        self.mj = mj
        self.model = model
        self.data = [mj.MjData(model) for _ in range(nsim)]
        self.qpos = np.zeros((nsim, model.nq))
        self.qvel = np.zeros((nsim, model.nv))
        self.warm = np.zeros((nsim, model.nv))
        self.sensor = np.zeros((nsim, model.nsensordata))
        self.solref = np.tile(model.pair_solref[None], (nsim, 1, 1))
        self.bquat = np.tile(model.body_quat[None], (nsim, 1, 1)) if locked_box else None
        self._q0 = model.pair_solref.copy()
        self._b0 = model.body_quat.copy()

    def _model_for(self, i):
        self.model.pair_solref[:] = self.solref[i]
        if self.bquat is not None:
            self.model.body_quat[:] = self.bquat[i]

    def _done(self):
        self.model.pair_solref[:] = self._q0
        self.model.body_quat[:] = self._b0

    def step(self, ids, nstep=1):
        mj, m = self.mj, self.model
        for i in np.asarray(ids).tolist():
            d = self.data[i]
            self._model_for(i)
            for _ in range(nstep):
                mj.mj_step2(m, d)
                mj.mj_step1(m, d)
            self.qpos[i] = d.qpos
            self.qvel[i] = d.qvel
            self.sensor[i] = d.sensordata
        self._done()

    def forward(self, ids):
        mj, m = self.mj, self.model
        for i in np.asarray(ids).tolist():
            d = self.data[i]
            self._model_for(i)
            d.qpos[:] = self.qpos[i]
            d.qvel[:] = self.qvel[i]
            d.qacc_warmstart[:] = self.warm[i]
            mj.mj_forward(m, d)
            self.sensor[i] = d.sensordata
        self._done()


def _sims(mj, model, nsim, nthread, locked_box, engine=None):
    if engine is None:
        try:
            import mujoco.batch  # noqa: F401
            engine = "batch"
        except ImportError:
            engine = "loop"
    cls = _BatchSims if engine == "batch" else _LoopSims
    return cls(mj, model, nsim, nthread, locked_box)


@dataclass
class _Trace:
    """What :func:`trace_mujoco` records of its one run."""

    impacts: list
    v_in: list
    v_out: list
    times: list
    arcs: list
    knots: list | None = None  # (t, x, y, z) of the centre along the current flight
    pending_out: np.ndarray | None = None  # velocity at the last release, not yet final


def _exit_message(label, k, x, y, flying):
    if flying:
        return f"{label}: bounce {k} leaves the terrain at x={x:.3f}, y={y:.3f}"
    after = "the landing" if k == 0 else f"bounce {k}"
    return f"{label}: the roll-out after {after} leaves the terrain at x={x:.3f}, y={y:.3f}"


def _validate(terrain, r, v, label):
    """Landing checks of :func:`.bounce.settle_many`: ``(status, reason, patch, landing)``."""
    n = len(r)
    status = np.full(n, SETTLED, dtype=np.int8)
    reason = [None] * n
    patch = np.full(n, -1, dtype=np.int64)
    landing = r.copy()
    for i in range(n):
        ri, vi = r[i], v[i]
        if not np.all(np.isfinite(ri)):
            status[i], reason[i] = INVALID, f"{label}: r_land must be 3 finite numbers, got " \
                                            f"{ri.tolist()}"
            continue
        if not np.all(np.isfinite(vi)):
            status[i], reason[i] = INVALID, f"{label}: v_land must be 3 finite numbers, got " \
                                            f"{vi.tolist()}"
            continue
        speed = float(np.linalg.norm(vi))
        if speed == 0.0:
            status[i], reason[i] = INVALID, f"{label}: v_land is zero"
            continue
        x, y, z = ri.tolist()
        p = int(terrain.patch_at(x, y))
        vh = math.hypot(vi[0], vi[1])
        if p >= 0 and vh > 1e-9 * speed:  # a shared edge: the patch on the approach side
            s = 1e-7 * terrain.feature_size / vh
            q = int(terrain.patch_at(x - vi[0] * s, y - vi[1] * s))
            p = q if q >= 0 else p
        if p < 0:
            status[i], reason[i] = LEFT, f"{label}: the landing point x={x:.3f}, y={y:.3f} is " \
                                         f"outside the terrain"
            continue
        zt = float(terrain.plane_heights(np.array([p]), np.array([x]), np.array([y]))[0])
        if abs(z - zt) > 1e-6 * (1.0 + abs(zt)):
            status[i], reason[i] = INVALID, (f"{label}: r_land is {z - zt:+.3g} m from the "
                                             f"terrain surface (z = {zt:.6f} at x={x:.3f}, "
                                             f"y={y:.3f})")
            continue
        if float(vi @ terrain.normals[p]) >= 0.0:
            status[i], reason[i] = INVALID, f"{label}: v_land does not point into the terrain " \
                                            f"at the landing point"
            continue
        patch[i] = p
        landing[i, 2] = zt
    return status, reason, patch, landing


def _initial(body: Body, landing, normal, v, attitude, spin, tilt=None):
    """Initial ``(centre (N,3), quat (N,4), omega_local (N,3))`` of the runs; ``tilt`` (N, 3)
    rotates each attitude (given, or the default) by a rotation vector in world axes (rad)."""
    if tilt is not None:
        if attitude is None:
            _, attitude, _ = _initial(body, landing, normal, v, None, None)
        attitude = _quat_mul(_quat_rotvec(tilt), attitude)
    r = body.radius
    n = len(landing)
    if attitude is None:
        if body.shape == "box":
            # a face on the patch, the body x axis along the velocity's trace on the patch
            t = v - np.sum(v * normal, axis=1, keepdims=True) * normal
            tn = np.linalg.norm(t, axis=1, keepdims=True)
            ex = np.where(tn > 1e-9 * (1 + np.linalg.norm(v, axis=1, keepdims=True)),
                          t / np.where(tn > 0, tn, 1.0), np.nan)
            bad = ~np.isfinite(ex[:, 0])
            if bad.any():  # a normal impact: the world x axis traced on the patch
                wx = np.array([1.0, 0.0, 0.0])
                tx = wx - (normal[bad] @ wx)[:, None] * normal[bad]
                small = np.linalg.norm(tx, axis=1) < 1e-6
                tx[small] = np.cross(normal[bad][small], [0.0, 1.0, 0.0])
                ex[bad] = tx / np.linalg.norm(tx, axis=1, keepdims=True)
            ey = np.cross(normal, ex)
            quat = _mat_quat(np.stack([ex, ey, normal], axis=2))
        else:
            quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        centre = landing + (r - DELTA0) * normal
    else:
        quat = np.asarray(attitude, dtype=float)
        quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        if body.shape == "box":
            rot = _quat_mat(quat)
            nb = np.einsum("nji,nj->ni", rot, normal)  # the normal in body axes
            s = -r * np.where(np.abs(nb) < 1e-9, 0.0, np.sign(nb))
            centre = landing - DELTA0 * normal - np.einsum("nij,nj->ni", rot, s)
        else:
            centre = landing + (r - DELTA0) * normal
    if spin is None or body.locked:
        om = np.zeros((n, 3))
    else:
        om = np.einsum("nji,nj->ni", _quat_mat(quat), np.asarray(spin, dtype=float))
    return centre, quat, om


def _run(terrain, r, v, g, body, friction, rolling, stop, shift, pose, max_time,
         label, nthread, samples=0, engine=None):
    """The engine: every run to its end; ``pose`` is the runs' ``(attitude, spin, tilt)``
    (each None or one row per run). Returns ``(SettleBatch, _Trace or None)``."""
    mj = _mujoco()
    n = len(r)
    status, reason, patch, landing = _validate(terrain, r, v, label)
    settle = np.full((n, 3), np.nan)
    bounces = np.zeros(n, dtype=np.int64)
    duration = np.full(n, np.nan)
    todo = np.flatnonzero(patch >= 0)
    rec = None
    if todo.size:
        scene = _scene(terrain)
        model = _model(scene, body, friction, rolling, g)
        normal = terrain.normals[patch[todo]]
        mu = np.clip(terrain.restitution[patch[todo]] + shift[todo], 0.0, 1.0)
        cals = [_calibration_for(float(e), g, body) for e in mu]
        att, sp, tl = (None if a is None else a[todo] for a in pose)
        centre0, quat0, om0 = _initial(body, landing[todo], normal, v[todo], att, sp, tl)
        if samples:
            rec = _Trace(impacts=[landing[todo[0]].copy()], v_in=[v[todo[0]].copy()],
                         v_out=[], times=[0.0], arcs=[])
        out = _Engine(mj, terrain, scene, model, body, g, stop, max_time, label, nthread,
                      engine, rec, samples).run(todo, centre0, quat0, om0, v[todo], cals)
        for i, (st, pt, k, t, why) in zip(todo.tolist(), out, strict=True):
            status[i] = st
            if st <= CAPPED:
                settle[i], bounces[i], duration[i] = pt, k, t
            else:
                reason[i] = why
    for a in (landing, settle, bounces, duration, status):
        a.setflags(write=False)
    return SettleBatch(landing=landing, settle=settle, bounces=bounces, duration=duration,
                       status=status, reason=tuple(reason)), rec


class _Pool:
    """The slots of one call's pool of simulations (:func:`_sims`): which run each holds, and
    the per-slot state of its chain (time, contact, slow time, flights, lift, step count)."""

    def __init__(self, sims, n, nslot, kind, start, cals):
        self.s = sims
        self.free, self.locked_box = kind
        self.centre0, self.quat0, self.om0, self.vel0 = start
        self.results = [None] * n
        contact = np.array([max(1, round(c.contact_time / TIMESTEP)) for c in cals])
        self.hold = np.maximum(20, np.ceil(_HOLD * contact)).astype(np.int64)
        self.solref = np.array([c.solref for c in cals])
        self.run_of = np.full(nslot, -1, dtype=np.int64)
        self.t = np.zeros(nslot)
        self.in_contact = np.zeros(nslot, dtype=bool)
        self.slow = np.zeros(nslot, dtype=np.int64)
        self.flights = np.zeros(nslot, dtype=np.int64)
        self.lift = np.zeros(nslot)  # highest clearance of the current flight (m)
        self.prev_v = np.zeros((nslot, 3))
        self.nstep = np.ones(nslot, dtype=np.int64)
        self.pending = list(range(n))[::-1]

    def load(self, slots):
        """The next pending runs into ``slots``, at their landing state."""
        s = self.s
        k = np.array([self.pending.pop() for _ in slots], dtype=np.int64)
        self.run_of[slots] = k
        self.t[slots] = 0.0
        self.in_contact[slots] = True  # the landing contact begins at t = 0
        self.slow[slots] = 0
        self.flights[slots] = 0
        self.lift[slots] = 0.0
        self.nstep[slots] = 1
        s.warm[slots] = 0.0
        s.solref[slots] = self.solref[k][:, None, :]
        if self.free:
            s.qpos[slots, :3] = self.centre0[k]
            s.qpos[slots, 3:7] = self.quat0[k]
            s.qvel[slots, :3] = self.vel0[k]
            s.qvel[slots, 3:6] = self.om0[k]
        else:
            s.qpos[slots] = self.centre0[k]
            s.qvel[slots] = self.vel0[k]
            if self.locked_box:
                s.bquat[slots, 1] = self.quat0[k]
        self.prev_v[slots] = self.vel0[k]
        s.forward(slots)

    def finish(self, slots, code, points=None, why=None):
        """The runs in ``slots`` end with status ``code``: at ``points`` (settled, capped) or
        with the messages ``why`` (failed); their slots are freed."""
        for j, sl in enumerate(np.asarray(slots).tolist()):
            k = int(self.run_of[sl])
            if code <= CAPPED:
                self.results[k] = (code, points[j], int(self.flights[sl]), float(self.t[sl]),
                                   None)
            else:
                self.results[k] = (code, None, 0, math.nan, why[j])
            self.run_of[sl] = -1


class _Now:
    """The state the live slots ``alive`` of a pool reach in one iteration's step (each slot
    stepped its ``nstep``: 1 or ``_CHUNK``), read from the contact sensor."""

    def __init__(self, pool, alive):
        s = pool.s
        self.ks = ks = pool.nstep[alive]
        many = ks > 1
        if many.any():
            s.step(alive[many], _CHUNK)
            if not many.all():
                s.step(alive[~many], 1)
        else:
            s.step(alive, 1)
        pool.t[alive] += TIMESTEP * ks
        self.qp = s.qpos[alive]
        self.qv = s.qvel[alive]
        self.sd = sd = s.sensor[alive]
        self.c = self.qp[:, :3]
        self.lin = lin = self.qv[:, :3]
        self.found = found = sd[:, 0] > 0.0
        self.dist = np.where(found, sd[:, 1], np.inf)
        self.touching = self.dist < RELEASE
        self.speed = np.sqrt(np.einsum("ij,ij->i", lin, lin))
        self.ic = pool.in_contact[alive]
class _Engine:
    """Steps the runs of one call in a pool of simulations (module docstring)."""

    def __init__(self, mj, terrain, scene, model, body, g, stop, max_time, label, nthread,
                 engine, rec, samples):
        self.mj, self.terrain, self.scene, self.model, self.body = mj, terrain, scene, model, body
        self.g, self.stop, self.max_time, self.label = g, stop, max_time, label
        self.nthread, self.engine, self.rec, self.samples = nthread, engine, rec, samples
        self.free = not body.locked
        r = body.radius
        self.gap = _gap(body)
        lip = math.sqrt(1.0 + math.tan(min(scene.slope_max, 1.5)) ** 2)
        # vertical clearance of the centre that keeps the body off the surface (beyond the gap)
        self.clear_hit = _bounding(body) * lip + self.gap + 2.0 * scene.error + 1e-4 * r
        self.clear_skip = self.clear_hit + 0.01 * r
        self.hop = max(CHATTER * r, H_MIN)  # a bounce, as the impulse model counts them
        self.v_align = math.sqrt(2.0 * g * self.hop)  # slower approaches are not aligned
        self.box_exact = terrain.kind == "heightmap" and getattr(terrain, "no_data", None) is None

    # -------------------------------------------------------------- helpers

    def _settle_point(self, c):
        """Contact-point equivalent of centres ``c`` (N,3) on the surface."""
        t = self.terrain
        nrm = t.normal_at(c[:, 0], c[:, 1])
        nrm = np.where(np.isfinite(nrm), nrm, [0.0, 0.0, 1.0])
        p = c - self.body.radius * nrm
        z = t.height(p[:, 0], p[:, 1])
        zc = t.height(c[:, 0], c[:, 1])
        p[:, 2] = np.where(np.isfinite(z), z, np.where(np.isfinite(zc), zc, p[:, 2]))
        return p

    def _advance(self, s, ids, tau):
        """Free flight of slots ``ids`` by ``tau`` (s), in closed form (isotropic inertia: the
        angular velocity is constant)."""
        g = self.g
        qp = s.qpos[ids]
        qv = s.qvel[ids]
        tt = tau[:, None]
        qp[:, :3] = qp[:, :3] + qv[:, :3] * tt
        qp[:, 2] -= 0.5 * g * tau * tau
        qv[:, 2] -= g * tau
        if self.free:
            q = qp[:, 3:7]
            w = np.einsum("nij,nj->ni", _quat_mat(q), qv[:, 3:6])
            qn = _quat_mul(_quat_rotvec(w * tt), q)
            qp[:, 3:7] = qn / np.linalg.norm(qn, axis=1, keepdims=True)
        s.qpos[ids] = qp
        s.qvel[ids] = qv

    # -------------------------------------------------------------- the loop

    def run(self, runs, centre0, quat0, om0, vel0, cals):
        """Simulate every run; ``[(status, settle point, bounces, duration, reason)]``.

        Every iteration steps each run once, or ``_CHUNK`` times where no event can fall in
        between: in contact faster than 1.25 ``stop_speed`` (a release then cannot settle), in
        a flight that cannot reach the detection gap in that time, or in a hop of the soft
        contact too slow for its impact to be aligned.
        """
        body = self.body
        n = len(runs)
        nslot = min(n, _SLOTS)
        locked_box = body.locked and body.shape == "box"
        s = _sims(self.mj, self.model, nslot, self.nthread, locked_box, self.engine)
        pool = _Pool(s, n, nslot, (self.free, locked_box), (centre0, quat0, om0, vel0), cals)
        pool.load(np.arange(nslot))
        it = 0
        while True:
            alive = np.flatnonzero(pool.run_of >= 0)
            if alive.size == 0:
                break
            it += 1
            now = _Now(pool, alive)
            ended = self._exits(pool, alive, now, it)
            self._contacts(pool, alive, now, ended)
            ic = self._rests(pool, alive, now, ended)
            pool.prev_v[alive] = now.lin
            self._next_steps(pool, alive, now, ended, ic)
            # the freed slots take the next runs
            free = np.flatnonzero(pool.run_of < 0)
            if pool.pending and free.size:
                pool.load(free[:len(pool.pending)])
        return pool.results

    def _exits(self, pool, alive, now, it):
        """Runs whose centre left the terrain end (``left_terrain``); returns the ended mask
        of ``alive``."""
        ended = np.zeros(alive.size, dtype=bool)
        if not self.scene.bounded:
            return ended
        c = now.c
        x0, x1, y0, y1 = self.terrain.bounds
        out = (c[:, 0] < x0) | (c[:, 0] > x1) | (c[:, 1] < y0) | (c[:, 1] > y1)
        if not self.box_exact and it % 4 == 0:
            out |= self.terrain.patch_at(c[:, 0], c[:, 1]) < 0
        if out.any():
            w = np.flatnonzero(out)
            flying = ~now.ic[w] & (pool.lift[alive[w]] >= self.hop)
            k = pool.flights[alive[w]] + flying
            pool.finish(alive[w], LEFT, why=[
                _exit_message(self.label, int(kk), float(c[j, 0]), float(c[j, 1]), bool(f))
                for j, kk, f in zip(w.tolist(), k, flying, strict=True)])
            ended |= out
        return ended

    def _contacts(self, pool, alive, now, ended):
        """Contacts released (the end of an impact: a run slower than ``stop_speed`` settles)
        and contacts begun (after a flight, a new impact; after chatter, the same one)."""
        rec = self.rec
        traced = rec is not None  # one run, in slot 0: index 0 of every array
        c, lin = now.c, now.lin
        rel = ~ended & now.ic & ~now.touching
        if rel.any():
            w = np.flatnonzero(rel)
            done = now.speed[w] < self.stop
            if done.any():
                pool.finish(alive[w[done]], SETTLED, self._settle_point(c[w[done]]))
                ended[w[done]] = True
                if traced:
                    rec.v_out.append(lin[0].copy())
            go = w[~done]
            pool.in_contact[alive[go]] = False
            pool.lift[alive[go]] = 0.0
            if traced and go.size:
                rec.pending_out = lin[0].copy()
                rec.knots = [(float(pool.t[0]), *c[0].tolist())]
        beg = ~ended & ~pool.in_contact[alive] & (now.dist < 0.0)
        if beg.any():
            sl = alive[beg]
            real = pool.lift[sl] >= self.hop
            pool.flights[sl[real]] += 1
            pool.slow[sl[real]] = 0
            pool.in_contact[sl] = True
            if traced:
                if real[0]:
                    self._record_impact(float(pool.t[0]), c[0], now.sd[0], pool.prev_v[0])
                else:
                    rec.knots = None
                    rec.pending_out = None

    def _rests(self, pool, alive, now, ended):
        """The airborne runs' clearance; runs in continuous contact slower than ``stop_speed``
        for long enough settle, runs at ``max_time`` are capped. Returns the in-contact mask
        of ``alive``."""
        rec = self.rec
        traced = rec is not None
        c, lin = now.c, now.lin
        ic = pool.in_contact[alive]
        # airborne
        nc = ~ended & ~ic
        pool.lift[alive[nc]] = np.maximum(pool.lift[alive[nc]], now.dist[nc])
        if traced and nc[0] and rec.knots is not None:
            rec.knots.append((float(pool.t[0]), *c[0].tolist()))
        # in continuous contact, slower than stop_speed for long enough
        cc = ~ended & ic
        slow_now = cc & (now.speed < self.stop)
        pool.slow[alive[slow_now]] += now.ks[slow_now]
        pool.slow[alive[cc & ~slow_now]] = 0
        held = slow_now & (pool.slow[alive] >= pool.hold[pool.run_of[alive]])
        if held.any():
            pool.finish(alive[held], SETTLED, self._settle_point(c[held]))
            ended |= held
            if traced:
                rec.v_out.append(lin[0].copy())
        # max_time
        late = ~ended & (pool.t[alive] >= self.max_time - 0.5 * TIMESTEP)
        if late.any():
            pool.finish(alive[late], CAPPED, self._settle_point(c[late]))
            ended |= late
            if traced:
                self._record_cap(lin[0], bool(ic[0]))
        return ic

    def _next_steps(self, pool, alive, now, ended, ic):
        """The next iteration's step count of every live run; a contact that begins within
        the next step is met exactly, a clear flight is flown in closed form."""
        dt = TIMESTEP
        chunk_time = _CHUNK * dt
        c, lin, sd, found, dist = now.c, now.lin, now.sd, now.found, now.dist
        live = ~ended
        room = (self.max_time - pool.t[alive]) > chunk_time + dt
        fast_contact = ic & now.touching & (now.speed > 1.25 * self.stop)
        reach = (now.speed + self.g * chunk_time) * (chunk_time + 2.0 * dt)
        approach = -np.einsum("ij,ij->i", lin, sd[:, 5:8])
        creep = found & (approach < self.v_align)  # a hop of the soft contact: not aligned
        far = ~ic & (np.where(found, dist > reach, reach < 0.5 * self.gap) | creep)
        pool.nstep[alive] = np.where(live & room & (fast_contact | far), _CHUNK, 1)
        # a contact that begins within the next step: met exactly
        cand = live & ~ic & found & (dist >= 0.0) & ~far
        if cand.any():
            w = np.flatnonzero(cand)
            self._align(pool.s, alive, w, now.qp, now.qv, sd, pool.t)
            pool.nstep[alive[w]] = 1
        # a clear flight: flown in closed form
        cand = live & ~ic & ~found
        if cand.any():
            w = np.flatnonzero(cand)
            clr = c[w, 2] - self.terrain.height(c[w, 0], c[w, 1])
            w = w[clr > self.clear_skip]
            if w.size:
                self._skip(pool.s, alive, w, c, lin, pool.t, pool.flights, pool.finish)
                pool.nstep[alive[w]] = 1

    # -------------------------------------------------------------- trace records

    def _record_impact(self, t_now, c, sd, v_before):
        """A contact after a flight: its point, time, incoming velocity and the flight's arc."""
        rec = self.rec
        p = np.array(sd[2:5], dtype=float)
        z = float(self.terrain.height(p[:1], p[1:2])[0])
        p[2] = z if math.isfinite(z) else p[2]
        rec.v_out.append(rec.pending_out if rec.pending_out is not None else
                         np.array(v_before, dtype=float))
        knots = np.array(rec.knots if rec.knots else [(t_now, *c.tolist())], dtype=float)
        rec.arcs.append(self._arc(knots, t_now, c, p))
        rec.impacts.append(p)
        rec.v_in.append(np.array(v_before, dtype=float))
        rec.times.append(t_now)
        rec.knots = None
        rec.pending_out = None

    def _record_cap(self, v_now, touching):
        rec = self.rec
        if touching or rec.pending_out is None:
            rec.v_out.append(np.array(v_now, dtype=float))
        else:
            rec.v_out.append(rec.pending_out)

    def _arc(self, knots, t_end, c_end, p_end):
        """``samples`` points of the contact-point equivalent along a flight's centre path."""
        kt = np.append(knots[:, 0], t_end)
        kc = np.vstack([knots[:, 1:], c_end])
        keep = np.concatenate([np.diff(kt) > 0, [True]])
        kt, kc = kt[keep], kc[keep]
        ts = np.linspace(kt[0], kt[-1], self.samples)
        pts = np.stack([np.interp(ts, kt, kc[:, q]) for q in range(3)], axis=1)
        nrm = self.terrain.normal_at(pts[:, 0], pts[:, 1])
        nrm = np.where(np.isfinite(nrm), nrm, [0.0, 0.0, 1.0])
        arc = pts - self.body.radius * nrm
        arc[-1] = p_end
        arc.setflags(write=False)
        return arc

    # -------------------------------------------------------------- exact contact, free flight

    def _align(self, s, alive, w, qp, qv, sd, t):
        """Slots ``alive[w]`` within the detection gap: if the contact begins within the next
        step, advance the free flight to the instant of ``DELTA0`` penetration."""
        c = qp[w, :3]
        lin = qv[w, :3]
        nrm = sd[w, 5:8]
        vc = lin.copy()
        if self.free and self.body.shape == "box":  # the velocity of the touching corner
            om = np.einsum("nij,nj->ni", _quat_mat(qp[w, 3:7]), qv[w, 3:6])
            vc = vc + np.cross(om, sd[w, 2:5] - c)
        va = -np.sum(vc * nrm, axis=1)
        dd = sd[w, 1] + DELTA0
        gn = self.g * nrm[:, 2]
        disc = va * va + 2.0 * gn * dd
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = 2.0 * dd / (va + np.sqrt(np.maximum(disc, 0.0)))
        ok = (disc >= 0.0) & np.isfinite(tau) & (tau >= 0.0) & (tau < TIMESTEP)
        if ok.any():
            sl = alive[w[ok]]
            self._advance(s, sl, tau[ok])
            t[sl] += tau[ok]
            s.forward(sl)

    def _skip(self, s, alive, w, c, lin, t, flights, finish):
        """Clear flights of slots ``alive[w]``, flown in closed form down to the clearance
        ``clear_hit`` above the terrain (or out of it, or to ``max_time``)."""
        h = self.terrain.hit_arcs((c[w, 0].copy(), c[w, 1].copy(), c[w, 2] - self.clear_hit),
                                  (lin[w, 0].copy(), lin[w, 1].copy(), lin[w, 2].copy()), self.g)
        sl = alive[w]
        tau = np.where(h.patch >= 0, h.t, np.nan_to_num(h.t_end, nan=np.inf))
        over = t[sl] + tau >= self.max_time
        tau = np.where(over, self.max_time - t[sl], tau)
        leave = (h.patch < 0) & ~over
        if leave.any():
            msgs = []
            for j in np.flatnonzero(leave).tolist():
                k = int(flights[sl[j]]) + 1
                x0, y0 = float(c[w[j], 0]), float(c[w[j], 1])
                vx, vy = float(lin[w[j], 0]), float(lin[w[j], 1])
                te = float(h.t_end[j])
                if int(h.reason[j]) == 1:
                    msgs.append(_exit_message(self.label, k, x0 + vx * te, y0 + vy * te, True))
                else:
                    msgs.append(f"{self.label}: bounce {k} from x={x0:.3f}, y={y0:.3f} finds no "
                                f"contact with the terrain")
            finish(sl[leave], LEFT, why=msgs)
        fly = ~leave & (over | (tau > 5 * TIMESTEP))
        if fly.any():
            fs, ft = sl[fly], tau[fly]
            if self.rec is not None and self.rec.knots is not None:
                self._knots_ballistic(s, fs[0], float(t[fs[0]]), float(ft[0]))
            self._advance(s, fs, ft)
            t[fs] += ft
            s.forward(fs)
            capped = fly & over
            if capped.any():
                cs = sl[capped]
                finish(cs, CAPPED, self._settle_point(s.qpos[cs, :3]))
                if self.rec is not None:
                    self._record_cap(s.qvel[cs[0], :3], False)

    def _knots_ballistic(self, s, sl, t0, tau):
        """Trace: points of the closed-form stretch of the traced run's flight."""
        c0 = s.qpos[sl, :3].copy()
        v0 = s.qvel[sl, :3].copy()
        for u in np.linspace(0.0, tau, 65)[1:]:
            p = c0 + v0 * u
            p[2] -= 0.5 * self.g * u * u
            self.rec.knots.append((t0 + float(u), *p.tolist()))


# ------------------------------------------------------------------------------ public entry


@dataclass(frozen=True)
class MujocoSettings:
    """How the engine runs (module docstring), beyond the chain's own settings.

    Attributes
    ----------
    max_time : float
        Simulated time after the landing (s) after which a run stops as ``max_bounces``,
        > 0.
    nthread : int
        Threads of MuJoCo's batch (1: the calling thread), >= 1; :func:`settle_mujoco` only.
    samples : int
        Points per drawn flight arc of :func:`trace_mujoco`, >= 2.

    Raises
    ------
    ValueError
        A field out of range, naming it.
    """

    max_time: float = 60.0
    nthread: int = 1
    samples: int = 24

    def __post_init__(self):
        mt = float(self.max_time)
        if not (math.isfinite(mt) and mt > 0.0):
            raise ValueError(f"max_time: must be a finite number > 0, got {self.max_time!r}")
        samples = int(self.samples)
        if samples < 2:
            raise ValueError(f"samples: must be >= 2, got {samples}")
        nthread = int(self.nthread)
        if nthread < 1:
            raise ValueError(f"nthread: must be an integer >= 1, got {self.nthread!r}")
        object.__setattr__(self, "max_time", mt)
        object.__setattr__(self, "samples", samples)
        object.__setattr__(self, "nthread", nthread)


def _arguments(touchdown, g, settings, attitude, spin):
    """The checked arguments of a call: ``(g, r, v, body, friction, rolling resistance, stop
    speed, restitution shifts, (attitudes, spins, tilts))``."""
    g = check_g(g)
    r, v = landing_arrays(touchdown.position, touchdown.velocity)
    n = len(r)
    body = settings.body
    if not isinstance(body, Body):
        raise ValueError(f"body: expected a Body, got {body!r}")
    fr = float(settings.friction)
    if not (math.isfinite(fr) and fr >= 0.0):
        raise ValueError(f"friction: must be a finite number >= 0, got {settings.friction!r}")
    rr = float(settings.rolling_resistance)
    if not (math.isfinite(rr) and rr >= 0.0):
        raise ValueError(f"rolling_resistance: must be a finite number >= 0, got "
                         f"{settings.rolling_resistance!r}")
    stop = float(settings.stop_speed)
    if not (math.isfinite(stop) and stop >= 0.0):
        raise ValueError(f"stop_speed: must be a finite number >= 0, got "
                         f"{settings.stop_speed!r}")
    restitution_shift = touchdown.restitution_shift
    shift = np.zeros(n) if restitution_shift is None else \
        np.broadcast_to(np.asarray(restitution_shift, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(shift)):
        raise ValueError("restitution_shift: must be finite")
    att = None
    if attitude is not None:
        att = np.array(attitude, dtype=float).reshape(-1, 4) if n else np.zeros((0, 4))
        if att.shape != (n, 4) or not np.all(np.isfinite(att)) or \
                np.any(np.linalg.norm(att, axis=1) == 0.0):
            raise ValueError(f"attitude: expected (N, 4) finite nonzero quaternions w, x, y, z, "
                             f"got shape {np.shape(attitude)}")
    sp = None
    if spin is not None:
        sp = np.broadcast_to(np.asarray(spin, dtype=float), (n, 3)).copy()
        if not np.all(np.isfinite(sp)):
            raise ValueError("spin: must be finite (rad/s)")
    tl = None
    if touchdown.tilt is not None:
        tl = np.broadcast_to(np.asarray(touchdown.tilt, dtype=float), (n, 3)).copy()
        if not np.all(np.isfinite(tl)):
            raise ValueError("tilt: must be finite (rad)")
    return g, r, v, body, fr, rr, stop, shift, (att, sp, tl)


def settle_mujoco(terrain: Terrain, touchdown, g, settings, *, label="hop",
                  engine=None) -> SettleBatch:
    """Settle chains of ``N`` landings simulated in MuJoCo (module docstring).

    Parameters
    ----------
    terrain : Terrain
        The surface.
    touchdown : LandingState
        ``N`` landings (:class:`~.chain.LandingState`): ``position`` (m, shape (N, 3), on the
        terrain, the robot as a point; within 1e-6 m), ``velocity`` (m/s, shape (N, 3), into
        the terrain); ``restitution_shift`` (float or shape (N,)) added to the landing patch's
        restitution, the sum clipped to [0, 1]; ``attitude`` (shape (N, 4), quaternions w, x,
        y, z; default a cube face-first: a face on the patch, yawed to the velocity's trace on
        it; the body's lowest point touches the landing point); ``tilt`` (rad, world axes,
        shape (3,) or (N, 3)): that attitude turned by this rotation vector, e.g. the attitude
        error at touchdown; ``spin`` (rad/s, world axes, shape (N, 3); default 0; ignored when
        rotation is locked). ``heading`` and ``friction_shift`` are not used.
    g : float
        Gravity (m/s²), > 0.
    settings : BounceSettings
        ``body`` (the robot's contact body), ``friction`` (Coulomb coefficient, >= 0),
        ``rolling_resistance`` (dimensionless ``c_rr`` >= 0: rolling friction ``c_rr ×
        radius``) and ``stop_speed`` (m/s, >= 0) of the chain; its ``model`` is not used.
    label : str, optional
        Names the hop in the messages.
    engine : MujocoSettings, optional
        ``max_time`` and ``nthread``; default ``MujocoSettings()``.

    Returns
    -------
    SettleBatch
        ``settle`` the contact-point equivalents on the surface, ``bounces`` the flights after
        the landing, ``duration`` the time of settling (s); ``status`` ``settled``,
        ``max_bounces`` (``max_time`` reached), ``left_terrain`` (the centre left the terrain;
        ``reason`` ``"{label}: bounce k leaves the terrain at x=..., y=..."``) or ``invalid``
        (the messages of :func:`.bounce.settle_many`).

    Raises
    ------
    MujocoMissing
        MuJoCo is not installed.
    ValueError
        Bad ``g``, arrays of the wrong shape, a negative ``friction``, ...
    RuntimeError
        A restitution that cannot be calibrated within 0.01 (:func:`calibrate`).
    """
    _mujoco()
    engine = MujocoSettings() if engine is None else engine
    g, r, v, body, fr, rr, stop, shift, pose = _arguments(
        touchdown, g, settings, touchdown.attitude, touchdown.spin)
    batch, _ = _run(terrain, r, v, g, body, fr, rr, stop, shift, pose, engine.max_time,
                    label, engine.nthread)
    return batch


def trace_mujoco(terrain: Terrain, touchdown, g, settings, *, label="hop",
                 engine=None) -> Bounces:
    """The MuJoCo settle chain of one landing, with its impacts and flights.

    Arguments as :func:`settle_mujoco` for one landing (``touchdown.position``,
    ``touchdown.velocity`` shape (3,), ``attitude`` shape (4,), ``spin`` shape (3,), a scalar
    ``restitution_shift``); ``engine.samples`` points per flight arc.

    Returns
    -------
    Bounces
        ``impacts``: the contact points where each contact after a flight begins (on the
        surface), ``impacts[0]`` the landing point; ``v_in`` / ``v_out``: the centre's velocity
        as each contact begins and is released (the last: at settling); ``times``: when each
        contact begins, after the landing, except the last entry, the time of settling (so that
        ``duration`` is that of :func:`settle_mujoco`); ``arcs``: the contact-point equivalent
        (``centre - radius · n̂``) along each flight between contacts, ``samples`` points, ending
        at the next impact; ``settle``, ``settled``, the same numbers as :func:`settle_mujoco`
        gives for this landing; ``model = "mujoco"``.

    Raises
    ------
    MujocoMissing
        MuJoCo is not installed.
    TerrainExit
        The run leaves the terrain (the message of ``SettleBatch.reason``).
    ValueError
        An invalid landing (the message of ``SettleBatch.reason``) or bad arguments.
    """
    _mujoco()
    engine = MujocoSettings() if engine is None else engine
    attitude, spin = touchdown.attitude, touchdown.spin
    att = None if attitude is None else np.asarray(attitude, dtype=float).reshape(1, 4)
    sp = None if spin is None else np.asarray(spin, dtype=float).reshape(1, 3)
    one = dataclasses.replace(
        touchdown, position=np.asarray(touchdown.position, dtype=float).reshape(1, -1),
        velocity=np.asarray(touchdown.velocity, dtype=float).reshape(1, -1),
        restitution_shift=0.0 if touchdown.restitution_shift is None
        else touchdown.restitution_shift)
    one = dataclasses.replace(one, tilt=None if touchdown.tilt is None
                              else np.asarray(touchdown.tilt, dtype=float).reshape(1, 3))
    g, r, v, body, fr, rr, stop, shift, pose = _arguments(one, g, settings, att, sp)
    batch, rec = _run(terrain, r, v, g, body, fr, rr, stop, shift, pose, engine.max_time,
                      label, 1, engine.samples)
    err = batch.error(0)
    if err is not None:
        raise err
    impacts = np.array(rec.impacts, dtype=float)
    times = np.array(rec.times, dtype=float)
    times[-1] = float(batch.duration[0])
    v_out = np.array(rec.v_out, dtype=float)
    arrays = (impacts, terrain.patch_at(impacts[:, 0], impacts[:, 1]).astype(np.int64),
              np.array(rec.v_in, dtype=float), v_out, times, np.array(batch.settle[0]))
    for a in arrays:
        a.setflags(write=False)
    return Bounces(impacts=arrays[0], patches=arrays[1], v_in=arrays[2], v_out=arrays[3],
                   times=arrays[4], arcs=tuple(rec.arcs), settle=arrays[5],
                   settled=bool(batch.status[0] == SETTLED), model="mujoco")
