"""The planner's answers: levels, texts and keys."""
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from fleet_cases import line_plan, odom, request

from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.stats import SolveStats
from bcbs_ros.core.zones import NoFlyZone, certify_zones
from bcbs_ros.fleet import answers
from bcbs_ros.fleet.answers import ERROR, OK, WARN
from bcbs_ros.fleet.freshness import odometry_report
from bcbs_ros.fleet.goals import FleetGoals
from bcbs_ros.ros.plan_store import StoredPlan


@dataclass(frozen=True)
class Result:
    """A PlanResult's fields the answers read."""

    T_s: float = 191.5
    solve_time_s: float = 0.0421
    iterations: int = 12
    stats: SolveStats = SolveStats(optimizer="slsqp")
    report: object = None


def published(result, file_note="", values=None):
    req = request(3, values=values or {"degree": 16})
    fleet = FleetGoals({"uav1": None, "uav2": None}, ("uav2",), ("uav3",))
    return answers.published(req, result, line_plan(), fleet, {"T_s": "191.500"}, file_note)


def test_published_is_ok_warn_for_an_anytime_plan_and_error_without_the_state_file():
    ok = published(Result())
    assert (ok.level, ok.event) == (OK, "plan_published")
    assert ok.message == ("trigger 3: plan published, T = 191.500 s, epoch 1000.000 s, solved in 42.1 ms, 2 UAVs "
                          "certified pairwise; goals kept for uav2; left out (no plan, no fresh odometry): uav3")
    assert ok.values["seq"] == 3 and "anytime_degree" not in ok.values
    anytime = published(Result(stats=SolveStats(optimizer="slsqp", anytime_degree=10)))
    assert anytime.level == WARN and anytime.values["anytime_degree"] == 10
    assert anytime.message.endswith("; solve_budget_s ran out: the verified degree-10 plan of the warm-start chain "
                                    "(degree 16 not reached)")
    assert published(Result(stats=SolveStats(optimizer="slsqp", anytime_degree=10)), "; state file NOT written (x)").level == ERROR


def test_solve_values_carry_the_figures_and_the_scope():
    values = answers.solve_values(Result(), {"uav_ids": "uav1"})
    assert values == {"solve_time_ms": "42.1", "T_s": "191.500", "certified_min_separation_m": "nan",
                      "iterations": 12, "optimizer": "slsqp", "uav_ids": "uav1"}
    assert math.isnan(answers.certificate_m(Result()))


def test_a_lost_solver_process_is_a_solve_failed_naming_it_with_the_scope_as_every_answer_of_a_solve():
    from bcbs_ros.fleet.solver_process import SolverProcessDied
    died = SolverProcessDied(-15, "ended by signal SIGTERM during the solve; a new one was started")
    for values, scope in (({}, "fleet"), ({"replan_scope": "named"}, "named")):
        a = answers.solver_died(request(5, values=values), died)
        assert (a.level, a.event) == (ERROR, "solve_failed")
        assert a.values["cause"] == "solver_process_died" and a.values["scope"] == scope and a.values["seq"] == 5
        assert a.message == ("trigger 5: no certified-safe plan (solver_process_died): the solver process ended by "
                             "signal SIGTERM during the solve; a new one was started; plan in force kept")


def test_answer_values_fill_the_common_keys():
    kv = answers.answer_values("late", 4, "1.5", 2 * 10**9, {"T_s": "9.000", "cause": "x"})
    assert kv == {"event": "late", "trigger": 4, "trigger_stamp": "1.5", "solve_time_ms": "", "T_s": "9.000",
                  "certified_min_separation_m": "", "iterations": "", "plan_stamp": "2.000000000", "cause": "x"}
    assert answers.answer_values("x", None, "", None, {})["trigger"] == ""


