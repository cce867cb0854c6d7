"""Write the example recordings and render each in the real Rerun viewer (the images of docs/img).

    python docs/render.py                     # every example mission, the lunar traverse with
                                              # heights ×4, a Monte Carlo campaign, into a new
                                              # scratch folder (printed); docs/img is untouched
    python docs/render.py --update-docs       # the same, replacing the committed docs/img/*.png
    python docs/render.py --out DIR           # into DIR
    python docs/render.py lunar paper-case-4  # only the recordings whose name contains a word
    python docs/render.py --keep DIR          # also keep the .rrd files in DIR

Only ``--update-docs`` writes into ``docs/img``: a trial render never overwrites the committed
images.

Each recording is written with the ``hopmission`` command line of the running Python, then
opened in the viewer (``rerun`` next to that Python) in a real window on a virtual X display
(``Xvfb``, started and stopped here) with ``--screenshot-to``; the viewer's headless mode fails
to load most recordings of this size. The viewer needs software Vulkan (Debian:
``apt-get install -y xvfb mesa-vulkan-drivers libvulkan1``). A render whose viewer log says
"Failed to load" (or that writes no image) is an error: the script exits 1 naming it.
Images over :data:`MAX_BYTES` are re-encoded with a 256-colour palette (Pillow).

Not run in CI: it takes ~15 s per image and a display server.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
WINDOW = (1600, 1000)
MAX_BYTES = 400_000
"""A PNG larger than this is re-encoded with an adaptive 256-colour palette."""
SCREENSHOT_TIMEOUT = 120.0
"""Seconds a viewer is given to load a recording and write its screenshot."""


def jobs():
    """``(name, hopmission command-line arguments after the output is known)`` per image;
    the image is ``recording-<name>.png`` in the image folder (:func:`image_folder`)."""
    missions = sorted((ROOT / "missions").glob("*.yaml")) + sorted(
        (ROOT / "missions" / "examples").glob("*.yaml")
    )
    short = {"lunar-heightmap-traverse": "lunar"}
    out = [(short.get(p.stem, p.stem), lambda o, p=p: ["plan", str(p), "-q", "-o", o])
           for p in missions]
    lunar = ROOT / "missions" / "lunar-heightmap-traverse.yaml"
    out.append(
        (
            "lunar-x4",
            lambda o: ["plan", str(lunar), "-q", "--vertical-exaggeration", "4", "-o", o],
        )
    )
    mars = ROOT / "missions" / "mars-points-traverse.yaml"
    out.append(
        (
            "montecarlo",
            lambda o: ["montecarlo", str(mars), "--runs", "200", "--seed", "1", "-q", "-o", o],
        )
    )
    return out


def _free_display():
    for n in range(87, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number in :87..:199")


class Xvfb:
    """A virtual X display for the lifetime of a ``with`` block. The screen is much larger
    than the window, so the pointer (at the screen's centre) is off the window and no hover
    tooltip covers the views."""

    def __init__(self, size=(4 * WINDOW[0] + 200, 4 * WINDOW[1] + 200)):
        self.size = size

    def __enter__(self):
        exe = shutil.which("Xvfb")
        if exe is None:
            raise SystemExit(
                "Xvfb not found: apt-get install -y xvfb mesa-vulkan-drivers libvulkan1")
        self.n = _free_display()
        w, h = self.size
        self.proc = subprocess.Popen(
            [exe, f":{self.n}", "-screen", "0", f"{w}x{h}x24", "-nolisten", "tcp"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        sock = Path(f"/tmp/.X11-unix/X{self.n}")
        deadline = time.monotonic() + 10.0
        while not sock.exists():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"Xvfb :{self.n} did not start")
            time.sleep(0.05)
        return self

    def __exit__(self, *exc):
        self.proc.terminate()
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _stop_group(proc):
    """Stop the viewer and its child (the venv's ``rerun`` is a wrapper that starts the real
    binary): the viewer runs in its own process group, so signal that group."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(5.0)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def screenshot(rrd, png, display, rerun):
    """Open ``rrd`` in the viewer on ``display`` and write its screenshot to ``png``.

    Returns the viewer's log; raises ``RuntimeError`` when it failed to load the file or wrote
    no image.
    """
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory() as runtime:
        os.chmod(runtime, 0o700)
        # RUST_LOG=error: the viewer shows its warnings (running in a container, software
        # rendering) as notifications over the views
        env = dict(os.environ, DISPLAY=f":{display}", XDG_RUNTIME_DIR=runtime, LANG="C.UTF-8",
                   RUST_LOG="error")
        log_path = Path(runtime) / "viewer.log"
        with open(log_path, "w") as log:
            proc = subprocess.Popen(
                [rerun, "--window-size", f"{WINDOW[0]}x{WINDOW[1]}", "--hide-welcome-screen",
                 "--bind", "127.0.0.1", "--port", "auto", "--screenshot-to", str(png), str(rrd)],
                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                start_new_session=True,
            )
            try:
                proc.wait(SCREENSHOT_TIMEOUT)
            except subprocess.TimeoutExpired:
                pass
            finally:
                _stop_group(proc)
        text = log_path.read_text(errors="replace")
    if "Failed to load" in text:
        raise RuntimeError(f"{rrd.name}: the viewer failed to load it:\n{text}")
    if not png.is_file() or png.stat().st_size == 0:
        raise RuntimeError(f"{rrd.name}: the viewer wrote no screenshot:\n{text}")
    return text


def shrink(png, limit=MAX_BYTES):
    """Scale ``png`` down to the window's size (the viewer writes it at twice that), and
    re-encode it with a 256-colour palette when it is still larger than ``limit`` bytes."""
    from PIL import Image

    with Image.open(png) as im:
        im = im.convert("RGB")
        if im.size[0] > WINDOW[0]:
            im = im.resize(WINDOW, Image.Resampling.LANCZOS)
        im.save(png, optimize=True)
        if png.stat().st_size > limit:
            # octree keeps the few saturated plot colours; dithering would dash thin lines
            im.quantize(colors=256, method=Image.Quantize.FASTOCTREE,
                        dither=Image.Dither.NONE).save(png, optimize=True)


def _exit_on_sigterm(signum, frame):
    raise SystemExit(128 + signum)  # unwinds the with-blocks: the viewer and Xvfb are stopped


def parser():
    """The command line: which images, and where they go (a scratch folder unless told)."""
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Without --out or --update-docs the images go to a new scratch folder (its path "
               "is printed), so a trial render never overwrites the committed docs/img.")
    ap.add_argument("only", nargs="*", help="render only the names containing one of these")
    ap.add_argument("--keep", metavar="DIR", help="keep the recordings in DIR")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR",
                       help="image folder (default: a new scratch folder, printed)")
    where.add_argument("--update-docs", action="store_true",
                       help=f"write into {IMG.relative_to(ROOT)}, replacing the committed images")
    return ap


