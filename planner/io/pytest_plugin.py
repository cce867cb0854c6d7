"""Mission files as pytest scenarios.

With this plugin active (entry point ``hopmission`` in the ``pytest11`` group, or ``pytest -p
hopmission.planner.io.pytest_plugin``), ``pytest some/folder`` collects every ``*.yaml`` / ``*.yml``
file that opts in (a top-level ``hopmission: 1`` line) and is a hopmission mission with an
``expect:`` block, and turns it into test items:

* one item per run: the mission itself (item name = the mission's ``name``), or one item per
  variant (item name = the variant's ``label``, e.g. ``paper-case-1.yaml::gamma_f=-60``);
  a variant whose effective ``expect`` is ``null`` has nothing to check and is not collected;
* running an item loads the file (:func:`hopmission.planner.mission.load_mission`, once per file)
  and flies the run (:func:`hopmission.planner.execute.run.run_mission`); every hop is then checked
  against the run's thresholds (a variant's own ``expect``, deep-merged over the base one);
* a violated threshold fails the item with one line per violated figure and no traceback::

      hop[0].final_error 4.72 > 0.001

  The figure is printed with 3 significant digits (``{:.3g}``; values of 1000 and more as
  whole numbers, never in exponent form), widened digit by digit when the rounded figure
  would not read as larger than the limit (``0.5004 > 0.5``, never ``0.5 > 0.5``). The
  limit is printed as written in the file. Non-finite figures (``nan``) always fail.
* a mission that does not validate (:class:`~hopmission.planner.errors.MissionError`) or a hop that
  cannot be flown (:class:`~hopmission.guidance.errors.InfeasibleHop`) fails the item with the
  error's one-line message, no traceback. Any other exception is a bug and shows its traceback.

Which YAML files are missions. The plugin is loaded by every pytest run of the environment it
is installed in, so deciding must cost next to nothing for YAML files that are not missions:

1. Opt-in: only a file whose first :data:`MARKER_BYTES` bytes have a line starting with
   ``hopmission:`` (the mission-format version key, ``hopmission: 1``) is looked at further;
   that is a byte search, no YAML parsing. The ini option ``hopmission_missions`` widens it:
   ``all`` looks at every YAML file, or give file-name globs (``missions/*.yaml *.mission.yml``,
   matched against the path relative to the rootdir, and against the file name).
2. A pre-check parses the file (the C YAML loader where available, inside a try/except) and
   requires a mapping with the keys ``name``, ``terrain``, ``waypoints`` and a non-null
   ``expect`` (at the top, or in one of the ``variants``). Anything else -- other YAML,
   broken YAML, several documents, non-UTF-8 bytes -- is silently ignored, never a
   collection error. Files larger than the mission size limit (1 MiB) are collected only when
   their first MiB shows those top-level keys (and then fail with the loader's size error).

Checked figures (:data:`hopmission.planner.expect.THRESHOLDS`; ``expect`` key → field of the
hop's JSON summary):

==========================  ==============================================  =========
``max_final_error``         ``final_error``                                 m
``max_miss``                ``miss``                                        m
``max_drift``               ``drift``                                       m
``max_impact_angle_error``  ``impact_angle_error`` =                        degrees
                            \\|impact_angle_deg − impact_angle_cmd_deg\\|
``max_control_effort``      ``control_effort``                              m²/s³
``max_bounces``             ``bounces``                                     count
==========================  ==============================================  =========

Every hop onto a waypoint is checked; a hop onto a site inserted by routing or onto an
approach's via site is not (the thresholds are the mission's, for its waypoints; such a hop
must only be flown), as a campaign judges its runs' success.

A mission file is planned once per pytest process for each content and seed: the items of its
variants, and tests that ask for the same mission through the ``planned_mission`` fixture
(:func:`planned_mission`: ``planned_mission(path, seed=None) -> MissionResult``), share one
:func:`~hopmission.planner.execute.run.run_mission` of it, keyed by the file's resolved path, a hash
of its bytes and the seed (a terrain data file changed during the session is not noticed).

The items carry the ``mission`` marker (``pytest -m mission`` / ``-m "not mission"``) and
record every checked figure in ``user_properties`` (``--junitxml``). ``--hopmission-seed N``
overrides the seed the runs are flown with (default: the mission's ``seed``, else 0, as
``hopmission plan``).
"""

from __future__ import annotations

import argparse
import fnmatch
import math
import os
import re
from pathlib import Path

import pytest

from ..expect import THRESHOLDS

# YAML is imported when a file carries the marker, the planner (numpy, scipy) only when a
# mission item runs: with the entry point installed this module is loaded by every pytest run
# in the environment.

__all__ = ["MissionFile", "MissionItem", "ExpectationFailed", "check_expectations",
           "planned_mission"]

