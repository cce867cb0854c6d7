# Routing demo: the direct hop from (10, 10) to (70, 10) crosses a 30 m ridge along x = 40
# (from y = 0 to y = 30). A 45° ballistic arc over those 60 m rises only 15 m, so the direct
# hop cannot be flown; the ridge ends at y = 30, and with planner.routing: auto the planner
# goes around it through intermediate landing sites north of its end (e.g. near (40, 50)).
# Lunar gravity; survey points on a 10 m grid (the ridge flanks are 70-77°, not landing sites).
hopmission: 1               # mission-format version; also marks the file for the pytest plugin
name: route-around-ridge
description: "Routing demo: a ridge higher than the ballistic arc blocks the direct hop"
gravity: 1.62
terrain:
  type: points
  points:   # rows of constant y; the ridge is z = 30 at x = 40, y <= 30
    - [0, 0, 0]
    - [10, 0, 0]
    - [20, 0, 0]
    - [30, 0, 0]
    - [40, 0, 30]
    - [50, 0, 0]
    - [60, 0, 0]
    - [70, 0, 0]
    - [80, 0, 0]
    - [0, 10, 0]
    - [10, 10, 0]
    - [20, 10, 0]
    - [30, 10, 0]
    - [40, 10, 30]
    - [50, 10, 0]
    - [60, 10, 0]
    - [70, 10, 0]
    - [80, 10, 0]
    - [0, 20, 0]
    - [10, 20, 0]
    - [20, 20, 0]
    - [30, 20, 0]
    - [40, 20, 30]
    - [50, 20, 0]
    - [60, 20, 0]
    - [70, 20, 0]
    - [80, 20, 0]
    - [0, 30, 0]
    - [10, 30, 0]
    - [20, 30, 0]
    - [30, 30, 0]
    - [40, 30, 30]
    - [50, 30, 0]
    - [60, 30, 0]
    - [70, 30, 0]
    - [80, 30, 0]
    - [0, 40, 0]
    - [10, 40, 0]
    - [20, 40, 0]
    - [30, 40, 0]
    - [40, 40, 0]
    - [50, 40, 0]
    - [60, 40, 0]
    - [70, 40, 0]
    - [80, 40, 0]
    - [0, 50, 0]
    - [10, 50, 0]
    - [20, 50, 0]
    - [30, 50, 0]
    - [40, 50, 0]
    - [50, 50, 0]
    - [60, 50, 0]
    - [70, 50, 0]
    - [80, 50, 0]
    - [0, 60, 0]
    - [10, 60, 0]
    - [20, 60, 0]
    - [30, 60, 0]
    - [40, 60, 0]
    - [50, 60, 0]
    - [60, 60, 0]
    - [70, 60, 0]
    - [80, 60, 0]
  restitution: 0.5
robot:
  launch_angle_deg: 45
  launch_speed: ballistic
  max_launch_speed: 12.0
bounce:
  model: specular
  stop_speed: 0.5
planner:
  impact_angle_deg: auto
  max_landing_slope_deg: 30
  routing: auto
waypoints:
  - {at: [10, 10], label: west of the ridge}
  - {at: [70, 10], label: east of the ridge}

# Regression expectations (`pytest missions/`): every routed hop lands on its aim.
expect:
  max_miss: 0.05
  max_impact_angle_error: 0.5
  max_final_error: 3.0
