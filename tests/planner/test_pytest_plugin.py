"""Missions as pytest scenarios: hopmission.planner.io.pytest_plugin run through ``pytester``."""

import glob
import importlib.metadata
import math
import textwrap
from types import SimpleNamespace

# Imported here so that pytester's in-process runs find them in sys.modules (its snapshot
# would otherwise drop and re-import numpy/scipy for every run).
import numpy as np  # noqa: F401
import pytest

import hopmission.planner.io.pytest_plugin as plugin
from hopmission.planner.errors import MissionError
from hopmission.planner.execute.run import run_mission
from hopmission.planner.io.pytest_plugin import _format_figure, check_expectations
from hopmission.planner.mission import Expect, load_mission, parse_mission

pytest_plugins = ["pytester"]

# A short hop on flat ground: lands on the aim, then bounces a few metres on.
FLAT = """\
hopmission: 1
name: {name}
gravity: 4.9
terrain: {{type: flat}}
planner: {{impact_angle_deg: -60, routing: off}}
waypoints:
  - [0, 0]
  - [10, 0]
"""

# This module imports the plugin, so pytest cannot assert-rewrite it again (it has no asserts).
PLUGIN = ("-p", "hopmission.planner.io.pytest_plugin",
          "-W", "ignore::pytest.PytestAssertRewriteWarning")


@pytest.fixture(autouse=True)
def no_autoload(monkeypatch):
    """Inner runs load only this plugin, explicitly: no entry points (fast, and loading the
    plugin by ``-p`` as well as by its entry point would register it twice, an error)."""
    monkeypatch.setenv("PYTEST_DISABLE_PLUGIN_AUTOLOAD", "1")


def run(pytester, *args):
    return pytester.runpytest(*PLUGIN, *args)


def mission(name, expect=None, extra=""):
    text = FLAT.format(name=name) + textwrap.dedent(extra)
    if expect is not None:
        text += "expect:\n" + "".join(f"  {k}: {v}\n" for k, v in expect.items())
    return text


def lit(line):
    """A literal line for fnmatch_lines (``hop[0]`` would be a character class)."""
    return "*" + glob.escape(line) + "*"


def no_traceback(result):
    for pattern in ("*Traceback*", "*def runtest*", "*run_mission(*", "*raise *"):
        result.stdout.no_fnmatch_line(pattern)


def flown(path, seed=None):
    """Hop summaries of every run of a mission file, flown directly."""
    return [[h.summary() for h in r.hops] for r in run_mission(load_mission(path), seed).runs]


def test_passing_mission_passes(pytester):
    pytester.makefile(".yaml", hop=mission("hop", {"max_final_error": 50, "max_miss": 0.5}))
    result = run(pytester, "-v")
    result.assert_outcomes(passed=1, warnings=0)
    result.stdout.fnmatch_lines(["*hop.yaml::hop PASSED*"])


def test_failing_expectation_names_hop_and_figure(pytester):
    path = pytester.makefile(".yaml", drifty=mission("drifty", {"max_final_error": 0.001}))
    (hop,) = flown(path)[0]
    assert hop["final_error"] > 1.0  # the bounce chain carries it metres past the target
    result = run(pytester)
    result.assert_outcomes(failed=1)
    line = f"hop[0].final_error {hop['final_error']:.3g} > 0.001"
    result.stdout.fnmatch_lines([lit(line), "*FAILED drifty.yaml::drifty - " + lit(line)[1:]])
    no_traceback(result)


def test_every_figure_checked_one_line_each(pytester):
    expect = {
        "max_final_error": 0.001,
        "max_miss": 1.0,  # met
        "max_drift": 0.001,
        "max_impact_angle_error": 0,
        "max_control_effort": 0.0001,
        "max_bounces": 0,
    }
    path = pytester.makefile(".yml", strict=mission("strict", expect))
    (hop,) = flown(path)[0]
    result = run(pytester)
    result.assert_outcomes(failed=1)
    angle_error = abs(hop["impact_angle_deg"] - hop["impact_angle_cmd_deg"])
    assert angle_error > 0
    result.stdout.fnmatch_lines(
        [
            lit(f"hop[0].final_error {hop['final_error']:.3g} > 0.001"),
            lit(f"hop[0].drift {hop['drift']:.3g} > 0.001"),
            lit(f"hop[0].impact_angle_error {angle_error:.3g} > 0"),
            lit(f"hop[0].control_effort {hop['control_effort']:.3g} > 0.0001"),
            lit(f"hop[0].bounces {hop['bounces']} > 0"),
        ]
    )
    result.stdout.no_fnmatch_line("*hop[[]0].miss*")


