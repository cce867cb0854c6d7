"""Benchmark: the impulse bounce model against MuJoCo, and what each costs.

    .venv/bin/python -m bench.bench_contact            # markdown on stdout
    .venv/bin/python -m bench.bench_contact --quick    # 30 random cases instead of 100

1. **The fit.** MuJoCo's contact is soft: it does not stop a sticking impact's slip within the
   impact, and an impact that slips rebounds a little faster than its restitution says. The
   impulse model's two free contact constants, the tangential restitution ``e_t`` and the
   slip rebound ``κ``, are fitted once, by least squares, to the tangential and the normal
   speed MuJoCo leaves after one impact on level ground (13.39 m/s, γ from -20° to -80°,
   friction 0.5, no rolling resistance, e = 0.6, g 4.9, a sphere free and locked). Every other
   figure below uses those values.
2. **Random landings.** 100 seeded cases: level ground (30 %) or a plane of 5-30° slope,
   γ_f uniform in [-90°, -20°], heading uniform, impact speed 5-15 m/s, g 4.9 or 1.62,
   restitution 0.6, a solid sphere of radius 0.1 m rotating freely, friction 0.5 and rolling
   resistance 0.2 (the defaults) in both engines. Pass: the two settle points within
   max(0.3 m, 15 % of MuJoCo's drift), and the bounce counts within 1.
   The same cases again with the rotation locked, and a cube face-first and tilted (MuJoCo
   only: how much the shape and the attitude at touchdown move the rest point).
3. **The paper's cases 1 and 4 planned with the impulse model**: the γ_f the planner picks,
   MuJoCo's drift there against MuJoCo's best over the range (1° grid).
4. **Throughput**: settle chains per second (impulse and MuJoCo), and a dispersion campaign of
   the Mars example with the impulse model against the specular one, in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from hopmission.planner.execute.run import run_mission
from hopmission.planner.mission import load_mission
from hopmission.planner.world.body import Body
from hopmission.planner.world.bounce import (
    BounceSettings,
    LandingState,
    impact_velocity,
    settle_many,
)
from hopmission.planner.world.contact import ContactLaw, impulse
from hopmission.planner.world.mujoco_engine import MujocoSettings, settle_mujoco, trace_mujoco
from hopmission.planner.world.terrain import Terrain

ROOT = Path(__file__).resolve().parents[1]
V = 13.39
E = 0.6
FRICTION = 0.5
ROLLING = 0.2
FIT_ANGLES = (-20, -30, -40, -50, -60, -70, -80)
#: The MuJoCo runs of this study: up to two simulated minutes.
LONG = MujocoSettings(max_time=120.0)


def _mj(body, friction=FRICTION, rolling_resistance=ROLLING, stop_speed=1.0):
    """The chain settings of a MuJoCo run of this study (its model name is not used)."""
    return BounceSettings("mujoco", stop_speed, friction=friction,
                          rolling_resistance=rolling_resistance, body=body)


def plane(beta, azimuth, restitution=E, half=400.0):
    """A plane through the origin falling at ``beta`` toward ``azimuth`` (rad), as a 2×2
    heightmap (one plane: MuJoCo makes it an exact plane)."""
    xs = np.array([-half, half])
    X, Y = np.meshgrid(xs, xs)
    Z = -math.tan(beta) * (X * math.cos(azimuth) + Y * math.sin(azimuth))
    return Terrain.heightmap(Z, cell_size=2 * half, origin=(-half, -half),
                             restitution=restitution)


def _one_impact(body, gammas, g=4.9):
    """MuJoCo's tangential and normal speed after one impact, per γ (level ground)."""
    flat = Terrain.flat(restitution=E)
    out = []
    for gd in gammas:
        gm = math.radians(gd)
        v = (V * math.cos(gm), 0.0, V * math.sin(gm))
        tr = trace_mujoco(flat, LandingState((0.0, 0.0, 0.0), v), g,
                          _mj(body, rolling_resistance=0.0), engine=MujocoSettings(max_time=0.5))
        out.append((v, (float(tr.v_out[0, 0]), float(tr.v_out[0, 2]))))
    return out


