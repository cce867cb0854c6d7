# Mondal & Upadhyay (2024), section 5.3, Figures 10-12: "Slope of landing surface varies".
# γ_i = 70°, γ_f = -60° fixed; landing on inclines of β = 5, 15, 25° (the variants).
#
# Stated in the paper (section 5): g = 0.5 g_e = 4.9 m/s²; μ = 0.6; start (30, 20, 0) m;
#   target (50, 50, 3) m "for an inclined surface"; launch speed from
#   V = sqrt(d g cos²β / (2 cos γ_i sin γ_i)) with β the landing slope (launch_speed: seed);
#   bouncing stopped below 1 m/s; γ_i = 70°, γ_f = -60°; β = 5, 15, 25°.
# Not stated, and the reading chosen (see docs/missions.md):
#   The shape of the ground. Read as the paper's vertical polyline (section 2) along the hop:
#   a profile from origin (30, 20) toward (50, 50), distance s along it. The target is at
#   s = D = sqrt(20² + 30²) = 36.0555 m. Flat at z = 0 from s = -30 (behind the start, room
#   for backward bounces) to the foot of the incline s0 = D - 3 / tan β; the incline of slope
#   β passes through (50, 50, 3) and continues 5 m past the target, to s1 = D + 5 at
#   z1 = 3 + 5 tan β; then flat on top to s = 120. So backward bounces run down onto flat
#   ground, as in Figure 13. The start (s = 0) is on the flat for every β (s0 = 1.77 m for 5°).
#   Numbers below are these expressions to 16 digits. The ground extends 50 m either side.
#   μ = 0.6 on every segment. The base mission (without variants) is the β = 15° one.
#   GENEX order n = 0; time to go: planned. Bounce model: specular about the patch normal
#   (the paper's section-2.1 rule, adding/subtracting β to the bounce angle, is
#   bounce.model: seed). No thruster limits; at most 50 bounces; no routing.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: paper-case-3
description: "Section 5.3: γ_i = 70°, γ_f = -60°, landing on inclines of 5/15/25° (Figures 10-12)"
gravity: {earth_fraction: 0.5}
terrain:
  type: profile
  origin: [30, 20]
  toward: [50, 50]
  half_width: 50
  # [s, z]: flat, foot of the incline (s0, 0), top (D + 5, 3 + 5 tan β), flat on top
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
  impact_angle_deg: -60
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
  - label: "beta=5"
    expect: {max_drift: 18.0}
    terrain:
      stations:
        - [-30, 0]
        - [1.7653558463558667, 0]
        - [41.05551275463989, 3.43744331762962]
        - [120, 3.43744331762962]
  - label: "beta=15"
    expect: {max_drift: 13.6}
    terrain:
      stations:
        - [-30, 0]
        - [24.85936033193326, 0]
        - [41.05551275463989, 4.339745962155614]
        - [120, 4.339745962155614]
  - label: "beta=25"
    expect: {max_drift: 17.0}
    terrain:
      stations:
        - [-30, 0]
        - [29.621991993111216, 0]
        - [41.05551275463989, 5.3315382907749935]
        - [120, 5.3315382907749935]
