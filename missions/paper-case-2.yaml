# Mondal & Upadhyay (2024), section 5.2, Figures 7-9: "Different γ_i and same γ_f".
# Flat ground; γ_f = -60° fixed; three launch angles (the variants).
#
# Stated in the paper (section 5): g = 0.5 g_e = 4.9 m/s²; μ = 0.6; start (30, 20, 0) m;
#   target (50, 50, 0) m on flat ground; launch speed from the section-5 formula
#   (robot.launch_speed: seed, so the speed changes with γ_i); bouncing stopped below 1 m/s;
#   γ_i = 30, 50, 70°; γ_f = -60°.
# Not stated, and the reading chosen (see docs/missions.md):
#   GENEX order n = 0; time to go: planned.
#   Bounce model: specular (equal to the section-2.1 rule on flat ground).
#   No thruster saturation or cable limits; at most 50 bounces; no routing.
#   The base mission (without variants) is the γ_i = 50° curve.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: paper-case-2
description: "Section 5.2: flat ground, γ_f = -60°, γ_i = 30/50/70° (Figures 7-9)"
gravity: {earth_fraction: 0.5}
terrain:
  type: flat
  z: 0.0
  restitution: 0.6
robot:
  launch_angle_deg: 50
  launch_speed: seed
guidance:
  order: 0
  time_to_go: planned
bounce:
  model: specular
  stop_speed: 1.0
  max_bounces: 50
planner:
  impact_angle_deg: -60
  aim: waypoint
  routing: off
waypoints:
  - [30, 20, 0]
  - [50, 50, 0]
# Regression expectations (checked by `pytest missions/`): the acceptance accuracy of the
# guidance (miss < 5 cm, impact angle within 0.5°) and the drift the physics gives for each
# curve (measured with `hopmission plan`, bound = measured + a few per cent).
expect:
  max_miss: 0.05
  max_impact_angle_error: 0.5
variants:
  - {label: "gamma_i=30", robot: {launch_angle_deg: 30}, expect: {max_drift: 20.5}}
  - {label: "gamma_i=50", robot: {launch_angle_deg: 50}, expect: {max_drift: 18.0}}
  - {label: "gamma_i=70", robot: {launch_angle_deg: 70}, expect: {max_drift: 27.5}}
