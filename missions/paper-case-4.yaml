# Mondal & Upadhyay (2024), section 5.4, Figures 13-15: "Landing on same slope with
# different γ_f". One incline; four commanded impact angles (the variants).
#
# Stated in the paper (section 5): g = 0.5 g_e = 4.9 m/s²; μ = 0.6; start (30, 20, 0) m;
#   target (50, 50, 3) m on the incline; launch speed from the section-5 formula
#   (launch_speed: seed); bouncing stopped below 1 m/s; γ_f = -90, -70, -50, -30°; with
#   γ_f = -90° the robot bounces backwards down the slope onto flat ground.
# Not stated, and the reading chosen (see docs/missions.md):
#   β = 15°: section 5.4 does not give the slope. 15° is the middle slope of case 3, and it
#     is the one that matches the text: with the section-2.1 rule the bounce angle is
#     -γ_f + β, so at γ_f = -70° it is 85° ("reaches almost near 90°"), above 90° (backwards)
#     at γ_f = -90° and forward for γ_f > -70° (5° would give 75° at -70°, 25° would give 95°).
#     Specular reflection gives 2β - γ_f: 100°, 120°, 80°, 60° -- the same picture.
#   γ_i = 70°: not given either; case 4 continues case 3 (same start, target and slope
#     family), whose γ_i is 70°.
#   The ground is case 3's profile for β = 15°: flat z = 0 from s = -30 to the foot
#     s0 = D - 3 / tan 15° = 24.859 m, the incline through (50, 50, 3) up to 5 m past the
#     target (s1 = D + 5, z1 = 3 + 5 tan 15°), then flat on top to s = 120 (D = 36.0555 m).
#   GENEX order n = 0; time to go: planned; bounce model specular (bounce.model: seed is the
#   paper's rule); no thruster limits; at most 50 bounces; no routing.
#   The base mission (without variants) is the γ_f = -70° curve.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: paper-case-4
description: "Section 5.4: β = 15°, γ_i = 70°, γ_f = -90/-70/-50/-30° (Figures 13-15)"
gravity: {earth_fraction: 0.5}
terrain:
  type: profile
  origin: [30, 20]
  toward: [50, 50]
  half_width: 50
  stations:
    - [-30, 0]
    - [24.85936033193326, 0]
    - [41.05551275463989, 4.339745962155614]
    - [120, 4.339745962155614]
  restitution: 0.6
robot:
  launch_angle_deg: 70
  launch_speed: seed
guidance:
  order: 0
  time_to_go: planned
bounce:
  model: specular
  stop_speed: 1.0
  max_bounces: 50
planner:
  impact_angle_deg: -70
  aim: waypoint
  routing: off
waypoints:
  - [30, 20, 0]
  - [50, 50, 3]
# Regression expectations (checked by `pytest missions/`): the acceptance accuracy of the
# guidance (miss < 5 cm, impact angle within 0.5°) and the drift the physics gives for each
# curve (measured with `hopmission plan`, bound = measured + a few per cent).
expect:
  max_miss: 0.05
  max_impact_angle_error: 0.5
variants:
  - {label: "gamma_f=-90", planner: {impact_angle_deg: -90}, expect: {max_drift: 26.5}}
  - {label: "gamma_f=-70", planner: {impact_angle_deg: -70}, expect: {max_drift: 19.5}}
  - {label: "gamma_f=-50", planner: {impact_angle_deg: -50}, expect: {max_drift: 8.6}}
  - {label: "gamma_f=-30", planner: {impact_angle_deg: -30}, expect: {max_drift: 21.5}}
