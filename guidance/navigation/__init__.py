"""Navigation: fly a hop on its estimated state.

Sensors (:mod:`.sensors`: IMU, beacon fixes, altimeter), an extended Kalman filter
(:mod:`.ekf`), the thruster's realisation of the lateral command through the believed attitude
(:mod:`.thrust`) and the navigated flight driver (:mod:`.flight`) with the knowledge the robot
carries from hop to hop. Settings in :mod:`.settings` (light: a mission file reads them without
loading the numerics).
"""

# The names are imported on first use (PEP 562), as in hopmission.guidance.
from ..lazy import lazy_names

_SUBMODULE = {
    **dict.fromkeys(("N_STATE", "nees"), "ekf"),
    **dict.fromkeys(("Innovation", "Launches", "NavBatch", "NavFlight", "NavKnowledge",
                     "NavOptions", "fly_navigated",
                     "fly_navigated_batch", "fly_navigated_runs", "generators",
                     "initial_knowledge", "initial_knowledge_batch", "settle_knowledge",
                     "settle_knowledge_batch"), "flight"),
    **dict.fromkeys(("AltimeterModel", "BeaconModel", "ImuModel", "NavSettings",
                     "ThrusterModel"), "settings"),
    **dict.fromkeys(("realise_thrust", "thrust_tilt"), "thrust"),
}

__all__ = [
    "N_STATE",
    "nees",
    "Innovation",
    "Launches",
    "NavBatch",
    "NavFlight",
    "NavKnowledge",
    "NavOptions",
    "fly_navigated",
    "fly_navigated_batch",
    "fly_navigated_runs",
    "generators",
    "initial_knowledge",
    "initial_knowledge_batch",
    "settle_knowledge",
    "settle_knowledge_batch",
    "AltimeterModel",
    "BeaconModel",
    "ImuModel",
    "NavSettings",
    "ThrusterModel",
    "realise_thrust",
    "thrust_tilt",
]


__getattr__, __dir__ = lazy_names(__name__, {n: f".{m}" for n, m in _SUBMODULE.items()},
                                   globals())

