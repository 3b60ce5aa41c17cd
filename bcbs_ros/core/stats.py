"""What a solve counted on its way: typed statistics of :func:`bcbs_ros.core.solver.solve`.

:class:`SolveStats` is ``PlanResult.stats``. The solver's stages fill one
:class:`StatsBuilder` as they run and :meth:`StatsBuilder.freeze` turns it into the
frozen record at the end. :meth:`SolveStats.to_dict` is the JSON rendering (the bench
scripts' and the CLI's), with only the keys of what happened.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

__all__ = ["SolveStats", "StatsBuilder"]


@dataclass(frozen=True)
class SolveStats:
    """Counters of one solve. A default value means "did not happen".

    Attributes
    ----------
    optimizer : what gave the returned plan: ``"slsqp"``, ``"interior"`` or ``"sqp"``; ``""`` when
        the solve ended before a plan (refused input, spent budget, numerical failure).
    optimizer_status : status code of the last optimizer run of the returned plan
        (SLSQP's ``OptimizeResult.status``, -1 for a run stopped because its T fell below
        zero, or ``InteriorResult.status``); None when the
        solve did not reach its end (or the plan came from ``anytime``).
    rounds : working-set / refinement rounds of the last stage that finished; None when
        none finished.
    refinements : rounds that added refined grid points after a failed dense check or
        certificate (summed over the requested-degree stages of every attempt).
    working_set_rows : rows SLSQP saw, one entry per SLSQP run of the requested degree
        (every attempt; the warm-start chain's runs are not counted), count.
    interior_iterations : Newton steps, one entry per interior-point solve, count.
    interior_fallback : the interior solve gave no verified plan and SLSQP took over from
        the same start.
    warm_start : per UAV, whether the caller's warm start gave its starting curve; ``()``
        when no warm start was used.
    warm_start_degrees : degrees the warm-start chain solved before the requested one, in
        order; ``()`` when there was no chain.
    warm_start_iterations : SLSQP iterations of each chain degree, same order, count.
    restarts : attempts from another start that followed a failed one (0: the first
        attempt's plan, or no fallback ran).
    anytime_degree : degree of the warm-start chain's verified plan returned because the
        budget ran out at a higher degree; None when the requested degree gave the plan.
    """

    optimizer: str = ""
    optimizer_status: int | None = None
    rounds: int | None = None
    refinements: int = 0
    working_set_rows: tuple[int, ...] = ()
    interior_iterations: tuple[int, ...] = ()
    interior_fallback: bool = False
    warm_start: tuple[bool, ...] = ()
    warm_start_degrees: tuple[int, ...] = ()
    warm_start_iterations: tuple[int, ...] = ()
    restarts: int = 0
    anytime_degree: int | None = None

    @property
    def slsqp_status(self) -> int | None:
        """``optimizer_status`` when SLSQP gave the plan, else None."""
        return self.optimizer_status if self.optimizer == "slsqp" else None

    def to_dict(self) -> dict:
        """Plain types for JSON: the fields that are not at their "absent" default
        (sequences as lists), plus ``slsqp_status`` when SLSQP gave the plan."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value == f.default or value is None:
                continue
            out[f.name] = list(value) if isinstance(value, tuple) else value
        if self.slsqp_status is not None:
            out["slsqp_status"] = self.slsqp_status
        return out


@dataclass
class StatsBuilder:
    """The mutable counters the stages of one solve share; :meth:`freeze` ends them.

    Same fields and meaning as :class:`SolveStats`, with lists that grow run by run.
    """

    optimizer: str = ""
    optimizer_status: int | None = None
    rounds: int | None = None
    refinements: int = 0
    working_set_rows: list = field(default_factory=list)
    interior_iterations: list = field(default_factory=list)
    interior_fallback: bool = False
    warm_start: tuple = ()
    warm_start_degrees: tuple = ()
    warm_start_iterations: tuple = ()
    restarts: int = 0
    anytime_degree: int | None = None

    def freeze(self) -> SolveStats:
        """The frozen record of what was counted so far."""
        return SolveStats(**{f.name: tuple(v) if isinstance(v := getattr(self, f.name), list) else v
                             for f in fields(self)})
