"""Navigation: fly a hop on its estimated state.

Sensors (:mod:`.sensors`: IMU, beacon fixes, altimeter), an extended Kalman filter
(:mod:`.ekf`), the thruster's realisation of the lateral command through the believed attitude
(:mod:`.thrust`) and the navigated flight driver (:mod:`.flight`) with the knowledge the robot
carries from hop to hop. Settings in :mod:`.settings` (light: a mission file reads them without
loading the numerics).
"""

# The names are imported on first use (PEP 562), as in hopmission.guidance.
_SUBMODULE = {
    **dict.fromkeys(("N_STATE", "nees"), "ekf"),
    **dict.fromkeys(("Innovation", "NavFlight", "NavKnowledge", "fly_navigated",
                     "fly_navigated_batch", "initial_knowledge", "settle_knowledge"), "flight"),
    **dict.fromkeys(("AltimeterModel", "BeaconModel", "ImuModel", "NavSettings",
                     "ThrusterModel"), "settings"),
    **dict.fromkeys(("realise_thrust", "thrust_tilt"), "thrust"),
}

__all__ = [
    "N_STATE",
    "nees",
    "Innovation",
    "NavFlight",
    "NavKnowledge",
    "fly_navigated",
    "fly_navigated_batch",
    "initial_knowledge",
    "settle_knowledge",
    "AltimeterModel",
    "BeaconModel",
    "ImuModel",
    "NavSettings",
    "ThrusterModel",
    "realise_thrust",
    "thrust_tilt",
]


def __getattr__(name):
    try:
        module = _SUBMODULE[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    import importlib

    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_SUBMODULE))
