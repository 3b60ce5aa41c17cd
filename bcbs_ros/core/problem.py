"""The cooperative planning problem: who flies from where to where, with which vehicle.

This module only describes the problem (validated, frozen dataclasses). The NLP built
from it lives in :mod:`bcbs_ros.core.nlp`, the solve loop in :mod:`bcbs_ros.core.solver`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from .bernstein import MAX_DEGREE
from .boundary import BoundaryState
from .committed import check_committed, check_starts
from .errors import InvalidInputError
from .limits import boundary_limit_violation
from .vehicle import Vehicle
from .wind import check_wind, wind_vector
from .zones import check_ends_outside, check_holds_outside, check_zones

#: A UAV id becomes its ROS namespace (``/<id>/odom``): one ROS name token, a letter, then
#: up to 62 letters, digits or '_'. The one rule for scenario files, plans and parameters.
UAV_ID_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,62}\Z")  # \Z, not $: "uav1\n" is no id
#: How :data:`UAV_ID_PATTERN` reads in an error message.
UAV_ID_RULE = "must be a ROS name token: a letter, then letters, digits or '_' (at most 63 characters)"

#: Paper's m (Eq. (17)); the NLP's node count per UAV.
DEFAULT_NODES = 100
#: ERRATA item 8: the paper never gives E_d. 300 m, documented and a parameter everywhere.
DEFAULT_SEPARATION_M = 300.0
#: The paper's main degree (Section IV).
DEFAULT_DEGREE = 6


def _degrees(value, where: str) -> tuple:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = (int(value),) * 3
    try:
        degs = tuple(value)
    except TypeError:
        raise InvalidInputError(where, value, "must be an integer or 3 integers (x, y, z)") from None
    if len(degs) != 3 or any(isinstance(d, bool) or not isinstance(d, (int, np.integer)) for d in degs):
        raise InvalidInputError(where, value, "must be an integer or 3 integers (x, y, z)")
    for d in degs:
        if not 3 <= int(d) <= MAX_DEGREE:
            raise InvalidInputError(where, value, f"each degree must be in [3, {MAX_DEGREE}]")
    return tuple(int(d) for d in degs)


@dataclass(frozen=True)
class UavSpec:
    """One UAV of the team.

    Attributes
    ----------
    id : str, non-empty; the ROS namespace of the UAV (``/<id>/odom``).
    start, goal : boundary states at tau = 0 and tau = 1.
    vehicle : its model and limits (Table 2 by default).
    degree : (n_x, n_y, n_z), Bezier degree of each axis (an int means all three), >= 3.
    """

    id: str
    start: BoundaryState
    goal: BoundaryState
    vehicle: Vehicle = field(default_factory=Vehicle)
    degree: tuple = (DEFAULT_DEGREE,) * 3

    def __post_init__(self):
        if not isinstance(self.id, str) or not self.id.strip():
            raise InvalidInputError("uav.id", self.id, "must be a non-empty string")
        for name, cls in (("start", BoundaryState), ("goal", BoundaryState), ("vehicle", Vehicle)):
            if not isinstance(getattr(self, name), cls):
                raise InvalidInputError(f"uav[{self.id}].{name}", getattr(self, name),
                                        f"must be a {cls.__name__}")
        object.__setattr__(self, "degree", _degrees(self.degree, f"uav[{self.id}].degree"))
        vh = self.vehicle
        for end in ("start", "goal"):
            b = getattr(self, end)
            bad = boundary_limit_violation(b.speed_mps, b.flight_path_angle_rad, vh)
            if bad is None:
                continue
            if bad.quantity == "speed":
                raise InvalidInputError(f"uav[{self.id}].{end}.speed_mps", b.speed_mps,
                                        f"outside the vehicle's [v_min, v_max] = "
                                        f"[{vh.v_min_mps:g}, {vh.v_max_mps:g}] m/s")
            raise InvalidInputError(
                f"uav[{self.id}].{end}.flight_path_angle_rad", b.flight_path_angle_rad,
                f"outside the vehicle's [gamma_min, gamma_max] = "
                f"[{vh.gamma_min_rad:.4f}, {vh.gamma_max_rad:.4f}] rad")

    @property
    def max_degree(self) -> int:
        """The common degree the three axes are elevated to in results and messages."""
        return max(self.degree)

    @property
    def straight_distance_m(self) -> float:
        """|p_f - p_i|, m."""
        return float(np.linalg.norm(self.goal.position - self.start.position))


@dataclass(frozen=True)
class Problem:
    """N UAVs, one common flight time T (simultaneous arrival), pairwise separation.

    Attributes
    ----------
    uavs : tuple of UavSpec, ids unique, N >= 1.
    separation_m : E_d, minimum distance between every pair at every t in [0, T], m (> 0).
    nodes : m, number of LGL nodes in tau at which the NLP imposes the path constraints
        (>= 10). Separation is imposed on a finer grid and certified afterwards.
    wind_mps : constant wind (wx, wy, wz), ENU m/s, a tuple of 3 floats (default still
        air); |w| must stay below every UAV's v_min. Boundary speeds and angles are
        air-relative, positions and curves ground-relative (:mod:`bcbs_ros.core.wind`).
    committed : tuple of :class:`bcbs_ros.core.committed.CommittedFlight`, other UAVs'
        plans in force (a named replan): fixed moving obstacles every UAV of ``uavs`` keeps
        E_d from over [0, T], certified like the pairs. Empty: a fleet problem.
    arrival_time_s : None (default): T is minimised. A number: time on target, T fixed
        to it (s, finite, > 0) and the least control effort flown instead
        (:mod:`bcbs_ros.core.time_on_target`).
    no_fly_zones : tuple of :class:`bcbs_ros.core.zones.NoFlyZone` no curve may enter
        (certified like the separation); every start and goal must be outside them.
    """

    uavs: tuple
    separation_m: float = DEFAULT_SEPARATION_M
    nodes: int = DEFAULT_NODES
    wind_mps: tuple = (0.0, 0.0, 0.0)
    committed: tuple = ()
    arrival_time_s: float | None = None
    no_fly_zones: tuple = ()

    def __post_init__(self):
        uavs = tuple(self.uavs)
        if not uavs:
            raise InvalidInputError("uavs", self.uavs, "at least one UAV is needed")
        for u in uavs:
            if not isinstance(u, UavSpec):
                raise InvalidInputError("uavs", u, "every entry must be a UavSpec")
        ids = [u.id for u in uavs]
        dupes = sorted({i for i in ids if ids.count(i) > 1})
        if dupes:
            raise InvalidInputError("uavs.id", dupes, "ids must be unique")
        object.__setattr__(self, "uavs", uavs)
        sep = self.separation_m
        if isinstance(sep, bool) or not isinstance(sep, (int, float, np.floating, np.integer)) \
                or not np.isfinite(sep) or sep <= 0:
            raise InvalidInputError("separation_m", sep, "must be a finite number > 0")
        object.__setattr__(self, "separation_m", float(sep))
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, (int, np.integer)) \
                or not 10 <= self.nodes <= 2000:
            raise InvalidInputError("nodes", self.nodes, "must be an integer in [10, 2000]")
        object.__setattr__(self, "nodes", int(self.nodes))
        slowest = min(uavs, key=lambda u: u.vehicle.v_min_mps)
        wind = check_wind(self.wind_mps, slowest.vehicle)
        object.__setattr__(self, "wind_mps", tuple(float(c) for c in wind))
        arrival = self.arrival_time_s
        if arrival is not None:
            if isinstance(arrival, bool) or not isinstance(arrival, (int, float, np.floating, np.integer)) \
                    or not np.isfinite(arrival) or arrival <= 0:
                raise InvalidInputError("arrival_time_s", arrival, "must be a finite number of seconds > 0, or None")
            object.__setattr__(self, "arrival_time_s", float(arrival))
        for u in uavs:
            for end in ("start", "goal"):
                p = getattr(u, end).position
                for other in uavs:
                    if other is u:
                        continue
                    d = float(np.linalg.norm(p - getattr(other, end).position))
                    if d < self.separation_m:
                        raise InvalidInputError(
                            f"uav[{u.id}].{end}.position_m", getattr(u, end).position_m,
                            f"is {d:.1f} m from uav[{other.id}] {end}, less than "
                            f"separation_m = {self.separation_m:g}: no separated plan exists")
        if self.committed:
            object.__setattr__(self, "committed", check_committed(self.ids, self.committed))
            check_starts(self)
        zones = check_zones(self.no_fly_zones)
        object.__setattr__(self, "no_fly_zones", zones)
        check_ends_outside(zones, uavs)
        if zones:  # the hold circles are sized for nothing without a zone to keep them from
            check_holds_outside(zones, uavs, self.wind_mps)

    @property
    def ids(self) -> tuple:
        return tuple(u.id for u in self.uavs)

    @property
    def wind(self) -> np.ndarray:
        """The wind as a read-only ndarray (3,), m/s."""
        return wind_vector(self.wind_mps)

    def with_changes(self, *, degree=None, nodes=None, separation_m=None, wind_mps=None) -> "Problem":
        """A copy with every UAV's degree, and/or nodes, separation and wind, replaced."""
        uavs = self.uavs
        if degree is not None:
            uavs = tuple(replace(u, degree=degree) for u in uavs)
        return replace(self, uavs=uavs,
                       nodes=self.nodes if nodes is None else nodes,
                       separation_m=self.separation_m if separation_m is None else separation_m,
                       wind_mps=self.wind_mps if wind_mps is None else wind_mps)
