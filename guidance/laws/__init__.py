"""In-flight guidance laws, one module each, and the registry that names them.

:data:`REGISTRY` maps the names of ``guidance.time_to_go`` in a mission file to the function that
prepares the law before launch:

``"planned"`` (:mod:`~hopmission.guidance.laws.planned`, the default)
    plan the minimum-effort hop and follow it, GENEX feedback (:class:`PlannedLaw`);
``"min_effort"``, ``"range"`` (:mod:`~hopmission.guidance.laws.genex`)
    the paper's GENEX toward the aim with that time-to-go estimator (:class:`GenexLaw`).

A prepare function is called as ``prepare(hop, g, *, speed, settings, thruster, plan)`` (a
:class:`~hopmission.guidance.launch.Hop`, gravity and launch speed in SI units, the
:class:`~hopmission.guidance.laws.base.LawSettings`, the
:class:`~hopmission.guidance.thruster.Thruster`, and ``plan`` a
:class:`~hopmission.guidance.plan.HopPlan` of this hop made beforehand, or None) and returns a
law (:mod:`hopmission.guidance.laws.base`: what a law provides).
:func:`hopmission.guidance.prepare_hop`, the mission schema and the dispersion campaign all read
:data:`REGISTRY`, so a new law is its module and one entry here.
"""

from .base import BatchedLaw, Command, Law, LawSettings, default_time_floor
from .genex import BatchedGenexLaw, GenexLaw, prepare_min_effort, prepare_range
from .planned import PLAN_ACCEL_MARGIN, BatchedPlannedLaw, PlannedLaw
from .planned import prepare as prepare_planned

__all__ = [
    "REGISTRY",
    "Command",
    "Law",
    "BatchedLaw",
    "LawSettings",
    "PlannedLaw",
    "BatchedPlannedLaw",
    "GenexLaw",
    "BatchedGenexLaw",
    "default_time_floor",
    "PLAN_ACCEL_MARGIN",
]

REGISTRY = {
    "planned": prepare_planned,
    "min_effort": prepare_min_effort,
    "range": prepare_range,
}
"""Name (``guidance.time_to_go``) → the function that prepares that law before launch."""
