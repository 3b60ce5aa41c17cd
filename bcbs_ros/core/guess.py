r"""Starting points for the NLP: flight time T0 and control points per UAV.

``"offset"`` (default): each UAV's straight line from start to goal, bent to its right
by :math:`A\sin(\pi\tau)` with :math:`A = E_d / (2\sin(\pi/N))`: the radius of a regular
N-gon of side E_d, so UAVs that would meet in the middle start already apart (a
symmetric head-on start is a saddle the optimiser is slow to leave). T0 is the longest
straight distance over 15/16 of the slowest v_max (about v_max: minimum-time plans fly
near it; 0.96 of it in wind). ``bench/bench_solver.py`` measures the effect of the start.
Points of the bent line inside a no-fly zone are moved radially out of it (:func:`bcbs_ros.core.zones.push_outside`).

In a wind, the fixed end points take the ground velocities (airspeed plus wind) and T0
is the longest flight along each UAV's straight line at the ground speed that airspeed
gives in that wind (:func:`bcbs_ros.core.wind.ground_speed_along`).

``"paper"``: Eq. (21)-(24): :math:`T_{APP} = S / ((v_{min}+v_{max})/2)` and the cubic
Bezier of the boundary conditions, fitted by least squares (ERRATA item 5: Eq. (24)
"inverts" a non-square matrix; it means a least-squares fit).
"""
from __future__ import annotations

import math

import numpy as np

from . import bernstein
from .boundary import fixed_control_points
from .errors import InvalidInputError
from .problem import Problem
from .wind import ground_speed_along, is_still
from .zones import push_outside

#: Values of ``method`` (``SolverOptions.initial_guess``, ``fallback_guesses``).
START_METHODS = ("offset", "paper", "layered")
#: Fraction of v_max the offset start assumes.
START_SPEED_FRACTION = 15.0 / 16.0
#: The same in wind. Closer to v_max: a downwind UAV's bend is sized for T0, and a bend
#: sized for a longer T than the plan's wastes length that the solve must then take back
#: out of its curve, often in a second working-set round (``bench/wind.py``).
WIND_START_SPEED_FRACTION = 0.96
#: In wind, the offset start bends a line further until its airspeed stays this share
#: of (v_max - v_min) above v_min (a little room for the fit's end segments).
WIND_AIRSPEED_MARGIN = 0.1
#: Amplitudes tried per straight distance by that search.
WIND_BEND_STEPS = 40
#: Samples of a bent line for its length and arc-length timing (the curve is smooth).
ARC_SAMPLES = 257
#: Samples of each bent line in the search for its amplitude (speeds vary slowly along it).
SEARCH_SAMPLES = 65


def _right_of(direction: np.ndarray) -> np.ndarray:
    """Horizontal unit vector to the right of ``direction`` (ENU: d x e_z)."""
    r = np.cross(direction, [0.0, 0.0, 1.0])
    norm = np.linalg.norm(r)
    return r / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])


def fit_free_points(start, goal, degrees, T: float, tau: np.ndarray, path: np.ndarray, *,
                    wind_mps=None):
    """Least-squares control points of given degrees through ``path`` with the fixed ends.

    Parameters
    ----------
    degrees : 3 ints (x, y, z).
    T : s; fixes P_1 and P_{n-1} (Eq. (16)).
    tau : ndarray (k,); path : ndarray (k, 3), m.
    wind_mps : (3,) m/s, default still air (the ends take the ground velocities).

    Returns
    -------
    list of 3 ndarrays (n_a+1,): control points per axis, m.
    """
    ends = fixed_control_points(start, goal, degrees, T, wind_mps=wind_mps)
    axes = []
    bases = {}  # axes of one degree share the basis matrix
    for a, n in enumerate(degrees):
        fixed = ends[:, a]
        if n not in bases:
            bases[n] = bernstein.basis(n, tau)
        B = bases[n]
        rhs = path[:, a] - B[:, [0, 1, n - 1, n]] @ fixed
        free = np.linalg.lstsq(B[:, 2 : n - 1], rhs, rcond=None)[0] if n > 3 else np.zeros(0)
        axes.append(np.concatenate((fixed[:2], free, fixed[2:])))
    return axes


def _longest_flight_s(problem: Problem, airspeed_mps: float) -> float:
    """Longest straight start-to-goal flight at ``airspeed_mps`` in the problem's wind, s."""
    dists = [u.straight_distance_m for u in problem.uavs]
    if is_still(problem.wind_mps):
        return max(dists) / airspeed_mps
    times = []
    for u, d in zip(problem.uavs, dists):
        line = (u.goal.position - u.start.position) / max(d, 1e-9)
        times.append(d / float(ground_speed_along(line, airspeed_mps, problem.wind_mps)))
    return max(times)