#  Mission files are at most this large (the loader's limit,
# :data:`hopmission.planner.mission.MAX_BYTES`).
_MAX_BYTES = 1 << 20
_REQUIRED = ("name", "terrain", "waypoints")
#: The opt-in marker is looked for in this many leading bytes of a YAML file.
MARKER_BYTES = 8192
_MARKER = re.compile(rb"^hopmission[ \t]*:", re.MULTILINE)

class ExpectationFailed(AssertionError):
    """One or more ``expect:`` thresholds violated; the message has one line per figure."""


# --------------------------------------------------------------------------------------------
# Hooks
# --------------------------------------------------------------------------------------------


def _seed(text):
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def pytest_addoption(parser):
    parser.addini(
        "hopmission_missions",
        "which YAML files the hopmission plugin looks at: 'marked' (default: files with a "
        "top-level 'hopmission: 1' line near the top), 'all', or file-name globs "
        "(whitespace-separated) looked at as well as the marked files",
        default="marked",
    )
    group = parser.getgroup("hopmission", "hopmission mission scenarios")
    group.addoption(
        "--hopmission-seed",
        dest="hopmission_seed",
        type=_seed,
        default=None,
        metavar="N",
        help="seed of the launch dispersion for mission items "
        "(default: the mission's seed, else 0)",
    )


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "mission: a hopmission mission file with an expect: block, collected by "
        "hopmission.planner.io.pytest_plugin",
    )


def pytest_report_header(config):
    seed = config.getoption("hopmission_seed", None)
    if seed is not None:
        return f"hopmission: mission items fly with seed {seed}"
    return None


def pytest_collect_file(file_path, parent):
    if file_path.suffix.lower() not in (".yaml", ".yml"):
        return None
    if not _opted_in(file_path, parent.config):
        return None
    plan = _precheck(file_path)
    if plan is None:
        return None
    return MissionFile.from_parent(parent, path=file_path, plan=plan)


def _opted_in(path: Path, config) -> bool:
    """The file carries the marker, or the ``hopmission_missions`` ini option names it."""
    words = str(config.getini("hopmission_missions")).split()
    if "all" in words:
        return True
    globs = [w for w in words if w != "marked"]
    if globs:
        try:
            rel = path.relative_to(config.rootpath).as_posix()
        except ValueError:
            rel = path.as_posix()
        if any(fnmatch.fnmatch(rel, g) or fnmatch.fnmatch(path.name, g) for g in globs):
            return True
    return has_marker(path)


def has_marker(path) -> bool:
    """A line starting with ``hopmission:`` in the first :data:`MARKER_BYTES` bytes of ``path``.

    A byte search, no YAML parsing (False for an unreadable file).
    """
    try:
        with open(path, "rb") as f:
            head = f.read(MARKER_BYTES)
    except OSError:
        return False
    return _MARKER.search(head.removeprefix(b"\xef\xbb\xbf")) is not None


# --------------------------------------------------------------------------------------------
# Pre-check: is this YAML file a mission with expectations, and which items does it give?
# --------------------------------------------------------------------------------------------


def _precheck(path: Path):
    """``(mission name, [(item name, variant label or None, expect line)])`` or None.

    Never raises: anything that is not clearly a mission with an ``expect`` is None.
    """
    try:
        with open(path, "rb") as f:
            data = f.read(_MAX_BYTES + 1)
        text = data.decode("utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return None
    if len(data) > _MAX_BYTES:
        # Too big for a mission; collect only if it plainly claims to be one, so that the
        # item fails with the loader's size message instead of vanishing.
        keys = set(re.findall(r"^([a-z_]+)[ \t]*:", text, flags=re.MULTILINE))
        if keys.issuperset(_REQUIRED + ("expect",)):
            return path.stem, [(path.stem, None, 1)]
        return None
    import yaml

    try:
        # The C loader (libyaml) where PyYAML was built with it: ~10x the pure-Python one.
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)(text)
        try:
            root = loader.get_single_node()
            if not isinstance(root, yaml.MappingNode):
                return None
            doc = loader.construct_document(root)
        finally:
            loader.dispose()
    except Exception:  # noqa: BLE001 -- not parseable as YAML: not a mission
        return None
    if not isinstance(doc, dict) or not all(k in doc for k in _REQUIRED):
        return None
    try:
        return _plan_items(path, root, doc)
    except Exception:  # noqa: BLE001 -- odd shapes (unhashable keys, ...): not a mission
        return None


def _key_lines(node):
    """Plain-string keys of a mapping node → (1-based line of the key, value node)."""
    import yaml

    out = {}
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value not in out:
                out[k.value] = (k.start_mark.line + 1, v)
    return out


