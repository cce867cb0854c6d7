"""The Dormand–Prince integrators: the scalar and batched drivers against exact solutions and
each other, the generated step, the shared controller and initial-step rule, the ``aux`` hook."""

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hopmission.guidance.integrate import (
    _ARRAY_OPS,
    _FLOAT_OPS,
    END,
    EVENT,
    STALLED,
    UNDEFINED,
    Hooks,
    StepControl,
    _batch_step,
    _controller,
    _initial_step,
    _stepper,
    dopri45,
    dopri45_batch,
)


def _stability(z):
    """Dormand–Prince 5(4)'s stability polynomial (the 5th-order solution on y' = λy)."""
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24 + z**5 / 120 + z**6 / 600


LAMBDAS = [-1.3, 0.4, -7.0]


def _linear(t, y):
    return [lam * v for lam, v in zip(LAMBDAS, y, strict=True)]


def _linear_rows(idx, t, Y):
    return Y * np.array(LAMBDAS)


@pytest.mark.parametrize("h", [0.01, 0.1, 0.3])
def test_one_step_is_the_stability_polynomial(h):
    y = [1.0, -2.0, 0.5]
    y_new, _, _ = _stepper(3)(_linear, 0.0, y, _linear(0.0, y), h, 1e-6, 1e-6)
    expect = [_stability(h * lam) * v for lam, v in zip(LAMBDAS, y, strict=True)]
    np.testing.assert_allclose(y_new, expect, rtol=1e-14)
    Y = np.array([y, [3.0, 1.0, -1.0]])
    Yn, _, _ = _batch_step(_linear_rows, np.arange(2), np.zeros(2), Y,
                           _linear_rows(None, 0.0, Y), np.array([h, h]))
    np.testing.assert_allclose(Yn, Y * _stability(h * np.array(LAMBDAS)), rtol=1e-14)


def test_the_batched_step_sums_its_stages_as_written():
    """The stage sums of ``_batch_step`` are the tableau's expressions to the bit."""
    from hopmission.guidance.integrate import _A, _B, _C, _E

    rng = np.random.default_rng(3)
    Y, h, t = rng.normal(size=(40, 3)), rng.uniform(0.01, 0.5, 40), rng.uniform(0, 2, 40)
    F = _oscillator_rows(None, t, Y)
    Yn, Fn, err = _batch_step(_oscillator_rows, np.arange(40), t, Y, F, h)
    hc, k = h[:, None], [F]
    for s in range(1, 6):
        a = _A[s]
        acc = a[0] * k[0]
        for j in range(1, s):
            acc = acc + a[j] * k[j]
        k.append(_oscillator_rows(None, t + _C[s] * h, Y + hc * acc))
    yn = Y + hc * (_B[0] * k[0] + _B[2] * k[2] + _B[3] * k[3] + _B[4] * k[4] + _B[5] * k[5])
    k7 = _oscillator_rows(None, t + h, yn)
    e = _E
    er = hc * (e[0] * k[0] + e[2] * k[2] + e[3] * k[3] + e[4] * k[4] + e[5] * k[5] + e[6] * k7)
    assert np.array_equal(Yn, yn) and np.array_equal(Fn, k7) and np.array_equal(err, er)


def _oscillator(t, y):
    return [y[1], -y[0] + 0.1 * math.sin(3.0 * t), y[0] * y[0]]


def _oscillator_rows(idx, t, Y):
    return np.stack([Y[:, 1], -Y[:, 0] + 0.1 * np.sin(3.0 * t), Y[:, 0] * Y[:, 0]], axis=1)


