"""The sparse-QP route for large fleets, measured: one SQP subproblem, dense against sparse.

At the start of a circle (:func:`bench.scaling.circle`, the radii of the scaling page:
3 km up to N = 50) the first SLSQP round of the large-fleet solve sees the working set
of :func:`bcbs_ros.core.slsqp_stage.working_set` at the degree-6 start of the warm-start
chain. This script builds the QP an SQP step solves there, in the NLP's own variables x
(``nlp.pack`` layout: T / T_ref, then control points / L_REF_M):

    min 1/2 d' H d + g' d   s.t.   c + J d >= 0

with g the objective's gradient (min T), J the working set's Jacobian plus the T-floor
row, c the rows less their margins, and H one of

- ``gauss-newton``: H = c_p J'J + eps I (``precondition_scale``, ``precondition_eps``),
  the metric in which SLSQP's first QP is posed: SLSQP starts from the identity in the
  preconditioned variables z (x = x0 + M z, M' H M = I), so this QP is exactly its first;
- ``diagonal``: the diagonal of that H, the cheapest curvature a sparse SQP could carry.

It solves that QP with SciPy's SLSQP in z (one iteration from z = 0 with its identity
start, the dense least-squares QP that dominates a large-fleet solve; the step is the QP's
solution when SLSQP takes it whole, checked by the agreement columns) and with each sparse
QP solver that imports (Clarabel, OSQP, PIQP, proxsuite), and prints J's sparsity, the
CPU and wall time per solve (median, solver setup included) and each solution's
objective and largest constraint violation. ``bcbs qp (numpy)`` is the interior-point QP
of the SQP stage (:mod:`bcbs_ros.core.qp`), always run.
"""
from __future__ import annotations

import argparse
import importlib
import pathlib
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.optimize import minimize

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from bench.docs_page import parse_and_run  # noqa: E402
from bench.scaling import circle, circle_radius_m  # noqa: E402
from bcbs_ros.core.guess import initial_guess  # noqa: E402
from bcbs_ros.core.nlp import CooperativeNlp, Selection  # noqa: E402
from bcbs_ros.core.objective import objective_for  # noqa: E402
from bcbs_ros.core.options import SolverOptions  # noqa: E402
from bcbs_ros.core.qp import solve_qp  # noqa: E402
from bcbs_ros.core.slsqp_stage import initial_grids, working_set  # noqa: E402
from bcbs_ros.core.solver import _lowered  # noqa: E402
from bcbs_ros.core.sqp_stage import QP_TOL  # noqa: E402

SPARSE_SOLVERS = ("clarabel", "osqp", "piqp", "proxsuite")
#: T / T_ref stays above this, as in the SLSQP stage (its T-floor row).
T_FLOOR_FRACTION = 0.05
INF = 1e20


@dataclass(frozen=True)
class Qp:
    """One SQP subproblem ``min 1/2 d'Hd + g'd s.t. c + J d >= 0`` in the NLP's variables.

    H : csc (n, n). g : (n,). J : csc (m, n), the last row the T floor. c : (m,).
    M : (n, n) dense with M' H M = I: SLSQP's variables z (x = x0 + M z), in which its
    identity start is this H. n_uavs : fleet size. rows_path, rows_sep : the working set's
    path and separation rows.
    """

    H: sp.csc_matrix
    g: np.ndarray
    J: sp.csc_matrix
    c: np.ndarray
    M: np.ndarray
    n_uavs: int
    rows_path: int
    rows_sep: int

    def objective(self, d) -> float:
        return float(0.5 * d @ (self.H @ d) + self.g @ d)

    def violation(self, d) -> float:
        return float(max(0.0, -np.min(self.c + self.J @ d)))


@dataclass(frozen=True)
class Solve:
    """One solver on one QP: its status, median CPU and wall time per solve (s), and the
    solution d (n,) of its last run."""

    name: str
    status: str
    cpu_s: float
    wall_s: float
    d: np.ndarray


