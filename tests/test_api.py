"""The public face: ``hopmission.__version__``, the lazy API names, ``--version``."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

import hopmission

CLI = Path(sys.executable).with_name("hopmission")


def test_version_matches_the_installed_distribution():
    assert hopmission.__version__ == version("hopmission")
    assert hopmission.__version__.count(".") == 2


@pytest.mark.parametrize("cmd", [[str(CLI)], [sys.executable, "-m", "hopmission"]],
                         ids=["script", "python -m"])
def test_version_flag(cmd):
    p = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=60)
    assert (p.returncode, p.stdout.strip(), p.stderr) == (
        0, f"hopmission {hopmission.__version__}", "")


def test_python_m_runs_the_command_line():
    p = subprocess.run([sys.executable, "-m", "hopmission", "validate", "no-such-file.yaml"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.startswith("hopmission validate: error: no-such-file.yaml")


def test_api_names_resolve_to_the_layer_functions():
    from hopmission.planner import mission
    from hopmission.planner.execute import campaign, run
    from hopmission.planner.io import inspect, record

    assert hopmission.load_mission is mission.load_mission
    assert hopmission.run_mission is run.run_mission
    assert hopmission.write_recording is record.write_recording
    assert hopmission.read_summary is inspect.read_summary
    assert hopmission.run_campaign is campaign.run_campaign
    assert set(hopmission.__all__) <= set(dir(hopmission))


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="has no attribute 'fly_everything'"):
        hopmission.fly_everything  # noqa: B018


def test_import_is_cheap():
    code = "import sys, hopmission; print(sorted(m for m in sys.modules if m.split('.')[0] in " \
           "('numpy', 'scipy', 'rerun', 'yaml')))"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[]"
