r"""Other UAVs' plans in force as fixed moving obstacles: a partial (named) replan.

A named replan solves only some UAVs; every other UAV keeps flying its committed plan
(epoch t0_k, flight time T_k, its curve, then its loiter circle). With t measured from the
new plan's epoch t0 and :math:`s_k = t_{0,k} - t_0` (usually < 0), UAV k is at

* :math:`q_k(t) = P_{k,0}` for :math:`t < s_k` (before its plan, as the follower holds it),
* :math:`q_k(t) = \sum_j B_{n,j}((t - s_k)/T_k) P_{k,j}` for :math:`s_k \le t \le s_k + T_k`,
* on its loiter circle (centre c, radius R, altitude z_c) after :math:`s_k + T_k`.

Rows, on the NLP's separation grid :math:`\tau_q` (:math:`t_q = \tau_q T`), per named
UAV i and committed UAV k, ``>= 0`` when satisfied:

* curve (and before it): :math:`(|p_i(\tau_q) - q_k(t_q)|^2 - E_d^2) / E_d^2`;
* loiter: :math:`((\rho - R)^2 + (p_z - z_c)^2 - E_d^2) / E_d^2`,
  :math:`\rho = |p_{i,xy} - c_{xy}|`: the squared distance to the whole circle.

The loiter bound (sufficient, stated): while UAV k loiters, the named UAV keeps E_d from
*every point* of k's circle, whatever k's phase on it. It is exact for any phase, so it
also holds when the follower enters the circle a little late, and it is what the
certificate proves: on each subdivision piece of p_i, :math:`\rho^2` lies between the
smallest and largest Bernstein coefficient of :math:`|p_{i,xy} - c_{xy}|^2` and
:math:`p_z - z_c` between those of its z row, which bounds the distance to the circle
from below. On the curve pieces both curves are restricted to the same time interval
(de Casteljau, affine in time) and :math:`|p_i - q_k|^2` is a polynomial of degree
:math:`n_i + n_k` in the common local parameter, bounded by its Bernstein coefficients as
in :func:`bcbs_ros.core.verify.certify_separation`. The certificate covers the new
curves' span [0, T]; after T, :func:`certify_after_arrival` bounds each committed curve
still flown from the named UAV's whole loiter circle (the same bound, roles swapped; no
rows: a plan that fails it is not verified), and once both hold, the two whole circles.
numpy only.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from . import bernstein
from .errors import InvalidInputError
from .loiter import LoiterCircle
from .pairs import squared_distance_coefficients
from .result import CERTIFICATE_TOL_M, MAX_SUBDIVISIONS, SeparationCertificate


@dataclass(frozen=True)
class CommittedFlight:
    """Another UAV's flight in force, seen from the epoch of the plan being solved.

    Attributes
    ----------
    uav_id : its id.
    control_points : ndarray (n+1, 3), ENU m, its committed curve.
    start_s : its plan's epoch minus the new plan's epoch, s (<= 0 when it flies already).
    duration_s : its T_k, s (> 0).
    loiter : its hold circle after its T_k (:class:`bcbs_ros.core.loiter.LoiterCircle`).
    """

    uav_id: str
    control_points: np.ndarray
    start_s: float
    duration_s: float
    loiter: LoiterCircle

    def __post_init__(self):
        P = np.array(self.control_points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2 or not np.all(np.isfinite(P)):
            raise InvalidInputError(f"committed[{self.uav_id}].control_points", P.shape,
                                    "must be finite, shape (n+1, 3) with n >= 1")
        P.setflags(write=False)
        object.__setattr__(self, "control_points", P)
        for name in ("start_s", "duration_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
                raise InvalidInputError(f"committed[{self.uav_id}].{name}", v, "must be a finite number of s")
            object.__setattr__(self, name, float(v))
        if self.duration_s <= 0.0:
            raise InvalidInputError(f"committed[{self.uav_id}].duration_s", self.duration_s, "must be > 0 s")
        if not isinstance(self.loiter, LoiterCircle):
            raise InvalidInputError(f"committed[{self.uav_id}].loiter", self.loiter, "must be a LoiterCircle")

    @property
    def end_s(self) -> float:
        """When it enters its loiter, s after the new epoch."""
        return self.start_s + self.duration_s

    def position_at(self, t) -> np.ndarray:
        """Where it is at ``t`` (k,) s after the new epoch, (k, 3) m (on the loiter circle at
        its own phase: the real position, not the bound)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((t.size, 3))
        s = np.clip((t - self.start_s) / self.duration_s, 0.0, 1.0)
        on_curve = t <= self.end_s
        out[on_curve] = bernstein.evaluate(self.control_points, s[on_curve])
        if np.any(~on_curve):
            out[~on_curve] = self.loiter.sample(t[~on_curve] - self.end_s)[0]
        return out


