"""What the collocation baseline returns: status, per-UAV solution, dense report, statistics."""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.polynomial import legendre

from .lg import legendre_fit

__all__ = ["BaselineStatus", "IPOPT_STATUS", "CollocationTrajectory", "CollocationReport",
           "CollocationStats", "CollocationResult", "SEPARATION_TOL_M"]

#: Separation below E_d by less than this is round-off, m.
SEPARATION_TOL_M = 1e-3


class BaselineStatus(enum.Enum):
    """Outcome of an IPOPT solve (node feasibility only; see :class:`CollocationReport`)."""

    #: IPOPT converged to its tolerance (a local optimum of the node-discretised NLP).
    CONVERGED = "converged"
    #: IPOPT stopped at its "acceptable" tolerance.
    ACCEPTABLE = "acceptable"
    #: IPOPT detected local infeasibility.
    INFEASIBLE = "infeasible"
    #: Iteration or time limit reached.
    LIMIT_REACHED = "limit_reached"
    #: Anything else (restoration failure, evaluation error, ...).
    FAILED = "failed"

    @property
    def solved(self) -> bool:
        return self in (BaselineStatus.CONVERGED, BaselineStatus.ACCEPTABLE)


#: IPOPT return status -> BaselineStatus (anything else: FAILED).
IPOPT_STATUS = {
    "Solve_Succeeded": BaselineStatus.CONVERGED,
    "Solved_To_Acceptable_Level": BaselineStatus.ACCEPTABLE,
    "Infeasible_Problem_Detected": BaselineStatus.INFEASIBLE,
    "Maximum_Iterations_Exceeded": BaselineStatus.LIMIT_REACHED,
    "Maximum_CpuTime_Exceeded": BaselineStatus.LIMIT_REACHED,
    "Maximum_WallTime_Exceeded": BaselineStatus.LIMIT_REACHED,
}


@dataclass(frozen=True)
class CollocationTrajectory:
    """One UAV's collocation solution and its interpolants.

    Attributes
    ----------
    uav_id : str.
    T_s : common flight time, s.
    tau_support : ndarray (K+1,), ``[-1, LG_1..LG_K]``.
    states : ndarray (K+2, 6): ``(x, y, z [m], v [m/s], gamma, psi [rad])`` at the support
        points followed by the final state (tau = +1). Read-only.
    controls : ndarray (K, 3): ``(F_T [N], alpha, phi [rad])`` at the K LG roots. Read-only.
    """

    uav_id: str
    T_s: float
    tau_support: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    _state_coef: np.ndarray = field(repr=False, compare=False, default=None)
    _control_coef: np.ndarray = field(repr=False, compare=False, default=None)

    def __post_init__(self):
        for name in ("tau_support", "states", "controls"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "_state_coef",
                           legendre_fit(self.tau_support, self.states[:-1]))
        object.__setattr__(self, "_control_coef",
                           legendre_fit(self.tau_support[1:], self.controls))

    @property
    def node_times_s(self) -> np.ndarray:
        """Times of the K LG roots from the plan epoch, s, shape (K,)."""
        return 0.5 * (self.tau_support[1:] + 1.0) * self.T_s

    def _tau(self, t_s) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return 2.0 * t / self.T_s - 1.0

    def state(self, t_s) -> np.ndarray:
        """Degree-K state interpolant at times ``t_s`` (k,) in [0, T] s; shape (k, 6)."""
        return legendre.legval(self._tau(t_s), self._state_coef).T

    def state_rate(self, t_s) -> np.ndarray:
        """d(state)/dt of the interpolant, shape (k, 6), per second."""
        c = legendre.legder(self._state_coef, 1) * (2.0 / self.T_s)
        return legendre.legval(self._tau(t_s), c).T

    def control(self, t_s) -> np.ndarray:
        """Degree-(K-1) control interpolant through the LG roots, shape (k, 3).

        GPM leaves the controls at tau = +-1 undefined: outside the first and last root
        they are held at the end values instead of extrapolating the polynomial (which
        swings far outside the roots).
        """
        tau = np.clip(self._tau(t_s), self.tau_support[1], self.tau_support[-1])
        return legendre.legval(tau, self._control_coef).T

    def kinematics(self, t_s):
        """Position polynomial and its time derivatives, each shape (k, 3): m, m/s, m/s^2."""
        tau = self._tau(t_s)
        c = self._state_coef[:, :3]
        c1 = legendre.legder(c, 1)
        c2 = legendre.legder(c, 2)
        s = 2.0 / self.T_s
        return (legendre.legval(tau, c).T, legendre.legval(tau, c1).T * s,
                legendre.legval(tau, c2).T * s * s)


