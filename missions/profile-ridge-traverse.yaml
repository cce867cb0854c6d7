# A traverse on Europa along a 300 m section across two icy ridges: 9 hops of 24-34 m.
# The ground is a vertical profile (the paper's polyline, section 2) running from (0, 0) at a
# heading of 30° (toward east-north-east), extruded 40 m to either side; waypoints wander up
# to 6 m off the section line. Slopes are mostly below 15°, with steeper flanks of 22°, 30°
# and 27° on the ridges. Restitution changes per segment: icy ridges 0.75-0.85, frosty
# regolith in the hollows 0.4-0.5.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: profile-ridge-traverse
description: "Europa, g = 1.315 m/s²: 9 hops along a two-ridge profile, per-segment restitution"
gravity: 1.315
terrain:
  type: profile
  origin: [0, 0]
  heading_deg: 30
  half_width: 40
  # [s, z]: distance along the section (m), height (m); 20 stations, 19 segments
  stations:
    - [-20, 0]
    - [0, 0]
    - [20, 0.5]
    - [40, 2]
    - [55, 5]
    - [65, 9]       # 21.8° flank
    - [72, 13]      # 29.7° flank
    - [80, 14]      # first crest
    - [95, 13.5]
    - [110, 10]
    - [125, 6]
    - [140, 5]      # hollow
    - [160, 5.5]
    - [180, 8]
    - [195, 12]
    - [205, 17]     # 26.6° flank
    - [215, 18]     # second crest
    - [230, 16]
    - [250, 14]
    - [280, 13.5]
  # one value per segment (19), from s = -20 onward
  restitution: [0.45, 0.45, 0.5, 0.55, 0.7, 0.8, 0.85, 0.8, 0.6, 0.5,
                0.4, 0.4, 0.45, 0.55, 0.75, 0.85, 0.8, 0.6, 0.5]
robot:
  launch_angle_deg: 50
  launch_speed: ballistic
  thruster_elevation_deg: [-60, 120]
guidance:
  order: 2
  time_to_go: min_effort
bounce:
  model: specular
  stop_speed: 0.6
  max_bounces: 60
planner:
  impact_angle_deg: auto
  impact_angle_range_deg: [-90, -25]
  candidates: 15
  aim: waypoint
  max_landing_slope_deg: 20
  routing: auto
waypoints:
  - {at: [1.73, 1.0], label: start}
  - [21.38, 16.96]
  - [44.8, 22.4]
  - {at: [70.88, 43.23], label: "first crest"}
  - [96.53, 48.8]
  - {at: [117.78, 68.0], label: hollow}
  - [138.66, 85.83]
  - [163.81, 92.27]
  - {at: [185.56, 110.6], label: "second crest"}
  - [214.18, 119.04]

# Regression expectations (`pytest missions/`).
expect:
  max_miss: 0.05
  max_impact_angle_error: 0.5
  max_drift: 20.0
  max_control_effort: 8.0