def circle_distance_sq(p, loiter: LoiterCircle) -> np.ndarray:
    """Squared distance of the points ``p`` (k, 3) m to the loiter circle, (k,) m^2."""
    p = np.atleast_2d(p)
    rho = np.hypot(p[:, 0] - loiter.center_m[0], p[:, 1] - loiter.center_m[1])
    return (rho - loiter.radius_m) ** 2 + (p[:, 2] - loiter.center_m[2]) ** 2


def check_committed(uav_ids, committed) -> tuple:
    """``committed`` as a tuple of CommittedFlight whose ids are not among ``uav_ids``;
    InvalidInputError naming the entry otherwise."""
    out = tuple(committed)
    seen = set(uav_ids)
    for k, c in enumerate(out):
        if not isinstance(c, CommittedFlight):
            raise InvalidInputError(f"committed[{k}]", type(c).__name__, "must be a CommittedFlight")
        if c.uav_id in seen:
            raise InvalidInputError(f"committed[{k}].uav_id", c.uav_id,
                                    "is already a UAV of the problem or another committed flight")
        seen.add(c.uav_id)
    return out


def check_starts(problem) -> None:
    """InvalidInputError when a named UAV starts closer than E_d to a committed UAV at the
    epoch (no separated plan exists), naming both and the distance."""
    for c in problem.committed:
        q = c.position_at(0.0)[0]
        for u in problem.uavs:
            d = float(np.linalg.norm(u.start.position - q))
            if d < problem.separation_m:
                raise InvalidInputError(
                    f"uav[{u.id}].start.position_m", u.start.position_m,
                    f"is {d:.1f} m from {c.uav_id} on its plan in force at the epoch, less than "
                    f"separation_m = {problem.separation_m:g}: no separated plan exists")


