"""Every example mission's JSON summary against its saved copy (tests/data/golden), planned on
this CPU and on an emulated other one.

The saved summaries pin the numbers users see, as any x86-64 CPU computes them. numpy's SIMD
kernels differ from one CPU to another in their last bits, so the comparison is at tolerances
that come from the solvers, and a choice is judged by what it achieves:

* **exactly**: the keys, strings, booleans and the hop sequence (index, variant, waypoint,
  ``intermediate``, target) -- a different sequence of hops is never a tie;
* **a hop whose choice and start match the saved one** (aim and ``γ_f`` command within
  :data:`CHOICE_TOL`: the planner puts them on a 10 µm / 1e-6° lattice, so on any CPU they are
  equal or at least a lattice step apart; start within :data:`START_TOL`): every number to
  :data:`RTOL` relative, at least :data:`ATOL` in its unit. ``RTOL`` is the flight
  integrator's ``rtol`` (1e-6), the loosest solver tolerance a figure passes through (the
  plan's Newton iterations stop at 1e-10, the contact root at 1e-12): two CPUs whose adaptive
  steps part ways agree to it. Integer counts (``bounces``) exactly;
* **any other hop** -- a genuinely equal candidate chosen instead, or a start moved by an
  earlier such hop -- by what it achieves: ``final_error`` and ``predicted_final_error`` within
  :data:`ACHIEVE_ERROR` (1 cm, the planner's own tie band ``TIE_FINAL``), the robust quantile
  within 1 cm or 5 %, ``miss`` within 1 mm, and the effort within 10 %.

A change that is meant to move the saved figures regenerates the files with
``HOPMISSION_REGEN_GOLDEN=1 python -m pytest tests/test_golden.py`` and says why in its commit
message. Plans being the same on every CPU, bit for bit in their choices, is what
``bench.bench_cpu`` measures; byte-identical campaigns on one machine are tested in
tests/planner/test_campaign.py -- and all of these run again under an emulated CPU.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench.cpu import emulated_below_top

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden"
MISSIONS = sorted([*ROOT.glob("missions/*.yaml"), *ROOT.glob("missions/examples/*.yaml")])

RTOL = 1e-6
"""Relative tolerance of a continuous figure of a matching hop (the flight's rtol)."""
ATOL = 1e-6
"""Absolute floor of that tolerance, in the figure's unit (m, m/s, s, degrees, m²/s³)."""
CHOICE_TOL = 1e-7
"""A hop's choice matches when its aim (m) and ``γ_f`` command (degrees) are this close."""
START_TOL = 1e-6
"""A hop's start matches when it is this close (m)."""
ACHIEVE_ERROR = 0.01
"""Final errors (m) of a hop compared by what it achieves."""
ACHIEVE_MISS = 1e-3
ACHIEVE_EFFORT = 0.10


def _num(x):
    return isinstance(x, int | float) and not isinstance(x, bool)


def _close(a, b, rtol=RTOL, atol=ATOL):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return abs(a - b) <= max(atol, rtol * max(abs(a), abs(b)))


def differences(a, b, path="$", rtol=RTOL, atol=ATOL):
    """The JSON paths where ``a`` and ``b`` differ (numbers to ``rtol``/``atol``, integers
    exactly), first ones first."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: keys {sorted(a.keys() ^ b.keys())} differ"]
        return [d for k in a for d in differences(a[k], b[k], f"{path}.{k}", rtol, atol)]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in differences(x, y, f"{path}[{i}]", rtol, atol)]
    if _num(a) and _num(b) and (isinstance(a, float) or isinstance(b, float)):
        return [] if _close(a, b, rtol, atol) else [f"{path}: {a!r} != {b!r}"]
    return [] if a == b and type(a) is type(b) else [f"{path}: {a!r} != {b!r}"]


_SEQUENCE = ("index", "variant", "waypoint", "intermediate")


def _matches(hop, saved):
    """The hop's choice and start are the saved hop's."""
    return (math.dist(hop["aim"], saved["aim"]) <= CHOICE_TOL
            and abs(hop["impact_angle_cmd_deg"] - saved["impact_angle_cmd_deg"]) <= CHOICE_TOL
            and math.dist(hop["start"], saved["start"]) <= START_TOL)


def _achieves(hop, saved, path):
    """Where a hop compared by what it achieves falls short of the saved one."""
    out = []

    def err(key, tol, rel=0.0):
        a, b = hop[key], saved[key]
        if a is None or b is None:
            if a is not b:
                out.append(f"{path}.{key}: {a!r} != {b!r}")
        elif not abs(a - b) <= max(tol, rel * abs(b)):
            out.append(f"{path}.{key}: {a!r} != {b!r} (compared by what it achieves)")

    err("final_error", ACHIEVE_ERROR)
    err("predicted_final_error", ACHIEVE_ERROR)
    err("predicted_final_error_q", ACHIEVE_ERROR, 0.05)
    if not hop["miss"] <= saved["miss"] + ACHIEVE_MISS:
        out.append(f"{path}.miss: {hop['miss']!r} > {saved['miss']!r} + {ACHIEVE_MISS}")
    if not hop["control_effort"] <= (1 + ACHIEVE_EFFORT) * saved["control_effort"] + 1e-3:
        out.append(f"{path}.control_effort: {hop['control_effort']!r} against "
                   f"{saved['control_effort']!r} (more than {ACHIEVE_EFFORT:.0%} above)")
    for key in ("target", "settled", "objective", "impact_angle_mode"):
        out += differences(hop[key], saved[key], f"{path}.{key}")
    return out


def compare(summary, saved):
    """``(differences, hops compared by what they achieve)`` between a mission's summary and
    its saved copy, by the rules of this module."""
    head = {k: v for k, v in summary.items() if k != "hops"}
    diff = differences(head, {k: v for k, v in saved.items() if k != "hops"})
    hops, ref = summary["hops"], saved["hops"]
    seq = [tuple(h[k] for k in _SEQUENCE) for h in hops]
    if seq != [tuple(h[k] for k in _SEQUENCE) for h in ref]:
        return diff + [f"$.hops: sequence {seq} != {[tuple(h[k] for k in _SEQUENCE) for h in ref]}"
                       ], []
    achieved = []
    for i, (h, s) in enumerate(zip(hops, ref, strict=True)):
        path = f"$.hops[{i}]"
        if h["target"] != s["target"] and math.dist(h["target"], s["target"]) > START_TOL:
            diff.append(f"{path}.target: {h['target']} != {s['target']}")
        elif _matches(h, s):
            diff += differences(h, s, path)
        else:
            achieved.append(i)
            diff += _achieves(h, s, path)
    return diff, achieved


def _check(stem, summary, regen=False):
    saved = GOLDEN / f"{stem}.json"
    if regen and os.environ.get("HOPMISSION_REGEN_GOLDEN"):
        saved.write_text(json.dumps(summary, indent=2) + "\n")
    diff, achieved = compare(summary, json.loads(saved.read_text()))
    assert not diff, f"{stem}: {len(diff)} difference(s), first: {diff[:3]}"
    return achieved


def test_golden_covers_every_example():
    assert sorted(p.stem for p in MISSIONS) == sorted(p.stem for p in GOLDEN.glob("*.json"))


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_summary_matches_saved(path, planned):
    summary = json.loads(json.dumps(planned(path).summary(recording=None)))  # the CLI's JSON
    _check(path.stem, summary, regen=True)


_EMULATED = emulated_below_top()

#: Run again under the emulated CPU: the golden comparisons, and the tests that a campaign is
#: byte-identical whatever its workers, chunks and batches.
EMULATED_SKIP = ("jacksboro-dem-traverse", "mars-points-traverse")
"""Examples the emulated run does not plan again: the two longest plans (two thirds of the
run's time); their choices on other CPUs are measured by ``bench.bench_cpu``."""
EMULATED_TESTS = (
    *(f"tests/test_golden.py::test_summary_matches_saved[{p.stem}]" for p in MISSIONS
      if p.stem not in EMULATED_SKIP),
    "tests/test_golden.py::test_golden_covers_every_example",
    "tests/planner/test_campaign.py::test_same_seed_same_json_for_any_workers_and_dask",
    "tests/planner/test_campaign.py::test_replayed_run_equals_its_row",
    "tests/planner/test_navigation_mission.py::"
    "test_a_navigated_run_replays_by_seed_and_does_not_depend_on_its_chunk",
    "tests/planner/test_navigation_mission.py::"
    "test_a_navigated_campaign_is_the_same_on_a_process_pool_and_dask",
    "tests/guidance/test_batch.py::test_a_run_does_not_depend_on_its_batch",
)


@pytest.mark.slow
@pytest.mark.skipif(_EMULATED is None, reason="this CPU has only numpy's baseline kernels")
def test_golden_and_determinism_tests_pass_on_another_cpu(record_property):
    """The golden comparisons (every example but :data:`EMULATED_SKIP` planned again) and the
    determinism tests, in a fresh pytest whose numpy runs the kernels of a CPU one level below
    this one
    (:func:`bench.cpu.emulated_below_top`: AVX2 on an AVX-512 machine, the baseline on an AVX2
    one); OpenBLAS's kernels are left as the machine has them (on one thread, as in the rest
    of the suite: tests/conftest.py)."""
    env = {k: v for k, v in os.environ.items() if k != "HOPMISSION_REGEN_GOLDEN"}
    env["NPY_DISABLE_CPU_FEATURES"] = _EMULATED
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "-p", "no:xdist", *EMULATED_TESTS], env=env, capture_output=True,
                       text=True, timeout=1200, cwd=ROOT)
    tail = p.stdout[-3000:] + p.stderr[-2000:]
    record_property("emulated_cpu", _EMULATED)
    assert p.returncode == 0, f"under NPY_DISABLE_CPU_FEATURES={_EMULATED!r}:\n{tail}"
    summary = p.stdout.strip().splitlines()[-1]
    assert " passed" in summary and "failed" not in summary and "skipped" not in summary, tail