def build_qp(n_uavs: int, hessian: str, opts: SolverOptions) -> Qp:
    """The QP at the start of the first SLSQP round of the circle of ``n_uavs``."""
    problem = _lowered(circle(n_uavs), opts.warm_start_degrees[0])
    T0, cps0 = initial_guess(problem, method=opts.initial_guess)
    path_tau, sep_tau = initial_grids(problem, opts)
    nlp = CooperativeNlp(problem, path_tau, sep_tau, T_ref=T0)
    x0 = nlp.pack(T0, cps0)
    sel = Selection.from_flat(nlp, working_set(nlp, nlp.all_rows(x0), opts))
    margins = np.full(sel.size, opts.row_margin)
    margins[sel.n_path :] = opts.separation_margin
    Jw = nlp.jacobian(x0, sel)
    H = opts.precondition_scale * (Jw.T @ Jw) + opts.precondition_eps * np.eye(nlp.n_vars)
    if hessian == "diagonal":
        H = np.diag(np.diag(H))
    L = scipy.linalg.cholesky(H, lower=True)
    M = scipy.linalg.solve_triangular(L, np.eye(nlp.n_vars), lower=True).T
    floor = np.zeros((1, nlp.n_vars))
    floor[0, 0] = 1.0
    J = sp.csc_matrix(np.vstack((Jw, floor)))
    c = np.concatenate((nlp.rows(x0, sel) - margins, [x0[0] - T_FLOOR_FRACTION]))
    g = objective_for(nlp, opts).gradient(x0)
    return Qp(sp.csc_matrix(H), g, J, c, M, n_uavs, sel.n_path, sel.n_sep)


def slsqp_dense(qp: Qp):
    """SciPy's SLSQP, one iteration in z from 0: its first (dense) QP, whose identity start
    in z is H in x (M' H M = I), the dense QP of the stage."""
    JM = qp.J @ qp.M
    gz = qp.M.T @ qp.g
    res = minimize(lambda z: float(gz @ z + 0.5 * z @ z), np.zeros(qp.M.shape[1]),
                   jac=lambda z: gz + z, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda z: qp.c + JM @ z, "jac": lambda z: JM}],
                   options={"maxiter": 1, "ftol": 1e-12})
    return f"{res.status}: {res.message}", qp.M @ res.x


def clarabel_solve(qp: Qp):
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(sp.triu(qp.H, format="csc"), qp.g, -qp.J, qp.c,
                                    [clarabel.NonnegativeConeT(qp.c.size)], settings)
    sol = solver.solve()
    return str(sol.status), np.asarray(sol.x)


def osqp_solve(qp: Qp):
    import osqp

    prob = osqp.OSQP()
    prob.setup(sp.triu(qp.H, format="csc"), qp.g, qp.J, -qp.c, np.full(qp.c.size, np.inf),
               verbose=False, eps_abs=1e-7, eps_rel=1e-7, polishing=True, max_iter=200000)
    res = prob.solve()
    return str(res.info.status), np.asarray(res.x)


def piqp_solve(qp: Qp):
    import piqp

    solver = piqp.SparseSolver()
    solver.settings.verbose = False
    solver.setup(sp.triu(qp.H, format="csc"), qp.g, None, None, -qp.J, None, qp.c)
    status = solver.solve()
    return str(status), np.asarray(solver.result.x)


def proxsuite_solve(qp: Qp):
    import proxsuite

    res = proxsuite.proxqp.sparse.solve(qp.H, qp.g, None, None, qp.J, -qp.c, np.full(qp.c.size, INF),
                                        eps_abs=1e-8, max_iter=100000)
    return str(res.info.status), np.asarray(res.x)


def bcbs_qp_solve(qp: Qp):
    """:func:`bcbs_ros.core.qp.solve_qp`, the interior-point QP of the SQP stage, at the
    tolerance the stage uses."""
    res = solve_qp(qp.H.toarray(), qp.g, qp.J, qp.c, tol=QP_TOL)
    return f"{res.status.value} ({res.iterations} iterations)", res.d


SOLVERS = {"slsqp (dense)": slsqp_dense, "bcbs qp (numpy)": bcbs_qp_solve, "clarabel": clarabel_solve,
           "osqp": osqp_solve, "piqp": piqp_solve, "proxsuite": proxsuite_solve}


