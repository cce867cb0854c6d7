"""A compiled kernel against vectorised numpy: the batched planned law's path projection.

    .venv/bin/python -m bench.bench_kernel             # markdown on stdout (needs numba)

The flights of a robust choice's dispersed outcomes take about a third of a robust plan, and
the batched planned law (:class:`hopmission.guidance.laws.planned.BatchedPlannedLaw`) most of a
flight's evaluations; its hottest part is :meth:`~.BatchedPlannedLaw.locate`, Newton's method
on the along-path error, per run. This bench records every ``locate`` call of the outcome
flights of the Mars traverse's first robust choice (the real rows, guesses and plans), then
replays them through the shipped numpy code and through the same rules written for numba
(``@njit``, a loop over the runs), and reports:

* whether the two give the same located times and planned states, bit for bit;
* the time per call of each, on the same calls (median of five passes);
* what numba costs a process: its import, and the first call's compile (no disk cache).

numba is not a dependency of hopmission; without it this bench says so and measures nothing.
"""

from __future__ import annotations

import math
import statistics
import sys
import time

import numpy as np

from bench.bench_plan import ROOT

MISSION = ROOT / "missions" / "mars-points-traverse.yaml"
PASSES = 5


def kernels():
    """``(locate, import seconds)``: the numba form of ``BatchedPlannedLaw.locate``."""
    t0 = time.perf_counter()
    from numba import njit
    t_import = time.perf_counter() - t0

    @njit(cache=False)
    def planned1(tau, coef, inv_h, i_cap, tau_ext, end, tf, out):
        if tau >= tau_ext:  # straight on along γ_f at the arrival speed
            s = (tau - 1.0) * tf * end[2]
            out[0] = end[0] + s * end[3]
            out[1] = end[1] + s * end[4]
            out[2] = end[2]
            out[3] = end[5]
            out[4] = 0.0
            return
        q = tau * inv_h
        i = np.int64(q if q < i_cap else i_cap)
        u = q - i
        for c in range(5):  # Horner, in the numpy code's order
            acc = u * coef[3, c, i]
            acc += coef[2, c, i]
            acc *= u
            acc += coef[1, c, i]
            acc *= u
            out[c] = acc + coef[0, c, i]

    @njit(cache=False)
    def locate(xi, zeta, tau0, coef, inv_h, i_cap, tau_ext, end, tf, px, pz, ptau, tol,
               slope, newton):
        n = xi.size
        tau_out = tau0.copy()
        state = np.empty((7, n))
        st = np.empty(5)
        for k in range(n):
            done = False
            ta = tau0[k]
            for attempt in range(2):
                if attempt == 1:  # restart once from the nearest node
                    best, bd = 0, np.inf
                    for j in range(px.size):
                        d = (px[j] - xi[k]) ** 2 + (pz[j] - zeta[k]) ** 2
                        if d < bd:
                            bd, best = d, j
                    ta = ptau[best]
                for _ in range(newton):
                    planned1(ta, coef, inv_h, i_cap, tau_ext, end, tf, st)
                    c, s = math.cos(st[3]), math.sin(st[3])
                    dx, dz = xi[k] - st[0], zeta[k] - st[1]
                    f = dx * c + dz * s
                    df = tf * ((dz * c - dx * s) * st[4] - st[2])
                    if not df < slope:  # Newton stalls: this attempt ends here
                        break
                    step = f / df
                    if abs(step) < tol:
                        tau_out[k] = ta
                        state[:5, k] = st
                        state[5, k], state[6, k] = c, s
                        done = True
                        break
                    ta = max(ta - step, 0.0)
                if done:
                    break
                tau_out[k] = ta
            if not done:
                planned1(tau_out[k], coef, inv_h, i_cap, tau_ext, end, tf, st)
                state[:5, k] = st
                state[5, k], state[6, k] = math.cos(st[3]), math.sin(st[3])
        return tau_out, state

    return locate, t_import


def recorded_calls():
    """Every ``locate`` call of the outcome flights of the Mars traverse's first robust choice:
    ``[(law, xi, zeta, tau guess)]``."""
    import hopmission.guidance.laws.planned as planned
    from hopmission.planner.decide.choose import ChoiceContext, HopToChoose, choose_impact_angle
    from hopmission.planner.mission import load_mission

    calls = []
    orig = planned.BatchedPlannedLaw.locate

    def recording(law, xi, zeta, tau):
        calls.append((law, xi.copy(), zeta.copy(), tau.copy()))
        return orig(law, xi, zeta, tau)

    m = load_mission(MISSION)
    a, b = (w.position for w in m.waypoints[:2])
    planned.BatchedPlannedLaw.locate = recording
    try:
        choose_impact_angle(ChoiceContext(m), HopToChoose(np.asarray(a, float),
                                                         np.asarray(b, float), flown=True))
    finally:
        planned.BatchedPlannedLaw.locate = orig
    return calls, orig


def _args(call):
    import hopmission.guidance.laws.planned as planned

    law, xi, zeta, tau = call
    return (xi, zeta, tau, law.coef, float(law.inv_h), float(law.i_cap), float(law.tau_ext),
            np.array(law.end, float), float(law.tf), np.asarray(law.px, float),
            np.asarray(law.pz, float), np.asarray(law.ptau, float), float(planned._NEWTON_TOL),
            float(planned._NEWTON_SLOPE), planned._NEWTON)


def measure():
    """``(markdown lines, headline figures)``."""
    try:
        locate_nb, t_import = kernels()
    except ImportError:
        return ["numba is not installed here: nothing measured "
                "(`pip install numba` to run this bench).", ""], {}
    calls, locate_np = recorded_calls()
    args = [_args(c) for c in calls]
    t0 = time.perf_counter()
    locate_nb(*args[0])
    t_compile = time.perf_counter() - t0
    same = 0
    for c, a in zip(calls, args, strict=True):
        ta, st = locate_np(*c)
        tb, sb = locate_nb(*a)
        same += bool(np.array_equal(ta, tb) and np.array_equal(st, sb))
    t_np, t_nb = [], []
    for _ in range(PASSES):
        t0 = time.perf_counter()
        for c in calls:
            locate_np(*c)
        t_np.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for a in args:
            locate_nb(*a)
        t_nb.append(time.perf_counter() - t0)
    n = len(calls)
    rows = statistics.mean(c[1].size for c in calls)
    npc, nbc = 1e6 * statistics.median(t_np) / n, 1e6 * statistics.median(t_nb) / n
    import numba

    lines = [
        f"The {n} `locate` calls of the outcome flights of the Mars traverse's first robust "
        f"choice ({rows:.0f} runs per call on average), replayed; numba {numba.__version__}, "
        f"median of {PASSES} passes.", "",
        "| | µs per call | vs numpy |", "|---|---:|---:|",
        f"| numpy (shipped) | {npc:.1f} | 1.00 |",
        f"| numba `@njit` | {nbc:.1f} | {npc / nbc:.2f}× |", "",
        f"Same located times and planned states, bit for bit: {same} of {n} calls. "
        f"A process pays {t_import:.2f} s to import numba and {t_compile:.2f} s for the "
        "first call's compile.", ""]
    return lines, {"speedup": npc / nbc, "same": same == n, "import_s": t_import,
                   "compile_s": t_compile}


def sections(quick=False):
    """The markdown lines (for ``python -m bench``)."""
    return measure()[0]


def main(argv=None):
    lines, _ = measure()
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