@dataclass(frozen=True)
class CollocationReport:
    """Dense-grid verification of a collocation solution (the same judge as for BCBS).

    Attributes
    ----------
    samples_per_uav : dense grid size in tau.
    constraints : tuple of :class:`bcbs_ros.core.result.ConstraintCheck` named as
        ``verify.CONSTRAINT_NAMES``, worst over UAVs, on the state/control interpolants
        (``accel_max`` from Eq. (1) with them).
    kinematic_constraints : the same limits judged as BCBS is judged: the position
        polynomial's p', p'' inverted exactly with ``dynamics.invert``.
    path_ok : every entry of ``constraints`` within the tolerance of ``verify``.
    separation_m : E_d, m.
    node_min_separation_m : min over pairs of the distance at the LG roots, m.
    dense_min_separation_m : min over pairs and the dense grid, m.
    dense_lower_bound_m : the dense minimum less a Lipschitz allowance
        (max relative speed x half the grid spacing), m: a sampled bound, not a certificate.
    pair, t_s : closest pair (ids) and the time of the dense minimum, s.
    separation_violations : tuple of (pair, t_start_s, t_end_s, t_min_s, min_m): the
        intervals where the dense separation falls below E_d, and its minimum there.
    max_position_defect_mps : max over the dense grid of |p'(t) - v e(gamma, psi)|, m/s:
        how far the position polynomial and the state polynomial disagree between nodes.
    max_state_defect : dict name -> max |x'(t) - f(x(t), u(t))| between nodes (unit/s).
    integration_end_error_m : max over UAVs of |p(T) - p_f| when Eq. (1) is integrated
        open loop from the start with the interpolated controls, m (``nan`` if skipped).
    """

    samples_per_uav: int
    constraints: tuple
    kinematic_constraints: tuple
    separation_m: float
    node_min_separation_m: float
    dense_min_separation_m: float
    dense_lower_bound_m: float
    pair: tuple | None
    t_s: float
    separation_violations: tuple
    max_position_defect_mps: float
    max_state_defect: dict
    integration_end_error_m: float
    path_ok: bool = False

    @property
    def separated(self) -> bool:
        """The dense separation is at least E_d (up to SEPARATION_TOL_M)."""
        return self.dense_min_separation_m >= self.separation_m - SEPARATION_TOL_M

    @property
    def ok(self) -> bool:
        return self.path_ok and self.separated


@dataclass(frozen=True)
class CollocationStats:
    """Where a collocation solve's time went, and the size of its NLP.

    ``CollocationResult.stats``; the BCBS solver's counterpart is
    :class:`bcbs_ros.core.stats.SolveStats`. The defaults (nan, 0) stand for a result
    built by hand rather than by a solve.

    Attributes
    ----------
    function_eval_s : wall time of CasADi's evaluations of the NLP functions and their
        derivatives inside the IPOPT call, s.
    ipopt_internal_s : the rest of the IPOPT call's wall time (mostly the KKT
        factorisations), s.
    cpu_s : process CPU time of the IPOPT call, all threads, s (summed over the rounds
        of :func:`~bcbs_ros.baseline.collocation.solve_collocation_refined`).
    variables, constraints : NLP size (decision variables, constraint rows).
    jac_nnz : structural non-zeros of the constraint Jacobian.
    warm_start : IPOPT ran with the warm-start options
        (:data:`~bcbs_ros.baseline.collocation.WARM_START_IPOPT_OPTIONS`).
    rounds : solves of :func:`~bcbs_ros.baseline.collocation.solve_collocation_refined`;
        None for a single solve.
    """

    function_eval_s: float = math.nan
    ipopt_internal_s: float = math.nan
    cpu_s: float = math.nan
    variables: int = 0
    constraints: int = 0
    jac_nnz: int = 0
    warm_start: bool = False
    rounds: int | None = None

    def to_dict(self) -> dict:
        """Plain types for JSON; ``rounds`` only when set."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        if self.rounds is None:
            del out["rounds"]
        return out


@dataclass(frozen=True)
class CollocationResult:
    """Result of :func:`solve_collocation`.

    Attributes
    ----------
    status : BaselineStatus (node-discretised NLP only).
    ipopt_status : IPOPT's return status string.
    message : in words.
    uav_ids : tuple of str, problem order.
    T_s : common flight time, s.
    nodes : K, number of LG collocation roots.
    trajectories : tuple of CollocationTrajectory, one per UAV.
    iterations : IPOPT iterations.
    solve_time_s : wall time of the IPOPT call (function evaluations included), s.
    setup_time_s : wall time to build the expression graph and the solver, s.
    seed : ``"straight_line"`` or ``"bcbs"``; T0_s the initial T, s.
    separation_points : extra separation points beyond the LG roots (0 = roots only).
    report : CollocationReport (``None`` if not verified).
    stats : :class:`CollocationStats`: where the solve time went, and the NLP's size.
    """

    status: BaselineStatus
    ipopt_status: str
    message: str
    uav_ids: tuple
    T_s: float
    nodes: int
    trajectories: tuple
    iterations: int
    solve_time_s: float
    setup_time_s: float
    seed: str
    T0_s: float
    separation_points: int = 0
    report: CollocationReport | None = None
    stats: CollocationStats = field(default_factory=CollocationStats, compare=False)

    @property
    def success(self) -> bool:
        return self.status.solved

    @property
    def total_time_s(self) -> float:
        return self.setup_time_s + self.solve_time_s

    def trajectory_of(self, uav_id: str) -> CollocationTrajectory:
        try:
            return self.trajectories[self.uav_ids.index(uav_id)]
        except ValueError:
            raise KeyError(uav_id) from None
