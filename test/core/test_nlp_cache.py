"""The NLP's evaluation caches: the rows at a point are those of that point, whatever
was evaluated before, and the in-place curve evaluation of a single-degree problem
matches the curves evaluated from the control points."""
from dataclasses import replace

import numpy as np

from bcbs_ros.core import bernstein
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.nlp import CooperativeNlp, Selection
from bcbs_ros.core.solver import solve

RNG_SEED = 16


def _nlp(problem):
    T0, cps = initial_guess(problem)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(problem.nodes), np.linspace(0.0, 1.0, 120), T_ref=T0)
    return nlp, nlp.pack(T0, cps)


def _mixed(problem):
    return replace(problem, uavs=(replace(problem.uavs[0], degree=(6, 7, 5)),) + problem.uavs[1:])


def test_rows_after_other_points_are_those_of_a_fresh_nlp(case1_problem):
    nlp, x = _nlp(case1_problem)
    rng = np.random.default_rng(RNG_SEED)
    points = [x, x + 1e-3 * rng.normal(size=x.size), x]
    sel = Selection.from_flat(nlp, np.flatnonzero(nlp.all_rows(x) < 0.5))
    for p in points:  # the first x again after another: no stale rows
        fresh, _ = _nlp(case1_problem)
        np.testing.assert_array_equal(nlp.all_rows(p), fresh.all_rows(p))
        np.testing.assert_array_equal(nlp.rows(p, sel), fresh.rows(p, sel))
        np.testing.assert_array_equal(nlp.jacobian(p, sel), fresh.jacobian(p, sel))


def test_separation_rows_match_the_curves_of_the_control_points(case1_problem):
    # One degree (the in-place path) and mixed degrees (the scatter path), each against
    # the squared distances of the curves evaluated from their control points.
    for problem in (case1_problem, _mixed(case1_problem)):
        nlp, x = _nlp(problem)
        cps = nlp.control_points(x)
        pos = [bernstein.evaluate(P, nlp.sep_tau) for P in cps]
        sep = nlp.all_rows(x)[nlp.n_path_rows : nlp.n_path_rows + nlp.n_sep_rows].reshape(len(nlp.pairs), -1)
        for p, (i, j) in enumerate(nlp.pairs):
            d2 = np.sum((pos[i] - pos[j]) ** 2, axis=1)
            np.testing.assert_allclose(sep[p], (d2 - problem.separation_m**2) / problem.separation_m**2,
                                       rtol=1e-9, atol=1e-9)


def test_problems_of_other_degrees_solved_in_turn_give_what_each_gives_alone(case1_problem):
    mixed = _mixed(case1_problem)
    alone = solve(case1_problem)
    other = solve(mixed)
    again = solve(case1_problem)
    assert alone.success and other.success and again.success
    assert again.T_s == alone.T_s and again.iterations == alone.iterations
    for a, b in zip(again.control_points, alone.control_points):
        np.testing.assert_array_equal(a, b)
    assert solve(mixed).T_s == other.T_s
