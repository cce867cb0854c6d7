# Mondal & Upadhyay (2024), section 5.1, Figures 4-6: "Different γ_f and the same γ_i".
# Flat ground; one launch angle; three commanded impact angles (the variants).
#
# Stated in the paper (section 5): g = eff * g_e with eff = 0.5 and g_e = 9.8 m/s²; μ = 0.6;
#   start (30, 20, 0) m; target (50, 50, 0) m on flat ground; launch speed from
#   V = sqrt(d g cos²β / (2 cos γ_i sin γ_i)) (robot.launch_speed: seed; β = 0 here);
#   bouncing stopped below 1 m/s; γ_f = -90, -60, -30°.
# Not stated, and the reading chosen (see docs/missions.md):
#   γ_i = 50°: section 5.1 gives no launch angle. 50° is the middle of the case-2 set
#     (30/50/70°), the default of this mission format, and the launch of the JSON example in
#     the README's JSON example (50°, 13.39 m/s, which is exactly the seed formula for this hop).
#   GENEX order n = 0 (the paper derives K1, K2 for general n and never gives the value used);
#     time to go: the planned one (the paper does not say how T is obtained).
#   Bounce model: specular about the patch normal, speed × μ; on flat ground this is the
#     section-2.1 rule exactly.
#   No thruster saturation and no cable-actuation limits (section 5 assumes the attitude is
#     corrected, so u_v is always available); at most 50 bounces; no routing (direct hop).
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: paper-case-1
description: "Section 5.1: flat ground, γ_i = 50°, γ_f = -90/-60/-30° (Figures 4-6)"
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
  impact_angle_deg: -90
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
  - {label: "gamma_f=-90", planner: {impact_angle_deg: -90}, expect: {max_drift: 0.05}}
  - {label: "gamma_f=-60", planner: {impact_angle_deg: -60}, expect: {max_drift: 18.0}}
  - {label: "gamma_f=-30", planner: {impact_angle_deg: -30}, expect: {max_drift: 18.0}}
