"""docs/walkthrough.md runs as written: in an empty folder, in order, its ```yaml blocks that
open with ``# NAME`` are saved as NAME, its ```python blocks run in one namespace, its ```bash
blocks run line by line with this environment's ``hopmission``, and a ```text block right after
a python or bash block is what that block prints (numbers to the last digit shown, give or
take one unit of it: another CPU may round a last digit the other way)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WALKTHROUGH = ROOT / "docs" / "walkthrough.md"
NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def blocks():
    """``[(language, code)]`` of the fenced blocks, in order."""
    text = WALKTHROUGH.read_text(encoding="utf-8")
    return re.findall(r"^```(\w+)\n(.*?)^```$", text, flags=re.S | re.M)


def same_output(got: str, want: str) -> bool:
    """Equal line for line, whitespace runs counted as one, each number within one unit of its
    last digit shown."""
    g, w = got.strip().splitlines(), want.strip().splitlines()
    if len(g) != len(w):
        return False
    for a, b in zip(g, w, strict=True):
        a, b = " ".join(a.split()), " ".join(b.split())
        if NUMBER.sub("#", a) != NUMBER.sub("#", b):
            return False
        for x, y in zip(NUMBER.findall(a), NUMBER.findall(b), strict=True):
            unit = 10.0 ** -(len(y.split(".")[1]) if "." in y else 0)
            if abs(float(x) - float(y)) > unit * 1.0001:
                return False
    return True


@pytest.mark.parametrize("got,want,ok", [
    ("a  1.234 b", "a 1.234 b", True), ("a 1.235", "a 1.234", True), ("a 1.236", "a 1.234", False),
    ("a 1.234 c", "a 1.234 b", False), ("x\ny", "x", False), ("-72.00", "-72.00", True),
])
def test_same_output_compares_to_the_digits_shown(got, want, ok):
    assert same_output(got, want) is ok


def test_the_walkthrough_has_every_kind_of_step():
    langs = [lang for lang, _ in blocks()]
    assert {"python", "bash", "yaml", "text"} <= set(langs)
    assert [c for lang, c in blocks() if lang == "yaml"][0].startswith("# mound-traverse.yaml\n")
    cmds = [ln for lang, c in blocks() if lang == "bash" for ln in c.splitlines()]
    assert any(c.startswith("hopmission validate ") for c in cmds)
    assert any(c.startswith("hopmission plan ") for c in cmds)


def test_the_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("PYTHONPATH", None)
    namespace = {"__name__": "__walkthrough__"}
    seq = blocks()
    ran = {"python": 0, "bash": 0, "text": 0}
    for k, (lang, code) in enumerate(seq):
        out = None
        if lang == "yaml":
            first = code.splitlines()[0]
            if re.fullmatch(r"# [\w.-]+\.yaml", first):
                (tmp_path / first[2:]).write_text(code, encoding="utf-8")
        elif lang == "python":
            exec(compile(code, f"docs/walkthrough.md block {k}", "exec"), namespace)
            out = capsys.readouterr().out
        elif lang == "bash":
            out = ""
            for line in code.splitlines():
                if not line.strip() or line.lstrip().startswith("#"):
                    continue
                r = subprocess.run(["bash", "-euo", "pipefail", "-c", line], cwd=tmp_path,
                                   env=env, capture_output=True, text=True, timeout=300)
                assert r.returncode == 0, f"{line}\n{r.stdout}\n{r.stderr}"
                out += r.stdout
        else:
            continue
        if lang in ran:
            ran[lang] += 1
        if out is not None and k + 1 < len(seq) and seq[k + 1][0] == "text":
            want = seq[k + 1][1]
            assert same_output(out, want), (f"block {k} ({lang}) printed:\n{out}\n"
                                            f"the page says:\n{want}")
            ran["text"] += 1
    assert ran["python"] >= 3 and ran["bash"] >= 3 and ran["text"] >= 4, ran
    for name in ("site.csv", "site.npy", "mound-traverse.yaml", "mound-traverse.rrd"):
        assert (tmp_path / name).is_file(), name


def test_the_quoted_validation_error_is_what_validate_says(tmp_path):
    """The page quotes the line ``validate`` prints for ``cell_size: 0``: it is that line."""
    text = WALKTHROUGH.read_text(encoding="utf-8")
    m = re.search(r"with `cell_size: 0` it says\s+`([^`]+)`", text)
    assert m, "the quoted error is gone"
    (yaml_block,) = [c for lang, c in blocks() if lang == "yaml" and c.startswith("# mound")]
    name = yaml_block.splitlines()[0][2:]
    broken = re.sub(r"cell_size: 2\.0", "cell_size: 0", yaml_block)
    assert broken != yaml_block
    (tmp_path / name).write_text(broken, encoding="utf-8")
    import numpy as np

    np.savetxt(tmp_path / "site.csv", np.zeros((3, 3)), delimiter=",")
    r = subprocess.run([sys.executable, "-m", "hopmission", "validate", name], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == f"hopmission validate: error: {m.group(1)}\n"