def test_heartbeat_is_warn_and_names_stale_odometry_and_refusals():
    odo = {"uav1": odom(10**9, [0.0, 0.0, 0.0], [25.0, 0.0, 0.0])}
    report = odometry_report(("uav1", "uav2"), odo, 10**9 + 10**8, 0.5)
    assert report.fresh == ["uav1"] and report.stale == ["uav2 none"]
    beat = answers.heartbeat(seq=2, loading=False, busy=False, odometry=report, max_age_s=0.5, newest=None,
                             source="", refused_by=["uav1"], repeats=0, state_file=False, state_problem="")
    assert beat.level == WARN
    assert beat.message == ("idle; odometry older than max_odom_age_s = 0.5 s or missing: uav2 none; the newest "
                            "plan was refused by uav1: the fleet flies more than one plan")
    assert beat.values["busy"] == "false" and beat.values["state_file"] == "" and beat.values["trigger"] == 2
    clock_less = odometry_report(("uav1",), odo, 0, 0.5)
    assert clock_less.stale == ["uav1 (no ROS time yet: no /clock received)"]


def _beat(newest, wind_mps, warn_mps=2.0):
    odo = {"uav1": odom(10**9, [0.0, 0.0, 0.0], [25.0, 0.0, 0.0])}
    return answers.heartbeat(seq=1, loading=False, busy=False, odometry=odometry_report(("uav1",), odo, 10**9, 0.5),
                             max_age_s=0.5, newest=newest, source="published", refused_by=[], repeats=0,
                             state_file=False, state_problem="", wind_mps=wind_mps, wind_warn_mps=warn_mps)


def test_heartbeat_warns_when_the_wind_estimate_left_the_plans_wind():
    base = line_plan(("uav1",))
    plan = make_plan(base.stamp_ns, base.uav_ids, base.control_points, base.duration_s, wind_mps=[3.0, 0.0, 0.0])
    stored = StoredPlan(plan, 300.0)
    calm = _beat(stored, [3.0, 1.5, 0.0])  # 1.5 m/s off: within wind_warn_mps
    assert calm.level == OK and calm.values["wind_change_mps"] == "1.500"
    assert calm.values["wind_mps"] == "3.000,1.500,0.000" and calm.values["plan_wind_mps"] == "3.000,0.000,0.000"
    beat = _beat(stored, [0.0, 4.0, 0.0])  # |(-3, 4, 0)| = 5 m/s
    assert beat.level == WARN and beat.values["wind_change_mps"] == "5.000"
    assert beat.message == ("idle; the wind estimate (0.000,4.000,0.000) m/s differs from the plan in force's wind "
                            "(3.000,0.000,0.000) m/s by 5.00 m/s (> wind_warn_mps = 2): its certificate is for "
                            "other air; a trigger replans with the estimate")
    nothing = _beat(None, [0.0, 4.0, 0.0])
    assert nothing.level == OK and nothing.values["wind_change_mps"] == "" and nothing.values["plan_wind_mps"] == ""


def test_wind_refused_names_the_reason_and_the_wind_kept():
    a = answers.wind_refused("header.frame_id = 'odom': must be 'map'", [1.0, 2.0, 0.0])
    assert a.level == ERROR and a.event == "wind_refused" and a.values == {"wind_mps": "1.000,2.000,0.000"}
    assert a.message == ("wind estimate refused: header.frame_id = 'odom': must be 'map'; the wind in force "
                         "(1.000,2.000,0.000) m/s and the plan in force kept")


def test_solve_values_carry_the_certified_zone_clearance_of_the_closest_zone():
    # Straight level passes at 1300 m and 1050 m from the axis of 1000 m columns: the
    # clearance is the offset minus r exactly, and the answer gives the smaller.
    rows = [np.linspace([-3000.0, offset, 1000.0], [3000.0, offset, 1000.0], 4) for offset in (1300.0, 1050.0)]
    far_zone = NoFlyZone(np.array([0.0, -5000.0]), 1000.0)
    zones = certify_zones(rows, 200.0, (NoFlyZone(np.array([0.0, 0.0]), 1000.0), far_zone))
    report = SimpleNamespace(zones=zones, separation=SimpleNamespace(min_lower_bound_m=300.0))
    values = answers.solve_values(Result(report=report), {})
    assert abs(float(values["min_zone_clearance_m"]) - 50.0) <= 0.1, values
    assert "min_zone_clearance_m" not in answers.solve_values(Result(), {})
