"""Heightmaps from GDAL rasters (GeoTIFF and any format GDAL reads), through rasterio.

An elevation product carries what a ``.npy`` grid leaves to the mission file: its cell size,
origin and orientation (the geotransform), its coordinate reference system, its no-data value,
the units of its heights. This module reads those from the file's header, and only the part
of the raster a mission plans in (a windowed read), so a product far larger than the
2048 x 2048 limit of a heightmap plans in the time of its window. One grid point in n is read
only when the mission asks (``decimate``), with GDAL's nearest-neighbour decimated read and
never the file's overviews, so the heights kept are the file's own. No-data (the file's value,
or NaN) comes back as NaN, for the heightmap to treat as off the map.

rasterio is an optional dependency (the extra ``hopmission[geo]``; ``pip install rasterio``),
imported only when a raster is read; GDAL does the format work (tiling, compression, overviews,
many drivers) that no planner should write itself.

Frames
------
The planner works in a *local* frame: metres, its x axis along the raster's columns, its y
axis along its rows such that (x, y, z up) is right-handed, and the raster's grid point
``[0, 0]`` (rows along +y) at ``origin``. For the usual north-up product x is east and y
north, and grid point ``[0, 0]`` is the centre of the south-west pixel. A rotated or
south-up geotransform gives a local frame rotated (or not flipped) accordingly, so the grid
is the same regular grid a ``.npy`` file with ``cell_size = (|column step|, |row step|)``
would give. :class:`MapFrame` converts between the local frame and the raster's map
coordinates (its projected CRS, in metres).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ...errors import FieldError

__all__ = ["GEO_HINT", "MapFrame", "RasterHeader", "NUMPY_EXTENSIONS", "RASTER_EXTENSIONS",
           "decimated", "grid_span", "is_raster",
           "open_header", "read_window", "read_resampled"]

#: Grid files read by numpy.
NUMPY_EXTENSIONS = (".npy", ".npz", ".csv")
#: Files opened with GDAL: GeoTIFF, VRT, ERDAS Imagine, ASCII and binary grids, DTED, SRTM
#: .hgt, netCDF, JPEG 2000, ENVI/EHdr, KEA, SAGA, ILWIS, and GDAL's virtual file prefixes.
RASTER_EXTENSIONS = (".tif", ".tiff", ".gtiff", ".vrt", ".img", ".asc", ".dem", ".dt0",
                     ".dt1", ".dt2", ".hgt", ".nc", ".jp2", ".bil", ".flt", ".adf", ".grd",
                     ".xyz", ".kea", ".sdat", ".rst", ".bt", ".ter", ".envi", ".hdr", ".ntf")
#: What to install to read rasters.
GEO_HINT = ("reading a GDAL raster needs rasterio (the extra hopmission[geo]): "
            "pip install rasterio")

#: Vertical units GDAL reports, as metres per unit (lower case; empty: metres assumed).
_UNITS = {
    "": 1.0, "m": 1.0, "metre": 1.0, "metres": 1.0, "meter": 1.0, "meters": 1.0,
    "ft": 0.3048, "foot": 0.3048, "feet": 0.3048, "international foot": 0.3048,
    "us survey foot": 1200.0 / 3937.0, "us-ft": 1200.0 / 3937.0, "ftus": 1200.0 / 3937.0,
    "km": 1000.0, "kilometre": 1000.0, "kilometer": 1000.0, "cm": 0.01, "mm": 0.001,
}


def is_raster(path) -> bool:
    """True when ``path`` is read with GDAL: an extension of :data:`RASTER_EXTENSIONS`."""
    return os.path.splitext(os.fspath(path))[1].lower() in RASTER_EXTENSIONS


def _rasterio(field):
    """The rasterio module, imported now; :class:`FieldError` naming ``field`` without it."""
    try:
        import rasterio
    except ImportError:
        raise FieldError(field, GEO_HINT) from None
    return rasterio


@dataclass(frozen=True)
class MapFrame:
    """The rigid map ↔ local transform of a raster heightmap.

    ``map = p0 + R (local - origin)``, ``R = [x_axis y_axis]`` (a rotation).

    Attributes
    ----------
    crs : str
        The raster's coordinate reference system (``"EPSG:32616"``, or its WKT).
    p0 : tuple of float
        Map coordinates (m) of grid point ``[0, 0]`` (a pixel centre).
    x_axis, y_axis : tuple of float
        Unit vectors of the local x and y axes in map coordinates.
    origin : tuple of float
        Local coordinates (m) of grid point ``[0, 0]``.
    """

    crs: str
    p0: tuple
    x_axis: tuple
    y_axis: tuple
    origin: tuple

    def to_local(self, e, n):
        """Local ``(x, y)`` (m) of map coordinates ``(e, n)`` (m; floats or arrays)."""
        de, dn = e - self.p0[0], n - self.p0[1]
        return (self.origin[0] + de * self.x_axis[0] + dn * self.x_axis[1],
                self.origin[1] + de * self.y_axis[0] + dn * self.y_axis[1])

    def to_map(self, x, y):
        """Map ``(e, n)`` (m) of local coordinates ``(x, y)`` (m; floats or arrays)."""
        dx, dy = x - self.origin[0], y - self.origin[1]
        return (self.p0[0] + dx * self.x_axis[0] + dy * self.y_axis[0],
                self.p0[1] + dx * self.x_axis[1] + dy * self.y_axis[1])

    def describe(self) -> dict:
        """The frame as plain JSON values (for summaries)."""
        return {"crs": self.crs, "grid_origin_map": list(self.p0),
                "x_axis": list(self.x_axis), "y_axis": list(self.y_axis),
                "grid_origin_local": list(self.origin)}


@dataclass(frozen=True)
class RasterHeader:
    """What a raster's header says, read without its data (:func:`open_header`).

    Attributes
    ----------
    path : str
    width, height : int
        Columns and rows of the raster.
    band : int
        The band read (1-based).
    dx, dy : float
        Grid spacing along the local x and y axes (m).
    flip : bool
        True when the local +y runs against the raster's row order (north-up products).
    frame : MapFrame
    nodata : float or None
        The no-data value (the file's, or the mission's ``nodata``).
    z_factor : float
        Metres per stored unit: the band's scale times its vertical unit.
    z_offset : float
        The band's offset, in metres.
    units : str
        The vertical unit the file states (empty when none: metres assumed).
    transform : tuple of float
        The geotransform ``(a, b, c, d, e, f)``: ``E = a col + b row + c``, ``N = d col + e row
        + f`` at pixel corners.
    """

    path: str
    width: int
    height: int
    band: int
    dx: float
    dy: float
    flip: bool
    frame: MapFrame
    nodata: float | None
    z_factor: float
    z_offset: float
    units: str
    transform: tuple


def open_header(path, field="terrain.file", band=1, origin=(0.0, 0.0), nodata=None,
                unit_field=None) -> RasterHeader:
    """Read a raster's header: size, geotransform, CRS, no-data value, vertical units.

    Parameters
    ----------
    path : str or path-like
        Any raster GDAL reads.
    field : str, optional
        Field named in errors.
    band : int, optional
        Band to read (1-based).
    origin : (float, float), optional
        Local coordinates (m) given to grid point ``[0, 0]``.
    nodata : float, optional
        A no-data value to use instead of (or where there is none) the file's.
    unit_field : str, optional
        Field named when the vertical unit is not known (default ``field``).

    Returns
    -------
    RasterHeader

    Raises
    ------
    FieldError
        rasterio missing (:data:`GEO_HINT`), a file GDAL cannot open, a missing band, no CRS,
        a geographic CRS (degrees: refused, reproject it to a projected CRS in metres), a
        CRS whose unit is not the metre, a sheared geotransform, an unknown vertical unit.
    """
    rasterio = _rasterio(field)
    p = os.fspath(path)
    try:
        src = rasterio.open(p)
    except Exception as exc:  # noqa: BLE001 - GDAL's reasons become one line
        raise FieldError(field, f"cannot read {p} as a raster: {_why(exc)}") from None
    with src:
        if not 1 <= band <= src.count:
            raise FieldError(field, f"{p} has {src.count} band(s); band {band} does not exist")
        crs = src.crs
        if crs is None:
            raise FieldError(field, f"{p} has no coordinate reference system; a raster "
                                    f"heightmap needs a projected CRS in metres")
        if crs.is_geographic:
            raise FieldError(field, f"{p} is in a geographic CRS ({_crs_name(crs)}, degrees); "
                                    f"reproject it to a projected CRS in metres, e.g. "
                                    f"gdalwarp -t_srs EPSG:326xx (UTM)")
        lin = crs.linear_units_factor if crs.is_projected else ("metre", 1.0)
        if abs(float(lin[1]) - 1.0) > 1e-12:
            raise FieldError(field, f"{p} is in {_crs_name(crs)}, whose unit is {lin[0]}; "
                                    f"the planner needs metres")
        a, b, c, d, e, f = (float(v) for v in tuple(src.transform)[:6])
        su = math.hypot(a, d)
        sw = math.hypot(b, e)
        det = a * e - b * d
        if su == 0.0 or sw == 0.0 or abs(a * b + d * e) > 1e-9 * su * sw or det == 0.0:
            raise FieldError(field, f"{p} has a sheared or degenerate geotransform "
                                    f"{(a, b, c, d, e, f)}; the grid must be rectangular")
        flip = det < 0.0
        xa = (a / su + 0.0, d / su + 0.0)  # (+ 0.0: no negative zeros)
        ya = (-b / sw + 0.0, -e / sw + 0.0) if flip else (b / sw + 0.0, e / sw + 0.0)
        row0 = src.height - 1 if flip else 0
        p0 = (c + a * 0.5 + b * (row0 + 0.5), f + d * 0.5 + e * (row0 + 0.5))
        nd = src.nodatavals[band - 1] if nodata is None else nodata
        nd = None if nd is None or (isinstance(nd, float) and math.isnan(nd)) else float(nd)
        units = (src.units[band - 1] or "").strip()
        factor = _UNITS.get(units.lower())
        if factor is None:
            raise FieldError(unit_field or field,
                             f"{p} states the vertical unit {units!r}, which the planner does "
                             f"not know (metres, feet, US survey feet, km, cm, mm)")
        scale = src.scales[band - 1]
        off = src.offsets[band - 1]
        scale = 1.0 if scale is None else float(scale)
        off = 0.0 if off is None else float(off)
        return RasterHeader(
            path=p, width=int(src.width), height=int(src.height), band=int(band), dx=su, dy=sw,
            flip=flip,
            frame=MapFrame(crs=_crs_name(crs), p0=p0, x_axis=xa, y_axis=ya,
                           origin=(float(origin[0]), float(origin[1]))),
            nodata=nd, z_factor=scale * factor, z_offset=off * factor, units=units,
            transform=(a, b, c, d, e, f))


def grid_span(h: RasterHeader, box):
    """The grid points ``(i0, i1, j0, j1)`` (inclusive) covering a local box, clipped.

    Parameters
    ----------
    h : RasterHeader
    box : (float, float, float, float)
        ``(xmin, ymin, xmax, ymax)`` in local coordinates (m).

    Returns
    -------
    tuple of int or None
        None when the box misses the raster.
    """
    ox, oy = h.frame.origin
    i0 = max(math.floor((box[0] - ox) / h.dx), 0)
    i1 = min(math.ceil((box[2] - ox) / h.dx), h.width - 1)
    j0 = max(math.floor((box[1] - oy) / h.dy), 0)
    j1 = min(math.ceil((box[3] - oy) / h.dy), h.height - 1)
    if i0 >= i1 or j0 >= j1:
        return None
    return i0, i1, j0, j1


def decimated(h: RasterHeader, span, step):
    """Every ``step``-th grid point of ``span``, as GDAL's decimated read gives them.

    GDAL's nearest-neighbour read of a window ``step`` times wider than its output takes the
    source pixel ``off + k step + step // 2`` for output pixel ``k``; the window is placed so
    that these are grid points of ``span`` (trimmed by less than ``step`` points where the
    raster's edge leaves no room).

    Parameters
    ----------
    h : RasterHeader
    span : (int, int, int, int)
        ``(i0, i1, j0, j1)`` from :func:`grid_span`.
    step : int
        Keep one grid point in ``step`` along each axis (>= 1).

    Returns
    -------
    tuple or None
        ``(i_first, j_first, nx, ny)``: the local grid indices of the first kept point along x
        and y, and how many are kept; None when fewer than 2 remain along an axis.
    """
    i0, i1, j0, j1 = span
    half = step // 2

    def axis(lo, hi, size):
        p0 = max(lo, half)
        k = (hi - p0) // step + 1
        k = min(k, (size - (p0 - half)) // step)
        return p0, k

    ci, kx = axis(i0, i1, h.width)
    rows = (h.height - 1 - j1, h.height - 1 - j0) if h.flip else (j0, j1)
    r0, ky = axis(rows[0], rows[1], h.height)
    if kx < 2 or ky < 2:
        return None
    j_first = h.height - 1 - (r0 + (ky - 1) * step) if h.flip else r0
    return ci, j_first, kx, ky


def read_window(h: RasterHeader, span, field="terrain.file", step=1) -> np.ndarray:
    """Heights (m, before ``z_scale``) of the grid points ``span``, rows along +y, NaN where
    there is no data (the no-data value, or NaN in the file).

    Parameters
    ----------
    h : RasterHeader
    span : (int, int, int, int)
        ``(i0, i1, j0, j1)`` from :func:`grid_span`; with ``step`` > 1, ``(i_first, j_first,
        nx, ny)`` from :func:`decimated`.
    field : str, optional
        Field named in errors.
    step : int, optional
        1: every grid point; n: one in n along each axis (a GDAL decimated read, nearest
        neighbour, the file's overviews not used).

    Returns
    -------
    ndarray, shape (j1 - j0 + 1, i1 - i0 + 1), or (ny, nx) when decimated
    """
    rasterio = _rasterio(field)
    try:
        with rasterio.open(h.path, OVERVIEW_LEVEL="NONE") as src:
            raw = _read_band(src, h.band, h, span, step)
    except Exception as exc:  # noqa: BLE001
        raise FieldError(field, f"cannot read {h.path}: {_why(exc)}") from None
    if raw.dtype.kind not in "iuf":
        raise FieldError(field, f"{h.path} holds {raw.dtype} values; heights must be real "
                                f"numbers")
    z = raw.astype(float)
    if h.nodata is not None:
        z[raw == h.nodata] = np.nan
    z[~np.isfinite(z)] = np.nan
    if h.flip:
        z = z[::-1]
    if h.z_factor != 1.0 or h.z_offset != 0.0:
        z = z * h.z_factor + h.z_offset
    return np.ascontiguousarray(z)


def read_resampled(path, h: RasterHeader, span, field, step=1) -> np.ndarray:
    """A second raster (e.g. restitution) on the grid points ``span`` of ``h``.

    The same grid (same geotransform, CRS and size) is read with a windowed read; any other
    grid is resampled onto these points bilinearly by GDAL (``rasterio.warp.reproject``).
    No-data becomes NaN.

    Parameters
    ----------
    path : str or path-like
    h : RasterHeader
        The heightmap's header.
    span : (int, int, int, int)
        As for :func:`read_window`.
    field : str
        Field named in errors.
    step : int, optional
        As for :func:`read_window` (a raster on the same grid is read with the same decimated
        read).

    Returns
    -------
    ndarray, shape of :func:`read_window`'s
    """
    rasterio = _rasterio(field)
    p = os.fspath(path)
    try:
        src = rasterio.open(p)
    except Exception as exc:  # noqa: BLE001
        raise FieldError(field, f"cannot read {p} as a raster: {_why(exc)}") from None
    with src:
        same = (tuple(float(v) for v in tuple(src.transform)[:6]) == h.transform
                and src.width == h.width and src.height == h.height
                and src.crs is not None and _crs_name(src.crs) == h.frame.crs)
        nd = src.nodatavals[0]
        try:
            if same:
                raw = _read_band(src, 1, h, span, step).astype(float)
            else:
                from rasterio.warp import Resampling, reproject

                if src.crs is None:
                    raise FieldError(field, f"{p} has no coordinate reference system, and its "
                                            f"grid differs from the heightmap's")
                dst_t, shape = _grid_transform(h, span, step)
                raw = np.full(shape, np.nan)
                reproject(rasterio.band(src, 1), raw, src_nodata=nd, dst_transform=dst_t,
                          dst_crs=rasterio.crs.CRS.from_user_input(h.frame.crs),
                          dst_nodata=np.nan, resampling=Resampling.bilinear)
        except FieldError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise FieldError(field, f"cannot read {p}: {_why(exc)}") from None
    if nd is not None and not math.isnan(nd):
        raw[raw == nd] = np.nan
    raw[~np.isfinite(raw)] = np.nan
    if h.flip:
        raw = raw[::-1]
    return np.ascontiguousarray(raw)


def _raster_window(h, span, step):
    """The raster window (rows in the file's order) read for ``span`` at ``step``, and the
    output shape ``(rows, columns)``."""
    from rasterio.windows import Window

    if step == 1:
        i0, i1, j0, j1 = span
        r0 = h.height - 1 - j1 if h.flip else j0
        return Window(i0, r0, i1 - i0 + 1, j1 - j0 + 1), (j1 - j0 + 1, i1 - i0 + 1)
    ci, jf, kx, ky = span
    half = step // 2
    r0 = h.height - 1 - (jf + (ky - 1) * step) if h.flip else jf
    return Window(ci - half, r0 - half, kx * step, ky * step), (ky, kx)


def _read_band(src, band, h, span, step):
    """One band on the grid points ``span`` at ``step``, rows in the file's order."""
    win, shape = _raster_window(h, span, step)
    if step == 1:
        return src.read(band, window=win)
    from rasterio.enums import Resampling

    return src.read(band, window=win, out_shape=shape, resampling=Resampling.nearest)


def _grid_transform(h, span, step):
    """The geotransform (pixel corners, the file's row order) of the grid points ``span`` at
    ``step``, and their shape ``(rows, columns)``: where another raster is resampled to."""
    from rasterio.transform import Affine

    win, shape = _raster_window(h, span, step)
    a, b, c, d, e, f = h.transform
    half = step // 2
    # the output pixel k is centred on source pixel off + k step + half
    shift = (win.col_off + half + 0.5 - step / 2, win.row_off + half + 0.5 - step / 2)
    t = Affine(a, b, c, d, e, f) @ Affine.translation(*shift) @ Affine.scale(step)
    return t, shape


def _crs_name(crs) -> str:
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg is not None else crs.to_wkt()


def _why(exc):
    """GDAL's message, one line, without what it quotes of the file."""
    import re

    why = " ".join(re.sub(r"b?'[^']*'|b?\"[^\"]*\"", "…", str(exc)).split())[:160]
    return why or type(exc).__name__
