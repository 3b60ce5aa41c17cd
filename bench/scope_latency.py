"""Named against fleet replans of one UAV of an N-UAV fleet, through the planner's request
path (:func:`bcbs_ros.fleet.planning.plan_request`: goals, predicted starts, committed
flights, solve, certificate) without a ROS graph: transport is the same for both scopes,
bar the message size, which is printed.

The fleet flies the circle scenario (:func:`bcbs_ros.core.scenario.circle_problem`); at
``t_into_s`` seconds into its plan one UAV (in turn) gets a new mission point, its goal
turned by ``turn_deg`` about the circle's centre. Each replan is solved with
``replan_scope`` ``fleet`` (every UAV replanned, the others keeping their goals) and
``named`` (that UAV alone, against the others' plans in force), in alternating order so
that the machine's load falls on both alike.
"""
from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

S = 1_000_000_000


@dataclass(frozen=True)
class Replan:
    """One replan of :func:`compare`: ``published`` (a plan came out), its solve time and
    this process's CPU time for the request (ms), T (s; NaN when none), the serialised
    plan message (bytes; 0 when none), and ``why`` not published ("" when it was)."""

    published: bool
    solve_ms: float
    cpu_ms: float
    T_s: float
    message_bytes: int
    why: str


def _turned(goal, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R @ goal.position, R @ goal.velocity


def _request(plan, problem, uid, goal_p, goal_v, now_ns, scope):
    from bcbs_ros.core.trigger import ReplanRequest
    from bcbs_ros.fleet.requests import Request
    from bcbs_ros.ros.codec import OdometrySample
    vehicle = problem.uavs[0].vehicle
    odometry = {}
    for u in problem.ids:
        st = plan.state_at(u, now_ns, vehicle)
        odometry[u] = OdometrySample(now_ns, st.position_m, st.velocity_mps)
    values = {"max_odom_age_s": 0.5, "max_plan_deviation_m": 50.0, "degree": 6, "separation_m": problem.separation_m,
              "nodes": problem.nodes, "solve_budget_s": 0.0, "optimizer": "slsqp", "start_delay_s": 2.0,
              "replan_scope": scope}
    trig = ReplanRequest(now_ns, (uid,), goal_p[None], goal_v[None])
    return Request(1, "", trig, now_ns, now_ns + 2 * S, odometry, values)


def compare(n_uavs: int, replans: int, t_into_s: float = 20.0, turn_deg: float = 18.0) -> dict:
    """Run the comparison; returns {scope: list of :class:`Replan`}.

    ``turn_deg`` 18: half the spacing of the goals of 10 UAVs, so that the new goal stays
    clear of the neighbours' loiter circles."""
    from rclpy.serialization import serialize_message

    from bcbs_ros.core.plan import make_plan
    from bcbs_ros.core.scenario import circle_problem
    from bcbs_ros.core.solver import SolverOptions, solve
    from bcbs_ros.fleet.planning import plan_request
    from bcbs_ros.ros import codec

    problem = circle_problem(n_uavs)
    first = solve(problem)
    if not first.success:
        raise RuntimeError(f"the {n_uavs}-UAV fleet plan failed: {first.message}")
    plan = make_plan(10 * S, problem.ids, first.control_points, first.T_s)
    vehicle = problem.uavs[0].vehicle
    out = {"fleet": [], "named": []}
    for k in range(replans):
        uid = problem.ids[k % n_uavs]
        goal_p, goal_v = _turned(problem.uavs[k % n_uavs].goal, turn_deg if k % 2 == 0 else -turn_deg)
        now = plan.stamp_ns + int((t_into_s + k) * S)
        for scope in (("fleet", "named") if k % 2 == 0 else ("named", "fleet")):
            req = _request(plan, problem, uid, goal_p, goal_v, now, scope)
            cpu = time.process_time()
            got = plan_request(req, problem.ids, plan, lambda u, t: plan if t >= plan.stamp_ns else None,
                               lambda values: vehicle, solve, SolverOptions, lambda: req.t0_ns - 1)
            cpu = (time.process_time() - cpu) * 1e3
            ok = got.plan is not None
            size = len(serialize_message(codec.plan_to_msg(got.plan))) if ok else 0
            solve_ms = got.result.solve_time_s * 1e3 if got.result is not None else math.nan
            why = "" if ok else got.answer.message
            out[scope].append(Replan(ok, solve_ms, cpu, got.result.T_s if ok else math.nan, size, why))
    return out


def print_table(results: dict, n_uavs: int) -> None:
    """The table of :func:`compare`'s results: medians over the successful replans."""
    print(f"\none UAV of {n_uavs} replanned, named against fleet scope, through plan_request "
          f"({len(results['fleet'])} replans each, alternating order)\n")
    print("| scope | published | solve ms, median | CPU ms, median | T s, median | plan message B |")
    print("|---|---|---|---|---|---|")
    for scope, rows in results.items():
        good = [r for r in rows if r.published]
        med = (lambda name: statistics.median(getattr(r, name) for r in good)) if good else (lambda name: math.nan)
        print(f"| {scope} | {len(good)} of {len(rows)} | {med('solve_ms'):.1f} | {med('cpu_ms'):.1f} | "
              f"{med('T_s'):.1f} | {med('message_bytes'):.0f} |")
    for scope, rows in results.items():
        for r in rows:
            if not r.published:
                print(f"{scope}: not published: {r.why}")
    pairs = [(f.cpu_ms, n.cpu_ms) for f, n in zip(results["fleet"], results["named"]) if f.published and n.published]
    if pairs:
        print(f"\nfleet CPU / named CPU, median of the ratios of the same replans: "
              f"{statistics.median(f / n for f, n in pairs):.2f} ({len(pairs)} pairs)")
