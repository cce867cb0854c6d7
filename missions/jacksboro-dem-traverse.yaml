# A traverse over REAL elevation data: 7 hops of 15-31 m across the USGS digital elevation
# model of the Jacksboro fault region (Tennessee), shipped with matplotlib as sample data.
# data/jacksboro-dem.npy (paths here are relative to this file, as the loader reads them)
# holds 160 x 200 of its 3 arc-second posts (int16 metres; made once by
# data/convert_jacksboro.py, which states the source window). Here the grid is scaled to a
# small lunar site: 1 m cells (the posts are ~75 m x ~93 m apart) and heights x 0.012, which
# keeps the real slopes within ~30 %: median 11°, 10 % above 23°,
# steepest 34°. Lunar gravity; one restitution for the regolith.
# The planner chooses aim and γ_f per hop so that the robot comes to rest on its waypoint,
# and with `dispersions:` it minimises the 95th percentile of the final error over them.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: jacksboro-dem-traverse
description: "Real DEM (USGS, Jacksboro fault) scaled to a lunar site: 7 pinpoint hops"
seed: 3
gravity: 1.62
terrain:
  type: heightmap
  file: data/jacksboro-dem.npy
  cell_size: 1.0
  origin: [0, 0]
  z_scale: 0.012
  restitution: 0.5
robot:
  launch_angle_deg: 55
  launch_speed: ballistic
  max_lateral_accel: 2.5
guidance:
  order: 0
bounce:
  model: specular
  stop_speed: 0.5
  max_bounces: 50
dispersions:                # `hopmission montecarlo`: standard deviations of the errors
  launch_angle_deg: 1.0
  launch_heading_deg: 0.5
  launch_speed: 0.05        # m/s
  restitution: 0.03
  start_position: 0.05      # m
  thrust_scale: 0.03        # 3 %
  terrain_height: 0.1       # m: the map's own vertical error, scaled like its heights
planner:
  impact_angle_deg: auto
  impact_angle_range_deg: [-85, -35]
  aim: compensate
  max_landing_slope_deg: 25
  routing: auto
  approach: auto            # a short last hop, climbing, where a waypoint would settle widely
waypoints:
  - {at: [65, 121], label: lander}
  - [75, 136]
  - [94, 124]
  - {at: [105, 95], label: "fault scarp foot"}
  - [133, 89]
  - [146, 81]
  - [149, 54]
  - {at: [132, 32], label: "south ridge"}

# Regression expectations (`pytest missions/`): every hop comes to rest within 0.3 m of its
# waypoint although the bounces carry it several metres.
expect:
  max_final_error: 0.3
  max_miss: 0.05
  max_impact_angle_error: 0.5
