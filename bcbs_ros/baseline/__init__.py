"""Reference solvers to measure BCBS against (optional ``bench`` extra, not a runtime dependency).

:mod:`.collocation` is a Gauss pseudospectral (Legendre-Gauss) direct-collocation solver
with CasADi + IPOPT for exactly the problem :func:`bcbs_ros.core.solver.solve` solves.
CasADi is imported lazily inside the solve call, so ``import bcbs_ros.baseline`` works
without it.
"""
from .collocation import (
    DEFAULT_COLLOCATION_NODES,
    WARM_START_IPOPT_OPTIONS,
    BaselineStatus,
    CollocationReport,
    CollocationResult,
    CollocationTrajectory,
    collocation_guess,
    gauss_nodes,
    solve_collocation,
    solve_collocation_refined,
    straight_line_guess,
    verify_collocation,
)

__all__ = [
    "DEFAULT_COLLOCATION_NODES", "WARM_START_IPOPT_OPTIONS", "BaselineStatus", "CollocationReport",
    "CollocationResult", "CollocationTrajectory", "collocation_guess", "gauss_nodes", "solve_collocation",
    "solve_collocation_refined", "straight_line_guess",
    "verify_collocation",
]