def _bent_line(p0, d, right, bend: float, sigma):
    """Points p0 + sigma d + bend sin(pi sigma) right at ``sigma`` (k,), shape (k, 3), m."""
    return p0 + np.outer(sigma, d) + np.outer(bend * np.sin(np.pi * sigma), right)


def _wind_path(p0, d, right, T0: float, A: float, vehicle, wind, tau):
    """A UAV's start path in a wind, (k, 3) m at ``tau``: the bent line flown at constant
    ground speed (arc-length timing, so a longer path is faster everywhere), its amplitude
    the smallest of A, A + |d|/WIND_BEND_STEPS, ... (up to A + |d|) whose airspeed stays
    WIND_AIRSPEED_MARGIN (v_max - v_min) inside [v_min, v_max], else the one with the most
    room to the nearer limit: a downwind UAV given the headwind UAV's T0 must fly further
    to stay above v_min, and a bend so wide that it turns into the wind flies too fast."""
    sigma = np.linspace(0.0, 1.0, SEARCH_SAMPLES)
    target = vehicle.v_min_mps + WIND_AIRSPEED_MARGIN * (vehicle.v_max_mps - vehicle.v_min_mps)
    top = vehicle.v_max_mps - WIND_AIRSPEED_MARGIN * (vehicle.v_max_mps - vehicle.v_min_mps)
    bends = A + np.linspace(0.0, float(np.linalg.norm(d)), WIND_BEND_STEPS + 1)
    # Every amplitude at once: tangents (bends, samples, 3), their airspeeds (bends, samples).
    tangent = d + np.multiply.outer(np.outer(bends, np.pi * np.cos(np.pi * sigma)), right)
    norm = np.linalg.norm(tangent, axis=2)
    length = np.sum(0.5 * (norm[:, 1:] + norm[:, :-1]) * np.diff(sigma), axis=1)
    air = np.linalg.norm((length / T0)[:, None, None] * tangent / norm[:, :, None] - wind, axis=2)
    room = np.minimum(air.min(axis=1) - target, top - air.max(axis=1))
    enough = np.flatnonzero(room >= 0.0)
    best = float(bends[enough[0]] if enough.size else bends[np.argmax(room)])
    sigma = np.linspace(0.0, 1.0, ARC_SAMPLES)
    pts = _bent_line(p0, d, right, best, sigma)
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
    return _bent_line(p0, d, right, best, np.interp(tau * arc[-1], arc, sigma))


def start_T(problem: Problem, T0: float) -> float:
    """The start's T, s: the problem's fixed ``arrival_time_s`` (time on target), else ``T0``."""
    return T0 if problem.arrival_time_s is None else problem.arrival_time_s


def initial_guess(problem: Problem, *, method: str = "offset"):
    """(T0 in s, per UAV a list of 3 control-point arrays) for ``method``."""
    tau = bernstein.lgl_nodes(problem.nodes)
    N = len(problem.uavs)
    wind = problem.wind_mps
    if method == "offset":
        v = min(u.vehicle.v_max_mps for u in problem.uavs) * (
            START_SPEED_FRACTION if is_still(wind) else WIND_START_SPEED_FRACTION)
        T0 = start_T(problem, max(_longest_flight_s(problem, v), 1.0))
        A = problem.separation_m / (2.0 * math.sin(math.pi / N)) if N >= 2 else 0.0
        out = []
        for u in problem.uavs:
            p0, pf = u.start.position, u.goal.position
            d = pf - p0
            right = _right_of(d / max(np.linalg.norm(d), 1e-9))
            if is_still(wind):
                path = _bent_line(p0, d, right, A, tau)
            else:
                path = _wind_path(p0, d, right, T0, A, u.vehicle, problem.wind, tau)
            path = push_outside(path, problem.no_fly_zones, right)
            out.append(fit_free_points(u.start, u.goal, u.degree, T0, tau, path, wind_mps=wind))
        return T0, out
    if method == "paper":
        u0 = problem.uavs[0]
        T0 = start_T(problem, max(_longest_flight_s(problem, 0.5 * (u0.vehicle.v_min_mps + u0.vehicle.v_max_mps)), 1.0))
        out = []
        for u in problem.uavs:
            cubic = fit_free_points(u.start, u.goal, (3, 3, 3), T0, tau, np.zeros((tau.size, 3)), wind_mps=wind)
            path = np.stack([bernstein.evaluate(c, tau)[:, 0] for c in cubic], axis=1)
            out.append(fit_free_points(u.start, u.goal, u.degree, T0, tau, path, wind_mps=wind))
        return T0, out
    if method == "layered":
        from .layered_guess import layered_start  # it builds on this module's fit

        return layered_start(problem, START_SPEED_FRACTION, WIND_START_SPEED_FRACTION)
    raise InvalidInputError("initial_guess", method, f"must be one of {', '.join(map(repr, START_METHODS))}")
