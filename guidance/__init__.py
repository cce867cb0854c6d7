"""Guidance for one thruster-assisted hop (pure numerical code: SI units, radians).

Knows nothing of missions, YAML or Rerun. The ground is a callable ``height(x, y)``.

Main entry points
-----------------
fly_hop
    Plan, launch and fly one hop; returns a :class:`Flight`.
prepare_hop, fly
    The same in two steps: the pre-launch plan (an in-flight law) and the closed-loop flight
    from any state.
Hop, Launch, LawSettings, Thruster, Surface, Solver
    What they take: the hop, how it is launched, the law's settings, the thruster, gravity and
    the ground, the integrator's settings.
plan_hop
    The minimum-effort hop (:class:`HopPlan`) the default law follows.
PlannedLaw, GenexLaw
    The in-flight laws (:mod:`hopmission.guidance.laws`: what a law provides, and the registry
    ``laws.REGISTRY`` of the names ``guidance.time_to_go`` takes).
genex_command, gains, predicted_effort
    The GENEX command of Mondal & Upadhyay (2024), section 3.1, vectorized.
fly_navigated, NavSettings
    The hop flown on its estimated state: sensors, an extended Kalman filter and the thruster's
    realisation through the believed attitude (:mod:`hopmission.guidance.navigation`).
"""

# The names are imported on first use (PEP 562), so that importing a light submodule
# (``hopmission.guidance.errors`` for the exception) does not load the flight code and scipy.
from .lazy import lazy_names

_SUBMODULE = {
    "InfeasibleHop": "errors",
    **dict.fromkeys(("Flight", "FlightEnd", "Solver", "Surface", "fly", "fly_hop",
                     "launch_speed_for", "prepare_hop"), "flight"),
    **dict.fromkeys(("direction", "flight_path_angles", "hop_frame", "lateral_components",
                     "velocity_frame"), "frames"),
    **dict.fromkeys(("Gains", "gains", "genex_command", "predicted_effort",
                     "zero_effort_errors"), "genex"),
    **dict.fromkeys(("Hop", "Launch", "ballistic_launch_speed", "hop_geometry",
                     "launch_velocity", "seed_launch_speed"), "launch"),
    **dict.fromkeys(("Command", "GenexLaw", "LawSettings", "PlannedLaw"), "laws"),
    **dict.fromkeys(("NavSettings", "fly_navigated"), "navigation"),
    **dict.fromkeys(("HopPlan", "HopToPlan", "PlanSettings", "plan_hop"), "plan"),
    **dict.fromkeys(("Thruster", "attitude_correction", "thruster_direction"), "thruster"),
    **dict.fromkeys(("min_effort_time_to_go", "range_over_speed"), "time_to_go"),
}


__getattr__, __dir__ = lazy_names(__name__, {n: f".{m}" for n, m in _SUBMODULE.items()},
                                   globals())



__all__ = [
    "InfeasibleHop",
    "Flight",
    "FlightEnd",
    "Solver",
    "Surface",
    "fly",
    "fly_hop",
    "prepare_hop",
    "launch_speed_for",
    "direction",
    "flight_path_angles",
    "hop_frame",
    "lateral_components",
    "velocity_frame",
    "Gains",
    "gains",
    "genex_command",
    "predicted_effort",
    "zero_effort_errors",
    "Hop",
    "Launch",
    "ballistic_launch_speed",
    "hop_geometry",
    "launch_velocity",
    "seed_launch_speed",
    "Command",
    "GenexLaw",
    "LawSettings",
    "PlannedLaw",
    "NavSettings",
    "fly_navigated",
    "HopPlan",
    "HopToPlan",
    "PlanSettings",
    "plan_hop",
    "Thruster",
    "attitude_correction",
    "thruster_direction",
    "min_effort_time_to_go",
    "range_over_speed",
]