def timed(name: str, qp: Qp, repeats: int) -> Solve:
    """``repeats`` runs of solver ``name`` on ``qp``; medians of CPU and wall."""
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        status, d = SOLVERS[name](qp)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return Solve(name, status, statistics.median(cpu), statistics.median(wall), d)


def available(names) -> list[str]:
    """The sparse solvers of ``names`` that import here, and print the ones that do not."""
    found = []
    for name in names:
        try:
            importlib.import_module(name)
            found.append(name)
        except ImportError as exc:
            print(f"- {name}: not importable ({exc})")
    return found


def run(args) -> int:
    opts = SolverOptions()
    solvers = available(args.solvers)
    versions = []
    for name in solvers:
        mod = importlib.import_module(name)
        versions.append(f"{name} {getattr(mod, '__version__', '?')}")
    print("Sparse solvers: " + (", ".join(versions) or "none"))
    print(f"\nThe QP: min 1/2 d'Hd + g'd s.t. c + J d >= 0 at the degree-{opts.warm_start_degrees[0]} "
          "start of the circle, working set of the first SLSQP round plus the T-floor row. "
          "Times: median of the runs, CPU (wall), s, solver setup included; "
          "objective and violation in the NLP's scaled units.")
    for n in args.n:
        for hessian in args.hessians:
            qp = build_qp(n, hessian, opts)
            m, nv = qp.J.shape
            print(f"\n### N = {n} (R = {circle_radius_m(n) / 1000:g} km), H = {hessian}\n")
            print(f"J: {m} rows ({qp.rows_path} path, {qp.rows_sep} separation, 1 T floor) x {nv} variables, "
                  f"nnz {qp.J.nnz} (density {qp.J.nnz / (m * nv):.4f}, {qp.J.nnz / m:.1f} per row); "
                  f"H nnz {qp.H.nnz} (density {qp.H.nnz / nv ** 2:.4f})\n")
            names = (["slsqp (dense)"] if n <= args.dense_max_n else []) + ["bcbs qp (numpy)"] + solvers
            results = []
            for name in names:
                reps = 1 if name == "slsqp (dense)" and n > args.single_dense_above_n else args.repeats
                results.append(timed(name, qp, reps))
            ref = min((r for r in results if qp.violation(r.d) < 1e-6), key=lambda r: qp.objective(r.d),
                      default=results[0])
            dense = next((r for r in results if r.name == "slsqp (dense)"), None)
            print("| solver | status | time (s) | vs SLSQP (CPU) | objective | max violation | max abs d - d_best |")
            print("|---|---|---|---|---|---|---|")
            for r in results:
                ratio = f"{dense.cpu_s / r.cpu_s:.1f}x" if dense else "-"
                print(f"| {r.name} | {r.status} | {r.wall_s:.4f} ({r.cpu_s:.4f}) | {ratio} | {qp.objective(r.d):.8g} "
                      f"| {qp.violation(r.d):.2e} | {np.max(np.abs(r.d - ref.d)):.2e} |")
            print(f"\nd_best: the {ref.name} solution (lowest objective among those feasible to 1e-6).")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, nargs="+", default=[24, 50], help="fleet sizes (circle)")
    p.add_argument("--hessians", nargs="+", default=["gauss-newton", "diagonal"],
                   choices=["gauss-newton", "diagonal"], help="H of the QP (see the module docstring)")
    p.add_argument("--solvers", nargs="+", default=list(SPARSE_SOLVERS), choices=SPARSE_SOLVERS,
                   help="sparse QP solvers to try (those that do not import are listed and skipped)")
    p.add_argument("--repeats", type=int, default=5, help="runs per solver and QP (median)")
    p.add_argument("--single-dense-above-n", type=int, default=30,
                   help="above this N the dense SLSQP QP runs once")
    p.add_argument("--dense-max-n", type=int, default=100, help="no dense SLSQP QP above this N")
    return parse_and_run(p, run, page="docs/bench/sparse_qp.md",
                         title="Sparse QP: one SQP subproblem of a large fleet, dense against sparse",
                         script=__file__, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