def test_non_missions_are_ignored(pytester):
    pytester.makefile(".yaml", hop=mission("hop", {"max_final_error": 50}))
    # Marked (so the pre-check looks at them) but not missions with expectations:
    pytester.makefile(".yml", ci="hopmission: 1\non: push\njobs: {test: {runs-on: x}}\n")
    pytester.makefile(".yaml", broken="hopmission: 1\nname: [unclosed\nwaypoints: {\n")
    pytester.makefile(".yaml", docs="hopmission: 1\n---\nname: a\n---\nname: b\n")
    pytester.makefile(".yaml", scalar="hopmission:\n just text\n")
    pytester.makefile(".yaml", noexpect=mission("noexpect"))
    pytester.makefile(".yaml", nullexpect=mission("nullexpect") + "expect: null\n")
    (pytester.path / "binary.yaml").write_bytes(b"hopmission: 1\nname: \xff\xfe\n")
    # A mission with expect: but without the marker does not opt in:
    pytester.makefile(".yaml", unmarked=mission("unmarked", {"max_final_error": 50})
                      .replace("hopmission: 1\n", ""))
    result = run(pytester, "--collect-only", "-q")
    assert result.ret == 0
    result.stdout.fnmatch_lines(["hop.yaml::hop", "1 test collected*"])
    result.stdout.no_fnmatch_line("*error*")
    result = run(pytester)
    result.assert_outcomes(passed=1)


def test_only_non_missions_collects_nothing(pytester):
    pytester.makefile(".yaml", broken="a: b: c\n", noexpect=mission("noexpect"))
    result = run(pytester)
    result.assert_outcomes()
    assert result.ret == pytest.ExitCode.NO_TESTS_COLLECTED


def test_variants_one_item_each(pytester):
    extra = """\
    variants:
      - {label: "gamma_f=-60"}
      - {label: "gamma_f=-30", planner: {impact_angle_deg: -30}, expect: {max_drift: 0.001}}
      - {label: unchecked, expect: null}
    """
    path = pytester.makefile(".yaml", fig=mission("fig", {"max_final_error": 50}, extra))
    runs = flown(path)
    result = run(pytester, "-v")
    result.assert_outcomes(passed=1, failed=1)
    drift = runs[1][0]["drift"]
    result.stdout.fnmatch_lines(
        [
            "*fig.yaml::gamma_f=-60 PASSED*",
            "*fig.yaml::gamma_f=-30 FAILED*",
            lit(f"hop[0].drift {drift:.3g} > 0.001"),
        ]
    )
    # The variant's expect merges over the base one: max_final_error 50 still holds there.
    result.stdout.no_fnmatch_line("*final_error*")
    result.stdout.no_fnmatch_line("*unchecked*")


def test_variant_expect_without_base_expect(pytester):
    extra = """\
    variants:
      - {label: free}
      - {label: checked, expect: {max_bounces: 0}}
    """
    pytester.makefile(".yaml", v=mission("v", None, extra))
    result = run(pytester, "-v")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*v.yaml::checked FAILED*", "hop[[]0].bounces * > 0"])
    result.stdout.no_fnmatch_line("*::free*")


def test_variant_item_flies_the_variants_run(pytester):
    """An item flies its variant alone; that is the variant's run of the whole mission."""
    extra = """\
    seed: 3
    variants:
      - {label: a}
      - {label: b, planner: {impact_angle_deg: -40}}
    """
    path = pytester.makefile(".yaml", disp=mission("disp", {"max_final_error": 50}, extra))
    base = load_mission(path)
    whole = run_mission(base)
    for v, r in zip(base.variants, whole.runs, strict=True):
        alone = run_mission(v.mission, seed=3).runs[0]
        for h1, h2 in zip(r.hops, alone.hops, strict=True):
            s1, s2 = h1.summary(), h2.summary()
            assert s1.pop("variant") == v.label and s2.pop("variant") is None
            assert s1 == s2


