# Real terrain from a GeoTIFF: 3 hops of 410-430 m across the USGS digital elevation model of
# the Jacksboro fault region (Tennessee), waypoints in map coordinates (UTM zone 16N, metres).
# Source: the USGS DEM shipped with matplotlib as sample data (US public domain), 3 arc-second
# posts in longitude/latitude; ../data/jacksboro-dem.npy (paths here are relative to this
# file, as the loader reads them) holds 160 x 200 of them (../data/convert_jacksboro.py).
# ../data/make_jacksboro_tif.py cut it once into ../data/jacksboro-utm16n.tif: reprojected by
# GDAL (bilinear) onto 80 m cells of WGS 84 / UTM zone 16N (EPSG:32616, a real projected
# geotransform), float32 metres, no-data -9999 in the corners the turned footprint leaves
# empty. Scaling: none; the heights and slopes are the
# real ones (median 10°, 99 % below 26°), flown under lunar gravity as if the site were lunar.
# Only the window around the waypoints is read (the default: 1.28 km, 16 cells, around them).
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: jacksboro-geotiff-traverse
description: "A GeoTIFF DEM (USGS, Jacksboro, UTM 16N) read through GDAL: 3 hops in map coordinates"
gravity: 1.62
terrain:
  type: heightmap
  file: ../data/jacksboro-utm16n.tif
  coordinates: map          # waypoints are UTM eastings and northings (the raster's CRS)
  restitution: 0.5
robot:
  launch_angle_deg: 55
bounce:
  stop_speed: 0.5
planner:
  objective: nominal
  aim: compensate           # come to rest on each waypoint despite 70-170 m of bouncing
  max_landing_slope_deg: 25
waypoints:
  - {at: [748000, 4052000], label: lander}
  - [748300, 4052300]
  - {at: [748700, 4052200], label: "valley floor"}
  - [749000, 4052500]

# Regression expectations (`pytest missions/`): every hop lands within 5 cm of its aim, at
# its commanded impact angle, and comes to rest within 0.1 m of its waypoint.
expect:
  max_miss: 0.05
  max_impact_angle_error: 0.5
  max_final_error: 0.1
