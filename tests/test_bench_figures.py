"""Measured figures have one source, bench/RESULTS.md: every figure docs/navigation.md ("Cost")
and the README ("Speed", and the cost of navigated campaigns) restate is read back from its
table there and must be what the table says, to the digits written. A measured-looking number
in those passages that no check here covers fails too, so a figure added to them is either
checked or declared a setting of the benchmark (a size, a rate, a tolerance)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = (ROOT / "bench" / "RESULTS.md").read_text(encoding="utf-8")

NUMBER = re.compile(r"(?<![\w.])(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:e[-+]?\d+)?")


# ---- reading bench/RESULTS.md -------------------------------------------------------------

def _table(after: str):
    """Header and rows of the first Markdown table after the (unique) text ``after``."""
    assert RESULTS.count(after) == 1, f"{after!r} is not unique in bench/RESULTS.md"
    lines = RESULTS[RESULTS.index(after):].splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
    block = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        block.append([c.strip() for c in ln.strip().strip("|").split("|")])
    head = block[0]
    # a first cell may hold a bare "|" (``max |Δ| vs settle``): join the surplus back into it
    rows = [["|".join(r[:len(r) - len(head) + 1]), *r[len(r) - len(head) + 1:]]
            for r in block[2:]]
    return head, rows


def _number(cell: str) -> float:
    m = NUMBER.search(cell.replace("−", "-"))
    assert m, cell
    return float(m.group().replace(",", ""))


def cells(after: str, row, col: str) -> list[float]:
    """The numbers in column ``col`` (a header, or a unique part of one) of the rows ``row``
    selects (a first cell equal to it, a tuple of leading cells, or a callable on the row)."""
    head, rows = _table(after)
    cols = [i for i, h in enumerate(head) if h == col] or [i for i, h in enumerate(head)
                                                             if col in h]
    assert len(cols) == 1, (after, col, head)
    if isinstance(row, str):
        pick = [r for r in rows if r[0] == row] or [r for r in rows if row in r[0]]
    elif isinstance(row, tuple):
        pick = [r for r in rows if tuple(r[:len(row)]) == row]
    else:
        pick = [r for r in rows if row(r)]
    assert pick, (after, row)
    return [_number(r[cols[0]]) for r in pick]


def cell(after, row, col) -> float:
    (v,) = cells(after, row, col)
    return v


def lo(after, row, col):
    return min(cells(after, row, col))


def hi(after, row, col):
    return max(cells(after, row, col))


# ---- the comparison ------------------------------------------------------------------------

def agrees(written: str, value: float) -> bool:
    """``written`` is ``value`` rounded to the digits shown: within half a unit of its last
    significant digit (trailing zeros of a whole number are not significant: 2,300 is
    2.3 thousand). A half-unit tie passes either way (27.5 may be written 27 or 28)."""
    d = Decimal(written.replace(",", ""))
    exp = d.as_tuple().exponent
    if exp == 0 and d != 0:
        digits = str(d.as_tuple().digits and int(d))
        exp = len(digits) - len(digits.rstrip("0"))
    half = Decimal(5) * Decimal(10) ** (exp - 1)
    return abs(float(d) - value) <= float(half) * (1 + 1e-9)


@pytest.mark.parametrize("written,value,ok", [
    ("2,300", 2322, True), ("2,800", 2835, True), ("2,800", 2851, False),
    ("0.53", 0.533, True), ("0.53", 0.536, False), ("27", 27.5, True), ("27", 27.6, False),
    ("60", 60.27, True), ("1,568", 1568, True), ("400", 1568, False), ("3.5", 2.28, False),
])
def test_agrees_means_rounded_to_the_digits_written(written, value, ok):
    assert agrees(written, value) is ok


# ---- the claims ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Claim:
    """A regular expression that finds the figures in the text (one group per figure) and, per
    group, what bench/RESULTS.md says (a function of nothing, read when the test runs)."""

    pattern: str
    values: tuple


def claim(pattern, *values):
    return Claim(pattern, values)


NAV = "## Navigation: knowledge errors"
NAV_HOP = "### Cost of a navigated hop"
NAV_CAMP = "### Campaign throughput with navigation"
ALONE = "navigated alone, with its reference"
IMU = "navigated, batch of 512, with the reference (IMU only)"
BEACON = "navigated, batch of 512, with the reference (IMU + beacon)"

NAVIGATION_COST = [
    claim(r"first hop \((\d+) samples at (\d+) Hz\)",
          lambda: _number(re.search(r"(\d+) samples\)", RESULTS[RESULTS.index(NAV_HOP):]
                                    ).group(1)),
          lambda: _number(re.search(r"(\d+) Hz IMU", RESULTS[RESULTS.index(NAV_HOP):]).group(1))),
    claim(r"takes about ([\d.]+) ms with\s+its reference flight, ([\d.]+)× the adaptive",
          lambda: cell(NAV_HOP, ALONE, "ms per hop"),
          lambda: cell(NAV_HOP, ALONE, "× `fly` alone")),
    claim(r"costs about\s+([\d.]+) ms with its reference \(IMU \+ beacon; ([\d.]+) ms with the IMU "
          r"only\): ([\d.]+)× the scalar\s+un-navigated `fly` and ([\d.]+)× the batched "
          r"un-navigated run \(([\d.]+)× with the IMU only\)",
          lambda: cell(NAV_HOP, BEACON, "ms per hop"),
          lambda: cell(NAV_HOP, IMU, "ms per hop"),
          lambda: cell(NAV_HOP, BEACON, "× `fly` alone"),
          lambda: cell(NAV_HOP, BEACON, "× `fly_batch` per run"),
          lambda: cell(NAV_HOP, IMU, "× `fly_batch` per run")),
    claim(r"rest included, (\d+) runs on one core\) flies ([\d,]+) hops per second, ([\d.]+)× the "
          r"cost of the same\s+campaign without `navigation:` \(([\d,]+) hops per second\)",
          lambda: _number(re.search(r"one chunk of (\d+) runs", RESULTS).group(1)),
          lambda: cell(NAV_CAMP, "navigated (IMU + beacon", "hops/s per core"),
          lambda: cell(NAV_CAMP, "navigated (IMU + beacon", "× un-navigated"),
          lambda: cell(NAV_CAMP, "un-navigated (no", "hops/s per core")),
]

README_NAVIGATION = [
    claim(r"a navigated hop costs about ([\d.]+) ms \(([\d.]+)–([\d.]+) ms with\s+its reference "
          r"flight\), ([\d.]+)–([\d.]+)× a \*batched\* un-navigated hop",
          lambda: cell(NAV_HOP, BEACON, "ms per hop"),
          lambda: cell(NAV_HOP, IMU, "ms per hop"),
          lambda: cell(NAV_HOP, BEACON, "ms per hop"),
          lambda: cell(NAV_HOP, IMU, "× `fly_batch` per run"),
          lambda: cell(NAV_HOP, BEACON, "× `fly_batch` per run")),
    claim(r"navigated campaign\s+flies ([\d,]+) hops per second per core, ([\d.]+)× the cost of "
          r"an un-navigated one",
          lambda: cell(NAV_CAMP, "navigated (IMU + beacon", "hops/s per core"),
          lambda: cell(NAV_CAMP, "navigated (IMU + beacon", "× un-navigated")),
    claim(r"interpreter-bound: about ([\d.]+) ms, ([\d.]+)× the un-navigated",
          lambda: cell(NAV_HOP, ALONE, "ms per hop"),
          lambda: cell(NAV_HOP, ALONE, "× `fly` alone")),
]

GUIDE = "### Time per hop (acceptance grid"
GRID = "#### Acceptance grid on its plane"
LUNAR = "#### Lunar heightmap (g = 1.62"
BASE = "baseline: GENEX range/speed"
PREP = "ours: flight + settle, plan prepared beforehand"
FULL = "ours: fly_hop default"
FLAT = "#### flat: flat ground"
HMAP = "#### heightmap: lunar-like"
SIZES = "### Terrain build and contact queries"
TERRAIN = "    .venv/bin/python -m bench.bench_terrain"
CAMPAIGN = "Campaign runs flown on one core in this process"
WORKERS = "Whole campaign (`run_campaign`"
CHUNKS = "### Chunks of a campaign: a tenth of the runs, at least 256"
CHOICE = "| mission | objective | hops | choice median s | choice max s |"
PLAN = "| mission (robust) | plan s, direct |"
RECORD = "    .venv/bin/python -m bench.bench_record"
VALIDATE = "### `hopmission validate`, whole process"
PLUGIN = "### The pytest plugin in an unrelated folder"
PROCESS = "### A whole `plan` process against a plain scipy-per-hop script"
WHOLE = "### Every example, `hopmission plan M --no-record --json`, whole process"
AHEAD = "### Two workers: via sites started while the direct hop is chosen"
NO_QUEUE = "### Two workers: no via site queued behind a busy worker"


def _two_workers(mission):
    """A whole plan's time on two workers as a share of the baseline's."""
    return cell(WHOLE, mission, "2 workers s") / cell(WHOLE, mission, "baseline s")
KINDS = ("profile", "heightmap", "points")


def _settle_many(batch):
    return lambda r: r[0].startswith("settle_many, ") and any(f"{k} ({batch} " in r[0]
                                                              for k in KINDS)


def _scalar_loop(batch=None, kinds=KINDS):
    return lambda r: any(f"chain, {k}, scalar settle() in a loop" in r[0] for k in kinds) and \
        (batch is None or f"batch of {batch})" in r[0])


def _robust(r):
    return r[1] == "robust"


def _nominal(r):
    return r[1] == "nominal"


README_SPEED = [
    claim(r"pre-launch plan ~([\d.]+) ms \+ flight ~([\d.]+) ms",
          lambda: cell(GUIDE, "pre-launch plan only", "median ms per hop"),
          lambda: cell(GUIDE, "planned law, default integrator (flight only)",
                       "median ms per hop")),
    claim(r"DOP853 at rtol 1e-10: (\d+) ms;",
          lambda: cell(GUIDE, "baseline: planned law, solve_ivp DOP853", "median ms per hop")),
    claim(r"as a batch of one run costs about (\d+)×",
          lambda: float(re.search(r"\(([\d.]+)× the scalar flight\)", RESULTS).group(1))),
    claim(r"(\d+) ms a hop on the grid, (\d+) ms on the lunar\s+heightmap\)",
          lambda: cell(GRID, BASE, "total ms/hop"), lambda: cell(LUNAR, BASE, "total ms/hop")),
    claim(r"settle chain is ([\d.]+)× faster on the grid and ([\d.]+)× on the heightmap",
          lambda: cell(GRID, PREP, "speed-up vs baseline"),
          lambda: cell(LUNAR, PREP, "speed-up vs baseline")),
    claim(r"missing the aim by ([\d.]+) mm instead of (\d+) mm and γ_f by ([\d.]+)° instead of "
          r"(\d+)°",
          lambda: 1000 * cell(GRID, PREP, "max miss m"),
          lambda: 1000 * cell(GRID, BASE, "max miss m"),
          lambda: cell(GRID, PREP, "max γ_f error °"),
          lambda: cell(GRID, BASE, "max γ_f error °")),
    claim(r"not do\): ([\d.]+)× on the grid, ([\d.]+)× on the heightmap",
          lambda: cell(GRID, FULL, "speed-up vs baseline"),
          lambda: cell(LUNAR, FULL, "speed-up vs baseline")),
    claim(r"compensation: ([\d.]+) s on flat ground, ([\d.]+) s on a",
          lambda: cell(FLAT, "100", "total s"), lambda: cell(HMAP, "100", "total s")),
    claim(r"1000 hops: (\d+) s and (\d+) s\.",
          lambda: cell(FLAT, "1000", "total s"), lambda: cell(HMAP, "1000", "total s")),
    claim(r"\(log-log slope\s+([\d.]+)–([\d.]+) from 100 to 1000 hops\)",
          lambda: min(cells(t, r, "slope")[0] for t in (FLAT, HMAP) for r in ("100", "1000")),
          lambda: max(cells(t, r, "slope")[0] for t in (FLAT, HMAP) for r in ("100", "1000"))),
    claim(r"peak memory (\d+)–(\d+) MB at 100 hops",
          lambda: lo("### Peak memory", lambda r: r[1] == "100", "after record (peak) MB"),
          lambda: hi("### Peak memory", lambda r: r[1] == "100", "after record (peak) MB")),
    claim(r"1,000,000-patch heightmap takes ([\d.]+) ms \(log-log slope\s+([\d.]+) in",
          lambda: cell(SIZES, ("heightmap", "999,698"), "settle chain") / 1000,
          lambda: cell("Log-log slopes over the sizes", "heightmap", "settle chain")),
    claim(r"a 1 ms time-stepped chain is (\d+)× slower\), building it (\d+) ms\.",
          lambda: cell(TERRAIN, "settle chain, baseline: time-stepped 1 ms", "vs exact"),
          lambda: cell(TERRAIN, "build heightmap 708x708", "median")),
    claim(r"costs ([\d.]+)–([\d.]+) µs per landing on the heightmap, profile\s+and survey-point "
          r"terrains in batches of 4,096",
          lambda: lo(TERRAIN, _settle_many(4096), "median"),
          lambda: hi(TERRAIN, _settle_many(4096), "median")),
    claim(r"(\d+)–(\d+)×\s+less than `settle\(\)` in a loop; in batches of 1,000, "
          r"([\d.]+)–([\d.]+) µs and (\d+)–(\d+)×; on flat ground\s+(\d+)–(\d+)×",
          lambda: lo(TERRAIN, _scalar_loop(4096), "vs exact"),
          lambda: hi(TERRAIN, _scalar_loop(4096), "vs exact"),
          lambda: lo(TERRAIN, _settle_many(1000), "median"),
          lambda: hi(TERRAIN, _settle_many(1000), "median"),
          lambda: lo(TERRAIN, _scalar_loop(1000), "vs exact"),
          lambda: hi(TERRAIN, _scalar_loop(1000), "vs exact"),
          lambda: lo(TERRAIN, _scalar_loop(kinds=("flat",)), "vs exact"),
          lambda: hi(TERRAIN, _scalar_loop(kinds=("flat",)), "vs exact")),
    claim(r"\*\*Campaigns\*\*: ([\d,]+)–([\d,]+) guided hops",
          lambda: lo(CAMPAIGN, lambda r: True, "batched: hops/s per core"),
          lambda: hi(CAMPAIGN, lambda r: True, "batched: hops/s per core")),
    claim(r"law\), ([\d.]+)–([\d.]+)× flying the\s+same runs one at a time",
          lambda: lo(CAMPAIGN, lambda r: True, "speed-up"),
          lambda: hi(CAMPAIGN, lambda r: True, "speed-up")),
    claim(r"a campaign of 200 runs flies ([\d.]+)–([\d.]+)× faster in one chunk than in "
          r"tenths",
          lambda: lo(CHUNKS, lambda r: r[1] == "200", "faster by"),
          lambda: hi(CHUNKS, lambda r: r[1] == "200", "faster by")),
    claim(r"2 workers ([\d.]+)× one on the whole Mars",
          lambda: cell(WORKERS, "1", "wall s") / cell(WORKERS, "2", "wall s")),
    claim(r"costs\s+([\d.]+)–([\d.]+) s per hop \(median; ([\d.]+) s at most\)",
          lambda: lo(CHOICE, _robust, "choice median s"),
          lambda: hi(CHOICE, _robust, "choice median s"),
          lambda: hi(CHOICE, _robust, "choice max s")),
    claim(r"a nominal\s+one ([\d.]+)–([\d.]+) s",
          lambda: lo(CHOICE, _nominal, "choice median s"),
          lambda: hi(CHOICE, _nominal, "choice median s")),
    claim(r"approach hops: Mars ([\d.]+) s \(([\d.]+) s direct\), DEM ([\d.]+) s \(([\d.]+) s "
          r"direct\)",
          lambda: cell(PLAN, "mars-points-traverse", "plan s, approach: auto"),
          lambda: cell(PLAN, "mars-points-traverse", "plan s, direct"),
          lambda: cell(PLAN, "jacksboro-dem-traverse", "plan s, approach: auto"),
          lambda: cell(PLAN, "jacksboro-dem-traverse", "plan s, direct")),
    claim(r"DEM\s+traverse plans in ([\d.]+) of the baseline's time on one worker and ([\d.]+) on "
          r"two, Mars in ([\d.]+)\s+and ([\d.]+), the lunar heightmap in ([\d.]+); every other "
          r"example takes at most ([\d.]+) s on one\s+worker",
          lambda: cell(WHOLE, "jacksboro-dem-traverse.yaml", "vs baseline"),
          lambda: _two_workers("jacksboro-dem-traverse.yaml"),
          lambda: cell(WHOLE, "mars-points-traverse.yaml", "vs baseline"),
          lambda: _two_workers("mars-points-traverse.yaml"),
          lambda: cell(WHOLE, "lunar-heightmap-traverse.yaml", "vs baseline"),
          lambda: hi(WHOLE, lambda r: not any(k in r[0] for k in (
              "jacksboro-dem", "mars-points", "lunar-heightmap")), "1 worker s")),
    claim(r"DEM's two-worker plan ([\d.]+) → ([\d.]+) s, medians of three",
          lambda: cell(NO_QUEUE, "jacksboro-dem-traverse", "before, median s"),
          lambda: cell(NO_QUEUE, "jacksboro-dem-traverse", "this tree, median s")),
    claim(r"Mars plans in ([\d.]+) s on one worker where it took\s+([\d.]+) s before",
          lambda: cell(AHEAD, ("mars-points-traverse", "1"), "this tree s"),
          lambda: cell(AHEAD, ("mars-points-traverse", "1"), "`e8a5589` s")),
    claim(r"the (\d+)-hop lunar traverse: ([\d.]+) s \(([\d.]+)× faster than logging sample by "
          r"sample;\s+([\d.]+)× at 1000 hops\)",
          lambda: cell(RECORD, "lunar-heightmap-traverse", "hops"),
          lambda: cell(RECORD, "lunar-heightmap-traverse", "send_columns (s)"),
          lambda: cell(RECORD, "lunar-heightmap-traverse", "speed-up"),
          lambda: cell(RECORD, "synthetic 1000 hops", "speed-up")),
    claim(r"100-waypoint mission ([\d.]+) s, where Python with numpy\s+and PyYAML alone takes "
          r"([\d.]+) s",
          lambda: cell(VALIDATE, "`hopmission validate flat-100.yaml`", "wall s"),
          lambda: cell(VALIDATE, '`python -c "import numpy, yaml"`', "wall s")),
    claim(r"(\d+) unrelated YAML\s+files of (\d+) KB",
          lambda: _number(re.search(r"(\d+) YAML data files", RESULTS).group(1)),
          lambda: _number(re.search(r"files of (\d+) KB", RESULTS).group(1))),
    claim(r"would be, (\d+)× slower\)",
          lambda: cell(PLUGIN, "plugin, `-o hopmission_missions=all`", "vs `-p no:hopmission`")),
    claim(r"is ([\d.]+)× faster than a script flying\s+the same legs",
          lambda: cell(PROCESS, "baseline: start-up", "ours faster by")),
    claim(r"baseline; ([\d.]+) s of it is importing numpy and scipy",
          lambda: cell(PROCESS, "of which the imports", "wall s")),
]

# Numbers in the passages that are settings of a benchmark (sizes, rates, tolerances), not
# measurements: a new number that is neither this nor a checked figure fails the test.
SETTINGS = {
    "navigation.md Cost": {"2", "15", "64", "512"},
    "README Speed": {"2", "1", "0.01", "100", "320,000", "1000", "1,000,000", "4,096", "1,000",
                     "64", "10", "20,000", "3", "400", "256", "200"},
    "README navigated campaigns": {"50", "2"},
}

PASSAGES = [
    ("navigation.md Cost", ROOT / "docs" / "navigation.md", "### Cost\n", "### Not modelled",
     NAVIGATION_COST),
    ("README Speed", ROOT / "README.md", "## Speed\n", "## Tests\n", README_SPEED),
    ("README navigated campaigns", ROOT / "README.md", "a navigated hop costs about",
     "un-navigated\n`fly`.", README_NAVIGATION),
]


def passage(path, start, end):
    text = path.read_text(encoding="utf-8")
    i = text.index(start)
    return text[i:text.index(end, i) + len(end)]


@pytest.mark.parametrize("name,path,start,end,claims", PASSAGES, ids=[p[0] for p in PASSAGES])
def test_each_restated_figure_is_what_bench_results_says(name, path, start, end, claims):
    text = passage(path, start, end)
    wrong = []
    for c in claims:
        found = re.findall(c.pattern, text)
        assert len(found) == 1, f"{name}: {c.pattern!r} matches {len(found)} times"
        got = found[0] if isinstance(found[0], tuple) else (found[0],)
        assert len(got) == len(c.values), c.pattern
        for written, value in zip(got, c.values, strict=True):
            v = value()
            if not agrees(written, v):
                wrong.append(f"{written} (bench/RESULTS.md: {v:g}) in {c.pattern!r}")
    assert not wrong, f"{name}: figures that are not bench/RESULTS.md's:\n" + "\n".join(wrong)


@pytest.mark.parametrize("name,path,start,end,claims", PASSAGES, ids=[p[0] for p in PASSAGES])
def test_no_figure_in_the_passage_goes_unchecked(name, path, start, end, claims):
    text = passage(path, start, end)
    for c in claims:
        text = re.sub(c.pattern, " ", text)
    text = re.sub(r"`[^`]*`", " ", text)  # code: names, options, rtol values written as code
    text = re.sub(r"\b1e-\d+\b", " ", text)  # tolerances
    left = [n for n in NUMBER.findall(text) if n not in SETTINGS[name]]
    assert not left, f"{name}: numbers neither checked against bench/RESULTS.md nor settings: " \
                     f"{left}"