class CommittedRows:
    """Rows and their derivatives against every committed flight on a separation grid.

    Parameters
    ----------
    committed : tuple of CommittedFlight (K of them).
    sep_tau : ndarray (ks,), tau of the separation rows of the named UAVs' NLP.
    separation_m : E_d, m.

    Rows are ordered (named uav i, committed k, node q), flat index ``(i K + k) ks + q``.
    """

    #: Below this horizontal distance to a circle's centre the row's gradient in x, y is
    #: taken as zero (rho = 0 is the one point where rho is not differentiable), m.
    RHO_FLOOR_M = 1e-9

    def __init__(self, committed, sep_tau, separation_m: float):
        self.committed = tuple(committed)
        self.K = len(self.committed)
        self.tau = np.asarray(sep_tau, dtype=float)
        self.E2 = float(separation_m) ** 2

    def evaluate(self, T: float, positions: np.ndarray):
        """Rows at flight time ``T`` (s) with the named UAVs at ``positions`` (ks, N, 3) m.

        Returns
        -------
        (rows, grad_p, grad_T): ndarray (N, K, ks), (N, K, ks, 3) the derivative of each
        row in p_i(tau_q) (1/m), (N, K, ks) its partial derivative in T at fixed p_i (1/s).
        """
        ks, N, _ = positions.shape
        p = positions.transpose(1, 0, 2)  # (N, ks, 3)
        rows = np.empty((N, self.K, ks))
        gp = np.zeros((N, self.K, ks, 3))
        gT = np.zeros((N, self.K, ks))
        t = self.tau * T
        for k, c in enumerate(self.committed):
            on_curve = t <= c.end_s
            s = np.clip((t - c.start_s) / c.duration_s, 0.0, 1.0)
            q = bernstein.evaluate(c.control_points, s)
            # dq/dT at fixed tau: q'(s) tau / T_k inside the curve, 0 before it (it holds P_0).
            inside = on_curve & (t >= c.start_s)
            dq = bernstein.evaluate(c.control_points, s, 1) * (self.tau * inside / c.duration_s)[:, None]
            delta = p - q[None]
            rows[:, k] = np.einsum("iqa,iqa->iq", delta, delta)
            gp[:, k] = 2.0 * delta
            gT[:, k] = -2.0 * np.einsum("iqa,qa->iq", delta, dq)
            lo = np.flatnonzero(~on_curve)
            if lo.size:
                L = c.loiter
                h = p[:, lo, :2] - L.center_m[:2]
                rho = np.linalg.norm(h, axis=2)
                dz = p[:, lo, 2] - L.center_m[2]
                rows[:, k, lo] = (rho - L.radius_m) ** 2 + dz**2
                floor = self.RHO_FLOOR_M
                scale = np.where(rho > floor, (rho - L.radius_m) / np.maximum(rho, floor), 0.0)
                gp[:, k, lo, :2] = 2.0 * scale[..., None] * h
                gp[:, k, lo, 2] = 2.0 * dz
                gT[:, k, lo] = 0.0  # the circle does not move
        return (rows - self.E2) / self.E2, gp / self.E2, gT / self.E2


def committed_jacobian(nlp, obs_index: np.ndarray, cache: dict) -> np.ndarray:
    r"""Jacobian of the committed rows ``obs_index`` (flat, see :class:`CommittedRows`) in
    the NLP's scaled variables, shape (s, nlp.n_vars).

    With :math:`p_i(\tau_q) = B_{fixed}F(T) + B_{free}X`, d p / d T at fixed tau is the
    NLP's ``c1`` and d p / d X the free basis row, so
    :math:`\partial g/\partial x_0 = T_{ref}(g_p \cdot c_1 + g_T)` and
    :math:`\partial g/\partial X_a = L\, g_{p,a} B_{free}`.
    """
    K, ks = nlp.committed.K, nlp.ks
    i, k, q = np.unravel_index(obs_index, (nlp.N, K, ks))
    gp = cache["obs_gp"][i, k, q]  # (s, 3)
    J = nlp.position_rows_jacobian(i, q, gp, np.zeros((obs_index.size, nlp.n_vars)))
    J[:, 0] += nlp.T_ref * cache["obs_gT"][i, k, q]
    return J


def _segment(P: np.ndarray, a: float, b: float) -> np.ndarray:
    """Control points of the Bezier curve P restricted to [a, b] in [0, 1], re-parameterised
    to [0, 1] (de Casteljau twice; exact)."""
    if b < 1.0:
        P = bernstein.subdivide(P, b)[0]
    if a > 0.0:
        P = bernstein.subdivide(P, a / b)[1]
    return P


def _circle_lower_sq(P: np.ndarray, loiter: LoiterCircle) -> float:
    """A lower bound of the squared distance from the curve P (on its whole parameter
    range) to the loiter circle, m^2, from the Bernstein hulls of rho^2 and z - z_c."""
    h = P[:, :2] - loiter.center_m[:2]
    rho2 = bernstein.product(h.T, h.T).sum(axis=0)
    rho_lo, rho_hi = math.sqrt(max(float(rho2.min()), 0.0)), math.sqrt(max(float(rho2.max()), 0.0))
    radial = max(0.0, rho_lo - loiter.radius_m, loiter.radius_m - rho_hi)
    dz = P[:, 2] - loiter.center_m[2]
    vertical = 0.0 if dz.min() <= 0.0 <= dz.max() else float(np.abs(dz).min())
    return radial**2 + vertical**2


