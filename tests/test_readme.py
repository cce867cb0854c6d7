"""The README's Python example runs as written, in a folder of its own; its quick start is
the two commands CI runs; its install section leads with commands that work from a clone."""

import hashlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def section(title):
    text = README.read_text(encoding="utf-8")
    body = text[text.index(f"\n## {title}\n"):]
    return body[:body.index("\n## ", 1)]


def commands(block):
    """The command lines of a ```bash block, without their comments."""
    return [ln.split("  #")[0].strip() for ln in block.splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]


def python_example():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("\n## Python API\n"):]
    section = section[:section.index("\n## ", 1)]
    (block,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    return block


@pytest.mark.slow
def test_python_api_example_runs(tmp_path, monkeypatch, capsys, campaigns_from_plan):
    """The example as written. Its campaign starts from the session's plan of the shipped Mars
    traverse (``campaigns_from_plan``: the same plan -- the copy's bytes are the shipped
    file's, and the mission has no corrections, launch dispersion or navigation that would
    make a campaign's nominal plan differ from it); any other mission is planned as the
    campaign would."""
    shipped = ROOT / "missions" / "mars-points-traverse.yaml"
    sha = hashlib.sha256(shipped.read_bytes()).hexdigest()
    campaigns_from_plan(shipped, lambda m: (
        m.source_sha256 == sha and m.planner.max_corrections == 0 and m.navigation is None
        and m.robot.launch_dispersion is None and (m.seed or 0) == 0))
    monkeypatch.chdir(tmp_path)  # it copies the examples here and writes its recording here
    code = python_example()
    exec(compile(code, "README.md:Python API", "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out.splitlines()
    assert (tmp_path / "paper-case-1.rrd").is_file()
    assert (tmp_path / "my-missions" / "data" / "lunar-site.npy").is_file()
    # the three variants of case 1, then the campaign line
    assert [ln.split(":")[0] for ln in out[:3]] == ["gamma_f=-90", "gamma_f=-60", "gamma_f=-30"]
    drift = float(re.search(r"drift ([\d.]+) m", out[1]).group(1))
    assert abs(drift - 17.727) < 1e-3  # the 60° landing drifts as far as the 30° one
    assert re.fullmatch(r"success \d+%; worst run \d+: hop \d+ \d+\.\d\d m off; replay: "
                        r"hopmission plan \.\.\. --seed \d+", out[3]), out[3]


def test_quick_start_is_two_commands_ci_runs():
    cmds = subprocess.run(
        ["awk", r"/^## Quick start/{q=1} q&&/^```bash/{b=1;next} b&&/^```/{exit} b&&NF",
         str(README)], capture_output=True, text=True, check=True).stdout.splitlines()
    assert len(cmds) == 2
    assert "pip install -q -e '.[dev]'" in cmds[0] and "hopmission plan missions/" in cmds[0]
    assert cmds[1] == ".venv/bin/python -m pytest -q -n auto --dist loadgroup"


def test_install_leads_with_what_works_from_a_clone():
    """The package is on no index a user has: the first install command is the clone's own
    (``pip install .``), a wheel is built and installed from a file, and the index command is
    named only as what will work once the package is published."""
    blocks = re.findall(r"```bash\n(.*?)```", section("Install"), flags=re.S)
    first, wheel = (commands(b) for b in blocks[:2])
    assert first[0] == "pip install ."
    assert [c for c in first[1:] if c.startswith("hopmission ")] == first[1:]
    assert wheel[0].startswith("pip wheel . ") and "-w dist" in wheel[0]
    assert wheel[1] == "pip install dist/hopmission-*.whl"
    for b in blocks:
        assert "pip install hopmission" not in b  # not a command to run yet
    (line,) = [ln for ln in section("Install").splitlines() if "pip install hopmission" in ln]
    assert line.startswith("Once hopmission is published")


@pytest.mark.slow
def test_install_wheel_commands_build_the_file_the_install_names(tmp_path, fresh_venv,
                                                                 copy_checkout):
    """The README's wheel command, run in a copy of the clone, writes one file that its
    install command's pattern names, and that file installs a working ``hopmission``."""
    blocks = re.findall(r"```bash\n(.*?)```", section("Install"), flags=re.S)
    build, install = commands(blocks[1])
    src = tmp_path / "clone"
    copy_checkout(src)
    argv = shlex.split(build)
    assert argv[:2] == ["pip", "wheel"] and "--no-deps" in argv  # nothing fetched here
    subprocess.run([sys.executable, "-m", "pip", *argv[1:], "-q"], cwd=src, check=True,
                   capture_output=True)
    pattern = shlex.split(install)[-1]
    (wheel,) = src.glob(pattern)
    py = fresh_venv(wheel)
    out = subprocess.run([py.parent / "hopmission", "--version"], cwd=tmp_path,
                         capture_output=True, text=True, check=True).stdout
    import hopmission

    assert hopmission.__version__ in out


def test_readme_speaks_of_the_project_alone():
    """The README names no planning documents, tracker items or working notes, nor a stale
    placeholder or a retired mission key: the words below are what this check looks for."""
    text = README.read_text(encoding="utf-8")
    for word in ("CONTRACTS", "issue", "afternoon", "helper", "session", "<mission>",
                 "launch_dispersion"):
        assert word not in text, word
    assert "routing: off                  # auto | off" not in text  # the default is auto
