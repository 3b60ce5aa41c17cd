r"""The only judge of "safe": a dense check of every path constraint and a separation
certificate for all t in [0, T].

Dense check. Each UAV's curve is inverted (:func:`bcbs_ros.core.dynamics.invert`,
exact) at ``samples`` uniformly spaced tau, and every limit of Eq. (6) is compared
with its bound; margins are in the constraint's own unit.

Separation certificate (ERRATA item 11). For UAVs i, j with control points elevated to
a common degree n, :math:`\Delta(\tau) = p_i(\tau) - p_j(\tau)` is a Bezier curve with
control points :math:`P_i - P_j`, and :math:`d^2(\tau) = \sum_a \Delta_a(\tau)^2` is a
polynomial of degree 2n whose Bernstein coefficients follow from the product rule
(:func:`bcbs_ros.core.bernstein.product`). A polynomial lies between the smallest and
largest of its Bernstein coefficients on [0, 1] and takes its end coefficients at the
ends, so best-first de Casteljau subdivision brackets the minimum over all pairs:
``min_lower_bound_m <= min_t min_pairs |p_i - p_j| <= min_sampled_m``. The bracket is
refined until it is narrower than ``tol_m``; "certified" means the lower bound clears E_d.

No-fly zones: :func:`bcbs_ros.core.zones.certify_zones`, the same bracket on the
horizontal distance to each zone's axis while in its altitude band.
"""
from __future__ import annotations

import heapq
import math

import numpy as np

from . import bernstein
from .committed import certify_after_arrival, certify_committed, merge_certificates
from .dynamics import invert
from .errors import InvalidInputError
from .loiter import loiter_circle
from .pairs import all_pairs
from .problem import Problem
from .result import (CERTIFICATE_TOL_M, MAX_SUBDIVISIONS, ConstraintCheck, SeparationCertificate,
                     VerificationReport)
from .zones import certify_zones

#: Dense grid size per UAV (issue 2 asks for >= 2000).
DEFAULT_SAMPLES = 2001
#: A path constraint passes when margin >= -VERIFY_RTOL * (its natural scale). 1e-6 of
#: a limit is far below anything a UAV can fly to (3e-5 m/s of speed, 1e-5 N of thrust)
#: and above the round-off of the inversion (~1e-12).
VERIFY_RTOL = 1e-6

#: (name, unit) of every path constraint in the report, in order.
CONSTRAINTS = (
    ("speed_min", "m/s"), ("speed_max", "m/s"), ("accel_max", "m/s^2"),
    ("gamma_min", "rad"), ("gamma_max", "rad"), ("alpha_max", "rad"), ("alpha_min", "rad"),
    ("roll_max", "rad"), ("thrust_min", "N"), ("thrust_max", "N"),
)
CONSTRAINT_NAMES = tuple(name for name, _ in CONSTRAINTS)


def constraint_margins(vehicle, velocity, acceleration, *, wind_mps=None):
    """Margins of every path constraint, in their units, at k samples.

    Parameters
    ----------
    vehicle : Vehicle.
    velocity, acceleration : ndarray (k, 3), ground velocity m/s and acceleration m/s^2.
    wind_mps : (3,) m/s, default still air; the margins are of the air-relative state.

    Returns
    -------
    (margins, limits, scales): ndarray (k, 10) in the order of ``CONSTRAINTS`` (>= 0
    satisfied), ndarray (10,) the bounds, ndarray (10,) the scale the tolerance applies to.
    """
    fs = invert(velocity, acceleration, vehicle, wind_mps=wind_mps)
    vh = vehicle
    # Built constraint by constraint, (10, k), and returned transposed: one contiguous
    # copy instead of a strided one (k is the dense grid).
    margins = np.array((
        fs.speed_mps - vh.v_min_mps,
        vh.v_max_mps - fs.speed_mps,
        vh.a_max_mps2 - fs.accel_mps2,
        fs.flight_path_angle_rad - vh.gamma_min_rad,
        vh.gamma_max_rad - fs.flight_path_angle_rad,
        vh.alpha_max_rad - fs.alpha_rad,
        fs.alpha_rad + vh.alpha_max_rad,
        vh.phi_max_rad - np.abs(fs.phi_rad),
        fs.thrust_n - vh.thrust_min_n,
        vh.thrust_max_n - fs.thrust_n,
    )).T
    limits = np.array([vh.v_min_mps, vh.v_max_mps, vh.a_max_mps2, vh.gamma_min_rad, vh.gamma_max_rad,
                       vh.alpha_max_rad, -vh.alpha_max_rad, vh.phi_max_rad, vh.thrust_min_n,
                       vh.thrust_max_n])
    scales = np.array([vh.v_max_mps, vh.v_max_mps, vh.a_max_mps2, 1.0, 1.0, vh.alpha_max_rad,
                       vh.alpha_max_rad, vh.phi_max_rad, vh.thrust_max_n, vh.thrust_max_n])
    return margins, limits, scales