class _Bracket:
    """The running bracket of the certificate: the smallest bound proven so far from above
    (``upper``, on the real positions) and of the quantity the rows bound (``bound_upper``:
    on loiter pieces the distance to the whole circle, never more than the real one)."""

    def __init__(self):
        self.upper, self.t, self.pair = math.inf, 0.0, None
        self.bound_upper = math.inf

    def sample(self, d2_real: float, d2_bound: float, t: float, pair) -> None:
        if d2_real < self.upper:
            self.upper, self.t, self.pair = d2_real, t, pair
        self.bound_upper = min(self.bound_upper, d2_bound)

    def settled(self, lower: float, E2: float, tol_m: float) -> bool:
        """The search can stop with ``lower`` (m^2) the smallest bound left: decided (a real
        violation, or the bound itself below E_d^2 where ``lower`` is too), or the bracket
        narrower than ``tol_m``."""
        if self.upper < E2 or self.bound_upper < E2 and lower < E2:
            return True
        return self.bound_upper - lower <= 2.0 * tol_m * math.sqrt(max(self.bound_upper, 0.0)) + 1e-12


def _pieces(c: CommittedFlight, T: float):
    """(tau_a, tau_b, kind) of the stretches of [0, 1] where ``c`` holds, flies, loiters."""
    cuts = [0.0, min(max(c.start_s / T, 0.0), 1.0), min(max(c.end_s / T, 0.0), 1.0), 1.0]
    for (a, b), kind in zip(zip(cuts[:-1], cuts[1:]), ("hold", "curve", "loiter")):
        if b > a:
            yield a, b, kind


def certify_committed(ids, control_points, T: float, committed, separation_m: float, *,
                      tol_m: float = CERTIFICATE_TOL_M,
                      max_subdivisions: int = MAX_SUBDIVISIONS) -> SeparationCertificate:
    """Certify every named UAV against every committed flight for t in [0, T] (module
    docstring: curve pieces exactly bounded, loiter pieces by the whole circle).

    Parameters
    ----------
    ids : ids of the named UAVs; control_points : per named UAV (n_i+1, 3), m.
    T : the named UAVs' flight time, s. committed : CommittedFlight sequence.
    separation_m : E_d, m.

    Returns
    -------
    SeparationCertificate; ``pair`` is (named id, committed id) of the closest approach
    sampled, ``t_s`` its time after the new epoch.
    """
    E2 = separation_m**2
    heap, br, counter = [], _Bracket(), 0
    for i, P in enumerate(control_points):
        P = np.asarray(P, dtype=float)
        for c in committed:
            pair = (ids[i], c.uav_id)
            for a, b, kind in _pieces(c, T):
                Pi = _segment(P, a, b)
                if kind == "loiter":
                    item, lower = (Pi, c, pair, kind), _circle_lower_sq(Pi, c.loiter)
                else:
                    sa, sb = ((a * T - c.start_s) / c.duration_s, (b * T - c.start_s) / c.duration_s) \
                        if kind == "curve" else (0.0, 0.0)
                    Q = _segment(c.control_points, max(sa, 0.0), min(sb, 1.0)) if kind == "curve" \
                        else np.repeat(c.control_points[:1], 2, axis=0)
                    coef = squared_distance_coefficients(Pi, Q)
                    item, lower = (coef, c, pair, kind), float(coef.min())
                _sample_ends(br, item, a, b, T)
                heapq.heappush(heap, (lower, counter, a, b, item))
                counter += 1
    subdivisions = 0
    while heap:
        lower, _, a, b, item = heap[0]
        if br.settled(lower, E2, tol_m) or subdivisions >= max_subdivisions:
            break
        heapq.heappop(heap)
        subdivisions += 1
        mid = 0.5 * (a + b)
        data, c, pair, kind = item
        if kind == "loiter":
            halves = [(h, _circle_lower_sq(h, c.loiter)) for h in bernstein.subdivide(data, 0.5)]
        else:
            halves = [(h, float(h.min())) for h in bernstein.subdivide_many(data, 0.5)]
        for (h, low), (lo, hi) in zip(halves, ((a, mid), (mid, b))):
            sub = (h, c, pair, kind)
            _sample_ends(br, sub, lo, hi, T)
            heapq.heappush(heap, (low, counter, lo, hi, sub))
            counter += 1
    lower = min(heap[0][0] if heap else math.inf, br.bound_upper)
    if br.upper < E2:
        status = "violated"
    elif lower >= E2:
        status = "certified"
    else:
        status = "indeterminate"
    return SeparationCertificate(status=status, separation_m=float(separation_m),
                                 min_lower_bound_m=math.sqrt(max(lower, 0.0)),
                                 min_sampled_m=math.sqrt(max(br.upper, 0.0)), pair=br.pair,
                                 t_s=float(br.t), subdivisions=subdivisions)


