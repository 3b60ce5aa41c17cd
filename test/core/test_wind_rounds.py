"""The SLSQP stage in wind: the working set's row minima, the first grids, the rounds."""
import math

import numpy as np

from bcbs_ros.core import bernstein
from bcbs_ros.core.dynamics import N_ROWS
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.nlp import CooperativeNlp
from bcbs_ros.core.options import SolverOptions
from bcbs_ros.core.slsqp_stage import initial_grids, row_minima, working_set
from bcbs_ros.core.solver import solve
from bcbs_ros.core.vehicle import Vehicle
from core_cases import make_case1
from reference import curve_at_times

WIND = (10.0, 0.0, 0.0)
#: 10 m/s toward each of the 8 compass directions.
WINDS_10 = [(10.0 * math.cos(math.radians(a)), 10.0 * math.sin(math.radians(a)), 0.0) for a in range(0, 360, 45)]


def _nlp(problem, nodes=12):
    return CooperativeNlp(problem, bernstein.lgl_nodes(nodes), np.linspace(0.0, 1.0, 9), T_ref=200.0)


def _minima_by_loops(rows, n_uavs, k, band):
    """Independent reference: a row is a dip if no neighbouring node of its UAV and kind
    is lower (an end node has one neighbour) and its slack is below ``band``."""
    G = rows.reshape(n_uavs, k, N_ROWS)
    mask = np.zeros_like(G, dtype=bool)
    for u in range(n_uavs):
        for j in range(N_ROWS):
            for i in range(k):
                left = G[u, i - 1, j] if i > 0 else math.inf
                right = G[u, i + 1, j] if i < k - 1 else math.inf
                mask[u, i, j] = G[u, i, j] <= left and G[u, i, j] <= right and G[u, i, j] < band
    return mask.reshape(-1)


def test_row_minima_are_the_dips_of_each_uav_and_row_kind_below_the_band():
    nlp = _nlp(make_case1().with_changes(wind_mps=WIND))
    rng = np.random.default_rng(7)
    rows = rng.uniform(-0.2, 2.0, nlp.n_path_rows)
    got = row_minima(nlp, rows, 1.0)
    want = _minima_by_loops(rows, 3, nlp.path_tau.size, 1.0)
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < got.size


def test_the_working_set_holds_the_row_minima_in_wind_only():
    opts = SolverOptions()
    still, windy = _nlp(make_case1()), _nlp(make_case1().with_changes(wind_mps=WIND))
    rng = np.random.default_rng(11)
    rows = rng.uniform(0.0, 2.0, still.n_rows)
    band = np.flatnonzero(np.concatenate((rows[: still.n_path_rows] < opts.active_threshold,
                                          rows[still.n_path_rows :] < opts.separation_threshold))
                          & ~still.constant_rows)
    np.testing.assert_array_equal(working_set(still, rows, opts), band)
    dips = np.flatnonzero(_minima_by_loops(rows[: windy.n_path_rows], 3, windy.path_tau.size, 1.0)
                          & ~windy.constant_rows[: windy.n_path_rows])
    np.testing.assert_array_equal(working_set(windy, rows, opts), np.union1d(band, dips))


def test_the_first_grids_are_denser_in_wind_and_unchanged_in_still_air():
    opts = SolverOptions()
    path, sep = initial_grids(make_case1(), opts)
    np.testing.assert_array_equal(path, bernstein.lgl_nodes(100))
    np.testing.assert_array_equal(sep, np.linspace(0.0, 1.0, opts.separation_nodes))
    path, sep = initial_grids(make_case1().with_changes(wind_mps=WIND), opts)
    assert path.size == 150 and path[0] == 0.0 and path[-1] == 1.0 and np.all(np.diff(path) > 0)
    assert sep.size == 2 * opts.separation_nodes


def test_case1_in_10_mps_needs_one_working_set_round_in_most_directions():
    """The target of the wind start and working set: no repeated round and no refinement
    round in at least 7 of the 8 directions, every plan certified; still air keeps its
    single round."""
    assert solve(make_case1()).stats.rounds == 1
    results = [solve(make_case1().with_changes(wind_mps=w)) for w in WINDS_10]
    assert all(r.success and r.safe for r in results), [r.message for r in results]
    assert sum(r.stats.rounds == 1 for r in results) >= 7, [r.stats.rounds for r in results]


def test_the_wind_start_does_not_bend_a_downwind_uav_into_the_wind():
    """A bend sized for v_min alone turned into a crosswind and flew the start at 1.4
    v_max (10 m/s toward 90 deg); the search keeps room to both limits, so the fitted
    start stays within 1.3 v_max and above v_min - 2 m/s in every direction."""
    veh = Vehicle()
    for w in WINDS_10:
        problem = make_case1().with_changes(wind_mps=w)
        T0, cps = initial_guess(problem)
        for axes in cps:
            P = np.stack([np.asarray(a) for a in axes], axis=1)
            air = np.linalg.norm(curve_at_times(P, T0, np.linspace(0.0, T0, 401)).v - np.array(w), axis=1)
            assert veh.v_min_mps - 2.0 < air.min() and air.max() < 1.3 * veh.v_max_mps, (w, air.min(), air.max())
