"""Reference solvers to measure BCBS against (optional ``bench`` extra, not a runtime dependency).

A Gauss pseudospectral (Legendre-Gauss) direct-collocation solver with CasADi + IPOPT for
exactly the problem :func:`bcbs_ros.core.solver.solve` solves, in rooms by concept:
:mod:`.lg` (nodes and Lagrange operators), :mod:`.seeds` (starting points),
:mod:`.collocation` (the transcription and the solve), :mod:`.results` (what it returns,
:class:`CollocationStats` included) and :mod:`.verification` (the dense judge). CasADi is
imported lazily inside the solve call, so ``import bcbs_ros.baseline`` works without it.
"""
from .collocation import WARM_START_IPOPT_OPTIONS, solve_collocation, solve_collocation_refined
from .lg import DEFAULT_COLLOCATION_NODES, gauss_nodes
from .results import BaselineStatus, CollocationReport, CollocationResult, CollocationStats, CollocationTrajectory
from .seeds import collocation_guess, straight_line_guess
from .verification import verify_collocation

__all__ = [
    "DEFAULT_COLLOCATION_NODES", "WARM_START_IPOPT_OPTIONS", "BaselineStatus", "CollocationReport",
    "CollocationResult", "CollocationStats", "CollocationTrajectory", "collocation_guess", "gauss_nodes",
    "solve_collocation", "solve_collocation_refined", "straight_line_guess",
    "verify_collocation",
]