def test_error_estimate_is_fifth_order_and_both_steps_agree():
    y, atol, rtol = [0.3, -1.2, 0.0], 1e-6, 1e-6
    f = _oscillator(0.4, y)
    step = _stepper(3)
    ens = [step(_oscillator, 0.4, y, f, h, atol, rtol)[2] for h in (0.2, 0.1)]
    assert 24.0 < ens[0] / ens[1] < 40.0  # local error estimate ~ h⁵
    y1, f1, en = step(_oscillator, 0.4, y, f, 0.137, atol, rtol)
    Y = np.array([y])
    Yn, Fn, err = _batch_step(_oscillator_rows, np.arange(1), np.array([0.4]), Y,
                              np.array([f]), np.array([0.137]))
    np.testing.assert_allclose(Yn[0], y1, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(Fn[0], f1, rtol=1e-14, atol=1e-16)
    en_rows = _ARRAY_OPS.rms(err, atol + rtol * np.maximum(np.abs(Y), np.abs(Yn)))
    assert en_rows[0] == pytest.approx(en, rel=1e-10)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(1e-4, 0.5), st.booleans())
def test_controller_is_one_rule_on_floats_and_arrays(en, err_old, rejected):
    fac, err_new = _controller(en, err_old, rejected, _FLOAT_OPS)
    fa, ea = _controller(np.array([en]), np.array([err_old]), np.array([rejected]), _ARRAY_OPS)
    # (numpy's power may differ from the C library's in the last bit)
    assert fac == pytest.approx(fa[0], rel=1e-15) and err_new == ea[0]
    assert 0.2 <= fac <= (1.0 if rejected else 5.0) and err_new == max(en, 1e-4)
    if en > 0.0 and not rejected:
        assert fac == pytest.approx(min(5.0, max(0.2, 0.9 * en**-0.17 * err_old**0.04)))


def test_initial_step_is_one_rule_on_floats_and_arrays():
    y = [0.3, -1.2, 0.0]
    h, k = _initial_step(_oscillator, 0.0, y, _oscillator(0.0, y), 1e-6, 1e-6, _FLOAT_OPS)
    Y = np.array([y, [1.0, 0.0, 2.0]])
    hb, kb = _initial_step(lambda t, yy: _oscillator_rows(None, t, yy), np.zeros(2), Y,
                           _oscillator_rows(None, 0.0, Y), 1e-6, 1e-6, _ARRAY_OPS)
    assert k == kb == 1 and hb[0] == pytest.approx(h, rel=1e-14)
    assert 1e-6 < h < 1.0


G = 9.81


def _projectile(t, y):
    return [y[2], y[3], 0.0, -G]


def _projectile_rows(idx, t, Y):
    return np.stack([Y[:, 2], Y[:, 3], np.zeros(len(Y)), np.full(len(Y), -G)], axis=1)


def _landing_time(z0, vz0):
    return (vz0 + math.sqrt(vz0 * vz0 + 2 * G * z0)) / G


def test_both_drivers_locate_the_event_exactly_and_agree():
    starts = [[0.0, 1.0, 3.0, 4.0], [0.0, 0.2, 1.0, 9.0], [2.0, 5.0, -1.0, 0.5]]
    rows = dopri45_batch(_projectile_rows, np.arange(3), (0.0, 20.0), np.array(starts),
                         control=StepControl(rtol=1e-6, atol=1e-6, max_step=0.2, max_steps=None),
                         hooks=Hooks(event=lambda Y: Y[:, 1]))
    assert np.all(rows.status == EVENT)
    for i, y0 in enumerate(starts):
        res = dopri45(_projectile, (0.0, 20.0), y0,
                      control=StepControl(rtol=1e-6, atol=1e-6, max_step=0.2),
                      hooks=Hooks(event=lambda t, y: y[1]))
        te = _landing_time(y0[1], y0[3])
        assert res.event and res.t[-1] == pytest.approx(te, abs=1e-10)
        assert abs(res.y[-1][1]) < 1e-12 and abs(rows.y[i, 1]) < 1e-12
        assert rows.t[i] == pytest.approx(te, abs=1e-10)
        np.testing.assert_allclose(rows.y[i], res.y[-1], atol=1e-9)
    # a row's result does not depend on the rows it is integrated with
    alone = dopri45_batch(_projectile_rows, np.arange(1), (0.0, 20.0), np.array(starts[1:2]),
                          control=StepControl(rtol=1e-6, atol=1e-6, max_step=0.2, max_steps=None),
                          hooks=Hooks(event=lambda Y: Y[:, 1]))
    assert np.array_equal(alone.y[0], rows.y[1]) and alone.t[0] == rows.t[1]


