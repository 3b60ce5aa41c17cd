"""What a solve returns: a frozen result with a status, and its verification report.

Numerical failure is a :class:`SolveStatus`, never an exception. A result is a
success only when the solver converged *and* :mod:`bcbs_ros.core.verify` found every
constraint satisfied on the dense grid *and* certified the separation for all t.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .stats import SolveStats


class SolveStatus(enum.Enum):
    """Outcome of a solve."""

    #: Converged and verified: dense check passed, separation certified for all t.
    CONVERGED = "converged"
    #: No feasible (verified) plan found: the optimiser reported infeasibility, or the
    #: best point it reached violates a constraint; see ``PlanResult.message``.
    INFEASIBLE = "infeasible"
    #: ``budget_s`` ran out before a verified plan was reached.
    BUDGET_EXCEEDED = "budget_exceeded"
    #: The request itself was refused (bad problem); nothing was solved.
    INVALID_INPUT = "invalid_input"
    #: Time on target: no plan at the problem's ``arrival_time_s``, which lies outside the
    #: feasible range found (``PlanResult.feasible_range_s``).
    ARRIVAL_TIME_INFEASIBLE = "arrival_time_infeasible"


@dataclass(frozen=True)
class ConstraintCheck:
    """One path constraint, worst case over the dense grid of every UAV.

    Attributes
    ----------
    name : e.g. ``"speed_max"``; see ``verify.CONSTRAINT_NAMES``.
    unit : unit of ``limit`` and ``worst_value`` (``"m/s"``, ``"rad"``, ``"N"``, ...).
    limit : the bound, in ``unit``.
    worst_value : the value closest to (or furthest past) the bound, in ``unit``.
    margin : distance to the bound in ``unit``; >= 0 satisfied, < 0 violated by -margin.
    uav_id : which UAV the worst value belongs to.
    t_s : time of the worst value from the plan epoch, s.
    """

    name: str
    unit: str
    limit: float
    worst_value: float
    margin: float
    uav_id: str
    t_s: float

    @property
    def violation(self) -> float:
        """max(0, -margin), in ``unit``."""
        return max(0.0, -self.margin)


#: Width of the separation bracket a certificate refines to, m (the fleet's and the one
#: against committed flights).
CERTIFICATE_TOL_M = 1e-3
#: Subdivision cap; past it a certificate is "indeterminate" unless already decided.
MAX_SUBDIVISIONS = 20000


@dataclass(frozen=True)
class SeparationCertificate:
    """Pairwise separation for all t in [0, T], from Bernstein bounds with subdivision.

    Attributes
    ----------
    status : ``"certified"`` (bound >= E_d everywhere), ``"violated"`` (a sample below
        E_d was found), or ``"indeterminate"`` (subdivision limit reached in between).
    separation_m : E_d, m.
    min_lower_bound_m : certified lower bound of min_t min_pairs |p_i - p_j|, m.
    min_sampled_m : smallest distance actually attained at an evaluated t, m; the true
        minimum lies in [min_lower_bound_m, min_sampled_m].
    pair : (id_i, id_j) of the closest pair (``None`` for a single UAV).
    t_s : time of ``min_sampled_m``, s.
    subdivisions : number of Bernstein subdivisions performed.
    """

    status: str
    separation_m: float
    min_lower_bound_m: float
    min_sampled_m: float
    pair: tuple | None
    t_s: float
    subdivisions: int

    @property
    def certified(self) -> bool:
        return self.status == "certified"


@dataclass(frozen=True)
class VerificationReport:
    """The judge of "safe": path constraints on a dense grid plus the separation certificate.

    Attributes
    ----------
    ok : every constraint has margin >= -tolerance, the separation is certified and so
        is every no-fly zone.
    samples_per_uav : dense grid size in tau.
    constraints : one ConstraintCheck per constraint name (worst over UAVs).
    separation : the certificate.
    zones : one :class:`bcbs_ros.core.zones.ZoneCertificate` per no-fly zone, in order.
    """

    ok: bool
    samples_per_uav: int
    constraints: tuple
    separation: SeparationCertificate
    zones: tuple = ()

    @property
    def max_violation(self) -> dict:
        """{constraint name: violation >= 0 in its unit}, plus ``"separation_m"``."""
        out = {c.name: c.violation for c in self.constraints}
        out["separation_m"] = max(0.0, self.separation.separation_m - self.separation.min_lower_bound_m) \
            if not self.separation.certified else 0.0
        if self.zones:
            out["no_fly_zone_m"] = max(max(0.0, -z.clearance_lower_bound_m) for z in self.zones)
        return out

    def worst(self) -> ConstraintCheck:
        """The constraint with the smallest margin relative to its limit."""
        return min(self.constraints, key=lambda c: c.margin / max(abs(c.limit), 1e-9))


@dataclass(frozen=True)
class PlanResult:
    """Result of :func:`bcbs_ros.core.solver.solve`.

    Attributes
    ----------
    status : SolveStatus.
    message : what happened, in words (names the failing constraint or input).
    uav_ids : tuple of str, in problem order.
    T_s : common flight time T, s (nan when nothing was solved).
    control_points : tuple of read-only ndarrays, one per UAV, shape (n_k+1, 3), ENU m,
        each UAV's axes elevated to its common degree n_k; tau = t / T.
    iterations : optimiser iterations summed over the working-set rounds.
    solve_time_s : wall time of the whole solve including verification, s.
    report : VerificationReport of the returned plan (``None`` if nothing was solved).
    rounds : number of working-set / refinement rounds.
    stats : :class:`~bcbs_ros.core.stats.SolveStats`, what the solve counted on its way
        (optimizer, rows, warm-start chain, fallbacks, anytime degree).
    feasible_range_s : time on target without a plan at ``arrival_time_s``: (T_min, T_max),
        s, the minimum T and the longest T the degree in use flies, each nan when its
        solve found no verified plan; None otherwise.
    """

    status: SolveStatus
    message: str
    uav_ids: tuple
    T_s: float
    control_points: tuple
    iterations: int
    solve_time_s: float
    report: VerificationReport | None = None
    rounds: int = 0
    stats: SolveStats = field(default_factory=SolveStats, compare=False)
    feasible_range_s: tuple | None = None

    def __post_init__(self):
        frozen = []
        for P in self.control_points:
            a = np.array(P, dtype=float)
            a.setflags(write=False)
            frozen.append(a)
        object.__setattr__(self, "control_points", tuple(frozen))

    def __setstate__(self, state):
        # Unpickling (a result from the solver process) bypasses __init__, and an
        # unpickled array is writeable: freeze the control points again.
        self.__dict__.update(state)
        self.__post_init__()

    @property
    def success(self) -> bool:
        """Converged and verified (safe)."""
        return self.status is SolveStatus.CONVERGED

    @property
    def safe(self) -> bool:
        """The returned curves pass the dense check and the separation certificate."""
        return self.report is not None and self.report.ok

    @property
    def degrees(self) -> tuple:
        return tuple(P.shape[0] - 1 for P in self.control_points)

    def control_points_of(self, uav_id: str) -> np.ndarray:
        try:
            return self.control_points[self.uav_ids.index(uav_id)]
        except ValueError:
            raise KeyError(uav_id) from None