def _sample_ends(br: _Bracket, item, a: float, b: float, T: float) -> None:
    """Record the real and the bounded squared distance at the right end of a piece (the
    left end is the right end of its neighbour, or tau = 0, sampled with the first piece)."""
    data, c, pair, kind = item
    for tau, local in ((a, 0), (b, -1)) if a == 0.0 else ((b, -1),):
        t = tau * T
        if kind == "loiter":
            p = data[local]
            real = float(np.sum((p - c.position_at(t)[0]) ** 2))
            bound = float(circle_distance_sq(p[None], c.loiter)[0])
        else:
            real = bound = float(data[local])
        br.sample(real, bound, t, pair)


def certify_after_arrival(ids, control_points, T: float, committed, separation_m: float, loiters, *,
                          tol_m: float = CERTIFICATE_TOL_M,
                          max_subdivisions: int = MAX_SUBDIVISIONS) -> SeparationCertificate:
    """Certify every named UAV's loiter after T against every committed flight still on its
    curve (or holding before it) then: E_d from the *whole* circle of the named UAV,
    whatever its phase (the bound of the loiter rows with the roles swapped), for t in
    [T, end_s] of each committed flight; and, once both hold, E_d between the two whole
    circles (:func:`circles_distance_sq`). Without it a named UAV that arrives early holds
    on a circle the others fly through later.

    Parameters
    ----------
    ids, control_points, T, committed, separation_m : as :func:`certify_committed`.
    loiters : per named UAV its LoiterCircle after T (entered at t = T).

    Returns
    -------
    SeparationCertificate (``pair`` (named id, committed id), ``t_s`` after the new
    epoch, >= T); certified with +inf bounds when every committed flight ends by T.
    """
    E2 = separation_m**2
    heap, br, counter = [], _Bracket(), 0
    circles = (math.inf, T, None)  # both holding: (squared bound, from when, pair)
    for i, L in enumerate(loiters):
        for c in committed:
            both = circles_distance_sq(L, c.loiter)
            if both < circles[0]:
                circles = (both, max(T, c.end_s), (ids[i], c.uav_id))
            pieces = []
            if c.start_s > T:  # it holds P_0 until its plan starts (module docstring)
                pieces.append((np.repeat(c.control_points[:1], 2, axis=0), T, c.start_s))
            a = max(T, c.start_s)
            if c.end_s > a:
                pieces.append((_segment(c.control_points, (a - c.start_s) / c.duration_s, 1.0), a, c.end_s))
            for Q, ta, tb in pieces:
                item = (Q, c, L, ids[i], ta, tb)
                _sample_after(br, item, ta, T)
                _sample_after(br, item, tb, T)
                heapq.heappush(heap, (_circle_lower_sq(Q, L), counter, item))
                counter += 1
    subdivisions = 0
    while heap:
        if br.settled(heap[0][0], E2, tol_m) or subdivisions >= max_subdivisions:
            break
        _, _, (Q, c, L, uid, ta, tb) = heapq.heappop(heap)
        subdivisions += 1
        mid = 0.5 * (ta + tb)
        for h, (lo, hi) in zip(bernstein.subdivide(Q, 0.5), ((ta, mid), (mid, tb))):
            sub = (h, c, L, uid, lo, hi)
            _sample_after(br, sub, mid, T)
            heapq.heappush(heap, (_circle_lower_sq(h, L), counter, sub))
            counter += 1
    lower = min(heap[0][0] if heap else math.inf, br.bound_upper)
    status = "violated" if br.upper < E2 else "certified" if min(lower, circles[0]) >= E2 else "indeterminate"
    pair, t_s = (br.pair, br.t) if br.pair else (None, T)
    if status == "indeterminate" and circles[0] < E2 <= lower:  # the two holds, whatever their phases
        _, t_s, pair = circles
    return SeparationCertificate(status=status, separation_m=float(separation_m),
                                 min_lower_bound_m=math.sqrt(max(min(lower, circles[0]), 0.0)),
                                 min_sampled_m=math.sqrt(max(br.upper, 0.0)), pair=pair,
                                 t_s=float(t_s), subdivisions=subdivisions)


