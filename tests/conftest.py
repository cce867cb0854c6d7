"""Fixtures shared across the suite: the project's wheel, throwaway virtual environments, and
the shipped missions planned and flown once."""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, **kw):
    """Run a command, fail the test with its output when it fails."""
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, **kw)
    if p.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")
    return p


@pytest.fixture(scope="session")
def hopmission_wheel(tmp_path_factory):
    """The wheel built (``pip wheel --no-deps``) from a copy of the repository's files, once
    per session: a build/ folder left in the checkout would lend it stale modules."""
    src = tmp_path_factory.mktemp("src")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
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
