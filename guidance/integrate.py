"""Dormand–Prince 5(4) with a terminal event: a scalar driver and a batched driver.

:func:`scipy.integrate.solve_ivp` spends most of a hop's time in its own per-step bookkeeping
(array allocation, validation, dense-output objects) rather than in the right-hand side, which
for a hop is a few microseconds of scalar arithmetic. This module runs the same method -- the
Dormand–Prince 5(4) pair with FSAL and DOPRI5's PI step-size controller (Hairer, Nørsett &
Wanner, *Solving ODEs I*, II.4) -- twice over:

:func:`dopri45`
    one state, on plain lists of floats (the flight of one hop);
:func:`dopri45_batch`
    many independent states, one row each, on numpy arrays (a dispersion campaign): every row
    keeps its own step size, acceptance, controller memory and event location, so a row's
    result does not depend on the rows it is integrated with.

Both read the one tableau below, the one step-size controller (:func:`_controller`, :func:`_shrink`)
and the one initial-step rule (:func:`_initial_step`), written once over an ``ops`` namespace
(:data:`_FLOAT_OPS` for floats, :data:`_ARRAY_OPS` for rows of arrays). The scalar step is
generated once per state size as straight-line code from the tableau (:func:`_stepper`: no
per-stage list comprehension, which for 8 floats costs more than the sums); the batched step
(:func:`_batch_step`) is the same tableau as numpy row operations.

A terminal event ``g(t, y)`` crossing from positive to non-positive is located exactly, by both
drivers alike (:func:`_locate`, and :func:`_locate_rows` on rows): the sign change is detected at
an accepted step; from the secant of the step's end values, the secant method, bracketed, runs
on exact Dormand–Prince sub-steps of ``t* - t_n`` from the step's start (integrator accuracy,
not interpolation accuracy) until ``|g| < 1e-12 (1 + |r|)`` (``r`` the first three components).

The float and row forms of the step and of the locator are twins side by side: the row form on
one state costs several times the float form (numpy's per-call overhead), and the float form
run row by row several times the row form.

The integrators are used by :func:`hopmission.guidance.flight.fly` (by default) and
:func:`hopmission.guidance.batch.fly_batch`; any :func:`solve_ivp` method can be chosen for the
former instead, and the tests check they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Integration", "BatchIntegration", "dopri45", "dopri45_batch", "EVENT", "END",
           "UNDEFINED", "STALLED"]

# Dormand–Prince 5(4) tableau
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_B = _A[6]
# error weights: b - b* (b* the embedded 4th-order weights, 7 stages with FSAL)
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


@dataclass(frozen=True, eq=False)
class Integration:
    """Result of :func:`dopri45`.

    Attributes
    ----------
    t : list of float
        Accepted step times, from ``t0`` to the end (the event time if one occurred).
    y : list of list of float
        States at those times.
    f : list of list of float
        Right-hand side at those states.
    event : bool
        Whether the terminal event ended the integration.
    nfev : int
        Right-hand-side evaluations.
    message : str
        How the integration ended.
    aux : list or None
        With ``aux=`` given to :func:`dopri45`, its value at each state, right after the
        evaluation of ``fun`` there (the FSAL one, or the exact sub-step's at the event).
    """

    t: list
    y: list
    f: list
    event: bool
    nfev: int
    message: str
    aux: list | None = None


class _FLOAT_OPS:  # noqa: N801 -- a namespace, as numpy is for arrays
    """The element-wise operations of :func:`_controller` and :func:`_initial_step` on floats."""

    where = staticmethod(lambda c, a, b: a if c else b)
    minimum = staticmethod(min)
    maximum = staticmethod(max)

    @staticmethod
    def rms(v, sc):
        """RMS of ``v / sc`` over the state (lists)."""
        return math.sqrt(sum((a / s) ** 2 for a, s in zip(v, sc, strict=True)) / len(v))

    @staticmethod
    def scale(y, atol, rtol):
        return [atol + rtol * abs(v) for v in y]

    @staticmethod
    def axpy(y, h, f):
        return [a + h * b for a, b in zip(y, f, strict=True)]

    @staticmethod
    def sub(a, b):
        return [p - q for p, q in zip(a, b, strict=True)]


class _ARRAY_OPS:  # noqa: N801
    """The same on arrays with one state per row (``h`` and the norms: one value per row)."""

    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)

    @staticmethod
    def rms(v, sc):
        return np.sqrt(np.sum((v / sc) ** 2, axis=1) / v.shape[1])

    @staticmethod
    def scale(y, atol, rtol):
        return atol + rtol * np.abs(y)

    @staticmethod
    def axpy(y, h, f):
        return y + h[:, None] * f

    @staticmethod
    def sub(a, b):
        return a - b


_BETA = 0.04
"""PI step-size control (Hairer, Nørsett & Wanner II.4; DOPRI5's default): the next step is
``h · 0.9 · err^-(0.2 - 0.75 β) · err_old^β``, at most 5× and at least 0.2× the last one, and
never larger than the last one right after a rejected step."""
_EXPO = 0.2 - 0.75 * _BETA


def _controller(en, err_old, rejected, ops):
    """Growth factor of the step after an accepted one, and the new ``err_old``.

    ``en`` is the accepted step's error norm (<= 1), ``err_old`` the last accepted one's
    (at least 1e-4; 1e-4 at the start), ``rejected`` whether this step followed a rejection.
    """
    fac = ops.where(en == 0.0, 5.0, ops.minimum(5.0, ops.maximum(
        0.2, 0.9 * ops.where(en > 0.0, en, 1.0) ** -_EXPO * err_old**_BETA)))
    return ops.where(rejected, ops.minimum(fac, 1.0), fac), ops.maximum(en, 1e-4)


def _shrink(en, ops):
    """Factor of a rejected step (error norm ``en`` > 1): ``max(0.2, 0.9 en^-(0.2 - 0.75 β))``."""
    return ops.maximum(0.2, 0.9 * en**-_EXPO)


def _initial_step(fun, t, y, f, atol, rtol, ops):
    """Hairer's estimate of the first step (*Solving ODEs I*, II.4): ``(h, evaluations)``."""
    sc = ops.scale(y, atol, rtol)
    d0, d1 = ops.rms(y, sc), ops.rms(f, sc)
    h0 = ops.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / ops.where(d1 > 0, d1, 1.0))
    f1 = fun(t + h0, ops.axpy(y, h0, f))
    d2 = ops.rms(ops.sub(f1, f), sc) / h0
    dm = ops.maximum(d1, d2)
    h1 = ops.where(dm <= 1e-15, ops.maximum(1e-6, h0 * 1e-3),
                   (0.01 / ops.where(dm > 0, dm, 1.0)) ** 0.2)
    return ops.minimum(100 * h0, h1), 1


_STEPPERS: dict = {}


def _stepper(n):
    """One Dormand–Prince step for states of ``n`` floats, unrolled, with the error norm.

    Returns ``step(fun, t, y, f0, h, atol, rtol) -> (y_new, f_new, err_norm)``, generated once
    per ``n`` as straight-line code from the tableau: stage ``j`` evaluates ``fun`` at
    ``y + Σ (h a_jk) k_k``, the new state is ``y + Σ (h b_k) k_k``, the error estimate
    ``Σ (h e_k) k_k`` and its norm the RMS of ``err / (atol + rtol max(|y|, |y_new|))``.
    """
    step = _STEPPERS.get(n)
    if step is not None:
        return step
    ix = range(n)

    def lst(expr):
        return "[" + ", ".join(expr.format(i=i) for i in ix) + "]"

    def unpack(name):
        return ", ".join(f"{name}{i}" for i in ix) + ","

    # p: y; q, r, s, u, w, x, z: k1 ... k7; n: y_new
    lines = [
        "def step(fun, t, y, f0, h, atol, rtol):",
        f"    {unpack('p')} = y",
        f"    {unpack('q')} = f0",
        "    c = h * A10",
        "    r_ = fun(t + C1 * h, " + lst("p{i} + c * q{i}") + ")",
        f"    {unpack('r')} = r_",
        "    c1, c2 = h * A20, h * A21",
        "    s_ = fun(t + C2 * h, " + lst("p{i} + c1 * q{i} + c2 * r{i}") + ")",
        f"    {unpack('s')} = s_",
        "    c1, c2, c3 = h * A30, h * A31, h * A32",
        "    u_ = fun(t + C3 * h, " + lst("p{i} + c1 * q{i} + c2 * r{i} + c3 * s{i}") + ")",
        f"    {unpack('u')} = u_",
        "    c1, c2, c3, c4 = h * A40, h * A41, h * A42, h * A43",
        "    w_ = fun(t + C4 * h, "
        + lst("p{i} + c1 * q{i} + c2 * r{i} + c3 * s{i} + c4 * u{i}")
        + ")",
        f"    {unpack('w')} = w_",
        "    c1, c2, c3, c4, c5 = h * A50, h * A51, h * A52, h * A53, h * A54",
        "    x_ = fun(t + h, "
        + lst("p{i} + c1 * q{i} + c2 * r{i} + c3 * s{i} + c4 * u{i} + c5 * w{i}")
        + ")",
        f"    {unpack('x')} = x_",
        "    b1, b3, b4, b5, b6 = h * B0, h * B2, h * B3, h * B4, h * B5",
        *(
            f"    n{i} = p{i} + b1 * q{i} + b3 * s{i} + b4 * u{i} + b5 * w{i} + b6 * x{i}"
            for i in ix
        ),
        "    y_new = " + lst("n{i}"),
        "    k7 = fun(t + h, y_new)",
        f"    {unpack('z')} = k7",
        "    e1, e3, e4, e5, e6, e7 = h * E0, h * E2, h * E3, h * E4, h * E5, h * E6",
        # max(abs(p), abs(n)) without the calls: ay = |p|, an = |n|
        *(f"    ay{i} = p{i} if p{i} >= 0.0 else -p{i}" for i in ix),
        *(f"    an{i} = n{i} if n{i} >= 0.0 else -n{i}" for i in ix),
        "    en = sqrt(("
        + " + ".join(
            f"((e1 * q{i} + e3 * s{i} + e4 * u{i} + e5 * w{i} + e6 * x{i} + e7 * z{i})"
            f" / (atol + rtol * (an{i} if an{i} > ay{i} else ay{i}))) ** 2"
            for i in ix
        )
        + f") / {n})",
        "    return y_new, k7, en",
    ]
    env = {"sqrt": math.sqrt, "C1": _C[1], "C2": _C[2], "C3": _C[3], "C4": _C[4]}
    for i in range(1, 6):
        for j, v in enumerate(_A[i]):
            env[f"A{i}{j}"] = v
    for j, v in enumerate(_B):
        env[f"B{j}"] = v
    for j, v in enumerate(_E):
        env[f"E{j}"] = v
    exec("\n".join(lines), env)  # noqa: S102 -- generated from the tableau above only
    step = _STEPPERS[n] = env["step"]
    return step


def dopri45(
    fun,
    t0,
    y0,
    t_end,
    *,
    rtol=1e-7,
    atol=1e-7,
    event=None,
    max_step=math.inf,
    first_step=None,
    max_steps=100000,
    aux=None,
):
    """Integrate ``y' = fun(t, y)`` from ``t0`` to ``t_end`` or a terminal event.

    Parameters
    ----------
    fun : callable
        ``fun(t, y) -> list``; ``y`` is a list of floats.
    t0, t_end : float
        Interval (s).
    y0 : sequence of float
        Initial state.
    rtol, atol : float, optional
        Tolerances of the local error (RMS norm, as in ``solve_ivp``).
    event : callable, optional
        ``event(t, y) -> float``; the integration stops where it crosses from positive to
        non-positive (a terminal event of direction -1).
    max_step : float, optional
        Largest step (s).
    first_step : float, optional
        Initial step (s); default from the standard estimate.
    max_steps : int, optional
        Give up after this many steps.
    aux : callable, optional
        ``aux() -> object``, called right after ``fun`` has been evaluated at each recorded
        state (at the start, at each accepted step's end -- its FSAL evaluation -- and at the
        event); the values are returned in :attr:`Integration.aux`. A right-hand side that
        remembers a by-product of its last call (the guidance command) can so return it for
        the recorded states without evaluating it again.

    Returns
    -------
    Integration
    """
    t = float(t0)
    y = [float(v) for v in y0]
    n = len(y)
    f = fun(t, y)
    nfev = 1
    xs = None if aux is None else [aux()]
    if first_step is None:
        h, k = _initial_step(fun, t, y, f, atol, rtol, _FLOAT_OPS)
        nfev += k
    else:
        h = float(first_step)
    h = min(h, max_step, t_end - t)
    ts, ys, fs = [t], [y], [f]
    step = _stepper(n)
    g_prev = event(t, y) if event is not None else None
    err_old = 1e-4  # the last accepted step's error norm (PI control)
    rejected = False
    for _ in range(max_steps):
        if t >= t_end:
            return Integration(ts, ys, fs, False, nfev, "reached the end of the interval", xs)
        if t_end - t < h:
            h = t_end - t
        while True:
            y_new, f_new, en = step(fun, t, y, f, h, atol, rtol)
            nfev += 6
            if en <= 1.0:
                break
            h *= _shrink(en, _FLOAT_OPS)
            rejected = True
            if h < 1e-14 * max(1.0, abs(t)):
                return Integration(ts, ys, fs, False, nfev, "step size fell below 1e-14", xs)
        t_new = t + h
        if event is not None:
            g_new = event(t_new, y_new)
            if g_prev > 0.0 and g_new <= 0.0:
                a_new = None if aux is None else aux()
                te, ye, fe, k, ae = _locate(
                    fun, event, t, y, f, t_new, y_new, f_new, g_prev, g_new, aux, xs, a_new
                )
                nfev += k
                ts.append(te)
                ys.append(ye)
                fs.append(fe)
                if xs is not None:
                    xs.append(ae)
                return Integration(ts, ys, fs, True, nfev, "a termination event occurred", xs)
            g_prev = g_new
        t, y, f = t_new, y_new, f_new
        ts.append(t)
        ys.append(y)
        fs.append(f)
        if xs is not None:
            xs.append(aux())
        fac, err_old = _controller(en, err_old, rejected, _FLOAT_OPS)
        rejected = False
        h = h * fac
        if h > max_step:
            h = max_step
    return Integration(ts, ys, fs, False, nfev, f"gave up after {max_steps} steps", xs)


def _locate(fun, event, t0, y0, f0, t1, y1, f1, g0, g1, aux=None, xs=None, a1=None):
    """Root of the event inside one step: the secant method on exact Dormand–Prince sub-steps.

    From the secant of the step's end values, every iterate's state is a step of exactly
    ``t - t0`` from the bracket's start; the bracket ``[a, b]`` keeps the sign change and an
    iterate outside it is replaced by the midpoint. Stops when ``|g| <= 1e-12 (1 + |r|)`` (``r``
    the first three components of the first iterate) or the bracket is below 1e-15 (1 + |b|),
    after at most 31 sub-steps. :func:`_locate_rows` is the same on rows.

    Returns ``(t, y, f, nfev, aux)``; ``aux`` is ``aux()`` right after the evaluation of
    ``fun`` at the returned state (``a1`` for ``y1``, ``xs[-1]`` for ``y0``).
    """
    if g1 == 0.0:
        return t1, y1, f1, 0, a1
    step = _stepper(len(y0))

    def exact(tt):
        if tt <= t0:
            return y0, f0, None if xs is None else xs[-1]
        ye, fe, _ = step(fun, t0, y0, f0, tt - t0, 1.0, 1.0)
        return ye, fe, None if aux is None else aux()

    a, ga, b, gb = t0, g0, t1, g1
    tr = t0 + (t1 - t0) * g0 / (g0 - g1)
    ye, fe, ae = exact(tr)
    nfev = 6
    ge = event(tr, ye)
    scale = 1.0 + max(abs(v) for v in ye[:3])
    for _ in range(30):
        if abs(ge) <= 1e-12 * scale or b - a <= 1e-15 * max(1.0, abs(b)):
            break
        if ge > 0.0:
            a, ga = tr, ge
        else:
            b, gb = tr, ge
        tn = a + (b - a) * ga / (ga - gb)
        if not a < tn < b:
            tn = 0.5 * (a + b)
        tr = tn
        ye, fe, ae = exact(tr)
        nfev += 6
        ge = event(tr, ye)
    return tr, ye, fe, nfev, ae


EVENT, END, UNDEFINED, STALLED = 0, 1, 2, 3
"""How a row of :func:`dopri45_batch` ended: the terminal event, the end of the interval, an
undefined event (``nan``: the state left the event's domain), the step size below 1e-14."""


@dataclass(frozen=True, eq=False)
class BatchIntegration:
    """Result of :func:`dopri45_batch`, one element (row) per state.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Where each row ended (s): its event time, ``t_end``, or its last accepted step.
    y : ndarray, shape (N, n)
        The states there.
    status : ndarray of int, shape (N,)
        :data:`EVENT`, :data:`END`, :data:`UNDEFINED` or :data:`STALLED`.
    nfev : ndarray of int, shape (N,)
        Right-hand-side evaluations per row.
    """

    t: np.ndarray
    y: np.ndarray
    status: np.ndarray
    nfev: np.ndarray


def _batch_step(fun, idx, t, Y, F, h):
    """:func:`_stepper` on rows, each with its own ``h``: ``(Y_new, F_new, err)``."""
    hc = h[:, None]
    k1 = F
    k2 = fun(idx, t + _C[1] * h, Y + hc * (_A[1][0] * k1))
    a = _A[2]
    k3 = fun(idx, t + _C[2] * h, Y + hc * (a[0] * k1 + a[1] * k2))
    a = _A[3]
    k4 = fun(idx, t + _C[3] * h, Y + hc * (a[0] * k1 + a[1] * k2 + a[2] * k3))
    a = _A[4]
    k5 = fun(idx, t + _C[4] * h, Y + hc * (a[0] * k1 + a[1] * k2 + a[2] * k3 + a[3] * k4))
    a = _A[5]
    k6 = fun(idx, t + h, Y + hc * (a[0] * k1 + a[1] * k2 + a[2] * k3 + a[3] * k4 + a[4] * k5))
    b = _B
    Yn = Y + hc * (b[0] * k1 + b[2] * k3 + b[3] * k4 + b[4] * k5 + b[5] * k6)
    k7 = fun(idx, t + h, Yn)
    e = _E
    err = hc * (e[0] * k1 + e[2] * k3 + e[3] * k4 + e[4] * k5 + e[5] * k6 + e[6] * k7)
    return Yn, k7, err


def _locate_rows(fun, event, idx, t0, y0, f0, t1, y1, f1, g0, g1):
    """:func:`_locate` on rows, each on its own: ``(t, y, f, nfev)`` of the event.

    The working set shrinks as rows converge; every row follows its own iterates.
    """
    a, ga, b, gb = t0.copy(), g0.copy(), t1.copy(), g1.copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        tr = np.where(g1 == 0.0, t1, t0 + (t1 - t0) * g0 / (g0 - g1))
    ye, fe = y1.copy(), f1.copy()
    ge = np.zeros(t0.size)
    scale = np.ones(t0.size)
    todo = np.flatnonzero(g1 != 0.0)
    nfev = np.zeros(t0.size, dtype=np.int64)
    for it in range(31):
        if todo.size == 0:
            break
        if it > 0:
            gt = ge[todo]
            pos = gt > 0.0
            a[todo] = np.where(pos, tr[todo], a[todo])
            ga[todo] = np.where(pos, gt, ga[todo])
            b[todo] = np.where(pos, b[todo], tr[todo])
            gb[todo] = np.where(pos, gb[todo], gt)
            aa, bb, gaa, gbb = a[todo], b[todo], ga[todo], gb[todo]
            tn = aa + (bb - aa) * gaa / (gaa - gbb)
            tr[todo] = np.where((aa < tn) & (tn < bb), tn, 0.5 * (aa + bb))
        hh = tr[todo] - t0[todo]
        yy, ff, _ = _batch_step(fun, idx[todo], t0[todo], y0[todo], f0[todo], hh)
        before = hh <= 0.0  # not past the bracket's start: its own state
        if before.any():
            yy[before], ff[before] = y0[todo[before]], f0[todo[before]]
        ye[todo], fe[todo] = yy, ff
        nfev[todo] += 6
        ge[todo] = event(yy)
        if it == 0:
            scale[todo] = 1.0 + np.max(np.abs(yy[:, :3]), axis=1)
        fin = (np.abs(ge[todo]) <= 1e-12 * scale[todo]) | (
            b[todo] - a[todo] <= 1e-15 * np.maximum(1.0, np.abs(b[todo])))
        todo = todo[~fin]
    return tr, ye, fe, nfev


def dopri45_batch(fun, idx, t0, y0, t_end, *, rtol=1e-7, atol=1e-7, event=None,
                  max_step=math.inf, record=None):
    """Integrate ``N`` independent states ``y' = fun(t, y)``, one per row, each on its own.

    The method of :func:`dopri45` (the same tableau, error norm, controller, initial step and
    exact event location) with every row's step size, acceptance and controller memory its
    own: a row's result does not depend on the other rows.

    Parameters
    ----------
    fun : callable
        ``fun(idx, t, Y) -> F``: the right-hand side of the rows ``idx`` (their ids, a subset of
        ``idx`` below), at their times ``t`` (shape ``(m,)``) and states ``Y`` (``(m, n)``).
    idx : ndarray of int, shape (N,)
        Ids of the rows, passed on to ``fun`` and ``record`` (a caller's own numbering).
    t0 : float or ndarray, shape (N,)
        Start times (s).
    y0 : ndarray, shape (N, n)
        Initial states.
    t_end : float or ndarray, shape (N,)
        End of the interval (s).
    rtol, atol, max_step
        As :func:`dopri45`.
    event : callable, optional
        ``event(Y) -> g`` per row; a row stops where ``g`` crosses from positive to
        non-positive (located exactly), or where it is ``nan`` (:data:`UNDEFINED`).
    record : callable, optional
        ``record(idx, t, Y)``, called with every recorded state: the start, each accepted step
        and the event.

    Returns
    -------
    BatchIntegration
    """
    y0 = np.asarray(y0, dtype=float)
    N = y0.shape[0]
    t = np.broadcast_to(np.asarray(t0, dtype=float), (N,)).copy()
    t_end = np.broadcast_to(np.asarray(t_end, dtype=float), (N,))
    Y = y0.copy()
    out_t, out_y = t.copy(), Y.copy()
    status = np.full(N, END, dtype=np.int64)
    rows = np.arange(N)
    F = fun(idx, t, Y)
    nfev = np.ones(N, dtype=np.int64)

    def rhs(k, tt, yy):  # fun on rows k (positions in 0..N-1)
        return fun(idx[k], tt, yy)

    h, k = _initial_step(lambda tt, yy: rhs(rows, tt, yy), t, Y, F, atol, rtol, _ARRAY_OPS)
    nfev += k
    h = np.minimum(np.minimum(h, max_step), t_end - t)
    g_prev = event(Y) if event is not None else np.ones(N)
    if record is not None:
        record(idx, t.copy(), Y.copy())
    act = rows
    err_old = np.full(N, 1e-4)
    rejected = np.zeros(N, dtype=bool)
    stopped = np.zeros(N, dtype=bool)
    brackets = []
    while act.size:
        ha = np.minimum(h[act], t_end[act] - t[act])
        Yn, Fn, err = _batch_step(rhs, act, t[act], Y[act], F[act], ha)
        nfev[act] += 6
        en = _ARRAY_OPS.rms(err, atol + rtol * np.maximum(np.abs(Y[act]), np.abs(Yn)))
        acc = en <= 1.0
        rj = ~acc
        if rj.any():  # rejected steps: shrink
            hr = ha[rj] * _shrink(en[rj], _ARRAY_OPS)
            r = act[rj]
            h[r] = hr
            rejected[r] = True
            tiny = r[hr < 1e-14 * np.maximum(1.0, np.abs(t[r]))]
            stopped[tiny] = True
            status[tiny] = STALLED
            out_t[tiny], out_y[tiny] = t[tiny], Y[tiny]
        ia = act[acc]
        if ia.size:
            tn = t[ia] + ha[acc]
            Ya, Fa = Yn[acc], Fn[acc]
            gn = event(Ya) if event is not None else np.ones(ia.size)
            cross = (g_prev[ia] > 0.0) & (gn <= 0.0)
            gone = np.isnan(gn)
            if cross.any():
                c = np.flatnonzero(cross)
                brackets.append((ia[c], t[ia[c]], Y[ia[c]], F[ia[c]], tn[c], Ya[c], Fa[c],
                                 g_prev[ia[c]], gn[c]))
                status[ia[c]] = EVENT
            if gone.any():
                k = np.flatnonzero(gone)
                status[ia[k]] = UNDEFINED
                out_t[ia[k]], out_y[ia[k]] = tn[k], Ya[k]
            adv = ~cross & ~gone
            ib = ia[adv]
            t[ib], Y[ib], F[ib], g_prev[ib] = tn[adv], Ya[adv], Fa[adv], gn[adv]
            fac, err_old[ib] = _controller(en[acc][adv], err_old[ib], rejected[ib], _ARRAY_OPS)
            rejected[ib] = False
            h[ib] = np.minimum(ha[acc][adv] * fac, max_step)
            if record is not None and ib.size:
                record(idx[ib], tn[adv].copy(), Ya[adv].copy())
            done = t[ib] >= t_end[ib]
            if done.any():
                d = ib[done]
                status[d] = END
                out_t[d], out_y[d] = t[d], Y[d]
            still = ib[~done]
        else:
            still = ia
        keep = act[~acc & ~stopped[act]]
        act = np.sort(np.concatenate([keep, still]))
    if brackets:  # locate the event of every row that met it
        cat = [np.concatenate([b[k] for b in brackets]) for k in range(9)]
        bi = cat[0]
        te, ye, _, k = _locate_rows(rhs, event, *cat)
        out_t[bi], out_y[bi] = te, ye
        nfev[bi] += k
        if record is not None:
            record(idx[bi], te, ye)
    return BatchIntegration(t=out_t, y=out_y, status=status, nfev=nfev)
