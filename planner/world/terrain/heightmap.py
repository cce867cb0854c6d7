"""The heightmap kind as a mission file writes it: its keys, and how a grid file or a raster
window becomes a :class:`~hopmission.planner.world.terrain.grid.GridTerrain`.

``terrain: {type: heightmap, file: ...}`` names a numpy grid (``.npy``, ``.npz``, ``.csv``, read
by :mod:`.loaders`) or any raster GDAL reads (:mod:`.raster`: its header gives the cell size and
the map frame, only the window around the waypoints is read). The keys are declared once,
:data:`HEIGHTMAP_KEYS`; the checks here are those across keys and against the file's contents.
"""

from __future__ import annotations

import math

import numpy as np
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from ...errors import FieldError
from ...fields import (
    COORD,
    EXP_FLOAT,
    MAX_COORD,
    STR,
    Key,
    KindKeys,
    describe,
    doc_range,
    fmt,
    int_in,
    lookup_line,
    mapping,
    node_line,
    num,
    number,
    one_line,
    one_of,
    point,
    range_schema,
    resolve_path,
    scalar,
    text,
    vector,
    with_schema,
    word_of,
)
from .base import Terrain
from .keys import RESTITUTION, RESTITUTION_RANGE
from .loaders import MAX_GRID_ELEMENTS, load_grid
from .raster import decimated, grid_span, is_raster, open_header, read_resampled, read_window

__all__ = ["CELL_SIZE_RANGE", "HEIGHTMAP_KEYS", "MAX_MAP_COORD", "WINDOW_MARGIN",
           "WINDOW_MARGIN_CELLS", "Z_SCALE_RANGE"]

#: Range of a heightmap's ``cell_size`` (m).
CELL_SIZE_RANGE = (1e-3, 1e4)
#: Range of a heightmap's ``z_scale``.
Z_SCALE_RANGE = (1e-6, 1e3)
#: How waypoints (and a window) are written: ``terrain.coordinates``.
_COORDINATES = ("map", "local")
#: Range of map coordinates (m): projected northings reach 1e7.
MAX_MAP_COORD = 1e8
#: The default window: the waypoints' box widened by this (m), and by at least
#: :data:`WINDOW_MARGIN_CELLS` cells.
WINDOW_MARGIN = 100.0
#: The least margin of the default window, in cells.
WINDOW_MARGIN_CELLS = 16


# ---- readers of the keys that take more than one form --------------------------------------


def _file(ctx, node, path):
    return resolve_path(ctx, node, path)


with_schema(_file, {"type": "string"}, "path")


def _cell_size(ctx, node, path):
    lo, hi = CELL_SIZE_RANGE
    if isinstance(node, SequenceNode):
        return vector(ctx, node, path, (2,), "a number or [dx, dy]", lo=lo, hi=hi)
    return number(ctx, node, path, lo=lo, hi=hi, alt="[dx, dy] or ")


_CELL = range_schema("number", *CELL_SIZE_RANGE)
with_schema(_cell_size, {"anyOf": [_CELL, {"type": "array", "items": _CELL, "minItems": 2,
                                           "maxItems": 2}]},
            "number or `[dx, dy]`", doc_range(*CELL_SIZE_RANGE))


def _is_path(node) -> bool:
    return isinstance(node, ScalarNode) and node.tag == STR and not EXP_FLOAT.fullmatch(node.value)


def _restitution(ctx, node, path):
    """A restitution, or the path of a grid of them (read once the heightmap's grid is)."""
    if _is_path(node):
        return resolve_path(ctx, node, path)
    return number(ctx, node, path, **RESTITUTION_RANGE, alt="a file path or ")


with_schema(_restitution, {"anyOf": [range_schema("number", **RESTITUTION_RANGE),
                                     {"type": "string"}]}, "number or path", "(0, 1]")


