"""The package as a user outside the repository gets it: a wheel with only ``hopmission/``,
the example missions inside it, ``hopmission examples`` and the cheap start-up."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from hopmission.bundled import CopyRefused, copy_examples, example_files, list_examples
from hopmission.planner.io.cli import main

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted(p.relative_to(ROOT / "missions").as_posix()
                  for p in (ROOT / "missions").rglob("*.yaml"))


@pytest.fixture
def wheel(hopmission_wheel):
    return hopmission_wheel


@pytest.mark.slow
def test_wheel_holds_only_the_hopmission_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"hopmission", f"{wheel.name.split('-py3')[0]}.dist-info"}
    for sub in ("guidance/flight.py", "planner/io/cli.py", "bundled.py", "examples/__init__.py",
                "examples/data/lunar-site.npy", "examples/data/lunar-restitution.npy"):
        assert f"hopmission/{sub}" in names
    # every module of the source folders, in subpackages too (pyproject's package list)
    for folder in ("guidance", "planner"):
        for f in sorted((ROOT / folder).rglob("*.py")):
            assert f"hopmission/{f.relative_to(ROOT).as_posix()}" in names, f
    assert sorted(n.removeprefix("hopmission/examples/") for n in names
                  if n.startswith("hopmission/examples/") and n.endswith(".yaml")) == MISSIONS
    meta = zipfile.ZipFile(wheel).read(f"{wheel.name.split('-py3')[0]}.dist-info/METADATA")
    assert b"License-Expression: MIT" in meta
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


@pytest.mark.slow
def test_installed_wheel_copies_and_flies_an_example(wheel, fresh_venv, tmp_path):
    """A fresh venv with only the wheel, run from a folder that has nothing of the
    repository."""
    py = fresh_venv(wheel)
    venv = py.parent.parent
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_path("
                                "'purelib'))"], capture_output=True, text=True,
                               check=True).stdout.strip())
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}

    def hm(*args):
        return subprocess.run([venv / "bin" / "hopmission", *args], cwd=work, env=env,
                              capture_output=True, text=True)

    r = hm("examples")
    assert r.returncode == 0, r.stderr
    assert "paper-case-1 " in r.stdout and "lunar-heightmap-traverse " in r.stdout
    r = hm("examples", "--copy", "D")
    assert r.returncode == 0, r.stderr
    assert (work / "D" / "data" / "lunar-site.npy").is_file()
    r = hm("plan", "D/paper-case-1.yaml", "--no-record", "--json")
    assert r.returncode == 0, r.stderr
    assert '"mission": "paper-case-1"' in r.stdout
    r = hm("validate", "D/lunar-heightmap-traverse.yaml")  # reads D/data/*.npy
    assert r.returncode == 0 and r.stdout.startswith("ok: lunar-heightmap-traverse"), r.stderr
    where = subprocess.run([py, "-c", "import hopmission; print(hopmission.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True).stdout
    assert where.startswith(str(site)), where  # the wheel's copy, not the repository's
    r = hm("examples", "--copy", "D")
    assert r.returncode == 2 and "exists" in r.stderr and "nothing written" in r.stderr


@pytest.mark.slow
def test_a_non_editable_install_works_from_the_clones_root(wheel, fresh_venv):
    """``pip install .`` then Python started in the clone's root: the root ``hopmission/``
    folder comes first on ``sys.path`` and must still find ``hopmission.guidance``,
    ``.planner`` and ``.examples`` (in the top-level folders); the README's test command
    collects the whole suite and runs from there."""
    py = fresh_venv(wheel)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}

    def run(*args):
        return subprocess.run([py, *args], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=600)

    r = run("-m", "hopmission", "--version")
    assert r.returncode == 0 and r.stdout.startswith("hopmission "), r.stderr
    r = run("-c", "import hopmission.planner.io.cli as c, hopmission.examples as e, hopmission;"
            "print(c.__file__); print(e.__file__); print(hopmission.list_examples()[0].name)")
    assert r.returncode == 0, r.stderr
    cli, examples, first = r.stdout.split()
    assert Path(cli) == ROOT / "planner" / "io" / "cli.py"  # the checkout's code, from its root
    assert Path(examples) == ROOT / "missions" / "__init__.py" and first
    r = run("-m", "pytest", "-q", "-p", "no:cacheprovider", "--collect-only")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "paper-case-1.yaml::gamma_f=-60" in r.stdout and "test_golden.py" in r.stdout
    r = run("-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_api.py",
            "missions/paper-case-1.yaml")
    assert r.returncode == 0 and " passed" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]


def test_list_examples_names_every_mission_with_its_description():
    found = list_examples()
    assert sorted(e.path for e in found) == MISSIONS
    case1 = next(e for e in found if e.name == "paper-case-1")
    assert case1.description.startswith("Section 5.1: flat ground")
    assert all(e.description for e in found)
    assert [e.name for e in found][-1] == "examples/route-around-ridge"  # sub-folders last


def test_copy_refuses_to_overwrite_and_writes_nothing(tmp_path):
    dest = tmp_path / "d"
    written = copy_examples(dest)
    assert sorted(p.relative_to(dest).as_posix() for p in written) == sorted(
        rel.as_posix() for rel, _ in example_files())
    assert (dest / "paper-case-1.yaml").read_bytes() == (
        ROOT / "missions" / "paper-case-1.yaml").read_bytes()
    (dest / "paper-case-1.yaml").write_text("mine")
    (dest / "data" / "lunar-site.npy").unlink()
    with pytest.raises(CopyRefused, match=r"exists and \d+ more; nothing written"):
        copy_examples(dest)
    assert (dest / "paper-case-1.yaml").read_text() == "mine"
    assert not (dest / "data" / "lunar-site.npy").exists()  # nothing written at all
    copy_examples(dest, overwrite=True)
    assert (dest / "paper-case-1.yaml").read_bytes() == (
        ROOT / "missions" / "paper-case-1.yaml").read_bytes()


def test_examples_command_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    for argv, needle in (
        (["examples", "--copy", str(tmp_path / "file")], "--copy: cannot write to"),
        (["examples", "--force"], "--force: only with --copy DIR"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("hopmission examples: error: "), err
        assert needle in err[0]


def _imported(args, tmp_path):
    """Top-level module names imported by ``python -X importtime -m hopmission ARGS``."""
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "hopmission", *args],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    names = set()
    for line in p.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            names.add(line.rsplit("|", 1)[1].strip())
    assert "hopmission.planner.io.cli" in names  # the parse worked
    return names


@pytest.mark.parametrize("args", [
    ["validate", str(ROOT / "missions" / "paper-case-1.yaml")],
    ["--help"],
    ["plan", "--help"],
    ["examples"],
])
def test_light_commands_import_neither_scipy_integrate_nor_rerun(args, tmp_path):
    names = _imported(args, tmp_path)
    for heavy in ("rerun", "scipy.integrate", "scipy.optimize", "networkx", "pyarrow"):
        assert heavy not in names, heavy


def test_a_plan_that_starts_no_pool_imports_no_process_machinery(tmp_path):
    """multiprocessing and concurrent.futures (some 40 modules) load only with a pool: a plan
    with no via site to farm out and ``validate`` never start one."""
    for args in (["plan", str(ROOT / "missions" / "paper-case-1.yaml"), "--no-record", "--json",
                  "--workers", "2"],
                 ["validate", str(ROOT / "missions" / "jacksboro-dem-traverse.yaml")]):
        names = _imported(args, tmp_path)
        for heavy in ("multiprocessing", "concurrent.futures", "zipfile"):
            assert heavy not in names, (args[0], heavy)


def test_plan_imports_rerun_only_when_it_records(tmp_path):
    mission = str(ROOT / "missions" / "paper-case-1.yaml")
    assert "rerun" not in _imported(["plan", mission, "--no-record", "--json"], tmp_path)
    assert "rerun" in _imported(["plan", mission, "-q"], tmp_path)
    names = _imported(["inspect", "paper-case-1.rrd"], tmp_path)  # reads what plan wrote
    assert "rerun" in names
    for heavy in ("scipy.integrate", "scipy.optimize", "networkx"):
        assert heavy not in names, heavy
