"""The README's Python example runs as written, in a folder of its own; its quick start is
the two commands CI runs."""

import re
import subprocess
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_example():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("\n## Python API\n"):]
    section = section[:section.index("\n## ", 1)]
    (block,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    return block


@pytest.mark.slow
def test_python_api_example_runs(tmp_path, monkeypatch, capsys):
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


def test_readme_speaks_of_the_project_alone():
    """The README names no planning documents, tracker items or working notes, nor a stale
    placeholder or a retired mission key: the words below are what this check looks for."""
    text = README.read_text(encoding="utf-8")
    for word in ("CONTRACTS", "issue", "afternoon", "helper", "session", "<mission>",
                 "launch_dispersion"):
        assert word not in text, word
    assert "routing: off                  # auto | off" not in text  # the default is auto
