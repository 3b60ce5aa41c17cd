"""Numerical core of bcbs_ros: numpy and scipy only (and PyYAML in :mod:`.scenario`, which
reads scenario files), no ROS, no I/O at import time.

Data flow: :class:`Problem` -> :func:`solve` (:mod:`.solver`) -> :class:`PlanResult`
(verified by :mod:`.verify`, no-fly zones in :mod:`.zones`, counters in :class:`SolveStats`) -> :class:`.plan.FleetPlan`,
the plan as data that the planner publishes and each follower flies
(:meth:`.plan.UavFlight.state_at`: the curve, then the loiter circle); a trigger as data
is :class:`.trigger.ReplanRequest`.
"""
from .boundary import BoundaryState
from .errors import BcbsError, InvalidInputError, PlanFormatError, ScenarioError
from .problem import DEFAULT_DEGREE, DEFAULT_NODES, DEFAULT_SEPARATION_M, Problem, UavSpec
from .result import ConstraintCheck, PlanResult, SeparationCertificate, SolveStatus, VerificationReport
from .stats import SolveStats
from .vehicle import Vehicle
from .zones import NoFlyZone, ZoneCertificate

__all__ = [
    "BoundaryState", "BcbsError", "InvalidInputError", "PlanFormatError", "ScenarioError",
    "DEFAULT_DEGREE", "DEFAULT_NODES", "DEFAULT_SEPARATION_M", "Problem", "UavSpec",
    "ConstraintCheck", "PlanResult", "SeparationCertificate", "SolveStatus",
    "VerificationReport", "SolveStats", "Vehicle", "NoFlyZone", "ZoneCertificate",
]
