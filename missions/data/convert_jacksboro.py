"""Convert a real elevation grid into the example heightmap ``jacksboro-dem.npy`` (run once).

Source: the USGS digital elevation model of the Jacksboro fault region (Tennessee, USA;
longitude -84.414 to -84.078, latitude 36.446 to 36.733, 3 arc-second posts, elevations in
metres, 344 x 403 posts), as shipped with matplotlib as its sample data file
``jacksboro_fault_dem.npz`` (``matplotlib.cbook.get_sample_data``). matplotlib is needed only
to run this script, not by hopmission.

What it writes: ``missions/data/jacksboro-dem.npy``, the 160 x 200 posts starting at row 100,
column 150 of the source (rows along +y from south to north, columns along +x from west to
east), as int16 elevations in metres, unchanged. The mission
``missions/jacksboro-dem-traverse.yaml`` then scales it to a small lunar site: 1 m cells and
heights times 0.012 (the posts are ~75 m x ~93 m apart, so the factor keeps the real slopes
within ~30 %), origin (0, 0).

Run::

    pip install matplotlib && python missions/data/convert_jacksboro.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROWS = slice(100, 260)
COLS = slice(150, 350)
OUT = Path(__file__).resolve().parent / "jacksboro-dem.npy"


def main():
    from matplotlib import cbook

    src = cbook.get_sample_data("jacksboro_fault_dem.npz")  # an NpzFile, already open
    z = np.asarray(src["elevation"])
    # the source's first row is the northern edge (its ymin field is the larger latitude):
    # flip so that rows run along +y (south to north)
    z = z[::-1][ROWS, COLS].astype(np.int16)
    np.save(OUT, z)
    print(f"{OUT.name}: {z.shape[0]} x {z.shape[1]} posts, {z.min()}..{z.max()} m")


if __name__ == "__main__":
    main()