def test_differences_finds_a_moved_figure():
    a = {"hops": [{"miss": 1.0, "label": "x", "bounces": 3}]}
    assert differences(a, {"hops": [{"miss": 1.0 + 5e-7, "label": "x", "bounces": 3}]}) == []
    assert differences(a, {"hops": [{"miss": 1.0 + 5e-6, "label": "x", "bounces": 3}]}) == [
        "$.hops[0].miss: 1.0 != 1.000005"]
    assert differences(a, {"hops": [{"miss": 1.0, "label": "y", "bounces": 3}]}) == [
        "$.hops[0].label: 'x' != 'y'"]
    assert differences(a, {"hops": [{"miss": 1.0, "label": "x", "bounces": 4}]}) == [
        "$.hops[0].bounces: 3 != 4"]
    assert differences(a, {"hops": []}) == ["$.hops: length 1 != 0"]
    # small figures: the absolute floor
    assert differences({"x": 1e-9}, {"x": 5e-7}) == []
    assert differences({"x": 0.0}, {"x": 2e-6}) == ["$.x: 0.0 != 2e-06"]


def _hop(**kw):
    h = {"index": 0, "variant": None, "waypoint": 1, "intermediate": False,
         "start": [0.0, 0.0, 0.0], "target": [10.0, 0.0, 0.0], "aim": [9.0, 0.0, 0.0],
         "impact_angle_cmd_deg": -60.0, "final_error": 0.02, "predicted_final_error": 0.015,
         "predicted_final_error_q": None, "miss": 1e-4, "control_effort": 2.0,
         "settled": True, "objective": "nominal", "impact_angle_mode": "auto", "bounces": 4}
    h.update(kw)
    return h


