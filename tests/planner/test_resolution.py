"""The planner's decisions do not depend on the last bits of its figures
(hopmission.planner.resolution): the lattice of candidates, the comparison keys, and a mission
planned with its predicted settle points perturbed as another CPU would perturb them."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hopmission.planner.decide import choose
from hopmission.planner.execute.run import run_mission
from hopmission.planner.mission import load_mission
from hopmission.planner.resolution import (
    AIM_LATTICE,
    ERROR_RESOLUTION,
    effort_key,
    error_key,
    snap,
    snap_aim,
    snap_gamma,
)

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

finite = st.floats(-1e5, 1e5, allow_nan=False)


@given(finite, finite)
def test_snap_is_the_nearest_lattice_point_and_idempotent(x, origin):
    s = snap(x, origin)
    assert abs(s - x) <= 0.5 * AIM_LATTICE * (1 + 1e-6) + 1e-10 * max(1.0, abs(x), abs(origin))
    assert snap(s, origin) == s
    assert snap(origin, origin) == origin
    assert snap_aim((x, origin), (origin, origin))[1] == origin


@given(st.integers(-9000, -1))
def test_hundredths_of_a_degree_are_lattice_angles(j):
    g = math.radians(j / 100.0)
    assert snap_gamma(g) == g
    assert snap_gamma(g * (1 + 4e-16)) == g  # a last-bit neighbour snaps back


@given(st.floats(-math.pi / 2, 0.0))
def test_snap_gamma_moves_an_angle_by_half_a_step_at_most(g):
    s = snap_gamma(g)
    assert abs(math.degrees(s - g)) <= 0.5e-6 + 1e-12
    assert snap_gamma(s) == s


@given(st.floats(0.0, 1e3), st.floats(0.0, 1e3))
def test_error_keys_keep_the_order_of_lengths_a_step_apart(a, b):
    if a + ERROR_RESOLUTION < b:
        assert error_key(a) < error_key(b)
    assert error_key(a) < error_key(math.inf) == error_key(math.nan)


def test_keys_are_ties_within_their_resolution():
    assert error_key(0.1234564) == error_key(0.1234564 + 1e-13)
    assert error_key(0.1) < error_key(0.1 + 2 * ERROR_RESOLUTION)
    assert effort_key(12.3456789) == effort_key(12.3456789 * (1 + 1e-10)) == 12.3457
    assert effort_key(1.0) < effort_key(1.00001)
    assert math.isinf(effort_key(math.nan)) and effort_key(0.0) == 0.0


def _noisy(fn, rng, scale):
    """``fn`` whose settle points carry relative noise of ``scale`` (another CPU's last bits)."""

    def noisy(*args, **kwargs):
        out = fn(*args, **kwargs)
        if isinstance(out, tuple):  # settle_ends: (landing, settle) tuples
            land, end = out
            return land, tuple(v * (1 + scale * rng.standard_normal()) for v in end)
        settle = out.settle * (1 + scale * rng.standard_normal(out.settle.shape))
        settle.flags.writeable = False
        return dataclasses.replace(out, settle=settle)

    return noisy


@pytest.mark.parametrize("name", ["lunar-heightmap-traverse.yaml", "paper-case-4.yaml"])
def test_a_mission_makes_the_same_choices_when_its_figures_carry_last_bit_noise(
        name, planned, monkeypatch):
    """Every settle point the choice predicts perturbed by 3e-15 relative (a few ulps, more
    than two CPUs differ by): the same aim and γ_f on every hop, bit for bit. Without the
    lattice and the keys, the lunar traverse's choices move."""
    path = MISSIONS / name
    ref = planned(path)
    rng = np.random.default_rng(5)
    monkeypatch.setattr(choose, "settle_many", _noisy(choose.settle_many, rng, 3e-15))
    monkeypatch.setattr(choose, "settle_ends", _noisy(choose.settle_ends, rng, 3e-15))
    noisy = run_mission(load_mission(path))
    pairs = [(h.choice.aim.tolist(), h.choice.gamma_f) for h in noisy.hops]
    assert pairs == [(h.choice.aim.tolist(), h.choice.gamma_f) for h in ref.hops]
    assert rng.standard_normal() != 0.0  # the noise was drawn
