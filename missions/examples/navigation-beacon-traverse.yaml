# Navigation demo: a four-hop traverse on lunar flat ground flown on the robot's ESTIMATED
# state (navigation: section). The robot carries a MEMS-grade IMU; its thruster is pointed with
# the attitude it believes it has (0.5° 1σ alignment error, 180°/s slew limit, 5 m/s² thrust).
# The lander at the start is a beacon (range, azimuth, elevation) the robot sees in flight at
# 2 Hz and takes 20 fixes of at rest after each settle.
#   variant "beacon":   IMU + beacon fixes: the start of each hop is reset at rest
#   variant "imu-only": no beacon: the landing's navigation error carries to the next start
# Impacts at -65° on soft ground (μ = 0.3) keep the bounce drift near 1 m. Without the beacon
# the landing misses grow from hop to hop (each start is known only as well as the previous
# settle point was estimated); with it they stay near the in-flight fix accuracy. Errors and
# noise are drawn from the mission seed; nav_miss in the JSON is the landing displacement
# against the same hop flown on the true state.
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: navigation-beacon-traverse
description: "A traverse flown on the estimated state: IMU only against IMU + lander beacon"
seed: 7
gravity: 1.62
terrain:
  type: flat
  z: 0.0
  restitution: 0.3
robot:
  launch_angle_deg: 55
  launch_speed: ballistic
guidance:
  order: 0
  time_to_go: planned
planner:
  impact_angle_deg: -65
  aim: waypoint
  routing: off
navigation:
  imu:
    rate: 50                 # Hz: the guidance loop runs at the IMU rate
    accel_noise: 0.002       # m/s/√s (velocity random walk)
    accel_bias: 0.005        # m/s², 1σ at power-on
    accel_bias_walk: 0.0001  # m/s²/√s
    gyro_noise_deg: 0.01     # deg/√s (angle random walk)
    gyro_bias_deg: 0.003     # deg/s, 1σ
  thruster:
    attitude_error_deg: 0.5  # 1σ per axis at the first launch
    slew_rate_deg: 180
    max_accel: 5.0
  beacon:
    position: [0, 0, 1.5]    # on the lander's mast
    rate: 2
    range_noise: 0.05
    bearing_noise_deg: 0.2
    rest_fixes: 20
  position_sigma: 0.02       # m: the first start, surveyed from the lander
  launch_velocity_sigma: 0.01
waypoints:
  - [2, 0]
  - [16, 6]
  - [30, 14]
  - [44, 18]
  - [56, 28]
# Regression bounds (measured with `hopmission plan`, plus margin).
expect:
  max_final_error: 1.6
  max_miss: 0.45
variants:
  - {label: beacon, expect: {max_miss: 0.2}}
  - {label: imu-only, navigation: {beacon: null}}