SLOPE = 0.4  # the event's surface z = SLOPE x: a hop from its foot meets it again at once


def _slope_time(vx, vz):
    return 2.0 * (vz - SLOPE * vx) / G


def test_a_hop_that_leaves_the_surface_and_meets_it_within_the_first_step_is_located():
    # from the surface (g = 0) the 0.5 s first step ends below it again: the arc is above it
    # in between and meets it at 0.0204 s; flying on would pass under the surface
    y0 = [0.0, 0.0, 1.0, 0.5]
    res = dopri45(_projectile, (0.0, 5.0), y0,
                  control=StepControl(rtol=1e-6, atol=1e-6, first_step=0.5),
                  hooks=Hooks(event=lambda t, y: y[1] - SLOPE * y[0]))
    assert res.event and res.located
    assert res.t[-1] == pytest.approx(_slope_time(1.0, 0.5), abs=1e-10)
    starts = np.array([y0, [0.0, 0.0, 2.0, 0.81], [0.0, 0.0, 1.0, 3.0]])
    rows = dopri45_batch(_projectile_rows, np.arange(3), (0.0, 5.0), starts,
                         control=StepControl(rtol=1e-6, atol=1e-6, max_steps=None),
                         hooks=Hooks(event=lambda Y: Y[:, 1] - SLOPE * Y[:, 0]))
    assert rows.status.tolist() == [EVENT] * 3
    np.testing.assert_allclose(rows.t, [_slope_time(*v) for v in starts[:, 2:]], atol=1e-10)
    np.testing.assert_allclose(rows.y[:, 1], SLOPE * rows.y[:, 0], atol=1e-13)


def test_a_state_that_does_not_leave_the_surface_ends_without_an_event():
    into = [0.0, 0.0, 1.0, 0.2]  # launched into the surface
    res = dopri45(_projectile, (0.0, 5.0), into,
                  hooks=Hooks(event=lambda t, y: y[1] - SLOPE * y[0]))
    assert not res.event and "does not leave the event's surface" in res.message
    assert res.t[-1] == 0.0
    starts = np.array([into, [0.0, 0.0, 1.0, 0.5]])
    rows = dopri45_batch(_projectile_rows, np.arange(2), (0.0, 5.0), starts,
                         hooks=Hooks(event=lambda Y: Y[:, 1] - SLOPE * Y[:, 0]))
    assert rows.status.tolist() == [STALLED, EVENT] and rows.t[0] == 0.0


def test_batched_rows_end_at_the_interval_or_where_the_event_is_undefined():
    def event(Y):  # undefined beyond x = 3
        return np.where(Y[:, 0] < 3.0, Y[:, 1], np.nan)

    Y0 = np.array([[0.0, 100.0, 2.5, 0.0], [0.0, 100.0, 0.1, 0.0]])
    seen = []
    res = dopri45_batch(_projectile_rows, np.array([7, 9]), (0.0, 2.0), Y0,
                        control=StepControl(max_step=0.25, max_steps=None),
                        hooks=Hooks(event=event, record=lambda idx, t, Y: seen.append(idx.copy())))
    assert res.status.tolist() == [UNDEFINED, END]
    assert res.y[0, 0] >= 3.0 and res.t[1] == 2.0
    assert res.y[1, 1] == pytest.approx(100.0 - 0.5 * G * 4.0, abs=1e-9)
    assert set(np.concatenate(seen).tolist()) == {7, 9}


def test_each_driver_refuses_the_other_drivers_hooks():
    with pytest.raises(ValueError, match="Hooks.record"):
        dopri45(_projectile, (0.0, 1.0), [0.0, 1.0, 1.0, 1.0], hooks=Hooks(record=print))
    with pytest.raises(ValueError, match="Hooks.aux"):
        dopri45_batch(_projectile_rows, np.arange(1), (0.0, 1.0), np.ones((1, 4)),
                      hooks=Hooks(aux=list))


