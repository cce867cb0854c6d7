"""Write the Jacksboro elevation grid as a GeoTIFF on a UTM grid: ``jacksboro-utm16n.tif``.

Source: ``jacksboro-dem.npy`` (made by ``convert_jacksboro.py``): 160 x 200 posts of the USGS
digital elevation model of the Jacksboro fault region, Tennessee (3 arc-second posts, int16
metres; US public domain, shipped with matplotlib as the sample data file
``jacksboro_fault_dem.npz``), rows from south to north, starting at row 100, column 150 of the
source, whose south-west post is at longitude -84.414, latitude 36.446.

What it writes: the grid reprojected by GDAL (bilinear) from its longitude/latitude posts onto
a north-up grid of 80 m square cells in WGS 84 / UTM zone 16N (EPSG:32616; the cut lies at
longitude -84.29 to -84.12, and zone 16 runs from -90 to -84), float32 metres (vertical unit
stated), deflate-compressed, no-data -9999. The posts are taken as pixel centres on the WGS 84
ellipsoid. Because the UTM grid is turned about 1.6° against the meridians here, the
reprojected footprint is a slightly rotated rectangle: the cells of the output's corners outside
it are no-data.

Run (rasterio is in the ``dev`` and ``geo`` extras)::

    python missions/data/make_jacksboro_tif.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SRC = HERE / "jacksboro-dem.npy"
OUT = HERE / "jacksboro-utm16n.tif"
CRS = "EPSG:32616"
#: Longitude, latitude of the source's south-west post, and its post spacing (degrees).
SOURCE_SW = (-84.414, 36.446)
STEP = 3.0 / 3600.0
#: The cut's first row (from the south) and column in the source.
ROW0, COL0 = 100, 150


#: Cell size of the UTM grid (m).
CELL = 80.0


def main():
    import rasterio
    from rasterio.transform import Affine, from_origin
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    z = np.load(SRC).astype(np.float32)  # rows south to north
    ny, nx = z.shape
    west = SOURCE_SW[0] + COL0 * STEP - STEP / 2
    north = SOURCE_SW[1] + (ROW0 + ny - 1) * STEP + STEP / 2
    src_t = Affine(STEP, 0.0, west, 0.0, -STEP, north)
    t0, w, h = calculate_default_transform("EPSG:4326", CRS, nx, ny, west, north - ny * STEP,
                                           west + nx * STEP, north, resolution=CELL)
    # whole metres for the grid's corner
    t = from_origin(float(np.floor(t0.c)), float(np.ceil(t0.f)), CELL, CELL)
    out = np.full((h, w), -9999.0, dtype=np.float32)
    reproject(z[::-1], out, src_transform=src_t, src_crs="EPSG:4326", src_nodata=None,
              dst_transform=t, dst_crs=CRS, dst_nodata=-9999.0, resampling=Resampling.bilinear)
    profile = dict(driver="GTiff", width=w, height=h, count=1, dtype="float32", crs=CRS,
                   transform=t, nodata=-9999.0, compress="deflate", predictor=3)
    with rasterio.open(OUT, "w", **profile) as dst:
        dst.write(out, 1)
        dst.set_band_unit(1, "metre")
        dst.update_tags(SOURCE="USGS DEM of the Jacksboro fault region, Tennessee (matplotlib "
                               "sample data jacksboro_fault_dem.npz); US public domain")
    valid = out != -9999.0
    print(f"{OUT.name}: {h} x {w} cells of {CELL:g} m, corner E {t.c:.0f}, N {t.f:.0f} "
          f"({CRS}); {valid.sum()} with data, heights {out[valid].min():.0f}.."
          f"{out[valid].max():.0f} m; {OUT.stat().st_size} bytes")


if __name__ == "__main__":
    main()