def _window(ctx, node, path, src):
    """``{margin: m}``, ``"full"`` or a box ``(x_min, y_min, x_max, y_max)``."""
    if isinstance(node, MappingNode):
        wm = mapping(ctx, node, path, ("margin",), required=("margin",))
        return {"margin": number(ctx, wm["margin"][1], f"{path}.margin", lo=0, hi=MAX_COORD)}
    if word_of(node) == "full":
        return "full"
    if isinstance(node, SequenceNode):
        lim = MAX_MAP_COORD if src.values["coordinates"] == "map" else MAX_COORD
        box = tuple(vector(ctx, node, path, (4,), "[x_min, y_min, x_max, y_max] or full or "
                           "{margin: m}", lo=-lim, hi=lim))
        if not (box[0] < box[2] and box[1] < box[3]):
            ctx.fail(path, node_line(node), f"must have x_min < x_max and y_min < y_max, got "
                                            f"[{', '.join(fmt(b) for b in box)}]")
        return box
    ctx.fail(path, node_line(node), f"must be [x_min, y_min, x_max, y_max], full or "
                                    f"{{margin: m}}, got {describe(node)}")


_window.uses_values = True
_BOX = {"type": "array", "items": range_schema("number", -MAX_MAP_COORD, MAX_MAP_COORD),
        "minItems": 4, "maxItems": 4}
with_schema(_window, {"anyOf": [_BOX, {"const": "full"}, {
    "type": "object", "required": ["margin"], "additionalProperties": False,
    "properties": {"margin": range_schema("number", 0, MAX_COORD)}}]},
    "`[x_min, y_min, x_max, y_max]`, `full` or `{margin: m}`",
    "raster only; a box in `coordinates`; `margin` in [0, 1e6] m; at most 2048 × 2048 grid "
    "points")


def _only(raster: bool, read):
    """``read`` for a key that only a raster file (``raster``) or only a numpy grid takes: the
    key is refused, whatever its value, when the file is of the other type."""

    def guarded(ctx, node, path, src):
        file = src.values["file"]
        if is_raster(file) != raster:
            ctx.fail(path, ctx.line_of.get(path, node_line(node)),
                     f"only for a raster file (GeoTIFF or another GDAL format); {file.name} "
                     f"is a numpy grid" if raster else
                     f"not for a raster file: {file.name} gives its cell size and "
                     f"orientation in its geotransform")
        if getattr(read, "uses_values", False):
            return read(ctx, node, path, src)
        return read(ctx, node, path)

    guarded.uses_values = True
    return with_schema(guarded, read.json_schema, read.doc_type, read.doc_allowed, read.scale)


# ---- the two builders ----------------------------------------------------------------------


def _grid(src, node, path, file, key=None) -> np.ndarray:
    try:
        grid = load_grid(file, key=key, field=path)
    except FieldError as exc:
        src.ctx.fail(path, node_line(node), one_line(exc.reason))
    return np.asarray(grid, dtype=float)


def _z_scale_offset(src, grid, fnode):
    """``z_scale`` and ``offset``, the scaled heights checked within ±1e6 m."""
    z_scale, offset = src.values["z_scale"], src.values["offset"]
    fin = grid[np.isfinite(grid)]
    top = (max(abs(float(fin.max()) * z_scale + offset), abs(float(fin.min()) * z_scale + offset))
           if fin.size else 0.0)
    if top > MAX_COORD:
        zn, on = src.node("z_scale"), src.node("offset")
        what = "heights × z_scale + offset" if on else "heights × z_scale"
        src.fail("z_scale" if zn else ("offset" if on else "file"),
                 f"{what} reach {fmt(top)} m; they must be within ±{fmt(MAX_COORD)} m",
                 line=node_line(zn or on or fnode))
    return z_scale, offset