def fit():
    """``(e_t, κ, table lines, rms of v_t, rms of v_n)``: the least-squares tangential
    restitution and slip rebound."""
    data = {k: _one_impact(Body(inertia=k), FIT_ANGLES) for k in (None, 0.4)}

    def model(et, k, v, kappa=0.0):
        c = ContactLaw(FRICTION, 0.0, 0.0 if k is None else 1.0 / k, et, kappa)
        vo, _ = impulse(tuple(np.array(v)), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), E, c)
        return float(vo[0]), float(vo[2])

    def loss(et):
        return sum((model(et, k, v)[0] - mj[0]) ** 2 for k, rows in data.items()
                   for v, mj in rows)

    et = float(minimize_scalar(loss, bounds=(-1.0, 0.5), method="bounded",
                               options={"xatol": 1e-4}).x)
    # v_n' = e |v_n| + κ |u|, the slip u = v_t of a landing without spin: linear in κ
    rows = [(v, mj) for r in data.values() for v, mj in r]
    u = np.array([v[0] for v, _ in rows])
    gain = np.array([mj[1] - E * -v[2] for v, mj in rows])
    kappa = float(u @ gain / (u @ u))
    lines = ["| body | γ | v_t in | MuJoCo v_t out | impulse, fitted | rigid stick e_t = 0 | "
             "v_n in | MuJoCo v_n out | impulse, fitted | rigid κ = 0 |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for k, rws in data.items():
        for gd, (v, mj) in zip(FIT_ANGLES, rws, strict=True):
            ft, fn = model(et, k, v, kappa)
            lines.append(f"| {'locked' if k is None else 'solid sphere'} | {gd}° | {v[0]:.2f} | "
                         f"{mj[0]:.2f} | {ft:.2f} | {model(0.0, k, v)[0]:.2f} | {-v[2]:.2f} | "
                         f"{mj[1]:.3f} | {fn:.3f} | {E * -v[2]:.3f} |")
    rms = math.sqrt(loss(et) / len(rows))
    rms_n = math.sqrt(float(np.mean((gain - kappa * u) ** 2)))
    return et, kappa, lines, rms, rms_n


def random_cases(n, seed=11):
    """``n`` landing cases: (terrain, r, v, g, beta)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        beta = 0.0 if rng.uniform() < 0.3 else math.radians(rng.uniform(5.0, 30.0))
        t = plane(beta, rng.uniform(-math.pi, math.pi))
        g, v = _landing(rng, t)
        out.append((t, np.zeros(3), v, g, beta))
    return out


def _landing(rng, t):
    """``(g, v)`` of one random landing on the plane ``t``: g 4.9 or 1.62, γ_f in
    [-90°, -20°], any heading, 5-15 m/s; a landing grazing the plane or meeting it from below
    is made steeper."""
    g = float(rng.choice([4.9, 1.62]))
    gf = math.radians(rng.uniform(-90.0, -20.0))
    psi = rng.uniform(-math.pi, math.pi)
    sp = rng.uniform(5.0, 15.0)
    v = sp * np.array([math.cos(gf) * math.cos(psi), math.cos(gf) * math.sin(psi),
                       math.sin(gf)])
    if v @ t.normals[0] >= -0.05 * sp:
        v[2] = -abs(v[2]) - 0.5 * sp
    return g, v


def _impulse(et, kappa, body, friction=FRICTION, rolling_resistance=ROLLING):
    """The impulse model's chain settings of this study, with the fitted constants."""
    return BounceSettings("impulse", friction=friction, rolling_resistance=rolling_resistance,
                          tangential_restitution=et, slip_rebound=kappa, body=body)


def held_cases(n, seed=12):
    """``n`` landings on 5-30° planes whose rolling resistance could hold a sphere at rest,
    ``c_rr = 1.5 tan β``, drawn as :func:`random_cases` draws the rest: (terrain, r, v, g, beta,
    c_rr)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        beta = math.radians(rng.uniform(5.0, 30.0))
        t = plane(beta, rng.uniform(-math.pi, math.pi))
        g, v = _landing(rng, t)
        out.append((t, np.zeros(3), v, g, beta, 1.5 * math.tan(beta)))
    return out


def held(fitted, n=20):
    """The free sphere on slopes its rolling resistance could hold (:func:`held_cases`): per
    case, where each engine ends."""
    lines = [f"**solid sphere on slopes rolling resistance could hold** (c_rr = 1.5 tan β, "
             f"{n} landings on 5–30° planes, otherwise drawn as above; rest, `left` the 800 m "
             f"plane, or `capped` still moving after two minutes):", "",
             "| case | slope | c_rr | g | γ | impulse drift m (bounces) | MuJoCo drift m "
             "(bounces) | settle diff m |", "|---:|---:|---:|---:|---:|---|---|---:|"]
    st = ("", "capped", "left", "invalid")
    for i, (t, r, v, g, beta, crr) in enumerate(held_cases(n)):
        m = settle_many(t, LandingState([r], [v]), g,
                        _impulse(*fitted, Body(), rolling_resistance=crr))
        mj = settle_mujoco(t, LandingState([r], [v]), g, _mj(Body(), rolling_resistance=crr),
                           engine=LONG)

        def d(b):
            return (f"{float(b.drift_horizontal[0]):.2f} ({int(b.bounces[0])})"
                    if b.settled[0] else st[int(b.status[0])])

        diff = (f"{float(np.hypot(*(m.settle[0, :2] - mj.settle[0, :2]))):.2f}"
                if m.settled[0] and mj.settled[0] else "-")
        gamma = math.degrees(math.asin(v[2] / np.linalg.norm(v)))
        lines.append(f"| {i} | {math.degrees(beta):.1f}° | {crr:.2f} | {g} | {gamma:.0f}° | "
                     f"{d(m)} | {d(mj)} | {diff} |")
    return lines + [""]


def compare(cases, body, fitted, *, shape_only=False):
    """Per case: model and MuJoCo settle, drift, bounces, status; ``fitted = (e_t, κ)``."""
    rows = []
    for t, r, v, g, beta in cases:
        s = _impulse(*fitted, body)
        m = None if shape_only else settle_many(t, LandingState([r], [v]), g, s)
        mj = settle_mujoco(t, LandingState([r], [v]), g, _mj(body), engine=LONG)
        rows.append((beta, g, v, m, mj))
    return rows


def judge(rows):
    """Counts ``(both rest, of them within, of them bounces within 1, neither rests, one
    only)`` and the table lines of every case that is not a pass."""
    rest = within = bounces = neither = one = 0
    misses = []
    st = ("settled", "capped", "left", "invalid")
    for i, (beta, g, v, m, mj) in enumerate(rows):
        a, b = bool(m.settled[0]), bool(mj.settled[0])
        gamma = math.degrees(math.asin(v[2] / np.linalg.norm(v)))
        head = f"| {i} | {math.degrees(beta):.1f}° | {g} | {gamma:.1f}° | "
        if a and b:
            rest += 1
            d = float(np.hypot(*(m.settle[0, :2] - mj.settle[0, :2])))
            dm = float(mj.drift_horizontal[0])
            good = d <= max(0.3, 0.15 * dm)
            okb = abs(int(m.bounces[0]) - int(mj.bounces[0])) <= 1
            within += good
            bounces += okb
            if not (good and okb):
                misses.append(head + f"{float(m.drift_horizontal[0]):.2f} | {dm:.2f} | {d:.2f} | "
                              f"{int(m.bounces[0])} / {int(mj.bounces[0])} | "
                              f"{_cause(m, mj)} |")
            continue
        neither += not (a or b)
        one += a != b
        if a != b:
            misses.append(head + f"{float(m.drift_horizontal[0]):.2f} | "
                          f"{float(mj.drift_horizontal[0]):.2f} | - | "
                          f"{int(m.bounces[0])} / {int(mj.bounces[0])} | model "
                          f"{st[int(m.status[0])]}, MuJoCo {st[int(mj.status[0])]} |")
    return (rest, within, bounces, neither, one), misses


def _cause(m, mj):
    """What a case that does not agree shows: which engine bounces more, and which drifts
    farther."""
    nb, mb = int(m.bounces[0]), int(mj.bounces[0])
    dm, dj = float(m.drift_horizontal[0]), float(mj.drift_horizontal[0])
    what = []
    if mb > nb + 1:
        what.append(f"MuJoCo bounces {mb - nb} more")
    elif nb > mb + 1:
        what.append(f"the model bounces {nb - mb} more")
    if dj > dm:
        what.append(f"MuJoCo drifts {100 * (dj / max(dm, 1e-9) - 1):.0f} % farther")
    else:
        what.append(f"the model drifts {100 * (dm / max(dj, 1e-9) - 1):.0f} % farther")
    return "; ".join(what)


SLIDE_SPEEDS = (0.25, 0.5, 1.0, 2.0, 5.0)
"""Normal impact speeds (m/s) of :func:`sliding_restitution`."""


def sliding_restitution(fitted):
    """MuJoCo's normal restitution of one impact on level ground (calibrated to 0.6, g 1.62)
    at the normal speeds :data:`SLIDE_SPEEDS`, vertical and with 6 m/s along the ground,
    sliding (no spin) or rolling (spin matching the speed), per body and rolling resistance,
    each beside the impulse model's (``0.6 + κ |u| / |v_n|``, ``u`` the arriving slip) with
    the fitted constants ``fitted = (e_t, κ)``."""
    flat = Terrain.flat(restitution=E)
    lines = ["| body | rolling resistance | along the ground | "
             + " | ".join(f"{v:g} m/s" for v in SLIDE_SPEEDS) + " |",
             "|---|---:|---|" + "---:|" * len(SLIDE_SPEEDS)]
    for name, k in (("locked", None), ("solid sphere", 0.4)):
        for rr in (0.0, ROLLING):
            for what, vt, spin in (("none (vertical)", 0.0, False), ("6 m/s, sliding", 6.0, False),
                                   ("6 m/s, rolling", 6.0, True)):
                if spin and k is None:
                    continue
                body = Body(inertia=k)
                row = []
                for vn in SLIDE_SPEEDS:
                    w = (0.0, vt / body.radius, 0.0) if spin else None  # ω (rad/s)
                    tr = trace_mujoco(flat, LandingState((0.0, 0.0, 0.0), (vt, 0.0, -vn), spin=w),
                                      1.62, _mj(body, rolling_resistance=rr, stop_speed=0.01),
                                      engine=MujocoSettings(max_time=1.6 * vn / 1.62 + 0.05))
                    ws = (0.0, vt if spin else 0.0, 0.0)  # the model's r ω: w × n = v_t
                    vo, _ = impulse((vt, 0.0, -vn), ws, (0.0, 0.0, 1.0), E,
                                    _impulse(*fitted, body, rolling_resistance=rr).contact)
                    row.append(f"{float(tr.v_out[0, 2]) / vn:.3f} / {float(vo[2]) / vn:.3f}")
                lines.append(f"| {name} | {rr:g} | {what} | " + " | ".join(row) + " |")
    return lines


def case_one(fitted):
    """The paper's case-1 landings (level ground, 13.39 m/s, g 4.9) in every model: the point
    models drift alike at -30° and -60°, the friction models do not."""
    t = Terrain.flat(restitution=E)
    lines = ["The paper's case-1 landings on level ground (13.39 m/s, g 4.9, μ 0.6; friction "
             "0.5, rolling resistance 0.2), drift m (bounces):", "",
             "| model | body | γ_f −30° | γ_f −60° |", "|---|---|---:|---:|"]
    for model, body, name in (("specular", Body(), "point"), ("seed", Body(), "point"),
                              ("impulse", Body(inertia=None), "sphere, locked"),
                              ("mujoco", Body(inertia=None), "sphere, locked"),
                              ("impulse", Body(), "solid sphere"),
                              ("mujoco", Body(), "solid sphere")):
        row = []
        for gd in (-30.0, -60.0):
            gm = math.radians(gd)
            v = [[V * math.cos(gm), 0.0, V * math.sin(gm)]]
            if model == "mujoco":
                b = settle_mujoco(t, LandingState([[0.0, 0.0, 0.0]], v), 4.9, _mj(body),
                                  engine=LONG)
            else:
                s = dataclasses.replace(_impulse(*fitted, body), model=model)
                b = settle_many(t, LandingState([[0.0, 0.0, 0.0]], v), 4.9, s)
            row.append(f"{float(b.drift_horizontal[0]):.2f} ({int(b.bounces[0])})")
        lines.append(f"| {model} | {name} | {row[0]} | {row[1]} |")
    return lines + [""]


def boxes(cases, fitted):
    """MuJoCo only: a cube (half side 0.1 m) face-first and tilted 20° at touchdown, beside the
    locked sphere of the impulse model, on the first cases."""
    lines = ["A cube in MuJoCo (half side 0.1 m, free to tumble), face-first and tilted 20° "
             "about the horizontal axis across its motion, against the impulse model's locked "
             "sphere, on the first 20 cases (drift m):", "",
             "| case | slope | γ | impulse, locked sphere | cube face-first | cube tilted 20° |",
             "|---:|---:|---:|---:|---:|---:|"]
    cube = Body("box", 0.1, 2.0 / 3.0)
    for i, (t, r, v, g, beta) in enumerate(cases):
        s = _impulse(*fitted, Body(inertia=None))
        m = settle_many(t, LandingState([r], [v]), g, s)
        h = math.atan2(v[1], v[0])
        a = (-math.sin(h), math.cos(h), 0.0)  # horizontal, across the motion
        th = math.radians(20.0)
        q = np.array([[math.cos(th / 2), *(math.sin(th / 2) * np.array(a))]])
        face = settle_mujoco(t, LandingState([r], [v]), g, _mj(cube), engine=LONG)
        tilt = settle_mujoco(t, LandingState([r], [v], attitude=q), g, _mj(cube), engine=LONG)

        def d(b):
            return f"{float(b.drift_horizontal[0]):.2f}" if b.settled[0] else \
                ("left" if b.status[0] == 2 else "capped")

        gamma = math.degrees(math.asin(v[2] / np.linalg.norm(v)))
        lines.append(f"| {i} | {math.degrees(beta):.1f}° | {gamma:.1f}° | {d(m)} | {d(face)} | "
                     f"{d(tilt)} |")
    return lines + [""]


def point_pick(k, model):
    """``(γ_f °, predicted drift m, MuJoCo's drift m)`` of paper case ``k`` planned with a point
    model: its landing settled by MuJoCo (the default body, friction 0.5, rolling resistance
    0.2)."""
    m = load_mission(ROOT / "missions" / f"paper-case-{k}.yaml")
    m = dataclasses.replace(m, variants=(), bounce=dataclasses.replace(m.bounce, model=model),
                            planner=dataclasses.replace(m.planner, impact_angle="auto"))
    (h,) = run_mission(m).hops
    s = m.bounce_settings
    v = impact_velocity(h.start, h.aim, m.robot.launch_angle, h.choice.gamma_f, m.gravity,
                        launch_speed=h.launch_speed)
    mj = settle_mujoco(m.terrain, LandingState([h.aim], [v]), m.gravity, _mj(s.body), engine=LONG)
    return math.degrees(h.choice.gamma_f), float(h.choice.predicted_drift), float(
        mj.drift_horizontal[0])


def paper_case(k, fitted):
    """The γ_f the impulse model picks on paper case ``k``, and MuJoCo's drift over γ_f."""
    m = load_mission(ROOT / "missions" / f"paper-case-{k}.yaml")
    m = dataclasses.replace(
        m, variants=(),
        bounce=dataclasses.replace(m.bounce, model="impulse", friction=FRICTION,
                                   rolling_resistance=ROLLING, tangential_restitution=fitted[0],
                                   slip_rebound=fitted[1]),
        planner=dataclasses.replace(m.planner, impact_angle="auto"))
    r = run_mission(m)
    (h,) = r.hops
    chosen = float(h.choice.gamma_f)
    s = m.bounce_settings
    grid = np.radians(np.arange(-90.0, -19.0, 1.0))
    grid = np.append(grid, chosen)
    rl, vl = [], []
    for gf in grid:
        v = impact_velocity(h.start, h.aim, m.robot.launch_angle, gf, m.gravity,
                            launch_speed=h.launch_speed)
        rl.append(np.asarray(h.aim, float))
        vl.append(v)
    rl, vl = np.array(rl), np.array(vl)
    mj = settle_mujoco(m.terrain, LandingState(rl, vl), m.gravity,
                       _mj(s.body, s.friction, s.rolling_resistance), engine=LONG)
    mo = settle_many(m.terrain, LandingState(rl, vl), m.gravity, s)
    d_mj = np.where(mj.ok, mj.drift_horizontal, np.inf)
    return chosen, grid, d_mj, mo.drift_horizontal


def sections(quick=False):
    out = []
    t0 = time.perf_counter()
    et, kappa, lines, rms, rms_n = fit()
    fitted = (et, kappa)
    out += [f"Fitted tangential restitution e_t = {et:.3f} (rms error {rms:.2f} m/s over "
            f"{2 * len(FIT_ANGLES)} impacts; the default of `bounce.tangential_restitution`) "
            f"and slip rebound κ = {kappa:.4f} (rms error {rms_n:.3f} m/s of the normal speed; "
            f"the default of `bounce.slip_rebound`):",
            "", *lines, ""]
    cases = random_cases(30 if quick else 100)
    for name, body in (("solid sphere, rotating freely", Body()),
                       ("sphere, rotation locked", Body(inertia=None))):
        rows = compare(cases, body, fitted)
        (rest, within, bounces, neither, one), misses = judge(rows)
        n = len(cases)
        out += [f"**{name}**, {n} random cases. Both engines bring it to rest in {rest}: of "
                f"those, settle points within max(0.3 m, 15 % of MuJoCo's drift) on {within} "
                f"({100 * within / max(rest, 1):.0f} %), bounce counts within 1 on {bounces} "
                f"({100 * bounces / max(rest, 1):.0f} %). Neither does in {neither} (the body "
                f"rolls or slides off the slope in both: counted as agreeing, "
                f"{100 * (within + neither) / n:.0f} % of all cases agree); one only in {one}. "
                f"The cases that do not agree:", "",
                "| case | slope | g | γ | drift impulse m | drift MuJoCo m | settle diff m | "
                "bounces | cause |", "|---:|---:|---:|---:|---:|---:|---:|---|---|", *misses, ""]
    out += ["MuJoCo's normal restitution of one impact on level ground (calibrated to 0.600 on "
            "vertical drops at 1-20 m/s) / the impulse model's, against the normal impact "
            "speed. MuJoCo's soft contact cannot slip without moving along the normal: an "
            "impact that slides gives back more than 0.6 of the normal speed, the more the "
            "slower it is (the later bounces of a chain); the model's slip rebound κ|u| is "
            "that, fitted on the 13.39 m/s impacts above. It does not follow MuJoCo's rise "
            "where only rolling resistance acts (the rolling rows of MuJoCo's cone are soft "
            "too), nor its fall under the calibration below about 0.5 m/s (calibrated from "
            "1 m/s up):", "", *sliding_restitution(fitted), ""]
    out += held(fitted, 8 if quick else 20)
    out += case_one(fitted)
    out += boxes(cases[:20], fitted)
    for k in (1, 4):
        for model in ("specular", "seed"):
            g_pick, pred, mj = point_pick(k, model)
            out.append(f"- paper case {k}, planned with `{model}`: γ_f = {g_pick:.2f}° "
                       f"(predicted drift {pred:.2f} m); MuJoCo drifts {mj:.2f} m there")
        chosen, grid, d_mj, d_mo = paper_case(k, fitted)
        best = float(np.min(d_mj[:-1]))
        at = float(d_mj[-1])
        gbest = math.degrees(grid[int(np.argmin(d_mj[:-1]))])
        out.append(f"- paper case {k}: the impulse model picks γ_f = {math.degrees(chosen):.2f}° "
                   f"(its drift {d_mo[-1]:.2f} m); MuJoCo drifts {at:.2f} m there, its best over "
                   f"the range is {best:.2f} m at {gbest:.0f}°; bound 1.2 × best + 0.3 = "
                   f"{1.2 * best + 0.3:.2f} m: {'met' if at <= 1.2 * best + 0.3 else 'MISSED'}")
    out += ["", *throughput(quick)]
    out += ["", f"_Took {time.perf_counter() - t0:.0f} s._"]
    return out


def throughput(quick=False):
    """Chains per second of each model on one core, and a campaign with each."""
    import hopmission.planner.execute.campaign as pc

    lines = ["Settle chains per second, one core, 13.39 m/s landings at random γ_f in "
             "[-90°, -20°] and headings (the lunar example's heightmap for the analytic "
             "models; MuJoCo on level ground and on the 15° plane, sphere, friction 0.5, "
             "rolling resistance 0.2):", "",
             "| model | terrain | landings | chains/s |", "|---|---|---:|---:|"]
    m = load_mission(ROOT / "missions" / "lunar-heightmap-traverse.yaml")
    rng = np.random.default_rng(5)
    n = 1000 if not quick else 300
    t = m.terrain
    x0, x1, y0, y1 = t.bounds
    x = rng.uniform(x0 + 20, x1 - 20, n)
    y = rng.uniform(y0 + 20, y1 - 20, n)
    r = np.c_[x, y, t.height(x, y)]
    gf = np.radians(rng.uniform(-90, -20, n))
    psi = rng.uniform(-math.pi, math.pi, n)
    v = V * np.c_[np.cos(gf) * np.cos(psi), np.cos(gf) * np.sin(psi), np.sin(gf)]
    for model in ("specular", "impulse"):
        s = BounceSettings(model)
        settle_many(t, LandingState(r[:20], v[:20]), m.gravity, s)
        t0 = time.perf_counter()
        settle_many(t, LandingState(r, v), m.gravity, s)
        lines.append(f"| {model} | lunar heightmap | {n} | {n / (time.perf_counter() - t0):,.0f} |")
    k = 64 if not quick else 16
    for name, terr in (("level", Terrain.flat()), ("15° plane", plane(math.radians(15.0), 0.3))):
        rr = np.zeros((k, 3))
        t0 = time.perf_counter()
        settle_mujoco(terr, LandingState(rr, v[:k]), 1.62, _mj(Body(), rolling_resistance=0.2),
                      engine=LONG)
        lines.append(f"| mujoco | {name} | {k} | {k / (time.perf_counter() - t0):,.1f} |")
    lines += ["", "Dispersion campaigns (the Mars example's dispersions, plus friction σ 0.05), "
              "512 runs flown on one core after the nominal plan, with each model (the plan "
              "made with the same model; the fixed plan flown open loop, so a run that starts "
              "a hop far from the plan's start can fail, and a flight that never meets the "
              "ground is the slowest hop there is):", "",
              "| mission | bounce model | plan s | hops/s per core | failed runs |",
              "|---|---|---:|---:|---:|"]
    disp = load_mission(ROOT / "missions" / "mars-points-traverse.yaml").dispersions
    for name, model in ((n, m) for n in ("lunar-heightmap-traverse", "mars-points-traverse")
                        for m in ("specular", "impulse")):
        mm = load_mission(ROOT / "missions" / f"{name}.yaml")
        mm = dataclasses.replace(mm, bounce=dataclasses.replace(mm.bounce, model=model),
                                 variants=())
        mm = dataclasses.replace(mm, dispersions=dataclasses.replace(
            mm.dispersions or disp, friction=0.05))
        t0 = time.perf_counter()
        nominal = run_mission(mm)
        tp = time.perf_counter() - t0
        kit = pc._kit(mm, nominal)
        runs = 512 if not quick else 128
        seeds = [pc.run_seed(7, i) for i in range(runs)]
        pc.fly_runs(kit, np.arange(8), seeds[:8])
        t0 = time.perf_counter()
        tab = pc.fly_runs(kit, np.arange(runs), seeds)
        dt = time.perf_counter() - t0
        lines.append(f"| {name} | {model} | {tp:.1f} | {runs * len(kit.hops) / dt:,.0f} | "
                     f"{sum(bool(f) for f in tab.failure)} |")
    return lines


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    a = p.parse_args()
    print("\n".join(sections(a.quick)))


if __name__ == "__main__":
    main()
