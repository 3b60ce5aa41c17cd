"""What the solve loop's stages share: their named result, the budget clock, grid refinement.

A stage solves the problem at fixed degrees from a start (:mod:`bcbs_ros.core.slsqp_stage`,
:mod:`bcbs_ros.core.interior_stage`) and returns a :class:`StageResult`. After each
solve the plan is verified densely; :func:`refine_grids` turns what the check found into
new grid points, and the stage goes on from there.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import bernstein
from .committed import closest_taus
from .interior import InteriorResult
from .nlp import CooperativeNlp
from .pairs import screen_pairs
from .result import VerificationReport
from .verify import VERIFY_RTOL, verify_with_margins
from .zones import zone_refinement_tau


class BudgetExceeded(Exception):
    """Raised by :meth:`Clock.check` inside a stage once the budget has run out."""


class Clock:
    """Wall time since the solve began, and its deadline (None: unlimited)."""

    def __init__(self, budget_s: float | None):
        self.start = time.perf_counter()
        self.deadline = None if budget_s is None else self.start + budget_s

    def check(self):
        """Raise :class:`BudgetExceeded` once past the deadline."""
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise BudgetExceeded

    def elapsed(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.start

    def remaining(self, floor_s: float = 1e-3) -> float | None:
        """Seconds left of the budget, at least ``floor_s`` (a later solve given the rest
        then reports the spent budget itself); None: unlimited."""
        if self.deadline is None:
            return None
        return max(self.deadline - time.perf_counter(), floor_s)


@dataclass(frozen=True)
class StageResult:
    """Where a stage (or a whole attempt) ended.

    Attributes
    ----------
    nlp : the CooperativeNlp of its last round (its grids), or None if it never ran.
    x : the NLP point reached (``nlp.pack`` layout: T / T_ref, then control points).
    last : the last optimizer run's result: SciPy's ``OptimizeResult`` (SLSQP) or an
        :class:`~bcbs_ros.core.interior.InteriorResult`.
    iterations : optimizer iterations (SLSQP) or Newton steps (interior), summed.
    report : VerificationReport of ``x``, or None when nothing could be verified.
    rounds : working-set / refinement rounds the stage ran.
    """

    nlp: CooperativeNlp | None
    x: np.ndarray | None
    last: Any
    iterations: int
    report: VerificationReport | None
    rounds: int

    @property
    def verified(self) -> bool:
        """The point reached passed the dense check and the separation certificate."""
        return self.report is not None and self.report.ok


def optimizer_name(last) -> str:
    """``"interior point"``, ``"SQP"`` or ``"SLSQP"``, as messages name the optimizer of ``last``."""
    return "interior point" if isinstance(last, InteriorResult) else getattr(last, "optimizer_name", "SLSQP")


@dataclass(frozen=True)
class Refinement:
    """The dense check of a stage's point and, when it failed, the grids to solve on next.

    Attributes
    ----------
    report : VerificationReport of the point.
    path_tau, sep_tau : ndarray, the old grids with the points where the dense check or
        the certificate found a violation; None when the point verified.
    """

    report: VerificationReport
    path_tau: np.ndarray | None = None
    sep_tau: np.ndarray | None = None

    @property
    def verified(self) -> bool:
        return self.path_tau is None


def refine_grids(problem, nlp: CooperativeNlp, x: np.ndarray, opts) -> Refinement:
    """Verify ``x`` (``opts.verify_samples`` per UAV) and, where it fails, add the
    violated tau to the path grid and the closest approaches to the separation grid."""
    T = nlp.T_of(x)
    cps = nlp.control_points(x)
    report, (tau, margins, _, scales) = verify_with_margins(problem, T, cps, samples=opts.verify_samples)
    if report.ok:
        return Refinement(report)
    path_tau, sep_tau = nlp.path_tau, nlp.sep_tau
    violated = margins < -VERIFY_RTOL * scales[:, None, :] * 0.5  # (N, samples, constraints)
    new_path = tau[np.any(violated, axis=(0, 2))]
    if new_path.size:
        # Only the worst few per stretch: neighbours of a dense violation are redundant.
        new_path = new_path[:: max(1, new_path.size // 20)]
        # And the deepest point of every violated stretch, which a subsample can miss.
        padded = np.pad(margins, ((0, 0), (1, 1), (0, 0)), mode="edge")
        deepest = (margins <= padded[:, :-2]) & (margins <= padded[:, 2:]) & violated
        new_path = np.union1d(new_path, tau[np.any(deepest, axis=(0, 2))])
    new_sep = []
    if not report.separation.certified:
        new_sep.append(min(report.separation.t_s / T, 1.0))  # a loiter after T: rows at the end are all there is
        # Also the local minima of the dense separation below E_d (+margin).
        E2 = problem.separation_m**2 * (1 + 2 * opts.row_margin)
        # Only pairs whose hulls come within that distance can have such a minimum.
        near = screen_pairs(cps, math.sqrt(E2), pairs=nlp.pairs)
        pos = np.stack([bernstein.evaluate(P, tau) for P in cps])
        for i, j in nlp.pairs[near.near]:  # none for one named UAV against committed flights
            row = np.einsum("ka,ka->k", pos[i] - pos[j], pos[i] - pos[j])
            idx = np.flatnonzero((row[1:-1] < row[:-2]) & (row[1:-1] <= row[2:]) & (row[1:-1] < E2)) + 1
            new_sep.extend(tau[idx])
        if problem.committed:
            new_sep.extend(closest_taus(cps, T, problem.committed, problem.separation_m, tau, 2 * opts.row_margin))
    failed_zones = [z for z in report.zones if not z.certified]
    if failed_zones:
        # Zone rows live on the separation grid: the certificate's tau and the dense closest approaches.
        new_sep.extend(z.t_s / T for z in failed_zones)
        new_sep.extend(zone_refinement_tau(cps, [problem.no_fly_zones[z.zone] for z in failed_zones], tau,
                                           margin=2 * opts.separation_margin))
    path_tau = np.union1d(path_tau, new_path)
    sep_tau = np.union1d(sep_tau, np.asarray(new_sep, dtype=float))
    return Refinement(report, path_tau, sep_tau)


def failure_message(report: VerificationReport | None, last) -> str:
    """Why a stage gave no verified plan, in words: the optimizer's message if it failed,
    the worst three violated constraints, and an uncertified separation."""
    parts = []
    if last is not None and not last.success:
        parts.append(f"{optimizer_name(last)}: {last.message}")
    if report is not None:
        bad = [c for c in report.constraints if c.violation > 0]
        for c in sorted(bad, key=lambda c: -c.violation / max(abs(c.limit), 1e-9))[:3]:
            parts.append(f"{c.name} violated by {c.violation:.3g} {c.unit} ({c.uav_id}, t = {c.t_s:.1f} s)")
        sep = report.separation
        if not sep.certified:
            parts.append(f"separation {sep.status}: {sep.min_lower_bound_m:.1f} m < E_d = "
                         f"{sep.separation_m:g} m ({sep.pair[0]}-{sep.pair[1]}, t = {sep.t_s:.1f} s)")
        for z in report.zones:
            if not z.certified:
                parts.append(f"no_fly_zones[{z.zone}] {z.status}: clearance {z.clearance_lower_bound_m:.1f} m "
                             f"({z.uav_id}, t = {z.t_s:.1f} s)")
    return "; ".join(parts) or "no feasible plan found"
