"""Fixtures shared across the suite: the project's wheel, throwaway virtual environments, and
the shipped missions planned and flown once."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import profiles  # noqa: F401 -- registers the suite's Hypothesis profiles (tests/profiles.py)
import pytest

from hopmission.planner.io.cli import BLAS_THREADS  # imports no numpy

# Progress lines on stderr come after a wall-clock threshold, which a loaded machine reaches in
# tests that count stderr's lines; they are off for the suite (and its subprocesses) except
# in the tests of the progress lines, which set the threshold themselves.
os.environ.setdefault("HOPMISSION_PROGRESS_AFTER", "1e9")

# numpy's BLAS on one thread unless the environment says otherwise, as the command line runs
# it (hopmission.planner.io.cli.single_threaded_blas, which leaves it alone once numpy is
# imported): the suite runs a process per core (pytest-xdist), and tests start more, where BLAS
# threads spin waiting for each other -- a test of a few BLAS-bound seconds took up to 20 times
# as long beside its neighbours. Set before numpy is imported here, in the xdist workers and in
# the subprocesses (which inherit it).
for _k in BLAS_THREADS:
    os.environ.setdefault(_k, "1")

ROOT = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    parser.addoption("--fuzz-report", metavar="DIR", default=None,
                     help="tests/test_fuzz.py writes its counts and failing cases to DIR")


#: The shipped missions that take seconds to plan (pinpoint searches over a DEM and a survey).
#: A test on one of them -- a parametrisation naming it, or its mission item -- is ``slow``,
#: and so is a test of the ``recorded`` fixture (every example, recorded).
EXPENSIVE = {"jacksboro-dem-traverse", "mars-points-traverse"}


def _names_expensive(item) -> bool:
    if item.get_closest_marker("mission") is not None:
        return Path(str(item.path)).stem in EXPENSIVE
    if "recorded" in getattr(item, "fixturenames", ()):
        return True
    params = getattr(getattr(item, "callspec", None), "params", {})
    return any(isinstance(v, str | Path) and Path(str(v)).stem.removesuffix(".yaml") in EXPENSIVE
               for v in params.values())


def pytest_collection_modifyitems(config, items):
    """Marks, and the workers of pytest-xdist.

    * ``slow`` on the tests of the :data:`EXPENSIVE` missions (the fast tier, ``-m "not
      slow"``, leaves them out with the other ``slow`` tests);
    * under pytest-xdist (``-n auto --dist loadgroup``, the README's command) the tests that
      read the shipped missions' plans -- the ``planned`` fixture, and the mission items of
      ``missions/`` -- run on one worker, which plans each example once; the rest are spread.
    """
    for item in items:
        if _names_expensive(item):
            item.add_marker(pytest.mark.slow)
        if "planned" in getattr(item, "fixturenames", ()) or item.get_closest_marker("mission"):
            item.add_marker(pytest.mark.xdist_group("planned"))


def _run(cmd, **kw):
    """Run a command, fail the test with its output when it fails."""
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, **kw)
    if p.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")
    return p


def _copy_checkout(dst):
    """Copy the repository's files (tracked and untracked, not ignored) into ``dst``."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dst / f)


@pytest.fixture
def copy_checkout():
    """``copy_checkout(dst)``: the repository's files copied into the folder ``dst``."""
    return _copy_checkout


@pytest.fixture(scope="session")
def hopmission_wheel(tmp_path_factory):
    """The wheel built (``pip wheel --no-deps``) from a copy of the repository's files, once
    per session: a build/ folder left in the checkout would lend it stale modules."""
    src = tmp_path_factory.mktemp("src")
    _copy_checkout(src)
    out = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", out, src])
    (wheel,) = out.glob("hopmission-*.whl")
    return wheel


@pytest.fixture
def fresh_venv(tmp_path):
    """``fresh_venv(*distributions)`` -> the python of a new virtual environment holding only
    those distributions (installed with ``--no-deps``); their dependencies come from this
    environment's site-packages through a path file, whose own .pth files (among them the
    editable install of this repository) are not processed."""

    def make(*dists, name="venv"):
        where = tmp_path / name
        venv.EnvBuilder(with_pip=False, clear=True).create(where)
        py = where / "bin" / "python"
        site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
                    .stdout.strip())
        (site / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
        for d in dists:
            _run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps",
                  "--no-index", d])
        return py

    return make


@pytest.fixture
def sh():
    """``sh(cmd, cwd=...)``: run a command (a list), fail the test with its output if it fails."""
    return _run


@pytest.fixture(scope="session")
def planned(planned_mission):
    """``planned(path)``: the mission file at ``path`` planned and flown
    (:func:`hopmission.run_mission`), once per test process -- several tests read the same
    example's result, a pinpoint example takes 10-17 s to plan, and the mission items of
    ``missions/`` take theirs from the same plan (the plugin's ``planned_mission``)."""
    return lambda path: planned_mission(path)


@pytest.fixture
def campaigns_from_plan(planned, monkeypatch):
    """``campaigns_from_plan(path, same)``: for this test, a campaign of a mission that
    ``same(mission)`` accepts starts from the session's plan of ``path`` (:func:`planned`: the
    same nominal plan the campaign would make), any other mission's is planned as usual."""
    import hopmission.planner.execute.campaign as campaign

    own = campaign._nominal

    def use(path, same):
        monkeypatch.setattr(campaign, "_nominal",
                            lambda m: planned(path) if same(m) else own(m))

    return use
