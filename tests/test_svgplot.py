"""The bench's SVG line charts: well-formed, one line per series, values mapped onto the axes."""

import math
import xml.etree.ElementTree as ET

import pytest

from bench.svgplot import Panel, Series, line_panels

NS = "{http://www.w3.org/2000/svg}"


def _lines(path):
    root = ET.parse(path).getroot()
    return [[tuple(map(float, p.split(","))) for p in e.get("points").split()]
            for e in root.iter(NS + "polyline")]


@pytest.mark.parametrize("log", [False, True])
def test_each_series_is_one_line_through_its_values(tmp_path, log):
    xs = (0.0, 0.5, 1.0, 2.0)
    a = Series("a", xs, (0.1, 0.2, 0.4, 0.8))
    b = Series("b", xs, (0.05, 0.05, math.nan, 1.6), colour=1, dashed=True)
    path = line_panels([Panel("p", "m", (a, b), refs=((0.1, "0.1 m"),), log=log),
                        Panel("q", "m", (a,))], "x", tmp_path / "f.svg", title="t")
    la, lb, la2 = _lines(path)
    assert len(la) == 4 and len(lb) == 3  # the nan point is left out
    # x: equal steps in x are equal steps in pixels; y: larger values are higher up
    dx = [q[0] - p[0] for p, q in zip(la, la[1:], strict=False)]
    assert dx[0] == pytest.approx(dx[1], abs=0.11) and dx[2] == pytest.approx(2 * dx[0], abs=0.11)
    assert all(q[1] < p[1] for p, q in zip(la, la[1:], strict=False))
    steps = [p[1] - q[1] for p, q in zip(la, la[1:], strict=False)]
    if log:  # each doubling is the same height on a log axis
        assert max(steps) - min(steps) < 0.2
    else:  # ... and doubles in height on a linear one
        assert steps[1] == pytest.approx(2 * steps[0], abs=0.5)
    assert la2[0][0] > la[-1][0]  # the second panel is to the right