def dense_margins(problem: Problem, T: float, control_points, samples: int = DEFAULT_SAMPLES):
    """Path-constraint margins of every UAV on a uniform grid, air-relative in the
    problem's wind.

    Returns
    -------
    (tau, margins, limits, scales): tau (samples,); margins (N, samples, 10) in units;
    limits and scales (N, 10).
    """
    tau = np.linspace(0.0, 1.0, samples)
    out, lims, scs = [], [], []
    for uav, P in zip(problem.uavs, control_points):
        B = bernstein.uniform_basis_matrices(P.shape[0] - 1, samples)
        vel = B.B1 @ P / T
        acc = B.B2 @ P / T**2
        m, lim, sc = constraint_margins(uav.vehicle, vel, acc, wind_mps=problem.wind_mps)
        out.append(m)
        lims.append(lim)
        scs.append(sc)
    # (N, 10, samples) underneath: each constraint's margins of a UAV contiguous.
    return tau, np.array([m.T for m in out]).transpose(0, 2, 1), np.stack(lims), np.stack(scs)


def all_squared_distance_coefficients(control_points):
    """:func:`bcbs_ros.core.pairs.squared_distance_coefficients` of every pair i < j,
    computed per degree in one batch (the same numbers as pair by pair).

    Returns
    -------
    (pairs, coefficients): ndarray (P, 2) of indices in order (0, 1), (0, 2) ...; a list
    of P ndarrays (2 n_ij + 1,), m^2, n_ij the larger degree of the pair.
    """
    cps = [np.asarray(P, dtype=float) for P in control_points]
    pairs = all_pairs(len(cps))
    degree = np.array([P.shape[0] - 1 for P in cps], dtype=int)
    pair_degree = np.maximum(degree[pairs[:, 0]], degree[pairs[:, 1]]) if pairs.size else np.zeros(0, int)
    out = [None] * len(pairs)
    for n in np.unique(pair_degree):
        members = np.flatnonzero(pair_degree == n)
        lifted = {k: bernstein.elevate(cps[k], int(n)) for k in np.unique(pairs[members])}
        D = np.stack([lifted[i] - lifted[j] for i, j in pairs[members]])  # (G, n+1, 3)
        Dt = D.transpose(0, 2, 1)
        c = bernstein.product(Dt, Dt).sum(axis=1)  # (G, 2n+1)
        for g, p in enumerate(members):
            out[p] = c[g]
    return pairs, out


def certify_separation(control_points, T: float, separation_m: float, ids=None, *,
                       tol_m: float = CERTIFICATE_TOL_M,
                       max_subdivisions: int = MAX_SUBDIVISIONS) -> SeparationCertificate:
    """Certify min over pairs and t in [0, T] of |p_i - p_j| against E_d (module docstring).

    Parameters
    ----------
    control_points : sequence of ndarray (n_k+1, 3), one per UAV, m.
    T : flight time, s (only to report the time of the minimum).
    separation_m : E_d, m.
    ids : UAV ids for the report (default: indices as strings).

    Returns
    -------
    SeparationCertificate.
    """
    N = len(control_points)
    ids = tuple(ids) if ids is not None else tuple(str(i) for i in range(N))
    E2 = separation_m**2
    if N < 2:
        return SeparationCertificate("certified", separation_m, math.inf, math.inf, None, 0.0, 0)
    pairs, coefficients = all_squared_distance_coefficients(control_points)
    # Finite coefficients (every plan that can pass) are subdivided as Python lists,
    # the same numbers at a fraction of numpy's cost per step on a dozen of them.
    finite = bool(np.isfinite(np.concatenate(coefficients)).all())
    if finite:
        coefficients = [c.tolist() for c in coefficients]
        split, low = bernstein.subdivide_row, min
    else:
        split, low = bernstein.subdivide_many, _array_min
    heap = []
    upper, upper_t, upper_pair = math.inf, 0.0, None
    for (i, j), c in zip(pairs, coefficients):
        for value, t in ((c[0], 0.0), (c[-1], 1.0)):
            if value < upper:
                upper, upper_t, upper_pair = float(value), t, (int(i), int(j))
        heap.append((float(low(c)), 0.0, 1.0, int(i), int(j), c))
    heapq.heapify(heap)
    subdivisions = 0
    lower = heap[0][0]
    while heap:
        lower, lo, hi, i, j, c = heap[0]
        # Bracket [lower, upper] on d^2; its width in metres is about (upper-lower)/(2 sqrt(upper)).
        if upper - lower <= 2.0 * tol_m * math.sqrt(max(upper, 0.0)) + 1e-12:
            break
        if subdivisions >= max_subdivisions:
            break
        heapq.heappop(heap)
        left, right = split(c, 0.5)
        subdivisions += 1
        mid = 0.5 * (lo + hi)
        if left[-1] < upper:
            upper, upper_t, upper_pair = float(left[-1]), mid, (i, j)
        heapq.heappush(heap, (float(low(left)), lo, mid, i, j, left))
        heapq.heappush(heap, (float(low(right)), mid, hi, i, j, right))
    lower = heap[0][0] if heap else lower
    lower = min(lower, upper)
    if upper < E2:
        status = "violated"
    elif lower >= E2:
        status = "certified"
    else:
        status = "indeterminate"
    return SeparationCertificate(
        status=status,
        separation_m=float(separation_m),
        min_lower_bound_m=math.sqrt(max(lower, 0.0)),
        min_sampled_m=math.sqrt(max(upper, 0.0)),
        pair=(ids[upper_pair[0]], ids[upper_pair[1]]),
        t_s=float(upper_t * T),
        subdivisions=subdivisions,
    )


