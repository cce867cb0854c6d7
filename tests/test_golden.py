"""Every example mission's JSON summary against its saved copy (tests/data/golden).

The saved summaries pin the numbers users see: a change to the code that moves any figure of
any example mission by more than 1e-9 (absolute, or relative for figures above 1) fails here,
and the failure names the mission and the JSON path of the first difference. A change that is
meant to move them regenerates the files with ``HOPMISSION_REGEN_GOLDEN=1 python -m pytest
tests/test_golden.py`` and says why in its commit message.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden"
MISSIONS = sorted([*ROOT.glob("missions/*.yaml"), *ROOT.glob("missions/examples/*.yaml")])
TOL = 1e-9


def differences(a, b, path="$"):
    """The JSON paths where ``a`` and ``b`` differ (numbers to ``TOL``), first ones first."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: keys {sorted(a.keys() ^ b.keys())} differ"]
        return [d for k in a for d in differences(a[k], b[k], f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in differences(x, y, f"{path}[{i}]")]
    num = (int, float)
    if isinstance(a, num) and isinstance(b, num) and not isinstance(a, bool | type(None)) \
            and not isinstance(b, bool):
        if math.isnan(a) and math.isnan(b):
            return []
        if abs(a - b) <= TOL * max(1.0, abs(a), abs(b)):
            return []
        return [f"{path}: {a!r} != {b!r}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def test_golden_covers_every_example():
    assert sorted(p.stem for p in MISSIONS) == sorted(p.stem for p in GOLDEN.glob("*.json"))


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_summary_matches_saved(path, planned):
    summary = planned(path).summary(recording=None)
    summary = json.loads(json.dumps(summary))  # the JSON the CLI prints
    saved = GOLDEN / f"{path.stem}.json"
    if os.environ.get("HOPMISSION_REGEN_GOLDEN"):
        saved.write_text(json.dumps(summary, indent=2) + "\n")
    diff = differences(summary, json.loads(saved.read_text()))
    assert not diff, f"{path.name}: {len(diff)} difference(s), first: {diff[:3]}"


def test_differences_finds_a_moved_figure():
    a = {"hops": [{"miss": 1.0, "label": "x"}]}
    assert differences(a, {"hops": [{"miss": 1.0 + 5e-10, "label": "x"}]}) == []
    assert differences(a, {"hops": [{"miss": 1.0 + 5e-9, "label": "x"}]}) == [
        "$.hops[0].miss: 1.0 != 1.000000005"]
    assert differences(a, {"hops": [{"miss": 1.0, "label": "y"}]}) == [
        "$.hops[0].label: 'x' != 'y'"]
    assert differences(a, {"hops": []}) == ["$.hops: length 1 != 0"]