def test_a_different_choice_is_judged_by_what_it_achieves():
    saved = {"mission": "m", "hops": [_hop(), _hop(index=1, start=[10.0, 0.0, 0.0])]}
    # another angle and aim achieving the same: a tie, and the next hop starts elsewhere
    tie = {"mission": "m", "hops": [
        _hop(aim=[9.01, 0.0, 0.0], impact_angle_cmd_deg=-61.0, final_error=0.025, bounces=5),
        _hop(index=1, start=[10.005, 0.0, 0.0], final_error=0.021)]}
    assert compare(tie, saved) == ([], [0, 1])
    # the same, landing 2 cm worse: not a tie
    worse = {"mission": "m", "hops": [_hop(aim=[9.01, 0.0, 0.0], final_error=0.045),
                                      saved["hops"][1]]}
    diff, _ = compare(worse, saved)
    assert len(diff) == 1 and diff[0].startswith("$.hops[0].final_error: 0.045 != 0.02")
    # a matching choice is held to the tight tolerance
    close = {"mission": "m", "hops": [_hop(final_error=0.0201), saved["hops"][1]]}
    assert compare(close, saved)[0] == ["$.hops[0].final_error: 0.0201 != 0.02"]
    # another sequence of hops is never a tie
    via = {"mission": "m", "hops": [_hop(intermediate=True), saved["hops"][1]]}
    assert "sequence" in compare(via, saved)[0][0]