def _plan_items(path: Path, root, doc):
    import yaml

    name = doc["name"] if isinstance(doc["name"], str) and doc["name"] else path.stem
    lines = _key_lines(root)
    base_expect = doc.get("expect")
    base_line = lines["expect"][0] if "expect" in lines else 1
    variants = doc.get("variants")
    if variants is None:
        return (name, [(name, None, base_line)]) if base_expect is not None else None
    vnode_list = lines["variants"][1]
    vnodes = vnode_list.value if isinstance(vnode_list, yaml.SequenceNode) else []
    well_formed = (
        isinstance(variants, list)
        and len(vnodes) == len(variants)
        and all(isinstance(v, dict) and isinstance(v.get("label"), str) for v in variants)
        and len({v["label"] for v in variants}) == len(variants)
    )
    if not well_formed:
        # Let the loader say what is wrong: one item for the whole file.
        if base_expect is None and not any(
            isinstance(v, dict) and v.get("expect") is not None for v in variants or ()
        ):
            return None
        return name, [(name, None, base_line)]
    items = []
    for v, vnode in zip(variants, vnodes, strict=True):
        if "expect" in v:
            if v["expect"] is None:
                continue  # `expect: null` unsets the base thresholds: nothing to check
            line = _key_lines(vnode)["expect"][0]
        elif base_expect is not None:
            line = base_line
        else:
            continue
        items.append((v["label"], v["label"], line))
    return (name, items) if items else None


# --------------------------------------------------------------------------------------------
# Checking a run
# --------------------------------------------------------------------------------------------


def _format_limit(limit) -> str:
    """The threshold as written in the file: ``0.5``, ``50``, ``0.001``."""
    if isinstance(limit, float) and limit.is_integer() and abs(limit) < 1e15:
        return str(int(limit))
    return repr(limit) if isinstance(limit, float) else str(limit)


def _format_figure(value, limit) -> str:
    """3 significant digits, no exponent from 1000 up, widened until it reads > ``limit``."""
    if isinstance(value, int | bool) or not isinstance(value, float):
        return str(value)
    if not math.isfinite(value):
        return repr(value)
    for digits in range(3, 18):
        text = f"{value:.0f}" if abs(value) >= 10**digits else f"{value:.{digits}g}"
        if float(text) > limit:
            return text
    return repr(value)


def check_expectations(expect, hops, prefix=""):
    """Failure lines (``hop[2].final_error 0.84 > 0.5``) of ``hops`` against ``expect``.

    Parameters
    ----------
    expect : hopmission.planner.mission.Expect or None
        The thresholds of the run (m, degrees, m²/s³, count).
    hops : sequence of hopmission.planner.execute.run.HopRecord
        The hops of the run; those onto an intermediate site (routing, approach) are skipped,
        and the final error of a hop onto a waypoint is judged on the last correction toward
        it when corrections follow (``planner.max_corrections``); a correction is judged on
        its final error alone (the other limits are the waypoint hop's), as a campaign does.
    prefix : str
        Put before every line (e.g. a variant label).

    Returns
    -------
    lines : list of str
        Empty when every hop meets every threshold.
    figures : list of (str, float)
        ``("hop[i].<figure>", value)`` for every checked figure.
    """
    lines, figures = [], []
    if expect is None:
        return lines, figures
    hops = list(hops)
    # a hop a correction toward the same waypoint follows is not where the robot rests: the
    # waypoint's final error is the last correction's
    corrected = {id(h) for i, h in enumerate(hops) if any(
        getattr(x, "kind", None) == "correction" and x.waypoint == h.waypoint
        for x in hops[i + 1:])}
    for hop in hops:
        if getattr(hop, "intermediate", False):  # a via or routed site: not the mission's
            continue
        # the figures as the JSON summary reports them
        summary = hop.summary()
        index = summary["index"]
        summary["impact_angle_error_deg"] = (
            summary["impact_angle_deg"] - summary["impact_angle_cmd_deg"])
        for t in THRESHOLDS:
            limit = getattr(expect, t.key)
            if limit is None or (t.column == "final_error" and id(hop) in corrected) or (
                    getattr(hop, "kind", None) == "correction" and t.column != "final_error"):
                continue
            value = t.measure(summary)
            figures.append((f"{prefix}hop[{index}].{t.figure}", value))
            if not value <= limit:  # NaN fails too
                lines.append(
                    f"{prefix}hop[{index}].{t.figure} "
                    f"{_format_figure(value, limit)} > {_format_limit(limit)}"
                )
    return lines, figures


# --------------------------------------------------------------------------------------------
# One plan of each mission per process
# --------------------------------------------------------------------------------------------

_PLANNED: dict = {}


def _content_key(path, seed):
    import hashlib

    path = Path(path).resolve()
    return str(path), hashlib.sha256(path.read_bytes()).hexdigest(), seed


