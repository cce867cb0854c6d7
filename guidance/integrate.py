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
an accepted step; from the secant of the step's end values, regula falsi with the Illinois rule
(an end kept by several iterates in a row has its value halved), then bisection, runs on exact
Dormand–Prince sub-steps of ``t* - t_n`` from the step's start (integrator accuracy, not
interpolation accuracy) until ``|g| < 1e-12 (1 + |r|)`` (``r`` the first three components) or
the bracket closes. The Illinois rule matters where ``g`` has a kink in the step (the ground past
a sharp edge): plain regula falsi then keeps the far end for ever and creeps to the root.

The float and row forms of the step and of the locator are twins side by side: the row form on
one state costs 35 times the float form on one flight (numpy's per-call overhead;
bench/RESULTS.md, "Guidance: time per hop"; about 30 times in the flights of a whole plan, "The
plan's flight"), and the float form run row by row several times the row form.

The integrators are used by :func:`hopmission.guidance.flight.fly` (by default) and
:func:`hopmission.guidance.batch.fly_batch`; any :func:`solve_ivp` method can be chosen for the
former instead, and the tests check they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["StepControl", "Hooks", "Integration", "BatchIntegration", "dopri45", "dopri45_batch",
           "EVENT", "END", "UNDEFINED", "STALLED", "STOPPED"]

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
    located : bool
        False when the event occurred but could not be located to tolerance (its value is not
        finite inside the step); the last state is then the nearest found, and ``message`` says
        so.
    """

    t: list
    y: list
    f: list
    event: bool
    nfev: int
    message: str
    aux: list | None = None
    located: bool = True


@dataclass(frozen=True)
class StepControl:
    """How the steps of :func:`dopri45` and :func:`dopri45_batch` are taken.

    Attributes
    ----------
    rtol, atol : float
        Tolerances of the local error (RMS norm, as in ``solve_ivp``; default 1e-7).
    max_step : float
        Largest step (s; default unbounded).
    max_steps : int or None
        Give up after this many steps (:func:`dopri45`: accepted ones; :func:`dopri45_batch`:
        tries per row, accepted or rejected, :data:`STALLED`; None there: unbounded).
        Default 100 000.
    first_step : float or None
        :func:`dopri45`: the initial step (s); default from the standard estimate. The batched
        driver always estimates it.
    stall : tuple of (int, float) or None
        ``(window, progress)``: a row that has advanced less than ``progress`` (s) over its
        last ``window`` tries (:func:`dopri45`: steps) gives up where it is (batched:
        :data:`STALLED`), as it would at the step budget, without spending the rest of it -- a
        right-hand side that drives the steps down to nanoseconds never ends otherwise, and
        with the budget it holds a batch for thousands of passes over its few stuck rows.
        Batched, it needs ``max_steps``. Default None.
    """

    rtol: float = 1e-7
    atol: float = 1e-7
    max_step: float = math.inf
    max_steps: int | None = 100000
    first_step: float | None = None
    stall: tuple | None = None


@dataclass(frozen=True)
class Hooks:
    """What :func:`dopri45` and :func:`dopri45_batch` watch and report besides the states.

    Attributes
    ----------
    event : callable or None
        The terminal event: the integration (a row) stops where it crosses from positive to
        non-positive, located exactly (direction -1). :func:`dopri45`: ``event(t, y) ->
        float``; a start on the surface (``g <= 0``) shortens the first step until it ends
        above it (:data:`_OFF_SURFACE_SHRINK`); a state that does not leave the surface ends
        the integration without an event. :func:`dopri45_batch`: ``event(Y) -> g`` per row
        (``event(idx_rows, Y)`` with ``event_rows``); a row also stops where ``g`` is ``nan``
        (:data:`UNDEFINED`), and one that does not leave the surface is :data:`STALLED`.
    event_rows : bool
        :func:`dopri45_batch`: call ``event(idx_rows, Y)``, with the ids of the rows (as
        ``fun``): an event that differs from row to row. Default False.
    stop : callable or None
        Called at each accepted step's end (after the event check). :func:`dopri45`:
        ``stop(t, y) -> str or None``, a string ends the integration there with that message
        (no event). :func:`dopri45_batch`: ``stop(idx, t, Y) -> bool array`` for the rows that
        go on, a row where it is true ends there (:data:`STOPPED`).
    aux : callable or None
        :func:`dopri45`: ``aux() -> object``, called right after ``fun`` has been evaluated at
        each recorded state (at the start, at each accepted step's end -- its FSAL evaluation
        -- and at the event); the values are returned in :attr:`Integration.aux`. A
        right-hand side that remembers a by-product of its last call (the guidance command) can
        so return it for the recorded states without evaluating it again.
    record : callable or None
        :func:`dopri45_batch`: ``record(idx, t, Y)``, called with every recorded state: the
        start, each accepted step and the event.
    quadrature : sequence of int
        Components that are integrals of their right-hand side that nothing else depends on
        (a flight's effort), and smooth: their value in the last returned state (each row's,
        in the batch) is Simpson's rule on each accepted step (:class:`_Simpson`: one more
        evaluation of ``fun`` per step, at the step's Hermite midpoint, after ``aux`` has been
        read), not the stages' (which still drive the step size, so the other components are
        as without it). The earlier states keep the stages' values. (An integrand with kinks,
        ``|u|`` through zero or at saturation, is better on the stages.) Default none.
    """

    event: object = None
    event_rows: bool = False
    stop: object = None
    aux: object = None
    record: object = None
    quadrature: tuple = ()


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


class _Simpson:
    """Components ``idx`` of a state integrated by Simpson's rule on each accepted step, the
    midpoint's value from ``fun`` at the step's cubic Hermite midpoint
    ``(y0 + y1)/2 + h (f0 - f1)/8`` (its two ends' states and derivatives): one evaluation per
    step, fifth order in the step locally. Not on the Dormand–Prince stages, where the state is
    of lower order, which a feedback command turns into noise in a small integrand; nor on the
    accepted states alone, which are too far apart for an integrand that changes within a step
    (a command through its terminal floor): there the error was 3e-4 of the effort at rtol 1e-6,
    with the midpoint 2e-5. :class:`_RowSimpson` is the same on rows."""

    def __init__(self, fun, idx):
        self.fun = fun
        self.idx = tuple(idx)
        self.acc = [0.0] * len(self.idx)

    def step(self, t0, y0, f0, t1, y1, f1):
        """Add the step from ``(t0, y0, f0)`` to ``(t1, y1, f1)``; evaluates ``fun`` once."""
        h = t1 - t0
        q = 0.125 * h
        ym = [0.5 * (a + b) + q * (c - d) for a, b, c, d in zip(y0, y1, f0, f1, strict=True)]
        fm = self.fun(t0 + 0.5 * h, ym)
        w = h / 6.0
        acc = self.acc
        for k, i in enumerate(self.idx):
            acc[k] += w * (f0[i] + 4.0 * fm[i] + f1[i])

    def finish(self, y0, ys):
        """``ys`` with its last state's quadrature components replaced (``y0`` the start)."""
        last = list(ys[-1])
        for i, v in zip(self.idx, self.acc, strict=True):
            last[i] = y0[i] + v
        ys[-1] = last
        return ys


def dopri45(fun, t_span, y0, *, control=None, hooks=None):
    """Integrate ``y' = fun(t, y)`` from ``t0`` to ``t_end`` or a terminal event.

    Parameters
    ----------
    fun : callable
        ``fun(t, y) -> list``; ``y`` is a list of floats.
    t_span : tuple of float
        ``(t0, t_end)``, the interval (s).
    y0 : sequence of float
        Initial state.
    control : StepControl, optional
        Tolerances and step limits (default :class:`StepControl`'s: rtol = atol = 1e-7, no
        largest step, 100 000 steps).
    hooks : Hooks, optional
        The terminal ``event``, ``stop``, ``aux`` and ``quadrature`` (:class:`Hooks`; its
        ``record`` and ``event_rows`` are the batched driver's). Default none.

    Returns
    -------
    Integration
    """
    control = StepControl() if control is None else control
    hooks = Hooks() if hooks is None else hooks
    if hooks.record is not None or hooks.event_rows:
        raise ValueError("dopri45: Hooks.record and Hooks.event_rows are dopri45_batch's "
                         "(use Hooks.aux)")
    rtol, atol, max_step, max_steps = control.rtol, control.atol, control.max_step, \
        control.max_steps
    first_step = control.first_step
    event, aux, stop, quadrature = hooks.event, hooks.aux, hooks.stop, hooks.quadrature
    t0, t_end = t_span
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
    quad = _Simpson(fun, quadrature) if len(quadrature) else None

    def done(event, message, located=True):
        if quad is not None:
            quad.finish(ys[0], ys)
        return Integration(ts, ys, fs, event, nfev, message, xs, located)
    g_prev = event(t, y) if event is not None else None
    err_old = 1e-4  # the last accepted step's error norm (PI control)
    rejected = False
    window, progress = (0, 0.0) if control.stall is None else control.stall
    mark_t, mark_n = t, 0  # where the flight was, at which try
    for tries in range(max_steps):
        if t >= t_end:
            return done(False, "reached the end of the interval")
        if window and tries - mark_n >= window:  # it stopped advancing: give up at once
            if t - mark_t < progress:
                return done(False, f"gave up after {tries} steps: less than {progress:.3g} s "
                                   f"advanced over the last {window}")
            mark_t, mark_n = t, tries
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
                return done(False, "step size fell below 1e-14")
        t_new = t + h
        if event is not None:
            g_new = event(t_new, y_new)
            if g_prev <= 0.0 and g_new <= 0.0:  # from the surface and not above it: shorter
                h *= _OFF_SURFACE_SHRINK
                rejected = True
                if h < 1e-14 * max(1.0, abs(t)):
                    return done(False, f"the state does not leave the event's surface at "
                                       f"t = {t:.17g} (event = {g_prev:.3g})")
                continue
            if g_prev > 0.0 and g_new <= 0.0:
                a_new = None if aux is None else aux()
                te, ye, fe, k, ae, located, ee = _locate(
                    fun, event, t, y, f, t_new, y_new, f_new, g_prev, g_new, aux, xs, a_new,
                    atol, rtol
                )
                nfev += k
                if ee > 1.0:  # the sub-step to the event fails the error test: shorter steps
                    h = (te - t) * _shrink(ee, _FLOAT_OPS)
                    rejected = True
                    if h < 1e-14 * max(1.0, abs(t)):
                        return done(False, "step size fell below 1e-14")
                    continue
                ts.append(te)
                ys.append(ye)
                fs.append(fe)
                if xs is not None:
                    xs.append(ae)
                message = ("a termination event occurred" if located else
                           f"the termination event was not located in [{t:.17g}, {t_new:.17g}] "
                           f"(event = {event(te, ye):.3g} at {te:.17g})")
                if quad is not None:
                    quad.step(t, y, f, te, ye, fe)
                    nfev += 1
                return done(True, message, located)
            g_prev = g_new
        t0_, y0_, f0_ = t, y, f
        t, y, f = t_new, y_new, f_new
        ts.append(t)
        ys.append(y)
        fs.append(f)
        if xs is not None:
            xs.append(aux())
        if quad is not None:  # after aux: it evaluates fun at the step's midpoint
            quad.step(t0_, y0_, f0_, t, y, f)
            nfev += 1
        if stop is not None:
            why = stop(t, y)
            if why:
                return done(False, why)
        fac, err_old = _controller(en, err_old, rejected, _FLOAT_OPS)
        rejected = False
        h = h * fac
        if h > max_step:
            h = max_step
    return done(False, f"gave up after {max_steps} steps")


_OFF_SURFACE_SHRINK = 0.125
"""Factor of the step from a state on the event's surface (``g <= 0``, a launch from the
ground) that ends on or below it: the step is taken shorter until its end is above (``g > 0``),
so an arc that leaves the surface and meets it again within one step (a short hop into a
valley) is located, not flown through."""

_ILLINOIS_STEPS = 20
"""Sub-steps of the event locator by the Illinois rule before it falls back to bisection."""
_KEPT = 5
"""The event locator halves the value of a bracket end kept by this many iterates in a row."""
_LOCATE_STEPS = 80
"""Sub-steps of the event locator at most: the 60 bisections after :data:`_ILLINOIS_STEPS`
close the bracket of any step up to 1000 s long below 1e-15 of the time."""


def _locate(fun, event, t0, y0, f0, t1, y1, f1, g0, g1, aux=None, xs=None, a1=None, atol=1.0,
            rtol=1.0):
    """Root of the event inside one step: the Illinois method on exact Dormand–Prince sub-steps.

    From the secant of the step's end values, every iterate's state is a step of exactly
    ``t - t0`` from the bracket's start; the bracket ``[a, b]`` keeps the sign change. Each
    iterate is the secant of the bracket's ends (regula falsi: a few iterates where ``g`` is
    smooth over the step), the end kept by :data:`_KEPT` iterates in a row having its value
    halved (the Illinois rule: plain regula falsi keeps one end for ever on a kinked event, the
    ground past a sharp edge, and creeps to the root); an iterate outside the bracket, or any
    after :data:`_ILLINOIS_STEPS`, is the midpoint. Stops when ``|g| <= 1e-12 (1 + |r|)`` (``r``
    the first three components of the first iterate) or the bracket is below 1e-15 (1 + |b|),
    which the bisection reaches within :data:`_LOCATE_STEPS` sub-steps. :func:`_locate_rows` is
    the same on rows.

    Returns ``(t, y, f, nfev, aux, located, err)``: of the evaluated states the one of least
    ``|g|`` (the last iterate unless the bracket closed first); ``aux`` is ``aux()`` right after
    the evaluation of ``fun`` at it (``a1`` for ``y1``, ``xs[-1]`` for ``y0``); ``located`` is
    False only when neither criterion was met (an event that is not finite inside the step);
    ``err`` the error norm of its sub-step at the tolerances ``atol``, ``rtol`` (the caller
    takes a shorter step where it is above 1: a right-hand side with a kink in the step can
    pass the error test over the whole step and fail it over the part up to the event).
    """
    if g1 == 0.0:
        return t1, y1, f1, 0, a1, True, 0.0
    step = _stepper(len(y0))

    def exact(tt):
        if tt <= t0:
            return y0, f0, None if xs is None else xs[-1], 0.0
        ye, fe, en = step(fun, t0, y0, f0, tt - t0, atol, rtol)
        return ye, fe, None if aux is None else aux(), en

    a, ga, b, gb = t0, g0, t1, g1
    tr = t0 + (t1 - t0) * g0 / (g0 - g1)
    ye, fe, ae, ee = exact(tr)
    nfev = 6
    ge = event(tr, ye)
    best = (abs(ge), tr, ye, fe, ae, ee)
    scale = 1.0 + max(abs(v) for v in ye[:3])
    side = 0  # k > 0: the last k iterates replaced a, k < 0: b
    located = False
    for it in range(_LOCATE_STEPS):
        if abs(ge) <= 1e-12 * scale or b - a <= 1e-15 * max(1.0, abs(b)):
            located = True
            break
        if ge > 0.0:
            a, ga = tr, ge
            side = side + 1 if side > 0 else 1
            if side >= _KEPT:
                gb *= 0.5
        elif ge <= 0.0:
            b, gb = tr, ge
            side = side - 1 if side < 0 else -1
            if side <= -_KEPT:
                ga *= 0.5
        else:  # nan: the event is not defined there
            break
        tn = a + (b - a) * ga / (ga - gb)
        if it >= _ILLINOIS_STEPS or not a < tn < b:
            tn = 0.5 * (a + b)
        tr = tn
        ye, fe, ae, ee = exact(tr)
        nfev += 6
        ge = event(tr, ye)
        if abs(ge) < best[0]:
            best = (abs(ge), tr, ye, fe, ae, ee)
    else:
        located = abs(ge) <= 1e-12 * scale or b - a <= 1e-15 * max(1.0, abs(b))
    if not abs(ge) <= best[0]:  # an earlier iterate was nearer the root
        _, tr, ye, fe, ae, ee = best
    return tr, ye, fe, nfev, ae, located, ee


_count = np.count_nonzero  # the .any() tests of a bool array, at a fraction of their cost

EVENT, END, UNDEFINED, STALLED, STOPPED = 0, 1, 2, 3, 4
"""How a row of :func:`dopri45_batch` ended: the terminal event, the end of the interval, an
undefined event (``nan``: the state left the event's domain), the step size below 1e-14 or
the step budget spent (``max_steps``), or ended by ``stop``."""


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
        :data:`EVENT`, :data:`END`, :data:`UNDEFINED`, :data:`STALLED` or :data:`STOPPED`.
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
    k2 = fun(idx, t + _C[1] * h, _weighted(hc, ((_A[1][0], k1),), Y))
    a = _A[2]
    k3 = fun(idx, t + _C[2] * h, _weighted(hc, ((a[0], k1), (a[1], k2)), Y))
    a = _A[3]
    k4 = fun(idx, t + _C[3] * h, _weighted(hc, ((a[0], k1), (a[1], k2), (a[2], k3)), Y))
    a = _A[4]
    k5 = fun(idx, t + _C[4] * h, _weighted(hc, ((a[0], k1), (a[1], k2), (a[2], k3),
                                                (a[3], k4)), Y))
    a = _A[5]
    k6 = fun(idx, t + h, _weighted(hc, ((a[0], k1), (a[1], k2), (a[2], k3), (a[3], k4),
                                        (a[4], k5)), Y))
    b = _B
    Yn = _weighted(hc, ((b[0], k1), (b[2], k3), (b[3], k4), (b[4], k5), (b[5], k6)), Y)
    k7 = fun(idx, t + h, Yn)
    e = _E
    err = _weighted(hc, ((e[0], k1), (e[2], k3), (e[3], k4), (e[4], k5), (e[5], k6),
                         (e[6], k7)))
    return Yn, k7, err


def _weighted(hc, terms, Y=None):
    """``Y + hc * (w_0 k_0 + w_1 k_1 + ...)`` over ``terms = ((w_0, k_0), ...)`` (without ``Y``
    when None), summed left to right as the expression is, in one buffer: the same numbers
    without a temporary array per operation."""
    (w0, k0), *rest = terms
    acc = w0 * k0
    if rest:
        tmp = np.empty_like(acc)
        for w, k in rest:
            np.multiply(w, k, out=tmp)
            acc += tmp
    acc *= hc
    if Y is not None:
        acc += Y
    return acc


def _locate_rows(fun, event, idx, t0, y0, f0, t1, y1, f1, g0, g1, atol=1.0, rtol=1.0):
    """:func:`_locate` on rows, each on its own: ``(t, y, f, nfev, err)`` of the event.

    The working set shrinks as rows converge; every row follows its own iterates (the Illinois
    rule, then bisection) and ends at its evaluated state of least ``|g|``. ``event(k, Y)``
    takes the rows' positions ``k`` in ``idx`` too.
    """
    a, ga, b, gb = t0.copy(), g0.copy(), t1.copy(), g1.copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        tr = np.where(g1 == 0.0, t1, t0 + (t1 - t0) * g0 / (g0 - g1))
    ye, fe = y1.copy(), f1.copy()
    ge = np.zeros(t0.size)
    scale = np.ones(t0.size)
    side = np.zeros(t0.size, dtype=np.int64)
    best = np.full(t0.size, np.inf)
    ee = np.zeros(t0.size)
    bt, by, bf, be = tr.copy(), ye.copy(), fe.copy(), ee.copy()
    todo = np.flatnonzero(g1 != 0.0)
    nfev = np.zeros(t0.size, dtype=np.int64)
    for it in range(_LOCATE_STEPS + 1):
        if todo.size == 0:
            break
        if it > 0:
            gt = ge[todo]
            pos = gt > 0.0
            neg = gt <= 0.0
            st = side[todo]
            st = np.where(pos, np.where(st > 0, st + 1, 1), np.where(st < 0, st - 1, -1))
            side[todo] = st
            a[todo] = np.where(pos, tr[todo], a[todo])
            ga[todo] = np.where(pos, gt, np.where(st <= -_KEPT, 0.5 * ga[todo], ga[todo]))
            b[todo] = np.where(neg, tr[todo], b[todo])
            gb[todo] = np.where(neg, gt, np.where(st >= _KEPT, 0.5 * gb[todo], gb[todo]))
            aa, bb, gaa, gbb = a[todo], b[todo], ga[todo], gb[todo]
            tn = aa + (bb - aa) * gaa / (gaa - gbb)
            if it > _ILLINOIS_STEPS:
                tn = 0.5 * (aa + bb)
            tr[todo] = np.where((aa < tn) & (tn < bb), tn, 0.5 * (aa + bb))
        hh = tr[todo] - t0[todo]
        yy, ff, err = _batch_step(fun, idx[todo], t0[todo], y0[todo], f0[todo], hh)
        en = _ARRAY_OPS.rms(err, atol + rtol * np.maximum(np.abs(y0[todo]), np.abs(yy)))
        before = hh <= 0.0  # not past the bracket's start: its own state
        if _count(before):
            yy[before], ff[before], en[before] = y0[todo[before]], f0[todo[before]], 0.0
        ye[todo], fe[todo], ee[todo] = yy, ff, en
        nfev[todo] += 6
        gt = event(idx[todo], yy)
        ge[todo] = gt
        nearer = np.abs(gt) < best[todo]
        if _count(nearer):
            k = todo[nearer]
            best[k], bt[k], by[k], bf[k] = np.abs(gt[nearer]), tr[k], yy[nearer], ff[nearer]
            be[k] = en[nearer]
        if it == 0:
            scale[todo] = 1.0 + np.max(np.abs(yy[:, :3]), axis=1)
        fin = (np.abs(gt) <= 1e-12 * scale[todo]) | (
            b[todo] - a[todo] <= 1e-15 * np.maximum(1.0, np.abs(b[todo]))) | np.isnan(gt)
        todo = todo[~fin]
    # every row ends at its evaluated state of least |g| (the last iterate unless the bracket
    # closed first); the rows with g1 == 0 at the step's end
    far = np.isfinite(best) & ~(np.abs(ge) <= best)
    tr[far], ye[far], fe[far], ee[far] = bt[far], by[far], bf[far], be[far]
    return tr, ye, fe, nfev, ee


class _RowSimpson:
    """:class:`_Simpson` on rows, each on its own: ``rhs(rows, t, Y)`` at the midpoints."""

    def __init__(self, rhs, n, idx):
        self.rhs = rhs
        self.idx = list(idx)
        self.acc = np.zeros((n, len(self.idx)))
        # a run of components as a slice (a view, not a gather)
        i0, m = self.idx[0], len(self.idx)
        self.cols = slice(i0, i0 + m) if self.idx == list(range(i0, i0 + m)) else self.idx

    def step(self, rows, t0, Y0, F0, t1, Y1, F1):
        """Add each row's step from ``(t0, Y0, F0)`` to ``(t1, Y1, F1)`` (positions ``rows``)."""
        if rows.size == 0:
            return
        h = (t1 - t0)[:, None]
        Fm = self.rhs(rows, t0 + 0.5 * h[:, 0], 0.5 * (Y0 + Y1) + 0.125 * h * (F0 - F1))
        q = self.cols
        self.acc[rows] += h / 6.0 * (F0[:, q] + 4.0 * Fm[:, q] + F1[:, q])


def dopri45_batch(fun, idx, t_span, y0, *, control=None, hooks=None):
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
        Ids of the rows, passed on to ``fun``, ``Hooks.record`` and an ``event_rows`` event (a
        caller's own numbering).
    t_span : tuple
        ``(t0, t_end)``: start times and ends of the interval (s), each a float or an ndarray
        of shape (N,).
    y0 : ndarray, shape (N, n)
        Initial states.
    control : StepControl, optional
        Tolerances and step limits, with ``max_steps`` per row and ``stall``
        (:class:`StepControl`; ``first_step`` is not used). Default :class:`StepControl`'s
        with ``max_steps=None``: unbounded.
    hooks : Hooks, optional
        The terminal ``event`` (``event_rows``), ``stop``, ``record`` and ``quadrature``
        (:class:`Hooks`; its ``aux`` is the scalar driver's). The steps across the event are
        located together, once every other row has ended or crossed: the locator's numpy calls
        are per pass, not per row, and rows cross at different steps (a campaign's landings
        spread over tens of steps). A row's result is the same as located at once (rows are
        independent). Default none.

    Returns
    -------
    BatchIntegration
    """
    control = StepControl(max_steps=None) if control is None else control
    hooks = Hooks() if hooks is None else hooks
    if hooks.aux is not None:
        raise ValueError("dopri45_batch: Hooks.aux is dopri45's (use Hooks.record)")
    rtol, atol, max_step = control.rtol, control.atol, control.max_step
    max_steps, stall = control.max_steps, control.stall
    event, event_rows, stop = hooks.event, hooks.event_rows, hooks.stop
    record, quadrature = hooks.record, hooks.quadrature
    t0, t_end = t_span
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

    quad = _RowSimpson(rhs, N, quadrature) if len(quadrature) else None

    def ev(k, yy):  # the event on rows k (positions in 0..N-1)
        return event(idx[k], yy) if event_rows else event(yy)

    h, k = _initial_step(lambda tt, yy: rhs(rows, tt, yy), t, Y, F, atol, rtol, _ARRAY_OPS)
    nfev += k
    h = np.minimum(np.minimum(h, max_step), t_end - t)
    g_prev = ev(rows, Y) if event is not None else np.ones(N)
    if record is not None:
        record(idx, t.copy(), Y.copy())
    act = rows
    err_old = np.full(N, 1e-4)
    rejected = np.zeros(N, dtype=bool)
    stopped = np.zeros(N, dtype=bool)
    brackets = []
    pending = []  # steps across the event not yet located: (rows, t1, y1, f1, g1)
    tried = np.zeros(N, dtype=np.int64)
    mark_t, mark_n = t.copy(), np.zeros(N, dtype=np.int64)  # where each row was, at which try
    while act.size or pending:
        if max_steps is not None and act.size:  # the step budget, per row
            tried[act] += 1
            if stall is not None:  # rows that stopped advancing give up at once
                window, progress = stall
                due = act[tried[act] - mark_n[act] >= window]
                if due.size:
                    stuck = due[t[due] - mark_t[due] < progress]
                    mark_t[due], mark_n[due] = t[due], tried[due]
                    tried[stuck] = max_steps + 1
            over = act[tried[act] > max_steps]
            if over.size:
                stopped[over] = True
                status[over] = STALLED
                out_t[over], out_y[over] = t[over], Y[over]
                act = act[tried[act] <= max_steps]
                continue
        if not act.size:  # every other row has ended or crossed: locate the crossings at once
            rc, t1, y1, f1, g1 = (np.concatenate([p[k] for p in pending]) for k in range(5))
            pending = []
            te, ye, fe, k, ee = _locate_rows(rhs, ev, rc, t[rc], Y[rc], F[rc], t1, y1, f1,
                                             g_prev[rc], g1, atol, rtol)
            nfev[rc] += k
            again = ee > 1.0  # the sub-step to the event fails the error test: shorter steps
            r = rc[again]
            h[r] = (te[again] - t[r]) * _shrink(ee[again], _ARRAY_OPS)
            rejected[r] = True
            tiny = r[h[r] < 1e-14 * np.maximum(1.0, np.abs(t[r]))]
            stopped[tiny] = True
            status[tiny] = STALLED
            out_t[tiny], out_y[tiny] = t[tiny], Y[tiny]
            ok = ~again
            brackets.append((rc[ok], te[ok], ye[ok], fe[ok]))
            status[rc[ok]] = EVENT
            act = np.sort(r[~stopped[r]])
            continue
        # the rows' states gathered once, by take (a fifth of fancy indexing's cost on rows)
        t_act, Y_act = t[act], Y.take(act, axis=0)
        ha = np.minimum(h[act], t_end[act] - t_act)
        Yn, Fn, err = _batch_step(rhs, act, t_act, Y_act, F.take(act, axis=0), ha)
        nfev[act] += 6
        en = _ARRAY_OPS.rms(err, atol + rtol * np.maximum(np.abs(Y_act), np.abs(Yn)))
        acc = en <= 1.0
        rj = ~acc
        if _count(rj):  # rejected steps: shrink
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
            ai = acc.nonzero()[0]
            Ya, Fa = Yn.take(ai, axis=0), Fn.take(ai, axis=0)
            gn = ev(ia, Ya) if event is not None else np.ones(ia.size)
            cross = (g_prev[ia] > 0.0) & (gn <= 0.0)
            gone = np.isnan(gn)
            retry = (g_prev[ia] <= 0.0) & (gn <= 0.0)  # from the surface, not above it
            if _count(retry):
                r = ia[retry]
                h[r] = ha[acc][retry] * _OFF_SURFACE_SHRINK
                rejected[r] = True
                tiny = r[h[r] < 1e-14 * np.maximum(1.0, np.abs(t[r]))]
                stopped[tiny] = True
                status[tiny] = STALLED
                out_t[tiny], out_y[tiny] = t[tiny], Y[tiny]
            if _count(cross):  # located later, with the other rows' crossings
                c = cross.nonzero()[0]
                pending.append((ia[c], tn[c], Ya[c], Fa[c], gn[c]))
            if _count(gone):
                k = gone.nonzero()[0]
                status[ia[k]] = UNDEFINED
                out_t[ia[k]], out_y[ia[k]] = tn[k], Ya[k]
                if quad is not None:
                    r = ia[k]
                    quad.step(r, t[r], Y[r], F[r], tn[k], Ya[k], Fa[k])
                    nfev[r] += 1
            adv = ~cross & ~gone & ~retry
            ib = ia[adv]
            bi_ = adv.nonzero()[0]
            Yb, Fb, tb = Ya.take(bi_, axis=0), Fa.take(bi_, axis=0), tn[adv]
            if quad is not None:
                quad.step(ib, t[ib], Y.take(ib, axis=0), F.take(ib, axis=0), tb, Yb, Fb)
                nfev[ib] += 1
            t[ib], Y[ib], F[ib], g_prev[ib] = tb, Yb, Fb, gn[adv]
            fac, err_old[ib] = _controller(en[acc][adv], err_old[ib], rejected[ib], _ARRAY_OPS)
            rejected[ib] = False
            h[ib] = np.minimum(ha[acc][adv] * fac, max_step)
            if record is not None and ib.size:
                record(idx[ib], tb.copy(), Yb.copy())
            done = t[ib] >= t_end[ib]
            if stop is not None and ib.size:
                halt = np.asarray(stop(idx[ib], tb, Yb), dtype=bool) & ~done
                if _count(halt):
                    h_ = ib[halt]
                    status[h_] = STOPPED
                    out_t[h_], out_y[h_] = t[h_], Y[h_]
                    done = done | halt
            if _count(done):
                d = ib[done & (status[ib] != STOPPED)]
                status[d] = END
                out_t[d], out_y[d] = t[d], Y[d]
            still = ib[~done]
            if _count(retry):
                r = ia[retry]
                still = np.concatenate([still, r[~stopped[r]]])
        else:
            still = ia
        keep = act[~acc & ~stopped[act]]
        act = np.sort(np.concatenate([keep, still]))
    if brackets:  # the located events
        bi, te, ye, fe = (np.concatenate([b[k] for b in brackets]) for k in range(4))
        out_t[bi], out_y[bi] = te, ye
        if quad is not None:  # each row's last step: from its last accepted state
            quad.step(bi, t[bi], Y[bi], F[bi], te, ye, fe)
            nfev[bi] += 1
    if quad is not None:
        q = quad.idx
        out_y[:, q] = y0[:, q] + quad.acc
    if brackets and record is not None:
        record(idx[bi], te, out_y[bi].copy())
    return BatchIntegration(t=out_t, y=out_y, status=status, nfev=nfev)
