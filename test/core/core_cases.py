"""The paper's case 1 built in code (no YAML), for the core tests."""
import math

from bcbs_ros.core import BoundaryState, Problem, UavSpec

CASE1_STARTS = [(0.0, 3000.0, 3000.0), (2600.0, -1500.0, 3000.0), (-2600.0, -1500.0, 3000.0)]
CASE1_GOALS = [(0.0, -3000.0, 4000.0), (-2600.0, 1500.0, 4000.0), (2600.0, 1500.0, 4000.0)]
CASE1_HEADINGS_DEG = [-90.0, 150.0, 30.0]


def make_case1(degree=6, nodes=100, separation_m=300.0, speed=25.0) -> Problem:
    uavs = tuple(
        UavSpec(id=f"uav{i + 1}",
                start=BoundaryState(CASE1_STARTS[i], speed, 0.0, math.radians(CASE1_HEADINGS_DEG[i])),
                goal=BoundaryState(CASE1_GOALS[i], 25.0, 0.0, math.radians(CASE1_HEADINGS_DEG[i])),
                degree=degree)
        for i in range(3))
    return Problem(uavs, separation_m=separation_m, nodes=nodes)




def straight_flight_bound_s(uav) -> float:
    """Closed-form lower bound of one UAV's flight time, s, whatever the others do.

    Any curve from start to goal is at least the straight distance d long, its speed is at
    most v_max and changes at most at a_max (|dv/dt| <= |p ddot|). The fastest speed
    profile over an arc of length d under those limits accelerates at a_max from the start
    speed, cruises at v_max, and brakes at a_max to the goal speed (or peaks below v_max
    on a short flight).
    """
    vh = uav.vehicle
    d = math.dist(uav.start.position_m, uav.goal.position_m)
    v0, v1, a, vmax = uav.start.speed_mps, uav.goal.speed_mps, vh.a_max_mps2, vh.v_max_mps
    ramps = (2 * vmax**2 - v0**2 - v1**2) / (2 * a)
    if ramps <= d:
        return (2 * vmax - v0 - v1) / a + (d - ramps) / vmax
    peak = math.sqrt((2 * a * d + v0**2 + v1**2) / 2)
    return (2 * peak - v0 - v1) / a