def planned_mission(path, seed=None, *, mission=None):
    """The mission file at ``path`` planned and flown, once per process for each content.

    Parameters
    ----------
    path : str or path-like
        The mission file.
    seed : int, optional
        The seed the runs are flown with (default: the mission's ``seed``, else 0, as
        ``hopmission plan``).
    mission : hopmission.planner.mission.Mission, optional
        The file already loaded (it is loaded from ``path`` otherwise).

    Returns
    -------
    hopmission.planner.execute.run.MissionResult
        Shared by every caller with the same file bytes and seed: treat it as read-only.
    """
    from ..execute.run import run_mission
    from ..mission import load_mission

    key = _content_key(path, seed)
    if key not in _PLANNED:
        m = load_mission(path) if mission is None else mission
        s = seed if seed is not None else (m.seed if m.seed is not None else 0)
        _PLANNED[key] = run_mission(m, seed=s)
    return _PLANNED[key]


@pytest.fixture(scope="session", name="planned_mission")
def _planned_mission_fixture():
    """``planned_mission(path, seed=None)``: a mission file planned and flown once per test
    process (:func:`planned_mission`)."""
    return planned_mission


# --------------------------------------------------------------------------------------------
# Collector and items
# --------------------------------------------------------------------------------------------


class MissionFile(pytest.File):
    """A mission file with an ``expect:`` block; loaded once, when its first item runs."""

    def __init__(self, *, plan, **kwargs):
        super().__init__(**kwargs)
        self.mission_name, self._items = plan
        self._loaded = None

    def collect(self):
        for item_name, label, line in self._items:
            yield MissionItem.from_parent(self, name=item_name, label=label, expect_line=line)

    def load(self):
        """The validated :class:`~hopmission.planner.mission.Mission` (raises MissionError)."""
        from ..errors import MissionError
        from ..mission import load_mission

        if self._loaded is None:
            try:
                self._loaded = load_mission(_display_path(self.path))
            except MissionError as exc:
                self._loaded = exc
        if isinstance(self._loaded, MissionError):
            raise MissionError(str(self._loaded))
        return self._loaded

    def teardown(self):
        self._loaded = None  # terrains can be large: let them go once the file is done


def _display_path(path: Path) -> str:
    """``path`` relative to the current folder when below it (error messages name it)."""
    try:
        rel = os.path.relpath(path)
    except ValueError:  # another drive
        return str(path)
    return str(path) if rel.startswith("..") else rel


class MissionItem(pytest.Item):
    """One run (the mission, or one variant) checked against its ``expect:`` thresholds."""

    def __init__(self, *, label, expect_line, **kwargs):
        super().__init__(**kwargs)
        self.label = label
        self.expect_line = expect_line
        self.add_marker("mission")

    def runtest(self):
        from ..errors import MissionError
        from ..execute.run import run_mission

        base = self.parent.load()
        chosen = self.config.getoption("hopmission_seed", None)  # None: the mission's own
        seed = chosen if chosen is not None else (base.seed if base.seed is not None else 0)
        key = _content_key(self.path, chosen)
        if self.label is None:
            # The mission, or (when the variants could not be read before loading) all of
            # its variants in one item.
            result = planned_mission(self.path, chosen, mission=base)
            lines = []
            for run in result.runs:
                prefix = "" if run.label is None else f"{run.label}: "
                bad, figures = check_expectations(run.mission.expect, run.hops, prefix)
                lines += bad
                self.user_properties.extend(figures)
        else:
            variant = next((v for v in base.variants if v.label == self.label), None)
            if variant is None:  # the file changed under us
                raise MissionError(f"{base.source_name}: no variant labelled {self.label!r}")
            if variant.mission.expect is None:
                pytest.skip(f"variant {self.label!r} has no expect: thresholds")
            # A variant's mission has no variants of its own: flying it alone with the base
            # seed is the variant's run of run_mission(base) (each run starts a fresh RNG),
            # so the whole mission's run is taken where it was planned already.
            whole = _PLANNED.get(key)
            if whole is not None:
                (run,) = [r for r in whole.runs if r.label == self.label]
            else:
                (run,) = run_mission(variant.mission, seed=seed).runs
            lines, figures = check_expectations(variant.mission.expect, run.hops)
            self.user_properties.extend(figures)
        if lines:
            raise ExpectationFailed("\n".join(lines))

    def repr_failure(self, excinfo, style=None):
        from ..errors import InfeasibleHop, MissionError

        if isinstance(excinfo.value, ExpectationFailed | MissionError | InfeasibleHop):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        what = self.parent.mission_name
        if self.label is not None:
            what += f" [{self.label}]"
        return self.path, self.expect_line - 1, f"{what} (expect: line {self.expect_line})"
