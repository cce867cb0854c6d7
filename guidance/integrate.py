"""A lean Dormand–Prince 5(4) integrator with a terminal event, on Python floats.

:func:`scipy.integrate.solve_ivp` spends most of a hop's time in its own per-step bookkeeping
(array allocation, validation, dense-output objects) rather than in the right-hand side, which
for a hop is a few microseconds of scalar arithmetic. This integrator runs the same method --
the Dormand–Prince 5(4) pair with FSAL and DOPRI5's PI step-size controller (Hairer, Nørsett &
Wanner, *Solving ODEs I*, II.4) -- on plain lists of floats, and locates a terminal event
exactly:

1. the event ``g(t, y)`` is evaluated at every accepted step; a sign change from positive to
   non-positive brackets the root;
2. Brent's method on the cubic Hermite interpolant of the step (its end values and slopes)
   gives a first estimate ``t*``;
3. the state at ``t*`` is recomputed by a Dormand–Prince step of exactly ``t* - t_n`` from the
   bracket's start (integrator accuracy, not interpolation accuracy), and the secant method on
   such exact steps drives ``g`` to zero (|g| < 1e-12 (1 + |y|)).

The step is generated once per state size as straight-line code (:func:`_stepper`, the same
arithmetic as the readable :func:`_step`), and ``aux=`` returns a by-product of ``fun``'s
evaluation at each recorded state (the guidance command) without evaluating it again.

``fun(t, y)`` takes and returns lists (``len(y)`` floats). The integrator is used by
:func:`hopmission.guidance.flight.fly` by default; any :func:`solve_ivp` method can be chosen
instead, and the tests check both agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Integration", "dopri45"]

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


def _step(fun, t, y, f0, h):
    """One Dormand–Prince step: (y_new, f_new, error vector).

    The readable definition; the integrator runs :func:`_stepper`'s unrolled copy of it.
    """
    a = _A
    k1 = f0
    c = h * a[1][0]
    k2 = fun(t + _C[1] * h, [p + c * q for p, q in zip(y, k1, strict=True)])
    c1, c2 = h * a[2][0], h * a[2][1]
    k3 = fun(t + _C[2] * h, [p + c1 * q + c2 * r for p, q, r in zip(y, k1, k2, strict=True)])
    c1, c2, c3 = (h * v for v in a[3])
    k4 = fun(
        t + _C[3] * h,
        [p + c1 * q + c2 * r + c3 * s for p, q, r, s in zip(y, k1, k2, k3, strict=True)],
    )
    c1, c2, c3, c4 = (h * v for v in a[4])
    k5 = fun(
        t + _C[4] * h,
        [
            p + c1 * q + c2 * r + c3 * s + c4 * u
            for p, q, r, s, u in zip(y, k1, k2, k3, k4, strict=True)
        ],
    )
    c1, c2, c3, c4, c5 = (h * v for v in a[5])
    k6 = fun(
        t + h,
        [
            p + c1 * q + c2 * r + c3 * s + c4 * u + c5 * w
            for p, q, r, s, u, w in zip(y, k1, k2, k3, k4, k5, strict=True)
        ],
    )
    b1, _, b3, b4, b5, b6 = (h * v for v in _B)
    y_new = [
        p + b1 * q + b3 * s + b4 * u + b5 * w + b6 * x
        for p, q, s, u, w, x in zip(y, k1, k3, k4, k5, k6, strict=True)
    ]
    k7 = fun(t + h, y_new)
    e1, _, e3, e4, e5, e6, e7 = (h * v for v in _E)
    err = [
        e1 * q + e3 * s + e4 * u + e5 * w + e6 * x + e7 * z
        for q, s, u, w, x, z in zip(k1, k3, k4, k5, k6, k7, strict=True)
    ]
    return y_new, k7, err


_STEPPERS: dict = {}


def _stepper(n):
    """:func:`_step` for states of ``n`` floats, unrolled, with the error norm.

    Returns ``step(fun, t, y, f0, h, atol, rtol) -> (y_new, f_new, err_norm)``: the same
    arithmetic as :func:`_step` and the RMS norm of :func:`dopri45`, term by term in the same
    order (bit-identical), generated once per ``n`` as straight-line code: no per-stage list
    comprehension, zip or generator, which for a state of 8 floats cost more than the sums.
    """
    step = _STEPPERS.get(n)
    if step is not None:
        return step
    ix = range(n)

    def lst(expr):
        return "[" + ", ".join(expr.format(i=i) for i in ix) + "]"

    def unpack(name):
        return ", ".join(f"{name}{i}" for i in ix) + ","

    # p: y; q, r, s, u, w, x, z: k1 ... k7; n: y_new (the names of _step)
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


def _hermite(t0, y0, f0, t1, y1, f1, t):
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, 3 * s2 - 2 * s3, s3 - s2
    return [
        h00 * a + h10 * h * da + h01 * b + h11 * h * db
        for a, da, b, db in zip(y0, f0, y1, f1, strict=True)
    ]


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
    if first_step is None:  # Hairer's estimate of the initial step
        sc = [atol + rtol * abs(v) for v in y]
        d0 = math.sqrt(sum((v / s) ** 2 for v, s in zip(y, sc, strict=True)) / n)
        d1 = math.sqrt(sum((v / s) ** 2 for v, s in zip(f, sc, strict=True)) / n)
        h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        y1 = [a + h0 * b for a, b in zip(y, f, strict=True)]
        f1 = fun(t + h0, y1)
        nfev += 1
        d2 = math.sqrt(sum(((b - a) / s) ** 2 for a, b, s in zip(f, f1, sc, strict=True)) / n) / h0
        h1 = max(1e-6, h0 * 1e-3) if max(d1, d2) <= 1e-15 else (0.01 / max(d1, d2)) ** 0.2
        h = min(100 * h0, h1)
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
            h *= max(0.2, 0.9 * en**-_EXPO)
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
        # _next_factor(en, err_old, rejected), inlined
        if en == 0.0:
            fac = 5.0
        else:
            fac = 0.9 * en**-_EXPO * err_old**_BETA
            if fac < 0.2:
                fac = 0.2
            if fac > 5.0:
                fac = 5.0
        if rejected and fac > 1.0:
            fac = 1.0
        err_old = en if en > 1e-4 else 1e-4
        rejected = False
        h = h * fac
        if h > max_step:
            h = max_step
    return Integration(ts, ys, fs, False, nfev, f"gave up after {max_steps} steps", xs)


_BETA = 0.04
"""PI step-size control (Hairer, Nørsett & Wanner II.4; DOPRI5's default): the next step is
``h · 0.9 · err^-(0.2 - 0.75 β) · err_old^β``, at most 5× and at least 0.2× the last one, and
never larger than the last one right after a rejected step."""
_EXPO = 0.2 - 0.75 * _BETA


def _next_factor(en, err_old, rejected):
    """Growth factor of the step after an accepted one (error norm ``en``)."""
    if en == 0.0:
        fac = 5.0
    else:
        fac = min(5.0, max(0.2, 0.9 * en**-_EXPO * err_old**_BETA))
    return min(fac, 1.0) if rejected else fac


def _locate(fun, event, t0, y0, f0, t1, y1, f1, g0, g1, aux=None, xs=None, a1=None):
    """Root of the event inside one step, on exact Dormand–Prince sub-steps.

    Returns ``(t, y, f, nfev, aux)``; ``aux`` is ``aux()`` right after the evaluation of
    ``fun`` at the returned state (``a1`` for ``y1``, ``xs[-1]`` for ``y0``).
    """
    from scipy.optimize import brentq  # here: importing the module stays free of scipy

    nfev = 0
    step = _stepper(len(y0))

    def g_interp(tt):
        return event(tt, _hermite(t0, y0, f0, t1, y1, f1, tt))

    if g1 == 0.0:
        return t1, y1, f1, nfev, a1
    try:
        ga = g_interp(t0 + 1e-12 * (t1 - t0))
        tr = brentq(g_interp, t0, t1, xtol=1e-14, rtol=4 * 2.2e-16) if ga > 0.0 else t1
    except ValueError:  # the interpolant does not change sign: start from the secant
        tr = t0 + (t1 - t0) * g0 / (g0 - g1)

    def exact(tt):
        if tt <= t0:
            return y0, f0, None if xs is None else xs[-1]
        ye, fe, _ = step(fun, t0, y0, f0, tt - t0, 1.0, 1.0)
        return ye, fe, None if aux is None else aux()

    # secant on exact sub-steps, bracketed by [a, b]
    a, ga, b, gb = t0, g0, t1, g1
    ye, fe, ae = exact(tr)
    nfev += 6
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
