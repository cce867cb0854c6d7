"""Shared settings of the paper's acceptance grid (section 5)."""

import math

import numpy as np
import pytest

G_PAPER = 0.5 * 9.8
START = np.array([30.0, 20.0, 0.0])
FLAT_AIM = np.array([50.0, 50.0, 0.0])  # d = 36.06 m
RISE_AIM = np.array([50.0, 50.0, 3.0])  # 3 m rise

GRID = [
    (gi, gf, rise) for gi in (30, 50, 70) for gf in (-90, -70, -50, -30) for rise in (False, True)
]


def grid_id(case):
    gi, gf, rise = case
    return f"gi{gi}-gf{gf}-{'rise' if rise else 'flat'}"


@pytest.fixture
def paper_hop():
    """Return (start, aim, γ_i, γ_f, g) for a grid case."""

    def make(gi, gf, rise):
        return START, RISE_AIM if rise else FLAT_AIM, math.radians(gi), math.radians(gf), G_PAPER

    return make
