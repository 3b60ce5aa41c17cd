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


