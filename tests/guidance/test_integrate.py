"""The lean Dormand–Prince integrator: the unrolled stepper and the ``aux`` hook."""

import math

from hopmission.guidance.integrate import _step, _stepper, dopri45


def _oscillator(t, y):
    return [y[1], -y[0] + 0.1 * math.sin(3.0 * t), y[0] * y[0]]


def test_unrolled_step_is_the_readable_step_bit_for_bit():
    y, h, atol, rtol = [0.3, -1.2, 0.0], 0.137, 1e-6, 1e-6
    f = _oscillator(0.4, y)
    y_ref, f_ref, err = _step(_oscillator, 0.4, y, f, h)
    en_ref = math.sqrt(
        sum(
            (e / (atol + rtol * max(abs(a), abs(b)))) ** 2
            for e, a, b in zip(err, y, y_ref, strict=True)
        )
        / len(y)
    )
    y_new, f_new, en = _stepper(3)(_oscillator, 0.4, y, f, h, atol, rtol)
    assert y_new == y_ref and f_new == f_ref and en == en_ref


def test_aux_is_the_last_evaluation_at_each_recorded_state():
    last = [None]

    def fun(t, y):
        last[0] = (t, tuple(y))
        return [y[1], -9.81]

    res = dopri45(fun, 0.0, [1.0, 2.0], 10.0, event=lambda t, y: y[0], max_step=0.05,
                  aux=lambda: last[0])
    assert res.event and len(res.aux) == len(res.t)
    for t, y, (ta, ya) in zip(res.t, res.y, res.aux, strict=True):
        assert math.isclose(ta, t, rel_tol=1e-15, abs_tol=1e-15) and list(ya) == y
    assert abs(res.y[-1][0]) < 1e-12