def _from_file(src):
    """A mission file's ``terrain: {type: heightmap, ...}``."""
    fnode, file = src.node("file"), src.values["file"]
    if is_raster(file):
        return _raster(src, fnode, file)
    if src.values["coordinates"] not in (None, "local"):
        src.fail("coordinates", f"map needs a raster file with a map frame (GeoTIFF or another "
                                f"GDAL format); {file.name} is a numpy grid, so coordinates "
                                f"are local", line=node_line(src.node("coordinates")))
    p, key = src.path, src.values["key"]
    grid = _grid(src, fnode, f"{p}.file", file, key)
    if grid.ndim != 2 or min(grid.shape) < 2:
        src.fail("file", f"must hold a 2-D grid of at least 2 x 2 heights, got shape "
                         f"{grid.shape}", line=node_line(fnode))
    if not np.all(np.isfinite(grid)):
        src.fail("file", "heights must be finite (found NaN or inf)", line=node_line(fnode))
    cell, origin = src.values["cell_size"], src.values["origin"]
    z_scale, offset = _z_scale_offset(src, grid, fnode)
    mu = spec_mu = src.values["restitution"]
    if not isinstance(mu, float | int):
        v = src.node("restitution")
        grid_mu = _grid(src, v, f"{p}.restitution", mu)
        if grid_mu.shape != grid.shape:
            src.fail("restitution", f"grid {mu.name} has shape {grid_mu.shape}, the heightmap "
                                    f"{grid.shape}; they must match", line=node_line(v))
        if not (grid_mu.min() > 0 and grid_mu.max() <= 1):
            src.fail("restitution", f"values in {mu.name} must be in (0, 1], got "
                                    f"[{fmt(grid_mu.min())}, {fmt(grid_mu.max())}]",
                     line=node_line(v))
        mu, spec_mu = grid_mu, str(mu)
    spec = {"type": "heightmap", "file": str(file), "cell_size": cell, "origin": origin,
            "z_scale": z_scale, "restitution": spec_mu}
    if offset != 0.0:
        spec["offset"] = offset
    if key is not None:
        spec["key"] = key
    return src.make(Terrain.heightmap, grid, cell, origin, z_scale, mu, offset=offset), spec


def _waypoint_box(wnode):
    """The box ``(xmin, ymin, xmax, ymax)`` of the waypoints as written (numbers that read as
    such; the waypoints are validated later), or None."""
    xs, ys = [], []
    items = wnode.value if isinstance(wnode, SequenceNode) else []
    for item in items:
        at = item
        if isinstance(item, MappingNode):
            at = next((v for k, v in item.value if isinstance(k, ScalarNode) and k.value == "at"),
                      None)
        if not isinstance(at, SequenceNode) or len(at.value) not in (2, 3):
            continue
        try:
            x, y = (float(scalar(n)) for n in at.value[:2])
        except (TypeError, ValueError, AttributeError, OverflowError):
            continue
        if math.isfinite(x) and math.isfinite(y):
            xs.append(x)
            ys.append(y)
    if not xs:
        return None
    return min(xs), min(ys), max(xs), max(ys)


