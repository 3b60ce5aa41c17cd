"""Time on target through the scenario key ``arrival_time_s`` and ``bcbs-plan --arrival-time``."""
import json
from dataclasses import replace

import numpy as np
import pytest

from bcbs_ros.cli import main
from bcbs_ros.core.errors import ScenarioError
from bcbs_ros.core.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from bcbs_ros.core.trajectory import BezierTrajectory


def test_scenario_key_sets_the_fixed_T_and_round_trips():
    problem = replace(load_scenario("case1"), arrival_time_s=220.0)
    data = scenario_to_dict(problem)
    assert data["arrival_time_s"] == 220.0
    assert scenario_from_dict(data) == problem
    assert "arrival_time_s" not in scenario_to_dict(load_scenario("case1"))


@pytest.mark.parametrize("value", [0, -1.0, "soon", float("nan"), True])
def test_bad_scenario_arrival_time_is_refused_by_key(value):
    data = scenario_to_dict(load_scenario("case1"))
    data["arrival_time_s"] = value
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    assert err.value.field == "arrival_time_s"


def test_cli_arrival_time_flies_exactly_that_T(tmp_path, capsys):
    out = tmp_path / "on_time.json"
    assert main(["case1", "--arrival-time", "220", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "T fixed to 220 s" in text
    doc = json.loads(out.read_text())
    assert doc["status"] == "converged" and doc["safe"]
    assert doc["arrival_time_s"] == 220.0 and doc["feasible_range_s"] is None
    assert abs(doc["T_s"] - 220.0) <= 1e-9
    # The curves in the file end where the scenario says, at t = 220 s.
    problem = load_scenario("case1")
    for uav, entry in zip(problem.uavs, doc["uavs"]):
        traj = BezierTrajectory(np.array(entry["control_points"]), doc["T_s"])
        np.testing.assert_allclose(traj.sample(220.0)[0][0], uav.goal.position, atol=1e-6)


def test_cli_arrival_time_below_the_minimum_exits_1_with_the_range(tmp_path, capsys):
    out = tmp_path / "early.json"
    assert main(["case1", "--arrival-time", "180", "--json", str(out)]) == 1
    text = capsys.readouterr().out
    assert "arrival_time_infeasible" in text and "below the minimum T = 197.8" in text
    assert "feasible    T in [197.8" in text
    doc = json.loads(out.read_text())
    assert doc["status"] == "arrival_time_infeasible" and not doc["safe"]
    lo, hi = doc["feasible_range_s"]
    assert lo == pytest.approx(197.8, abs=0.1) and hi > 250.0


@pytest.mark.parametrize("value", ["0", "-3", "nan", "inf"])
def test_cli_bad_arrival_time_exits_2_naming_the_option(value, capsys):
    assert main(["case1", f"--arrival-time={value}"]) == 2
    err = capsys.readouterr().err
    assert "--arrival-time" in err and value in err
