"""The ``impulse`` bounce model: rigid-body impacts with friction and spin, and the roll-out.

The paper's rule (section 2.1) scales the whole velocity by the restitution ``μ`` at every impact,
so the drift along the ground shrinks like the bounce height. A body that strikes the ground
obliquely loses its along-ground speed to friction instead, and a round body keeps part of it as
spin. This model follows the rigid-body impact theory of Brach, *Mechanical Impact
Dynamics* (1991, ch. 4) and Stronge, *Impact Mechanics* (2000, ch. 2-3) for a round body of
radius ``r`` and moment of inertia ``I = k m r²`` (:class:`~hopmission.planner.world.body.Body`).

Impact
    With ``n̂`` the patch normal, ``v_n = v·n̂ < 0`` the normal and ``v_t`` the tangential
    velocity of the centre, ``w = r ω`` the spin as a surface speed and
    ``u = v_t - w × n̂`` the slip of the contact point, the normal impulse per unit mass is
    ``j_n = -(1 + e) v_n`` (``e`` the patch restitution, ``μ`` of the terrain). The tangential
    impulse that turns the slip into ``-e_t u`` is ``-(1 + e_t) q u``, with ``q = k / (1 + k)``
    (``q = 1`` with rotation locked) and ``e_t`` the tangential restitution in Cross's
    convention (*Am. J. Phys.* 70, 482 (2002); -1 frictionless, 0 a rigid stick, > 0 a grip
    that reverses the slip); Coulomb's law caps it at ``f j_n`` (``f`` the friction
    coefficient):

    .. math:: \\mathbf{j}_t = -\\mathbf{u}\\,\\min\\Big((1 + e_t)\\,q,
              \\frac{f\\,j_n}{|\\mathbf{u}|}\\Big),
              \\qquad \\mathbf{v}' = \\mathbf{v}_t + \\mathbf{j}_t - e\\,v_n\\hat{\\mathbf{n}},
              \\qquad \\mathbf{w}' = \\mathbf{w} - \\hat{\\mathbf{n}}\\times\\mathbf{j}_t / k.

    Rolling resistance acts in the impact too: a couple of up to ``c_rr r j_n`` (the torque of
    the roll-out below, integrated over the impact) takes up to ``c_rr j_n / k`` off the rolling
    part of ``w`` before friction acts.

    Friction and the rolling couple share one limit, an ellipse, as the friction force and the
    moment of a contact patch do in the ellipsoidal limit surface of Howe & Cutkosky
    (*Int. J. Robot. Res.* 15, 557 (1996)) and in MuJoCo's elliptic friction cone:

    .. math:: \\Big(\\frac{|\\mathbf{j}_t|}{f\\,j_n}\\Big)^2
              + \\Big(\\frac{\\rho}{c_{rr}\\,j_n}\\Big)^2 \\le 1,

    ``ρ`` the couple as a force at the contact. The impact is solved with the whole couple,
    then once more with the couple's limit cut to ``c_rr j_n √(1 - (|j_t| / f j_n)²)`` (one
    corrector pass): a sliding impact, whose friction is at its limit, meets no rolling
    resistance, a gentle one nearly all of it.

    A soft contact cannot slip without moving along its normal (Todorov, *Convex and
    analytically-invertible dynamics with contacts and constraints*, ICRA 2014: "the only way
    to initiate slip is to generate some motion in the normal direction"): an impact whose
    contact point arrives slipping at ``|u|`` leaves with ``κ |u|`` more normal speed,

    .. math:: v'_n = -e\\,v_n + \\kappa\\,|\\mathbf{u}|  \\qquad (e > 0),

    ``κ`` the slip rebound (``0`` a rigid body; a plastic impact, ``e = 0``, gains none). Fitted
    to MuJoCo's oblique impacts with ``e_t`` it is :data:`SLIP_REBOUND`, the default.

    The first case is stick (with ``e_t = 0`` the contact point leaves without slip: a solid
    sphere keeps 5/7 of its tangential speed), the second slip (it loses ``f (1 + e) |v_n|``).
    The spin is carried unchanged through the flight that follows. MuJoCo's soft friction
    does not stop the slip within an impact: fitted to its oblique impacts it behaves as
    ``e_t ≈ -0.40`` (docs/bounce.md), the default.

Roll-out
    A bounce that would rise less than :data:`H_MIN` above its patch is not flown: the rest of
    the decaying bounces is one plastic impact (``e = 0``, the same law), and the body moves on
    the ground. There gravity's along-patch part ``g_t`` drives it and friction ``F`` holds the
    contact point (stick) up to ``f g n_z``; rolling resistance is a torque of up to ``c_rr r N``
    against the rolling, sharing the elliptic limit with friction as in the impact (a sphere
    rolling on level ground then decelerates by ``c_rr g √(1 - r²) / (1 + k)``, ``r = c_rr /
    (f (1 + k))``). Each step takes the friction that ends the slip within the step, capped by
    Coulomb's law (an implicit step, stable at any step length):

    .. math:: \\mathbf{F} = -\\frac{\\mathbf{u}/\\Delta t + \\mathbf{g}_t}{1 + 1/k},
              \\qquad |\\mathbf{F}| \\le f g n_z .

    The body follows the ground across patch edges (its velocity projected on the new patch)
    and stops where its speed falls below the stop speed, as the paper's section 5 stops the
    bouncing.

The normal restitution ``e`` here is the patch's ``μ``; the along-ground motion is friction's,
not ``μ``'s. With ``f = 0`` and rotation locked, the tangential velocity is kept at every impact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ContactLaw", "H_MIN", "RollOut", "RollStart", "SLIP_REBOUND", "TANGENTIAL_RESTITUTION",
           "impulse", "roll_out"]

#: A bounce rising less than this above its patch (m) is not flown: the body stays in contact.
H_MIN = 0.01
#: The default tangential restitution ``e_t``: fitted to MuJoCo's oblique impacts (docs/bounce.md).
TANGENTIAL_RESTITUTION = -0.40
#: The default slip rebound ``κ``: fitted to MuJoCo's oblique impacts (docs/bounce.md).
SLIP_REBOUND = 0.008
_DT_MAX = 0.25  # longest roll-out step (s)
_DT_MIN = 1e-3  # shortest roll-out step (s)
_STEP_FRACTION = 0.5  # a roll-out step travels at most this fraction of the terrain's feature size
# rows of the roll-out's state matrix
_X, _Y, _Z, _VX, _VY, _VZ, _WX, _WY, _WZ, _T, _F, _I = range(12)
_ROWS = 12
_V = slice(_VX, _VZ + 1)
_W = slice(_WX, _WZ + 1)
MAX_ROLL_TIME = 120.0  # a roll-out still moving after this long (s) is capped


@dataclass(frozen=True)
class ContactLaw:
    """The constants of the impulse model for one chain (see the module docstring).

    Attributes
    ----------
    friction : float
        Coulomb coefficient ``f`` of the ground, >= 0.
    rolling_resistance : float
        ``c_rr``: rolling-resistance torque over ``r N``, >= 0 (MuJoCo's rolling friction
        ``c_rr r``, in m).
    ik : float
        ``1 / k = m r² / I``; 0 with rotation locked.
    tangential_restitution : float
        ``e_t`` in [-1, 1]: the slip after a sticking impact is ``-e_t`` times the slip before.
    slip_rebound : float
        ``κ >= 0``: normal speed gained per unit of the contact point's slip at an impact
        (0 a rigid body).
    """

    friction: float
    rolling_resistance: float
    ik: float
    tangential_restitution: float = 0.0
    slip_rebound: float = 0.0

    @property
    def q(self) -> float:
        """Impulse per unit slip of a sticking impact, ``(1 + e_t) k / (1 + k)`` (``1 + e_t``
        with rotation locked)."""
        return (1.0 + self.tangential_restitution) / (1.0 + self.ik)


def _cross_n(wx, wy, wz, nx, ny, nz):
    """``w × n̂`` on components."""
    return wy * nz - wz * ny, wz * nx - wx * nz, wx * ny - wy * nx


def impulse(v, w, n, e, c: ContactLaw, friction=None):
    """One impact (module docstring), vectorized over the components' shapes.

    Parameters
    ----------
    v : tuple of 3 arrays
        Incoming velocity of the centre (m/s), pointing into the patch.
    w : tuple of 3 arrays
        Spin as a surface speed ``r ω`` (m/s).
    n : tuple of 3 arrays
        Unit upward normal of the patch.
    e : float or array
        Normal restitution, in [0, 1].
    c : ContactLaw
        Friction, rolling resistance and inertia.
    friction : float or array, optional
        Coulomb coefficient per impact, in place of ``c.friction`` (a dispersed run's).

    Returns
    -------
    (v', w') : tuple of two 3-tuples of arrays
        Outgoing velocity (m/s) and spin (m/s).
    """
    vx, vy, vz = (np.asarray(a, dtype=float) for a in v)
    w = tuple(np.asarray(a, dtype=float) for a in w)
    nx, ny, nz = n
    vn = vx * nx + vy * ny + vz * nz
    t = (vx - vn * nx, vy - vn * ny, vz - vn * nz)
    jn = -(1.0 + e) * np.minimum(vn, 0.0)
    lim = (c.friction if friction is None else friction) * jn
    if c.ik > 0.0 and c.rolling_resistance > 0.0:
        couple = c.rolling_resistance * jn
        jt, *_ = _tangential(t, w, n, couple, lim, c)
        couple = couple * _share(jt, lim)
    else:
        couple = 0.0
    (jx, jy, jz), wo = _tangential(t, w, n, couple, lim, c)[1:]
    en = -e * np.minimum(vn, 0.0) + np.maximum(vn, 0.0)
    if c.slip_rebound > 0.0:  # the soft contact's rebound from the arriving slip
        cx, cy, cz = _cross_n(*w, nx, ny, nz)
        ux, uy, uz = t[0] - cx, t[1] - cy, t[2] - cz
        en = en + np.where(np.asarray(e) > 0.0, c.slip_rebound, 0.0) * np.sqrt(
            ux * ux + uy * uy + uz * uz)
    vo = (t[0] + jx + en * nx, t[1] + jy + en * ny, t[2] + jz + en * nz)
    return vo, wo


def _share(jt, lim):
    """The part of the rolling couple's limit that a friction impulse (or force) ``jt`` leaves
    under the elliptic limit (module docstring): ``√(1 - (jt / lim)²)``."""
    r = np.minimum(jt / np.where(lim > 0.0, lim, 1.0), 1.0)
    return np.sqrt(1.0 - r * r)


def _tangential(t, w, n, couple, lim, c: ContactLaw):
    """The tangential part of one impact: ``(|j_t|, j_t, w')``, the friction impulse that turns
    the contact point's slip into ``-e_t`` of itself, capped at ``lim``, after the rolling
    couple (up to ``couple``, as an impulse at the contact) has acted on the spin ``w``."""
    wx, wy, wz = w
    nx, ny, nz = n
    ik = c.ik
    spare = 0.0
    if ik > 0.0 and np.any(couple):
        wx, wy, wz, spare = _resist(wx, wy, wz, nx, ny, nz, couple, ik)
    cx, cy, cz = _cross_n(wx, wy, wz, nx, ny, nz)
    ux, uy, uz = t[0] - cx, t[1] - cy, t[2] - cz
    um = np.sqrt(ux * ux + uy * uy + uz * uz)
    jm = np.minimum(_stick((1.0 + c.tangential_restitution) * um, spare, ik), lim)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(um > 0.0, jm / np.where(um > 0.0, um, 1.0), 0.0)
    j = (-scale * ux, -scale * uy, -scale * uz)
    if ik == 0.0:
        return jm, j, (wx, wy, wz)
    # the part of the friction impulse the rolling couple does not take up spins the body
    turn = ik * np.where(jm > spare, (jm - spare) / np.where(jm > 0.0, jm, 1.0), 0.0)
    kx, ky, kz = _cross_n(*j, nx, ny, nz)  # j × n = -(n × j)
    return jm, j, (wx + turn * kx, wy + turn * ky, wz + turn * kz)


def _resist(wx, wy, wz, nx, ny, nz, cap, ik):
    """The rolling couple, up to ``cap`` (an impulse or a force per unit mass, as a tangential
    force at the contact), against the rolling part of the spin ``w``: ``(w', spare)``, the
    spin after it and the part of ``cap`` left to resist a spin-up."""
    wn = wx * nx + wy * ny + wz * nz
    rx, ry, rz = wx - wn * nx, wy - wn * ny, wz - wn * nz
    wm = np.sqrt(rx * rx + ry * ry + rz * rz)
    dec = cap * ik
    frac = np.where(wm > dec, dec / np.where(wm > 0.0, wm, 1.0), 1.0)
    spare = np.maximum(cap - wm / ik, 0.0)
    return wx - frac * rx, wy - frac * ry, wz - frac * rz, spare


def _stick(need, spare, ik):
    """Magnitude of the tangential impulse (or force) that changes the contact point's slip by
    ``need``: the body's translation takes all of it, its spin what the rolling couple's
    ``spare`` does not hold back (``|j| + ik (|j| - spare)⁺ = need``)."""
    return np.where(need <= spare, need, (need + ik * spare) / (1.0 + ik))


@dataclass(frozen=True, eq=False)
class RollStart:
    """Bodies at the start of a roll-out on the ground (:func:`roll_out`).

    Attributes
    ----------
    x, y : array_like, shape (N,)
        Start points on the ground (m).
    v, w : array_like, shape (N, 3)
        Velocity along the patch (m/s) and spin ``r ω`` (m/s).
    patch : array_like of int, shape (N,)
        Patch under each start.
    friction : array_like, shape (N,), optional
        Coulomb coefficient of each body's ground, in place of the law's (a dispersed run's).
    """

    x: object
    y: object
    v: object
    w: object
    patch: object
    friction: object = None


def _roll_state(terrain, bodies: RollStart, p, c: ContactLaw):
    """The state matrix of :func:`roll_out`'s bodies (one row per quantity, one column per
    body), their velocities projected onto their patches, and those patches' normals (3, N)."""
    n_rows = len(p)
    S = np.empty((_ROWS, n_rows))
    S[_X], S[_Y] = np.asarray(bodies.x, dtype=float), np.asarray(bodies.y, dtype=float)
    S[_Z] = terrain.plane_heights(p, S[_X], S[_Y])
    S[_V] = np.asarray(bodies.v, dtype=float).reshape(n_rows, 3).T
    S[_W] = np.asarray(bodies.w, dtype=float).reshape(n_rows, 3).T
    S[_T] = 0.0
    S[_F] = np.asarray(c.friction if bodies.friction is None else bodies.friction, dtype=float)
    S[_I] = np.arange(n_rows)
    n = terrain.normals[p].T.copy()
    vn = S[_VX] * n[0] + S[_VY] * n[1] + S[_VZ] * n[2]
    S[_V] -= vn * n
    return S, n


def _roll_step(S, n, sp, g, c: ContactLaw, stop, step_len):
    """One implicit friction step of every moving body (module docstring), in place on the
    state matrix ``S``; ``sp`` are the bodies' speeds (m/s). The step that crosses the stop
    speed ends at the crossing (the speed taken linear in the step)."""
    vx, vy, vz = S[_VX], S[_VY], S[_VZ]
    nx, ny, nz = n
    crr = c.rolling_resistance
    ik = c.ik
    dt = np.clip(step_len / np.maximum(sp, 1e-12), _DT_MIN, _DT_MAX)
    gn = g * nz
    gx, gy, gz = gn * nx, gn * ny, gn * nz - g  # gravity along the patch
    lim = S[_F] * gn
    inv = 1.0 / dt

    def forces(couple):
        # the rolling couple (up to ``couple`` per unit mass, as a force at the contact)
        # against the rolling, then the friction that ends the slip within the step, capped
        # by Coulomb's law
        wx, wy, wz = S[_WX], S[_WY], S[_WZ]
        spare = 0.0
        if couple is not None:
            wx, wy, wz, spare = _resist(wx, wy, wz, nx, ny, nz, couple * dt, ik)
            spare = spare / dt
        cx, cy, cz = _cross_n(wx, wy, wz, nx, ny, nz)
        fx = -((vx - cx) * inv + gx)
        fy = -((vy - cy) * inv + gy)
        fz = -((vz - cz) * inv + gz)
        need = np.sqrt(fx * fx + fy * fy + fz * fz)
        fm = np.minimum(_stick(need, spare, ik), lim)
        return wx, wy, wz, spare, fx, fy, fz, need, fm

    if ik > 0.0 and crr > 0.0:  # rolling resistance: a torque against the rolling
        couple = crr * gn
        fm = forces(couple)[-1]
        wx, wy, wz, spare, fx, fy, fz, need, fm = forces(couple * _share(fm, lim))
    else:
        wx, wy, wz, spare, fx, fy, fz, need, fm = forces(None)
    cap = np.where(need > 0.0, fm / np.where(need > 0.0, need, 1.0), 0.0)
    fx, fy, fz = fx * cap, fy * cap, fz * cap
    ax, ay, az = gx + fx, gy + fy, gz + fz
    ux, uy, uz = vx + ax * dt, vy + ay * dt, vz + az * dt
    sp_new = np.sqrt(ux * ux + uy * uy + uz * uz)
    cross = sp_new < stop
    theta = np.where(cross, np.clip((sp - stop) / np.maximum(sp - sp_new, 1e-300),
                                    0.0, 1.0), 1.0)
    h = dt * theta
    xn = S[_X] + vx * h + 0.5 * ax * h * h
    yn = S[_Y] + vy * h + 0.5 * ay * h * h
    if ik > 0.0:  # what the rolling couple does not hold back spins the body
        turn = ik * h * np.where(fm > spare, (fm - spare) / np.where(fm > 0.0, fm, 1.0), 0.0)
        jx, jy, jz = _cross_n(fx, fy, fz, nx, ny, nz)  # f × n = -(n × f)
        wx, wy, wz = wx + turn * jx, wy + turn * jy, wz + turn * jz
    S[_WX], S[_WY], S[_WZ] = wx, wy, wz
    S[_VX] = np.where(cross, 0.0, ux)
    S[_VY] = np.where(cross, 0.0, uy)
    S[_VZ] = np.where(cross, 0.0, uz)
    S[_T] += h
    S[_X], S[_Y] = xn, yn


def roll_out(terrain, bodies: RollStart, g, c: ContactLaw, stop, *, path=False) -> RollOut:
    """Move bodies on the ground until each is slower than ``stop`` (module docstring).

    Parameters
    ----------
    terrain : Terrain
        The surface.
    bodies : RollStart
        Where the ``N`` bodies start, their velocities, spins, patches and frictions.
    g : float
        Gravity (m/s²).
    c : ContactLaw
        Friction, rolling resistance and inertia.
    stop : float
        Stop speed (m/s).
    path : bool, optional
        Keep the points passed (for drawing one body's roll-out).

    Returns
    -------
    RollOut
        Where each body stops, how long it took, and whether it left the terrain or was
        still moving after :data:`MAX_ROLL_TIME`.
    """
    n_rows = len(bodies.x)
    p = np.array(bodies.patch, dtype=np.int64).reshape(n_rows)
    # the state of the bodies still moving, one row per quantity: filtered in one go
    S, n = _roll_state(terrain, bodies, p, c)
    normals = terrain.normals
    out = np.full((n_rows, 3), np.nan)
    t_out = np.zeros(n_rows)
    code = np.zeros(n_rows, dtype=np.int8)  # 0 rest, 1 still moving (capped), 2 left terrain
    size = terrain.feature_size
    step_len = _STEP_FRACTION * size if math.isfinite(size) else math.inf
    pts = [S[_X:_Z + 1].T.copy()] if path else None
    pts_t = [S[_T].copy()] if path else None

    def finish(sel, c_):
        i = S[_I, sel].astype(np.int64)
        out[i] = S[_X:_Z + 1, sel].T
        t_out[i] = S[_T, sel]
        code[i] = c_

    while S.shape[1]:
        vx, vy, vz = S[_VX], S[_VY], S[_VZ]
        sp = np.sqrt(vx * vx + vy * vy + vz * vz)
        done = (sp < stop) | (sp <= 1e-9)
        late = ~done & (S[_T] >= MAX_ROLL_TIME)
        if done.any() or late.any():
            finish(done, 0)
            finish(late, 1)
            keep = ~(done | late)
            S, n, p, sp = S[:, keep], n[:, keep], p[keep], sp[keep]
            if not S.shape[1]:
                break
        _roll_step(S, n, sp, g, c, stop, step_len)
        q = terrain.patch_at(S[_X], S[_Y])
        gone = q < 0
        if gone.any():
            S[_Z, gone] = np.nan
            finish(gone, 2)
            keep = ~gone
            S, n, p, q = S[:, keep], n[:, keep], p[keep], q[keep]
            if not S.shape[1]:
                break
        moved = np.flatnonzero(q != p)
        if moved.size:
            nq = normals[q[moved]].T
            vm = S[_V][:, moved]
            S[_VX:_VZ + 1, moved] = vm - np.sum(vm * nq, axis=0) * nq
            n[:, moved] = nq
            p = q
        S[_Z] = terrain.plane_heights(p, S[_X], S[_Y])
        if path:
            pts.append(S[_X:_Z + 1].T.copy())
            pts_t.append(S[_T].copy())
    one = path and n_rows == 1
    return RollOut(point=out, time=t_out, code=code,
                   path=np.concatenate(pts) if one else None,
                   path_times=np.concatenate(pts_t) if one else None)


@dataclass(frozen=True, eq=False)
class RollOut:
    """Result of :func:`roll_out`.

    Attributes
    ----------
    point : ndarray, shape (N, 3)
        Where each body stopped (m); z nan where it left the terrain.
    time : ndarray, shape (N,)
        Duration of each roll-out (s).
    code : ndarray of int8, shape (N,)
        0 at rest, 1 still moving after :data:`MAX_ROLL_TIME`, 2 left the terrain.
    path : ndarray, shape (S, 3) or None
        The points passed, for a single body with ``path=True``.
    path_times : ndarray, shape (S,) or None
        Their times from the start of the roll-out (s).
    """

    point: np.ndarray
    time: np.ndarray
    code: np.ndarray
    path: np.ndarray | None
    path_times: np.ndarray | None