def _raster(src, fnode, file):
    """A heightmap read from a GDAL raster (:mod:`.raster`): header, window, data."""
    ctx, p, v = src.ctx, src.path, src.values
    coords = v["coordinates"]
    if coords is None:
        src.fail("coordinates", "is required with a raster file: map (waypoints and window in "
                                "the raster's CRS) or local (metres from the grid's origin)",
                 line=ctx.line_of.get(p, node_line(fnode)))
    band, origin, nodata = v["band"], v["origin"], v["nodata"]
    try:
        h = open_header(file, field=f"{p}.file", band=band, origin=origin, nodata=nodata)
    except FieldError as exc:
        ctx.fail(exc.field, lookup_line(ctx.line_of, exc.field, node_line(fnode)),
                 one_line(exc.reason))
    frame = h.frame
    wpath = f"{p}.window"
    win, wnode = v["window"], src.node("window")
    margin = box = None
    if win is None or isinstance(win, dict):
        margin = (win["margin"] if win is not None
                  else max(WINDOW_MARGIN, WINDOW_MARGIN_CELLS * max(h.dx, h.dy)))
        wb = _waypoint_box(src.waypoints)
        if wb is None:
            ctx.fail(wpath, ctx.line_of.get(wpath, ctx.line_of.get(p, node_line(fnode))),
                     "the waypoints give no area to read; give window: [x_min, y_min, "
                     "x_max, y_max] or full")
        box = (wb[0] - margin, wb[1] - margin, wb[2] + margin, wb[3] + margin)
    elif win != "full":
        box = win
    # where an error about the window read goes: the window, else the file
    at = (wpath, node_line(wnode)) if wnode is not None else (f"{p}.file", node_line(fnode))
    if box is None:
        span = (0, h.width - 1, 0, h.height - 1)
    else:
        if coords == "map":  # the local box around the map box's corners
            cx, cy = frame.to_local(np.array([box[0], box[2], box[2], box[0]]),
                                    np.array([box[1], box[1], box[3], box[3]]))
            box = (float(cx.min()), float(cy.min()), float(cx.max()), float(cy.max()))
        span = grid_span(h, box)
        if span is None:
            ctx.fail(*at, f"the window misses the raster {file.name} "
                          f"({_raster_extent_text(h, coords)})")
    i0, i1, j0, j1 = span
    step = v["decimate"]
    read = span
    if step > 1:
        read = decimated(h, span, step)
        if read is None:
            src.fail("decimate", f"keeps fewer than 2 x 2 of the window's {j1 - j0 + 1} x "
                                 f"{i1 - i0 + 1} grid points",
                     line=node_line(src.node("decimate")))
        i0, j0, kx, ky = read
        i1, j1 = i0 + (kx - 1) * step, j0 + (ky - 1) * step
    nxw, nyw = (i1 - i0) // step + 1, (j1 - j0) // step + 1
    n = nxw * nyw
    if n > MAX_GRID_ELEMENTS:
        ctx.fail(*at, f"the window covers {nyw} x {nxw} = {n} grid points of "
                      f"{file.name}{f' (one in {step})' if step > 1 else ''}, more than the "
                      f"limit of {MAX_GRID_ELEMENTS} (2048 x 2048); give a smaller window or "
                      f"decimate: n")
    try:
        grid = read_window(h, read, field=f"{p}.file", step=step)
    except FieldError as exc:
        ctx.fail(f"{p}.file", node_line(fnode), one_line(exc.reason))
    ok = np.isfinite(grid)
    if not (ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, :-1] & ok[1:, 1:]).any():
        ctx.fail(*at, f"the window read of {file.name} ({j1 - j0 + 1} x {i1 - i0 + 1} grid "
                      f"points) holds no cell with data at its four corners (all no-data)")
    z_scale, offset = _z_scale_offset(src, grid, fnode)
    mu = spec_mu = v["restitution"]
    if not isinstance(mu, float | int):
        mpath, mnode, mu_file = f"{p}.restitution", src.node("restitution"), mu
        if not is_raster(mu_file):
            ctx.fail(mpath, node_line(mnode), f"{mu_file.name} is a numpy grid; with a raster "
                                              f"heightmap the restitution map is a raster too "
                                              f"(it is read on the heightmap's window)")
        try:
            grid_mu = read_resampled(mu_file, h, read, mpath, step=step)
        except FieldError as exc:
            ctx.fail(mpath, node_line(mnode), one_line(exc.reason))
        with np.errstate(invalid="ignore"):
            bad = np.isfinite(grid_mu) & ~((grid_mu > 0) & (grid_mu <= 1))
        if bad.any():
            ctx.fail(mpath, node_line(mnode), f"values in {mu_file.name} must be in (0, 1], "
                                              f"got {fmt(grid_mu[bad][0])}")
        mu, spec_mu = grid_mu, str(mu_file)
    wx0 = origin[0] + i0 * h.dx
    wy0 = origin[1] + j0 * h.dy
    spec = {"type": "heightmap", "file": str(file), "coordinates": coords, "band": band,
            "origin": origin, "cell_size": [h.dx * step, h.dy * step], "z_scale": z_scale,
            "restitution": spec_mu, "window_grid": [i0, i1, j0, j1], "map": frame,
            "crs": frame.crs, "vertical_units": h.units or "metre (not stated)",
            "decimate": step}
    if offset != 0.0:
        spec["offset"] = offset
    if nodata is not None:
        spec["nodata"] = nodata
    if margin is not None:
        spec["window_margin"] = margin
    return src.make(Terrain.heightmap, grid, [h.dx * step, h.dy * step], [wx0, wy0], z_scale,
                    mu, offset=offset, nodata=True), spec


