"""docs/render.py writes into the committed docs/img only when told (``--update-docs``): by
default a render goes to a new scratch folder. Checked without a display: the viewer, the
virtual display and the flights are stood in for."""

import importlib.util
import subprocess
import sys
import tempfile
from contextlib import nullcontext
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "render.py"


@pytest.fixture
def render():
    spec = importlib.util.spec_from_file_location("render_script", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_default_image_folder_is_a_new_scratch_folder(render):
    a = render.image_folder(render.parser().parse_args([]))
    b = render.image_folder(render.parser().parse_args(["lunar"]))
    try:
        for d in (a, b):
            assert d.is_dir() and not any(d.iterdir())
            assert d.resolve().is_relative_to(Path(tempfile.gettempdir()).resolve())
            assert not d.resolve().is_relative_to(ROOT)
        assert a != b
    finally:
        a.rmdir()
        b.rmdir()


def test_only_update_docs_names_docs_img(render, tmp_path):
    assert render.image_folder(render.parser().parse_args(["--update-docs"])) == \
        ROOT / "docs" / "img"
    assert render.image_folder(render.parser().parse_args(["--out", str(tmp_path)])) == tmp_path


def test_out_and_update_docs_together_are_refused(render, capsys):
    with pytest.raises(SystemExit) as exc:
        render.parser().parse_args(["--out", "x", "--update-docs"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_help_says_where_the_images_go():
    out = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True,
                         text=True, check=True).stdout
    text = " ".join(out.split())
    assert "--update-docs write into docs/img, replacing the committed images" in text
    assert "a new scratch folder" in text


def test_a_default_render_leaves_docs_img_alone(render, monkeypatch, capsys):
    img = ROOT / "docs" / "img"
    before = {p.name: (p.stat().st_mtime_ns, p.stat().st_size) for p in img.iterdir()}
    written = []

    def fake_run(cmd, **kw):
        Path(cmd[cmd.index("-o") + 1]).write_bytes(b"rrd")
        return subprocess.CompletedProcess(cmd, 0, "", "")

    def fake_screenshot(rrd, png, display, rerun):
        assert not png.resolve().is_relative_to(ROOT), f"would write {png}"  # write nothing there
        png.write_bytes(b"png")
        written.append(png)

    monkeypatch.setattr(render, "Xvfb", lambda: nullcontext(type("X", (), {"n": 99})))
    monkeypatch.setattr(render.subprocess, "run", fake_run)
    monkeypatch.setattr(render, "screenshot", fake_screenshot)
    monkeypatch.setattr(render, "shrink", lambda png: None)
    monkeypatch.setattr(render.shutil, "which", lambda name: "/usr/bin/rerun")
    monkeypatch.setattr(render.signal, "signal", lambda *a: None)
    assert render.main(["paper-case-1"]) == 0
    (png,) = written
    folder = Path(capsys.readouterr().out.splitlines()[0].removeprefix("images: "))
    assert png == folder / "recording-paper-case-1.png" and png.is_file()
    assert not png.resolve().is_relative_to(ROOT)
    after = {p.name: (p.stat().st_mtime_ns, p.stat().st_size) for p in img.iterdir()}
    assert after == before
    png.unlink()
    folder.rmdir()