def test_aux_is_the_last_evaluation_at_each_recorded_state():
    last = [None]

    def fun(t, y):
        last[0] = (t, tuple(y))
        return [y[1], -9.81]

    res = dopri45(fun, (0.0, 10.0), [1.0, 2.0], control=StepControl(max_step=0.05),
                  hooks=Hooks(event=lambda t, y: y[0], aux=lambda: last[0]))
    assert res.event and len(res.aux) == len(res.t)
    for t, y, (ta, ya) in zip(res.t, res.y, res.aux, strict=True):
        assert math.isclose(ta, t, rel_tol=1e-15, abs_tol=1e-15) and list(ya) == y
    assert abs(res.y[-1][0]) < 1e-12


def _chatter(idx, t, Y):
    """Row 0 switches sign across y = 0 (a bang-bang command chattering); the others ramp."""
    F = np.ones_like(Y)
    chatter = idx == 0
    F[chatter] = -1e9 * np.sign(Y[chatter])
    return F


def test_a_batched_row_whose_steps_are_driven_down_gives_up_within_its_step_budget():
    """A right-hand side that switches sign across y = 0 (a bang-bang command chattering)
    keeps a row's steps near 1e-8 s: with ``max_steps`` the row gives up there (STALLED) in a
    bounded number of steps, and the other rows are not held back."""
    from hopmission.guidance.integrate import STALLED

    y0 = np.array([[1e-6], [0.0]])
    res = dopri45_batch(_chatter, np.arange(2), (0.0, 10.0), y0,
                        control=StepControl(rtol=1e-6, atol=1e-6, max_steps=500))
    assert res.status[0] == STALLED and res.t[0] < 1e-3
    assert res.status[1] == END and res.y[1, 0] == pytest.approx(10.0, rel=1e-9)
    assert res.nfev[0] <= 6 * 500 + 20


def test_a_batched_row_that_stops_advancing_gives_up_at_its_stall_window():
    """With ``stall=(window, progress)`` the chattering row of the test above gives up after
    about ``window`` tries instead of its whole step budget; a row that keeps advancing is
    not touched, with or without it."""
    from hopmission.guidance.integrate import STALLED

    y0 = np.array([[1e-6], [0.0]])
    control = StepControl(rtol=1e-6, atol=1e-6, max_steps=5000)
    slow = dopri45_batch(_chatter, np.arange(2), (0.0, 10.0), y0, control=control)
    fast = dopri45_batch(_chatter, np.arange(2), (0.0, 10.0), y0,
                         control=replace(control, stall=(100, 1e-3)))
    assert slow.status[0] == fast.status[0] == STALLED
    assert slow.nfev[0] > 6 * 4000 and fast.nfev[0] <= 6 * 200 + 20
    assert fast.status[1] == END
    np.testing.assert_array_equal(fast.y[1], slow.y[1])
    np.testing.assert_array_equal(fast.nfev[1], slow.nfev[1])


def test_the_scalar_driver_gives_up_at_its_stall_window_too():
    """The float form keeps the same rule: the chattering state of the tests above gives up
    after about ``window`` steps instead of its budget, saying so; a state that advances is
    integrated to the bit as without it."""

    def chatter(t, y):
        return [-1e9 * math.copysign(1.0, y[0]) if y[0] != 0.0 else 0.0]

    def ramp(t, y):
        return [1.0]

    control = StepControl(rtol=1e-6, atol=1e-6, max_steps=5000)
    slow = dopri45(chatter, (0.0, 10.0), [1e-6], control=control)
    fast = dopri45(chatter, (0.0, 10.0), [1e-6], control=replace(control, stall=(100, 1e-3)))
    assert slow.message == "gave up after 5000 steps" and slow.nfev > 6 * 4000
    assert re.fullmatch(r"gave up after (100|200) steps: less than 0\.001 s advanced over the "
                        r"last 100", fast.message) and fast.nfev <= 6 * 200 + 20
    a = dopri45(ramp, (0.0, 10.0), [0.0], control=control)
    b = dopri45(ramp, (0.0, 10.0), [0.0], control=replace(control, stall=(100, 1e-3)))
    assert a.t == b.t and a.y == b.y and a.message == b.message == "reached the end of the interval"