def _array_min(c: np.ndarray) -> float:
    """The smallest coefficient, NaN if any is (numpy's rule; Python's ``min`` has none)."""
    return float(c.min())


def verify(problem: Problem, T: float, control_points, *, samples: int = DEFAULT_SAMPLES) -> VerificationReport:
    """Dense check of every path constraint plus the separation certificate.

    Parameters
    ----------
    problem : the problem the plan answers (vehicles, E_d).
    T : flight time, s.
    control_points : sequence of ndarray (n_k+1, 3), one per UAV in problem order, m.
    samples : dense grid size per UAV (>= 2000 recommended).

    Returns
    -------
    VerificationReport; ``ok`` only if every margin >= -VERIFY_RTOL * scale, the
    separation is certified and every no-fly zone is.
    """
    return verify_with_margins(problem, T, control_points, samples=samples)[0]


def verify_with_margins(problem: Problem, T: float, control_points, *, samples: int = DEFAULT_SAMPLES):
    """:func:`verify`, and the dense margins it judged.

    Returns
    -------
    (VerificationReport, (tau, margins, limits, scales)) with the second part as
    :func:`dense_margins` returns it, so a caller that refines on the violations need not
    invert every curve again.
    """
    if not (isinstance(T, (int, float, np.floating)) and math.isfinite(T) and T > 0):
        raise InvalidInputError("T", T, "must be a finite number of seconds > 0")
    if len(control_points) != len(problem.uavs):
        raise InvalidInputError("control_points", len(control_points),
                                f"need one (n+1, 3) array per UAV ({len(problem.uavs)})")
    dense = dense_margins(problem, T, control_points, samples)
    tau, margins, limits, scales = dense
    ok = True
    checks = []
    ids = problem.ids
    for c, (name, unit) in enumerate(CONSTRAINTS):
        m = margins[:, :, c]
        if not np.all(np.isfinite(m)):
            i, q = np.argwhere(~np.isfinite(m))[0]
            worst_margin, i, q = -math.inf, int(i), int(q)
        else:
            i, q = np.unravel_index(np.argmin(m), m.shape)
            worst_margin = float(m[i, q])
        limit = float(limits[i, c])
        # Lower bounds: value = limit + margin; upper bounds (roll: |phi|): limit - margin.
        value = limit + worst_margin if name.endswith("_min") else limit - worst_margin
        checks.append(ConstraintCheck(name, unit, limit, value, worst_margin, ids[i], float(tau[q] * T)))
        if not worst_margin >= -VERIFY_RTOL * scales[i, c]:
            ok = False
    cert = certify_separation(control_points, T, problem.separation_m, ids)
    if problem.committed:  # a named replan: also against the others' plans in force
        cert = merge_certificates(cert, certify_committed(ids, control_points, T, problem.committed,
                                                          problem.separation_m))
        cert = merge_certificates(cert, certify_after_arrival(ids, control_points, T, problem.committed,
                                                              problem.separation_m,
                                                              _loiters(problem, T, control_points)))
    zones = certify_zones(control_points, T, problem.no_fly_zones, ids)
    ok = ok and cert.certified and all(z.certified for z in zones)
    report = VerificationReport(ok=ok, samples_per_uav=int(samples), constraints=tuple(checks), separation=cert,
                                zones=zones)
    return report, dense


def _loiters(problem: Problem, T: float, control_points) -> list:
    """The hold circle each UAV of ``problem`` enters at T (``control_points`` per UAV
    (n+1, 3) m), in the problem's wind: what its follower flies after the plan."""
    out = []
    for uav, P in zip(problem.uavs, control_points):
        P = np.asarray(P, dtype=float)
        velocity = (P.shape[0] - 1) * (P[-1] - P[-2]) / T  # p'(T), m/s
        out.append(loiter_circle(P[-1], velocity, uav.vehicle, wind_mps=problem.wind_mps))
    return out
