"""Fixtures shared across the suite: the project's wheel and throwaway virtual environments."""

from __future__ import annotations

import subprocess
import sys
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
    """The wheel built from this checkout (``pip wheel --no-deps``), once per session."""
    out = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", out, ROOT])
    (wheel,) = out.glob("hopmission-*.whl")
    return wheel


@pytest.fixture
def make_venv(tmp_path):
    """``make_venv(name)`` -> the python of a new, empty virtual environment under tmp_path."""

    def make(name="venv"):
        where = tmp_path / name
        venv.EnvBuilder(with_pip=True, clear=True).create(where)
        return where / "bin" / "python"

    return make


@pytest.fixture
def sh():
    """``sh(cmd, cwd=...)``: run a command (a list), fail the test with its output if it fails."""
    return _run