def test_seed_option(pytester, monkeypatch):
    import hopmission.planner.execute.run as planner_run

    seeds = []
    real = planner_run.run_mission

    def spy(m, seed=None, **kw):
        seeds.append(seed)
        return real(m, seed=seed, **kw)

    monkeypatch.setattr(planner_run, "run_mission", spy)
    path = pytester.makefile(".yaml", s=mission("s", {"max_miss": 0}, "seed: 1\n"))
    (hop,) = flown(path)[0]
    for args, seed in (((), 1), (("--hopmission-seed", "7"), 7)):
        result = run(pytester, *args)
        result.assert_outcomes(failed=1)
        result.stdout.fnmatch_lines([lit(f"hop[0].miss {hop['miss']:.3g} > 0")])
        assert seeds[-1] == seed
    result.stdout.fnmatch_lines(["hopmission: mission items fly with seed 7"])
    result = run(pytester, "--hopmission-seed", "-2")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*--hopmission-seed*must be an integer >= 0*"])


def test_invalid_mission_fails_with_one_line(pytester):
    text = mission("bad", {"max_final_error": 1}).replace("gravity: 4.9", "gravity: -1")
    pytester.makefile(".yaml", bad=text)
    result = run(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        ["*_ bad *", "bad.yaml:3: gravity: must be * in [[]0.001, 100], got -1",
         "*FAILED bad.yaml::bad*"]
    )
    no_traceback(result)


def test_invalid_variant_mission_fails_each_item(pytester):
    extra = """\
    variants:
      - {label: ok}
      - {label: broken, robot: {launch_angle_deg: 95}}
    """
    pytester.makefile(".yaml", v=mission("v", {"max_final_error": 50}, extra))
    result = run(pytester)
    result.assert_outcomes(failed=2)
    result.stdout.fnmatch_lines(["*v.yaml:*: variants[[]1].robot.launch_angle_deg: *"])
    no_traceback(result)


def test_unflyable_mission_fails_with_infeasible_hop(pytester):
    extra = "robot: {max_launch_speed: 1}\n"
    text = mission("slow", {"max_final_error": 50}, extra)
    pytester.makefile(".yaml", slow=text)
    result = run(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        ["slow.yaml:*: waypoints[[]1]: hop 0 cannot be flown*robot.max_launch_speed*"]
    )
    no_traceback(result)


def test_marker_and_location(pytester):
    pytester.makefile(".yaml", hop=mission("hop", {"max_final_error": 50}))
    result = run(pytester, "--strict-markers", "-m", "not mission")
    result.assert_outcomes(deselected=1)
    result = run(pytester, "--markers")
    result.stdout.fnmatch_lines(["@pytest.mark.mission:*"])
    items, _ = pytester.inline_genitems(*PLUGIN)
    (item,) = items
    assert item.get_closest_marker("mission") is not None
    expect_line = FLAT.count("\n") + 1
    assert item.location[:2] == ("hop.yaml", expect_line - 1)
    assert item.location[2] == f"hop (expect: line {expect_line})"


