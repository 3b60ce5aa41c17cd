r"""No-fly zones: vertical cylinders a plan must stay out of, and their certificate.

A zone is the open set
:math:`\{p : (p_x - c_x)^2 + (p_y - c_y)^2 < r^2,\ z_{min} < p_z < z_{max}\}`; with
``z_min_m = -inf`` and ``z_max_m = +inf`` it is the whole column. A curve touching the
surface is outside.

Certificate. For a UAV with control points P (n+1, 3) the squared horizontal distance to
the axis, :math:`h(\tau) = (x(\tau) - c_x)^2 + (y(\tau) - c_y)^2`, is a polynomial of
degree 2n whose Bernstein coefficients follow from the product rule, and z is one of
degree n. On a piece of [0, 1] the curve is proven outside when the smallest coefficient
of h is at least r^2, or every z coefficient is at least z_max, or every one at most
z_min (a Bernstein polynomial lies between its extreme coefficients). Best-first
de Casteljau subdivision brackets the smallest horizontal distance over the times the
curve is within the zone's altitude band:
``clearance_lower_bound_m <= min (|p_xy - c| - r) <= clearance_sampled_m``; "certified"
means the lower bound is >= 0 (or no time is in the band), "violated" that a sample is
inside, "indeterminate" that the subdivision limit came first; ``t_s`` then names where.

Scenario form (key ``no_fly_zones``, a list) and the flat parameter form (5 numbers per
zone) are both read and written here.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from . import bernstein
from .errors import InvalidInputError
from .loiter import loiter_circle
from .numbers import real

#: Width of the clearance bracket the certificate refines to, m.
ZONE_TOL_M = 1e-3
#: Subdivision cap per zone; past it the certificate is "indeterminate" unless decided.
ZONE_MAX_SUBDIVISIONS = 20000
#: Keys of one zone in a scenario file.
ZONE_KEYS = ("center_m", "radius_m", "z_min_m", "z_max_m")
#: Numbers per zone in the flat parameter form: [c_x, c_y, r, z_min, z_max].
FLAT_ZONE_SIZE = 5


@dataclass(frozen=True)
class NoFlyZone:
    """A vertical cylinder no UAV may enter (ENU, z up).

    Attributes
    ----------
    center_m : ndarray (2,), the axis (x, y), m; finite.
    radius_m : r, m; finite, > 0.
    z_min_m, z_max_m : altitude band, m; -inf / +inf for a column open below / above;
        z_min_m < z_max_m.
    """

    center_m: np.ndarray
    radius_m: float
    z_min_m: float = -math.inf
    z_max_m: float = math.inf

    def __post_init__(self):
        c = self.center_m
        if isinstance(c, (str, bytes)) or not hasattr(c, "__len__") or len(c) != 2:
            raise InvalidInputError("no_fly_zone.center_m", c, "must be 2 numbers [x, y] in m")
        c = np.array([real(v, f"no_fly_zone.center_m[{k}]") for k, v in enumerate(c)])
        if not np.all(np.isfinite(c)):
            raise InvalidInputError("no_fly_zone.center_m", c.tolist(), "must be finite")
        c.setflags(write=False)
        object.__setattr__(self, "center_m", c)
        r = real(self.radius_m, "no_fly_zone.radius_m")
        if not math.isfinite(r) or r <= 0.0:
            raise InvalidInputError("no_fly_zone.radius_m", self.radius_m, "must be a finite number > 0")
        object.__setattr__(self, "radius_m", r)
        lo = real(self.z_min_m, "no_fly_zone.z_min_m")
        hi = real(self.z_max_m, "no_fly_zone.z_max_m")
        if lo == math.inf:
            raise InvalidInputError("no_fly_zone.z_min_m", lo, "must be finite or -inf")
        if hi == -math.inf:
            raise InvalidInputError("no_fly_zone.z_max_m", hi, "must be finite or +inf")
        if not lo < hi:
            raise InvalidInputError("no_fly_zone.z_min_m", lo, f"must be below z_max_m = {hi:g}")
        object.__setattr__(self, "z_min_m", lo)
        object.__setattr__(self, "z_max_m", hi)

    def __eq__(self, other):
        return isinstance(other, NoFlyZone) and self.as_flat() == other.as_flat()

    def __hash__(self):
        return hash(tuple(self.as_flat()))

    @property
    def column(self) -> bool:
        """The zone is the whole column (no altitude bound)."""
        return self.z_min_m == -math.inf and self.z_max_m == math.inf

    def as_flat(self) -> list:
        """[c_x, c_y, r, z_min, z_max] (the parameter form), m."""
        return [float(self.center_m[0]), float(self.center_m[1]), self.radius_m, self.z_min_m, self.z_max_m]

    def horizontal_distance_m(self, position) -> float:
        """Distance of ``position`` (3,) to the axis, m."""
        return float(np.hypot(position[0] - self.center_m[0], position[1] - self.center_m[1]))

    def in_band(self, z):
        """``z`` (m; a number or an ndarray) is strictly inside the altitude band."""
        return (self.z_min_m < z) & (z < self.z_max_m)

    def contains(self, position) -> bool:
        """``position`` (3,) is inside the open cylinder."""
        return self.horizontal_distance_m(position) < self.radius_m and self.in_band(position[2])


def _renamed(exc: InvalidInputError, prefix: str, error=InvalidInputError) -> InvalidInputError:
    return error(exc.field.replace("no_fly_zone", prefix, 1), exc.value, exc.reason)


def zone_from_dict(data, path: str, error=InvalidInputError) -> NoFlyZone:
    """A zone from ``{center_m: [x, y], radius_m: r, z_min_m: a, z_max_m: b}`` (z keys
    optional); ``error`` (an InvalidInputError class) names ``path`` and the key."""
    if not isinstance(data, dict):
        raise error(path, data, "must be a mapping {center_m: [x, y], radius_m: r, z_min_m: a, z_max_m: b}")
    for key in data:
        if key not in ZONE_KEYS:
            raise error(f"{path}.{key}", data[key], f"unknown key (known: {', '.join(ZONE_KEYS)})")
    for key in ("center_m", "radius_m"):
        if key not in data:
            raise error(f"{path}.{key}", None, "required key is missing")
    try:
        return NoFlyZone(center_m=data["center_m"], radius_m=data["radius_m"],
                         z_min_m=data.get("z_min_m", -math.inf), z_max_m=data.get("z_max_m", math.inf))
    except InvalidInputError as exc:
        raise _renamed(exc, path, error) from None


def zone_to_dict(zone: NoFlyZone) -> dict:
    """The scenario form of ``zone``; open bounds are left out."""
    out = {"center_m": [float(zone.center_m[0]), float(zone.center_m[1])], "radius_m": zone.radius_m}
    if zone.z_min_m > -math.inf:
        out["z_min_m"] = zone.z_min_m
    if zone.z_max_m < math.inf:
        out["z_max_m"] = zone.z_max_m
    return out


def zones_from_flat(values, name: str = "no_fly_zones") -> tuple:
    """Zones from the flat parameter form: 5 numbers per zone, [c_x, c_y, r, z_min, z_max]
    (m; -inf / +inf for an open bound). None or an empty list: no zone."""
    if values is None:
        return ()
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise InvalidInputError(name, values, "must be a list of numbers, 5 per zone [c_x, c_y, r, z_min, z_max]")
    values = list(values)
    if len(values) % FLAT_ZONE_SIZE:
        raise InvalidInputError(name, values, f"has {len(values)} numbers: need 5 per zone "
                                "[c_x, c_y, r, z_min, z_max] (m; -.inf / .inf for an open bound)")
    zones = []
    for k in range(0, len(values), FLAT_ZONE_SIZE):
        cx, cy, r, lo, hi = values[k : k + FLAT_ZONE_SIZE]
        try:
            zones.append(NoFlyZone(center_m=(cx, cy), radius_m=r, z_min_m=lo, z_max_m=hi))
        except InvalidInputError as exc:
            raise _renamed(exc, f"{name}[{k // FLAT_ZONE_SIZE}]") from None
    return tuple(zones)


def zones_to_flat(zones) -> list:
    """The flat parameter form of ``zones``."""
    return [v for z in zones for v in z.as_flat()]


def check_zones(zones) -> tuple:
    """``zones`` as a tuple of NoFlyZone; InvalidInputError otherwise."""
    try:
        zones = tuple(zones)
    except TypeError:
        raise InvalidInputError("no_fly_zones", zones, "must be a sequence of NoFlyZone") from None
    for k, z in enumerate(zones):
        if not isinstance(z, NoFlyZone):
            raise InvalidInputError(f"no_fly_zones[{k}]", z, "must be a NoFlyZone")
    return zones


def zones_from_list(value, error=InvalidInputError) -> tuple:
    """The scenario key ``no_fly_zones``: a list of zone mappings (:func:`zone_from_dict`)."""
    if not isinstance(value, (list, tuple)):
        raise error("no_fly_zones", value, "must be a list of {center_m: [x, y], radius_m: r, z_min_m: a, z_max_m: b}")
    return tuple(zone_from_dict(v, f"no_fly_zones[{k}]", error) for k, v in enumerate(value))


def check_ends_outside(zones, uavs, *, by_index: bool = False, error=InvalidInputError) -> None:
    """Refuse a start or goal of ``uavs`` (UavSpec) inside a zone: ``error`` names the
    UAV (``uav[<id>]``, or ``uavs[<k>]`` with ``by_index``), the end, the zone and the
    horizontal distance to its axis."""
    for i, u in enumerate(uavs):
        for end in ("start", "goal"):
            position = getattr(u, end).position
            for k, z in enumerate(zones):
                if z.contains(position):
                    who = f"uavs[{i}]" if by_index else f"uav[{u.id}]"
                    raise error(f"{who}.{end}.position_m", [float(v) for v in position],
                                f"is inside no_fly_zones[{k}]: {z.horizontal_distance_m(position):.1f} m from its "
                                f"axis, radius_m = {z.radius_m:g}, altitude in ({z.z_min_m:g}, {z.z_max_m:g}) m")


def check_holds_outside(zones, uavs, wind_mps) -> None:
    """Refuse a goal of ``uavs`` (UavSpec) whose hold circle enters a zone: after T each
    follower loiters on the level circle through its goal (:func:`bcbs_ros.core.loiter.loiter_circle`,
    fixed by the goal's velocity, the vehicle and the wind ``wind_mps`` (3,) m/s), which no
    curve of the plan can move. Closed form: at the circle's altitude, the horizontal
    distance of its points to a zone's axis spans [| |c - a| - R |, |c - a| + R]."""
    for u in uavs:
        goal = u.goal
        try:
            circle = loiter_circle(goal.position, goal.ground_velocity(wind_mps), u.vehicle, wind_mps=wind_mps)
        except InvalidInputError:  # no hold circle (a vertical end): the follower refuses such a plan
            continue
        z_c = float(circle.center_m[2])
        for k, z in enumerate(zones):
            if not z.in_band(z_c):
                continue
            nearest = abs(float(np.hypot(*(circle.center_m[:2] - z.center_m))) - circle.radius_m)
            if nearest < z.radius_m:
                raise InvalidInputError(
                    f"uav[{u.id}].goal.position_m", [float(v) for v in goal.position],
                    f"its hold circle after T (centre ({circle.center_m[0]:.1f}, {circle.center_m[1]:.1f}) m, "
                    f"radius {circle.radius_m:.1f} m) comes {nearest:.1f} m from the axis of no_fly_zones[{k}], "
                    f"radius_m = {z.radius_m:g}: the hold would enter it")


# ----------------------------------------------------------------------- certificate

@dataclass(frozen=True)
class ZoneCertificate:
    """One zone against every UAV's curve, for all t in [0, T] (module docstring).

    Attributes
    ----------
    zone : index of the zone in ``Problem.no_fly_zones``.
    status : ``"certified"``, ``"violated"`` (a sample inside) or ``"indeterminate"``.
    radius_m : r, m.
    clearance_lower_bound_m : certified lower bound of the smallest horizontal distance to
        the zone's surface while in its altitude band, m (negative: not proven; +inf: no
        UAV is ever in the band).
    clearance_sampled_m : the smallest such distance at an evaluated t, m (+inf when no
        evaluated t was in the band: the certificate stops refining once every piece left
        is proven outside horizontally).
    uav_id : the UAV of the sampled minimum, or of the undecided piece (None if none).
    t_s : time of that minimum, or the middle of the piece left undecided, s.
    subdivisions : Bernstein subdivisions performed.
    """

    zone: int
    status: str
    radius_m: float
    clearance_lower_bound_m: float
    clearance_sampled_m: float
    uav_id: str | None
    t_s: float
    subdivisions: int

    @property
    def certified(self) -> bool:
        return self.status == "certified"


def zone_coefficients(P, zone: NoFlyZone) -> np.ndarray:
    """Bernstein coefficients of (h, z), shape (2, 2n+1): h = squared horizontal distance
    to the axis (m^2, degree 2n), z elevated to degree 2n (m). P: ndarray (n+1, 3), m."""
    P = np.asarray(P, dtype=float)
    n = P.shape[0] - 1
    D = (P[:, :2] - zone.center_m).T  # (2, n+1)
    h = bernstein.product(D, D).sum(axis=0)
    z = bernstein.elevate(P[:, 2:3], 2 * n)[:, 0]
    return np.stack((h, z))


def certify_zone(control_points, T: float, zone: NoFlyZone, index: int = 0, ids=None, *,
                 tol_m: float = ZONE_TOL_M, max_subdivisions: int = ZONE_MAX_SUBDIVISIONS) -> ZoneCertificate:
    """Certify that no curve enters ``zone`` (module docstring).

    Parameters
    ----------
    control_points : sequence of ndarray (n_k+1, 3), one per UAV, m.
    T : flight time, s (only to report times).
    zone : the zone; index : its place in the problem's list (for the report).
    ids : UAV ids for the report (default: indices as strings).
    """
    ids = tuple(ids) if ids is not None else tuple(str(i) for i in range(len(control_points)))
    r2 = zone.radius_m**2
    heap, subdivisions = [], 0
    upper, upper_t, upper_uav = math.inf, 0.0, None

    def sample(h, z, t, i):
        nonlocal upper, upper_t, upper_uav
        if zone.in_band(z) and h < upper:
            upper, upper_t, upper_uav = float(h), t, i

    def push(c, lo, hi, i):
        # A piece wholly above or below the band is outside whatever its horizontal distance.
        if c[1].min() >= zone.z_max_m or c[1].max() <= zone.z_min_m:
            return
        heapq.heappush(heap, (float(c[0].min()), lo, hi, i, c))

    for i, P in enumerate(control_points):
        c = zone_coefficients(P, zone)
        sample(c[0, 0], c[1, 0], 0.0, i)
        sample(c[0, -1], c[1, -1], 1.0, i)
        push(c, 0.0, 1.0, i)
    while heap and subdivisions < max_subdivisions:
        lower = heap[0][0]
        if math.isfinite(upper):
            if upper - lower <= 2.0 * tol_m * math.sqrt(max(upper, 0.0)) + 1e-12:
                break  # bracket of the in-band minimum narrow enough
        elif lower >= r2:
            break  # no in-band sample yet, and every piece left is outside horizontally
        _, lo, hi, i, c = heapq.heappop(heap)
        left, right = bernstein.subdivide_many(c, 0.5)
        subdivisions += 1
        mid = 0.5 * (lo + hi)
        sample(left[0, -1], left[1, -1], mid, i)
        push(left, lo, mid, i)
        push(right, mid, hi, i)
    lower = min(heap[0][0], upper) if heap else upper
    if upper < r2:
        status, t, uav = "violated", upper_t, upper_uav
    elif lower >= r2:
        status, t, uav = "certified", upper_t, upper_uav
    else:
        _, lo, hi, uav, _ = heap[0]
        status, t = "indeterminate", 0.5 * (lo + hi)
    return ZoneCertificate(
        zone=int(index), status=status, radius_m=zone.radius_m,
        clearance_lower_bound_m=math.sqrt(max(lower, 0.0)) - zone.radius_m,
        clearance_sampled_m=math.sqrt(upper) - zone.radius_m,
        uav_id=None if uav is None else ids[uav], t_s=float(t * T), subdivisions=subdivisions)


def certify_zones(control_points, T: float, zones, ids=None, **kwargs) -> tuple:
    """One :class:`ZoneCertificate` per zone, in order (keywords of :func:`certify_zone`)."""
    return tuple(certify_zone(control_points, T, z, k, ids, **kwargs) for k, z in enumerate(zones))


#: Most tau :func:`zone_refinement_tau` takes from one stretch inside a zone, evenly spread:
#: a curve that cuts the corner of a band (between a node outside the radius and one above
#: the top) is inside over an interval, which one new node per round would take many
#: rounds to cover.
REFINE_POINTS_PER_STRETCH = 8


def zone_refinement_tau(control_points, zones, tau, *, margin: float = 0.0) -> np.ndarray:
    """tau of the dense grid ``tau`` (k,) to add rows at after a failed certificate: where
    a curve is inside the band and closer to a zone's axis than r sqrt(1 + margin), its
    local minima of the horizontal distance and up to ``REFINE_POINTS_PER_STRETCH`` evenly
    spread points of every such stretch."""
    out = []
    for P in control_points:
        pos = bernstein.evaluate(P, tau)
        for z in zones:
            h = (pos[:, 0] - z.center_m[0]) ** 2 + (pos[:, 1] - z.center_m[1]) ** 2
            near = (h < z.radius_m**2 * (1.0 + margin)) & z.in_band(pos[:, 2])
            padded = np.pad(h, 1, mode="edge")
            out.extend(tau[(h <= padded[:-2]) & (h <= padded[2:]) & near])
            edges = np.flatnonzero(np.diff(np.concatenate(([0], near.astype(int), [0]))))
            for a, b in zip(edges[::2], edges[1::2]):  # stretches [a, b) of near
                picks = np.linspace(a, b - 1, min(REFINE_POINTS_PER_STRETCH, b - a)).round().astype(int)
                out.extend(tau[picks])
    return np.unique(np.asarray(out, dtype=float))


#: How far outside a zone :func:`push_outside` puts a starting path, as a fraction of r:
#: the start should clear the zone by more than the curve fit's wobble.
GUESS_CLEARANCE = 0.05


def push_outside(path, zones, side, *, clearance: float = GUESS_CLEARANCE) -> np.ndarray:
    """A starting path with every point inside a zone's band and within r (1 + clearance)
    of its axis moved radially out to that radius; a point on the axis moves along
    ``side``. path: ndarray (k, 3), m; side: ndarray (3,), a horizontal unit vector.
    Returns a new (k, 3) array (the solver fits its curves through it)."""
    out = np.array(path, dtype=float)
    for z in zones:
        d = out[:, :2] - z.center_m
        dist = np.hypot(d[:, 0], d[:, 1])
        rr = z.radius_m * (1.0 + clearance)
        inside = (dist < rr) & z.in_band(out[:, 2])
        if not inside.any():
            continue
        unit = np.where(dist[:, None] > 1e-6 * z.radius_m, d / np.maximum(dist, 1e-300)[:, None], side[None, :2])
        out[inside, :2] = z.center_m + rr * unit[inside]
    return out
