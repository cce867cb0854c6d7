"""Regenerate the example terrains of ``missions/`` (deterministic, fixed seeds).

Run from anywhere::

    python missions/data/make_terrains.py

It writes

* ``missions/data/lunar-site.npy``         heightmap (m), 91 rows (+y) × 131 columns (+x),
  2 m cells, element [0, 0] at (-10, -10): rolling mare with a tilt, two craters (one
  small fresh crater with rims of ~35°) and smoothed noise;
* ``missions/data/lunar-restitution.npy``  restitution grid of the same shape: 0.3 on fine
  regolith, up to ~0.8 on the rocky crater rims and ejecta;
* the ``terrain:`` block of ``missions/mars-points-traverse.yaml`` between its
  ``# BEGIN generated`` / ``# END generated`` markers: scattered survey points (a jittered
  15 m grid over dunes, a mesa and a low scarp, plus a small rocky outcrop with ~65° flanks)
  with one restitution per point (sand ~0.35-0.45, rock ~0.7).

Every output is a pure function of the constants below; running the script twice gives
identical bytes.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

HERE = Path(__file__).resolve().parent
MISSIONS = HERE.parent

LUNAR_SEED = 20240613
MARS_SEED = 37100

# Lunar site grid.
LUNAR_CELL = 2.0
LUNAR_ORIGIN = (-10.0, -10.0)
LUNAR_SHAPE = (91, 131)  # rows along +y, columns along +x
# Craters: centre x, y (m), radius R (m), depth (m), rim height (m), rim width (m).
LUNAR_CRATERS = (
    (95.0, 115.0, 20.0, 4.0, 1.6, 5.0),  # old, soft crater
    (175.0, 35.0, 9.0, 3.2, 1.8, 2.2),  # small fresh crater: the steep patch
)


def lunar_site() -> tuple[np.ndarray, np.ndarray]:
    """Heights (m) and restitution of the lunar heightmap, both of shape LUNAR_SHAPE."""
    rng = np.random.default_rng(LUNAR_SEED)
    ny, nx = LUNAR_SHAPE
    x = LUNAR_ORIGIN[0] + LUNAR_CELL * np.arange(nx)
    y = LUNAR_ORIGIN[1] + LUNAR_CELL * np.arange(ny)
    X, Y = np.meshgrid(x, y)  # (ny, nx): row j is y[j], column i is x[i]
    z = 2.5 * np.sin(2 * np.pi * X / 220.0) * np.cos(2 * np.pi * Y / 170.0) + 0.03 * X
    rock = np.zeros_like(z)
    for cx, cy, radius, depth, rim_h, rim_w in LUNAR_CRATERS:
        r = np.hypot(X - cx, Y - cy)
        bowl = np.where(r < radius, -depth * (1.0 - (r / radius) ** 2), 0.0)
        rim = rim_h * np.exp(-(((r - radius) / rim_w) ** 2))
        z += bowl + rim
        rock += np.exp(-(((r - radius) / (2.0 * rim_w)) ** 2))  # ejecta on and near the rim
    noise = gaussian_filter(rng.standard_normal(LUNAR_SHAPE), sigma=2.5)
    z += 0.25 * noise / noise.std()
    # Restitution: fine regolith 0.3-0.45 varying slowly, rocky rims up to ~0.8.
    patchy = gaussian_filter(rng.standard_normal(LUNAR_SHAPE), sigma=8.0)
    patchy = (patchy - patchy.min()) / (patchy.max() - patchy.min())
    mu = 0.3 + 0.15 * patchy + 0.35 * np.clip(rock, 0.0, 1.0)
    return np.round(z, 3), np.round(np.clip(mu, 0.2, 0.85), 3)


def mars_points() -> tuple[np.ndarray, np.ndarray]:
    """Survey points (x, y, z) (m) and one restitution per point for the Mars traverse."""
    rng = np.random.default_rng(MARS_SEED)
    gx, gy = np.arange(0.0, 211.0, 15.0), np.arange(0.0, 121.0, 15.0)
    X, Y = np.meshgrid(gx, gy)
    x, y = X.ravel(), Y.ravel()
    interior = (x > 0) & (x < gx[-1]) & (y > 0) & (y < gy[-1])  # keep the hull a rectangle
    x = x + np.where(interior, rng.uniform(-4.0, 4.0, x.size), 0.0)
    y = y + np.where(interior, rng.uniform(-4.0, 4.0, y.size), 0.0)
    # A small rocky outcrop: a top point and a ring of flank points around it.
    ox, oy = 127.0, 22.0
    ang = np.deg2rad([0.0, 120.0, 240.0])
    x = np.concatenate([x, [ox], ox + 3.0 * np.cos(ang)])
    y = np.concatenate([y, [oy], oy + 3.0 * np.sin(ang)])

    def ground(x, y):
        dunes = 2.2 * np.sin(2 * np.pi * (0.8 * x + 0.6 * y) / 45.0)
        mesa = 6.0 * np.exp(-((x - 120.0) ** 2 + (y - 88.0) ** 2) / (2 * 14.0**2))
        scarp = 4.0 / (1.0 + np.exp(-(x - 165.0) / 3.0))
        return dunes + mesa + scarp + 0.03 * x

    z = ground(x, y)
    n = x.size
    z[n - 4] += 4.5  # outcrop top
    z[n - 3 :] += 1.0  # outcrop flanks
    sand = 0.35 + 0.1 * rng.uniform(0.0, 1.0, n)
    rocky = np.zeros(n, dtype=bool)
    rocky[n - 4 :] = True
    rocky |= np.hypot(x - 120.0, y - 88.0) < 16.0  # mesa cap: rock
    mu = np.where(rocky, 0.7, sand)
    pts = np.column_stack([np.round(x, 2), np.round(y, 2), np.round(z, 3)])
    return pts, np.round(mu, 3)


def _mars_block(pts: np.ndarray, mu: np.ndarray) -> str:
    lines = [
        "terrain:",
        "  type: points",
        f"  # {len(pts)} survey points [x, y, z] (m), then one restitution per point",
        "  points:",
    ]
    lines += [f"    - [{x:.2f}, {y:.2f}, {z:.3f}]" for x, y, z in pts]
    rows = [", ".join(f"{m:.3f}" for m in mu[i : i + 10]) for i in range(0, len(mu), 10)]
    lines += ["  restitution: ["] + [f"      {row}," for row in rows[:-1]] + [f"      {rows[-1]}"]
    lines.append("    ]")
    return "\n".join(lines) + "\n"


def write_mars_block(path: Path) -> None:
    """Replace the generated terrain block of the Mars mission file in place."""
    text = path.read_text(encoding="utf-8")
    pts, mu = mars_points()
    pattern = re.compile(
        r"(# BEGIN generated by (?:missions/)?data/make_terrains\.py[^\n]*\n)(.*?)"
        r"(# END generated)",
        re.S,
    )
    if not pattern.search(text):
        raise SystemExit(f"{path}: generated-block markers not found")
    text = pattern.sub(lambda m: m.group(1) + _mars_block(pts, mu) + m.group(3), text)
    path.write_text(text, encoding="utf-8")


def main() -> None:
    z, mu = lunar_site()
    np.save(HERE / "lunar-site.npy", z)
    np.save(HERE / "lunar-restitution.npy", mu)
    write_mars_block(MISSIONS / "mars-points-traverse.yaml")


if __name__ == "__main__":
    main()
