# A lunar traverse: 8 hops of 27-35 m across a rolling mare heightmap with two craters.
# Terrain (paths here are relative to this file, as the loader reads them):
# data/lunar-site.npy (91 x 131 heights, 2 m cells, element [0, 0] at
# (-10, -10), so x in [-10, 250] m and y in [-10, 170] m) with a restitution grid of the same
# shape, data/lunar-restitution.npy: 0.3-0.45 on fine regolith, up to ~0.7 on the
# rocky rims and ejecta. Slopes are mostly below 8°; the old crater at (95, 115) has ~30°
# walls and the fresh one at (175, 35) ~45°. Regenerate both files with
# `python data/make_terrains.py` in this file's folder.
# The planner aims so that the settle point (after the bounces) is the waypoint.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: lunar-heightmap-traverse
description: "Moon, g = 1.62 m/s²: 8 hops over a heightmap with a varying restitution grid"
seed: 7
gravity: 1.62
terrain:
  type: heightmap
  file: data/lunar-site.npy
  cell_size: 2.0
  origin: [-10, -10]
  z_scale: 1.0
  restitution: data/lunar-restitution.npy
robot:
  launch_angle_deg: 55
  launch_speed: ballistic
  max_lateral_accel: 2.0
guidance:
  order: 0
bounce:
  model: specular
  stop_speed: 0.5
  max_bounces: 50
planner:
  impact_angle_deg: auto
  impact_angle_range_deg: [-85, -35]
  candidates: 11
  aim: compensate
  max_landing_slope_deg: 25
  routing: auto
waypoints:
  - {at: [10, 20], label: lander}
  - [35, 30]
  - [62, 45]
  - [88, 68]
  - {at: [120, 80], label: "south of the old crater"}
  - [150, 95]
  - {at: [175, 75], impact_angle_deg: -75, label: "between the craters"}
  - [200, 60]
  - {at: [225, 45], label: "east rim survey"}

# Regression expectations (`pytest missions/`): with aim compensation every hop settles
# within 0.3 m of its waypoint although the bounces carry it up to ~3.7 m.
expect:
  max_final_error: 0.3
  max_miss: 0.05
  max_impact_angle_error: 0.5
  max_control_effort: 5.0

# Launch errors for `hopmission montecarlo` (standard deviations; `plan --seed <run seed>`
# replays one run): 2 % of the ~7 m/s launch speed.
dispersions:
  launch_angle_deg: 1.0
  launch_heading_deg: 0.5
  launch_speed: 0.15
