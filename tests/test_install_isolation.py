"""hopmission installs beside other distributions that own the names ``guidance``/``planner``.

Both are names of other published packages. A local dummy distribution providing top-level
``guidance`` and ``planner`` packages is installed into a throwaway environment *after*
hopmission (the order that used to overwrite hopmission's files); both sides must import their
own code, ``hopmission plan`` must still fly a mission, and removing the dummy must leave
hopmission whole.
"""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

DUMMY_PYPROJECT = """\
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "dummy-guidance-planner"
version = "1.0"

[tool.setuptools]
packages = ["guidance", "planner"]
"""


def _dummy(tmp_path):
    src = tmp_path / "dummy"
    for pkg in ("guidance", "planner"):
        (src / pkg).mkdir(parents=True)
        (src / pkg / "__init__.py").write_text(f"OWNER = 'dummy-{pkg}'\n")
    (src / "pyproject.toml").write_text(DUMMY_PYPROJECT)
    return src


@pytest.mark.slow
def test_other_guidance_and_planner_packages_coexist(tmp_path, hopmission_wheel, fresh_venv,
                                                     sh):
    run = sh
    # hopmission first, then the other distribution: the order that used to overwrite files
    py = fresh_venv(hopmission_wheel)
    dummy = tmp_path / "dummy-wheel"
    run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
         "-w", dummy, _dummy(tmp_path)])
    (dummy_wheel,) = dummy.glob("*.whl")
    run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps",
         "--no-index", dummy_wheel])
    check = textwrap.dedent("""
        import guidance, planner, hopmission, hopmission.guidance, hopmission.planner.execute.run
        from hopmission.guidance import InfeasibleHop
        print(guidance.OWNER, planner.OWNER, hopmission.guidance.__name__,
              hopmission.planner.execute.run.__name__)
    """)
    out = run([py, "-c", check], cwd=tmp_path).stdout.split()
    assert out == ["dummy-guidance", "dummy-planner", "hopmission.guidance",
                   "hopmission.planner.execute.run"]
    cli = py.parent / "hopmission"
    mission = ROOT / "missions" / "paper-case-1.yaml"
    summary = json.loads(run([cli, "plan", mission, "--json", "--no-record"],
                             cwd=tmp_path).stdout)
    assert summary["mission"] == "paper-case-1" and len(summary["hops"]) == 3
    assert max(h["miss"] for h in summary["hops"]) < 1e-3
    # removing the other distribution deletes none of hopmission's files
    run([sys.executable, "-m", "pip", "--python", py, "uninstall", "-y", "-q",
         "dummy-guidance-planner"])
    again = run([cli, "plan", mission, "--json", "--no-record"], cwd=tmp_path).stdout
    assert json.loads(again)["hops"] == summary["hops"]
    gone = run([py, "-c", "import importlib.util as u; print(u.find_spec('guidance'))"],
               cwd=tmp_path).stdout.strip()
    assert gone == "None"


def test_wheel_holds_every_module_of_the_source_tree(hopmission_wheel):
    """Every tracked module of hopmission/, guidance/ and planner/ is in the wheel, under
    hopmission/ (a subpackage missing from pyproject's package list would be left out)."""
    import subprocess
    import zipfile

    files = subprocess.run(["git", "ls-files", "hopmission", "guidance", "planner"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    want = set()
    for f in files:
        if f.endswith(".py"):
            top, _, rest = f.partition("/")
            want.add(f if top == "hopmission" else f"hopmission/{top}/{rest}")
    names = set(zipfile.ZipFile(hopmission_wheel).namelist())
    assert want and want <= names, sorted(want - names)