def image_folder(args) -> Path:
    """Where the images go: ``docs/img`` only with ``--update-docs``, ``--out DIR`` if given,
    else a new folder under the system's temporary directory."""
    if args.update_docs:
        return IMG
    if args.out is not None:
        return Path(args.out)
    return Path(tempfile.mkdtemp(prefix="hopmission-render-"))


def main(argv=None):
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    args = parser().parse_args(argv)
    rerun = Path(sys.executable).parent / "rerun"
    rerun = str(rerun) if rerun.is_file() else shutil.which("rerun")
    if rerun is None:
        raise SystemExit("no rerun executable (pip install rerun-sdk)")
    todo = [(n, a) for n, a in jobs() if not args.only or any(w in n for w in args.only)]
    out_dir = image_folder(args)
    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"images: {out_dir}", flush=True)
    failed = []
    with tempfile.TemporaryDirectory() as tmp, Xvfb() as x:
        keep = Path(args.keep) if args.keep else Path(tmp)
        keep.mkdir(parents=True, exist_ok=True)
        for name, argf in todo:
            rrd = keep / f"{name}.rrd"
            png = out_dir / f"recording-{name}.png"
            t0 = time.monotonic()
            cmd = [sys.executable, "-m", "hopmission", *argf(str(rrd))]
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            if proc.returncode != 0:
                failed.append(name)
                print(f"{name}: {' '.join(cmd)} exited {proc.returncode}\n{proc.stderr}",
                      file=sys.stderr)
                continue
            try:
                screenshot(rrd, png, x.n, rerun)
            except RuntimeError as exc:
                failed.append(name)
                print(exc, file=sys.stderr)
                continue
            shrink(png)
            print(f"{png.relative_to(ROOT) if png.is_relative_to(ROOT) else png}: "
                  f"{png.stat().st_size / 1e3:.0f} KB, {time.monotonic() - t0:.1f} s", flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