def test_other_exceptions_keep_their_traceback(pytester, monkeypatch):
    import hopmission.planner.execute.run as planner_run

    def boom(*args, **kwargs):
        raise RuntimeError("planner bug")

    monkeypatch.setattr(planner_run, "run_mission", boom)
    pytester.makefile(".yaml", hop=mission("hop", {"max_final_error": 50}))
    result = run(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*RuntimeError: planner bug*"])


def test_entry_point(pytester, monkeypatch):
    """Installed with its entry point, plain ``pytest`` collects missions (no ``-p``)."""
    eps = importlib.metadata.entry_points(group="pytest11", name="hopmission")
    if not any(ep.value == "hopmission.planner.io.pytest_plugin" for ep in eps):
        pytest.skip("entry point pytest11:hopmission not installed (pyproject.toml, pip install)")
    monkeypatch.delenv("PYTEST_DISABLE_PLUGIN_AUTOLOAD")
    pytester.makefile(".yaml", hop=mission("hop", {"max_final_error": 50}))
    result = pytester.runpytest("-v")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*hop.yaml::hop PASSED*"])


# ---- opting in ---------------------------------------------------------------------------


def unmarked(name, expect):
    return mission(name, expect).replace("hopmission: 1\n", "")


@pytest.mark.parametrize(
    "ini, collected",
    [
        ("", ["marked.yaml::marked"]),
        ("hopmission_missions = marked", ["marked.yaml::marked"]),
        ("hopmission_missions = all", ["marked.yaml::marked", "sub/plain.yaml::plain"]),
        ("hopmission_missions = sub/*.yaml", ["marked.yaml::marked", "sub/plain.yaml::plain"]),
        ("hopmission_missions = plain.*", ["marked.yaml::marked", "sub/plain.yaml::plain"]),
        ("hopmission_missions = other/*.yaml", ["marked.yaml::marked"]),
    ],
)
def test_only_files_that_opt_in_are_collected(pytester, ini, collected):
    pytester.makefile(".yaml", marked=mission("marked", {"max_final_error": 50}))
    (pytester.path / "sub").mkdir()
    (pytester.path / "sub" / "plain.yaml").write_text(unmarked("plain", {"max_final_error": 50}))
    pytester.makeini(f"[pytest]\n{ini}\n")
    result = run(pytester, "--collect-only", "-q")
    lines = [ln for ln in result.outlines if "::" in ln]
    assert lines == collected


@pytest.mark.parametrize(
    "head, marked",
    [
        (b"hopmission: 1\n", True),
        (b"\xef\xbb\xbfhopmission: 1\n", True),  # UTF-8 byte-order mark
        (b"# comment\nhopmission   : 1\n", True),
        (b"robot:\n  hopmission: 1\n", False),  # not at the top level
        (b"# hopmission: 1\n", False),
        (b"hopmissions: 1\n", False),
        (b"x" * plugin.MARKER_BYTES + b"\nhopmission: 1\n", False),  # too far down
    ],
)
def test_marker_is_a_top_level_line_near_the_top(tmp_path, head, marked):
    path = tmp_path / "m.yaml"
    path.write_bytes(head + b"name: m\n")
    assert plugin.has_marker(path) is marked


def test_marker_version_must_be_1(pytester):
    text = mission("v2", {"max_final_error": 50}).replace("hopmission: 1", "hopmission: 2")
    pytester.makefile(".yaml", v2=text)
    result = run(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["v2.yaml:1: hopmission: the mission-format version must be 1, "
                                 "got 2"])
    no_traceback(result)
    with pytest.raises(MissionError, match=r"<string>:1: hopmission: must be an integer"):
        parse_mission(mission("s").replace("hopmission: 1", "hopmission: one"))
    assert parse_mission(mission("ok")).name == "ok"
    assert parse_mission(unmarked("ok", None)).name == "ok"  # the key is optional


def test_unrelated_yaml_is_not_parsed(pytester, monkeypatch):
    """A folder of big YAML data files and one test: nothing collected from the YAML and
    nothing parsed (only the first bytes of each file are read)."""
    calls = {"precheck": 0, "marker": 0}
    precheck, has_marker = plugin._precheck, plugin.has_marker

    def counting(name, fn):
        def wrapped(*args):
            calls[name] += 1
            return fn(*args)
        return wrapped

    monkeypatch.setattr(plugin, "_precheck", counting("precheck", precheck))
    monkeypatch.setattr(plugin, "has_marker", counting("marker", has_marker))
    row = "  - {x: 1.25, y: -3.5, z: 0.125, tags: [a, b, c], name: sample}\n"
    body = "name: data\nterrain: {}\nwaypoints: []\nexpect: {}\nrows:\n" + row * 5600
    assert len(body) > 350_000
    for i in range(40):
        (pytester.path / f"data{i:02d}.yaml").write_text(body)
    pytester.makepyfile(test_trivial="def test_one():\n    assert 1 + 1 == 2\n")
    result = run(pytester, "-v")
    result.assert_outcomes(passed=1)
    result.stdout.no_fnmatch_line("*.yaml::*")
    assert calls == {"precheck": 0, "marker": 40}
    # With the marker the same file is parsed, and collected: the pre-check looks at the
    # shape only (loading it would report what is wrong).
    (pytester.path / "data00.yaml").write_text("hopmission: 1\n" + body)
    result = run(pytester, "--collect-only", "-q")
    assert calls["precheck"] == 1
    result.stdout.fnmatch_lines(["data00.yaml::data"])


# ---- formatting and checking, without pytest in the loop -----------------------------------


@pytest.mark.parametrize(
    "value, limit, text",
    [
        (0.84, 0.5, "0.84"),
        (4.715704, 0.001, "4.72"),
        (0.5004, 0.5, "0.5004"),  # never "0.5 > 0.5"
        (1234.56, 1000.0, "1235"),
        (1000.4, 1000.0, "1000.4"),
        (2.5e-05, 1e-05, "2.5e-05"),
        (math.nan, 1.0, "nan"),
        (7, 3, "7"),
    ],
)
def test_format_figure(value, limit, text):
    assert _format_figure(value, limit) == text


def fake_hop(index, **over):
    s = dict(
        index=index,
        final_error=0.2,
        miss=0.01,
        drift=0.2,
        impact_angle_deg=-58.0,
        impact_angle_cmd_deg=-60.0,
        control_effort=3.0,
        bounces=2,
    )
    s.update(over)
    return SimpleNamespace(summary=lambda: s)


def test_check_expectations():
    hops = [fake_hop(0), fake_hop(1, impact_angle_deg=-63.5, bounces=4, final_error=math.nan)]
    expect = Expect(max_final_error=0.5, max_impact_angle_error=3, max_bounces=3)
    lines, figures = check_expectations(expect, hops)
    assert lines == [
        "hop[1].final_error nan > 0.5",
        "hop[1].impact_angle_error 3.5 > 3",
        "hop[1].bounces 4 > 3",
    ]
    assert ("hop[0].impact_angle_error", 2.0) in figures and len(figures) == 6
    assert check_expectations(Expect(), hops) == ([], [])
    assert check_expectations(None, hops) == ([], [])
    assert check_expectations(Expect(max_miss=0.01), hops)[0] == []  # equal to the limit passes


def test_planned_mission_plans_each_content_and_seed_once(tmp_path, monkeypatch):
    from hopmission.planner.execute import run
    from hopmission.planner.io import pytest_plugin

    monkeypatch.setattr(pytest_plugin, "_PLANNED", {})
    flights = []
    real = run.run_mission
    monkeypatch.setattr(run, "run_mission", lambda m, seed=None: flights.append(seed) or real(
        m, seed=seed))
    path = tmp_path / "hop.yaml"
    path.write_text(mission("hop"))
    first = pytest_plugin.planned_mission(path)
    assert pytest_plugin.planned_mission(str(path)) is first and flights == [0]
    assert pytest_plugin.planned_mission(path, seed=4) is not first and flights == [0, 4]
    path.write_text(mission("hop").replace("[10, 0]", "[12, 0]"))  # another content
    moved = pytest_plugin.planned_mission(path)
    assert flights == [0, 4, 0] and moved.hops[0].target[0] == 12.0


def test_mission_items_take_the_plan_a_test_made_with_the_fixture(pytester):
    """A test asking ``planned_mission`` for a file, then that file's mission item: one flight."""
    pytester.makefile(".yaml", hop=mission("hop", {"max_final_error": 50}))
    pytester.makeconftest("""
        import hopmission.planner.execute.run as run
        FLIGHTS = []
        real = run.run_mission
        def counted(m, seed=None, **kw):
            FLIGHTS.append(m.name)
            return real(m, seed=seed, **kw)
        run.run_mission = counted
        def pytest_unconfigure(config):  # the inner run shares this process: put it back
            run.run_mission = real
    """)
    pytester.makepyfile(test_a="""
        from conftest import FLIGHTS
        def test_first(planned_mission):
            assert planned_mission("hop.yaml").hops[0].final_error < 50
        def test_zz_after_the_item():
            assert FLIGHTS == ["hop"]
    """)
    result = run(pytester, "-v", "-p", "no:randomly", "test_a.py::test_first", "hop.yaml",
                 "test_a.py::test_zz_after_the_item")
    result.assert_outcomes(passed=3)


def test_hops_onto_intermediate_sites_are_not_held_to_the_missions_thresholds():
    via = fake_hop(0, final_error=2.0)
    via.intermediate = True
    hops = [via, fake_hop(1, final_error=0.6)]
    lines, figures = check_expectations(Expect(max_final_error=0.5), hops)
    assert lines == ["hop[1].final_error 0.6 > 0.5"]
    assert [f for f, _ in figures] == ["hop[1].final_error"]