def _raster_extent_text(h, coords) -> str:
    """What a raster covers, in the coordinates of the mission's waypoints."""
    ox, oy = h.frame.origin
    xs = np.array([ox, ox + (h.width - 1) * h.dx])
    ys = np.array([oy, oy + (h.height - 1) * h.dy])
    if coords == "map":
        gx, gy = np.meshgrid(xs, ys)
        e, n = h.frame.to_map(gx.ravel(), gy.ravel())
        return (f"its grid points span E in [{e.min():.2f}, {e.max():.2f}], N in "
                f"[{n.min():.2f}, {n.max():.2f}] of {h.frame.crs}")
    return f"x in [{fmt(xs[0])}, {fmt(xs[1])}], y in [{fmt(ys[0])}, {fmt(ys[1])}]"


HEIGHTMAP_KEYS = KindKeys(
    keys=(
        Key("file", _file, required=True,
            note="`.npy`, `.npz`, `.csv`: a 2-D grid, ≥ 2 × 2 and at most 2048 × 2048 = "
                 "4 194 304 points, finite, integer or float dtype; or a GDAL raster (`.tif`, "
                 "`.tiff`, `.vrt`, `.img`, `.asc`, `.hgt`, `.dt0`–`.dt2`, `.nc`, `.jp2`, `.bil`, "
                 "`.flt`, `.adf`, `.grd`, `.xyz`, `.kea`, `.sdat`, `.rst`, `.bt`, `.ter`, "
                 "`.envi`, `.hdr`, `.ntf`; needs the extra `hopmission[geo]`), see \"Raster "
                 "heightmaps\" below; heights × `z_scale` + `offset` within ±1e6",
            doc="heights (m before `z_scale`); element `[j, i]` is at `(ox + i dx, oy + j dy)`: "
                "rows along +y, columns along +x"),
        Key("key", _only(False, text), default="first array", note="not with a raster",
            doc="array name inside an `.npz`"),
        Key("cell_size", _only(False, _cell_size), value=1.0,
            note="not with a raster (its geotransform gives it)", doc="m per cell"),
        Key("origin", point(2, "[x, y]", **COORD), value=[0.0, 0.0],
            doc="m, position of element `[0, 0]` (with a raster: of the raster's grid point "
                "`[0, 0]`, see below)"),
        Key("z_scale", num(lo=Z_SCALE_RANGE[0], hi=Z_SCALE_RANGE[1]), value=1.0,
            doc="factor on the heights"),
        Key("offset", num(**COORD), value=0.0,
            doc="m, added after `z_scale`: the surface is `height × z_scale + offset`"),
        Key("restitution", _restitution, value=RESTITUTION,
            note="a numpy file must have the heightmap's shape; with a raster heightmap, a "
                 "raster (see below)",
            doc="per grid point; a patch's μ is the mean of its vertices"),
        Key("coordinates", one_of(_COORDINATES), default="`local`; **required** with a raster",
            note="`map` only with a raster",
            doc="how the waypoints and `window` are written: `map`, in the raster's CRS (e.g. "
                "UTM eastings and northings, m); `local`, in the planner's frame (m)"),
        Key("band", _only(True, int_in(lo=1, hi=65535)), value=1,
            note="raster only; at most the number of bands", doc="the band holding the heights"),
        Key("window", _only(True, _window), default="`{margin: max(100 m, 16 cells)}`",
            doc="the part of the raster read (a windowed read): a box, the whole raster, or the "
                "waypoints' box widened by `margin`"),
        Key("nodata", _only(True, num()), default="the file's", note="raster only",
            doc="a no-data value used instead of the file's (heights equal to it are no-data)"),
        Key("decimate", _only(True, int_in(lo=1, hi=1000)), value=1, note="raster only",
            doc="read one grid point in `decimate` along each axis (a GDAL decimated read, "
                "nearest neighbour, never the file's overviews): the cell size is `decimate` "
                "times the file's; `validate` and the summary's `map.decimate` say so"),
    ),
    build=_from_file,
    doc="a regular grid of heights: a numpy grid file or a GDAL raster")
"""The keys of ``terrain: {type: heightmap}`` and their builder."""