def circles_distance_sq(a: LoiterCircle, b: LoiterCircle) -> float:
    """Squared smallest distance between two level circles, m^2 (closed form: the gap of the
    planar circles, max(0, d - R_a - R_b, |R_a - R_b| - d) with d the distance of the
    centres, and the altitude difference)."""
    d = float(np.hypot(*(a.center_m[:2] - b.center_m[:2])))
    gap = max(0.0, d - a.radius_m - b.radius_m, abs(a.radius_m - b.radius_m) - d)
    return gap**2 + float(a.center_m[2] - b.center_m[2]) ** 2


def _sample_after(br: _Bracket, item, t: float, T: float) -> None:
    """Record, at ``t`` s (>= T), the real squared distance of the committed flight to the
    named UAV on its circle and the bounded one (to the whole circle)."""
    _, c, L, uid, _, _ = item
    q = c.position_at(t)
    real = float(np.sum((L.sample(t - T)[0][0] - q[0]) ** 2))
    br.sample(real, float(circle_distance_sq(q, L)[0]), t, (uid, c.uav_id))


def merge_certificates(fleet: SeparationCertificate, committed: SeparationCertificate) -> SeparationCertificate:
    """One certificate of both: the worse status, the smaller bounds, and the pair and time
    of the part that fails (or of the closer one when both pass or both fail)."""
    rank = {"certified": 0, "indeterminate": 1, "violated": 2}
    worst = max(fleet, committed, key=lambda c: (rank[c.status], -c.min_sampled_m))
    return SeparationCertificate(
        status=worst.status, separation_m=fleet.separation_m,
        min_lower_bound_m=min(fleet.min_lower_bound_m, committed.min_lower_bound_m),
        min_sampled_m=min(fleet.min_sampled_m, committed.min_sampled_m),
        pair=worst.pair, t_s=worst.t_s, subdivisions=fleet.subdivisions + committed.subdivisions)


def closest_taus(control_points, T: float, committed, separation_m: float, tau: np.ndarray,
                 margin: float) -> list:
    """Local minima in tau (of the grid ``tau``) of each named UAV's distance to each
    committed flight (loiter: to its circle) below E_d (1 + margin): separation grid points
    for the next round of a failed check."""
    out = []
    E2 = separation_m**2 * (1.0 + margin)
    rows = CommittedRows(committed, tau, separation_m)
    pos = np.stack([bernstein.evaluate(P, tau) for P in control_points], axis=1)  # (k, N, 3)
    g, _, _ = rows.evaluate(T, pos)
    d2 = (g + 1.0) * separation_m**2
    for row in d2.reshape(-1, tau.size):
        idx = np.flatnonzero((row[1:-1] < row[:-2]) & (row[1:-1] <= row[2:]) & (row[1:-1] < E2)) + 1
        out.extend(tau[idx])
    return out
