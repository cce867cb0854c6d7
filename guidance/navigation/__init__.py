"""Navigation: fly a hop on its estimated state.

Sensors (:mod:`.sensors`: IMU, beacon fixes, altimeter), an extended Kalman filter
(:mod:`.ekf`), the thruster's realisation of the lateral command through the believed attitude
(:mod:`.thrust`) and the navigated flight driver (:mod:`.flight`) with the knowledge the robot
carries from hop to hop. Settings in :mod:`.settings`.
"""

from .ekf import N_STATE, nees
from .flight import (
    Innovation,
    NavFlight,
    NavKnowledge,
    fly_navigated,
    fly_navigated_batch,
    initial_knowledge,
    settle_knowledge,
)
from .settings import AltimeterModel, BeaconModel, ImuModel, NavSettings, ThrusterModel
from .thrust import realise_thrust, thrust_tilt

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
