"""bcbs-plan, run for real: in-process through main(argv) and as a subprocess."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bcbs_ros.cli import main
from bcbs_ros.core.scenario import list_scenarios, load_scenario
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.core.verify import CONSTRAINT_NAMES

REQUIRED_KEYS = {"status", "safe", "T_s", "solve_time_s", "iterations", "certified_min_separation_m",
                 "max_violation", "uavs"}

WEAK_UAV = """\
# One UAV that must climb 500 m with 1 N of thrust: level flight alone needs ~1.4 N.
vehicle: {thrust_max_n: 1.0}
uavs:
  - id: a
    start: {position_m: [0, 0, 1000], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
    goal: {position_m: [4000, 0, 1500], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
"""


def run_cli(*args, timeout=120):
    """The CLI in its own interpreter, as a user runs it."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "bcbs_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def case1_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "case1.json"
    proc = run_cli("case1", "--json", out)
    return proc, json.loads(out.read_text())


def test_case1_exits_0_and_prints_the_summary(case1_run):
    proc, doc = case1_run
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert f"T           {doc['T_s']:.4f} s" in text
    assert f"({doc['iterations']} iterations" in text
    for name in CONSTRAINT_NAMES:
        assert f"  {name} " in text
    assert "m/s^2" in text and " deg " in text and " N " in text  # units on every row
    assert f"min distance >= {doc['certified_min_separation_m']:.2f} m for all t" in text
    assert "\nsafe        yes\n" in text
    assert proc.stderr == ""


def test_case1_json_has_the_contract_keys_and_types(case1_run):
    _, doc = case1_run
    assert REQUIRED_KEYS <= doc.keys()
    assert doc["status"] == "converged" and doc["safe"] is True
    assert isinstance(doc["iterations"], int) and doc["iterations"] > 0
    assert 0 < doc["solve_time_s"] < 60 and 150 < doc["T_s"] < 300
    assert set(doc["max_violation"]) == set(CONSTRAINT_NAMES) | {"separation_m"}
    assert all(v == 0.0 for v in doc["max_violation"].values())
    assert doc["certified_min_separation_m"] >= 300.0
    assert [u["id"] for u in doc["uavs"]] == ["uav1", "uav2", "uav3"]
    for u in doc["uavs"]:
        assert u["degree"] == 6 and len(u["control_points"]) == 7
        assert all(len(row) == 3 and all(isinstance(c, float) for c in row) for row in u["control_points"])


def test_case1_json_curves_meet_the_scenario_and_keep_apart(case1_run):
    """Rebuild the curves from the JSON alone and check what it claims."""
    _, doc = case1_run
    problem, T = load_scenario("case1"), doc["T_s"]
    trajs = [BezierTrajectory(u["control_points"], T) for u in doc["uavs"]]
    for spec, tr in zip(problem.uavs, trajs):
        pos, vel, _ = tr.sample(np.array([0.0, T]))
        np.testing.assert_allclose(pos, [spec.start.position, spec.goal.position], atol=1e-6)
        np.testing.assert_allclose(vel, [spec.start.velocity, spec.goal.velocity], atol=1e-6)
    t = np.linspace(0.0, T, 20001)
    p = [tr.sample(t)[0] for tr in trajs]
    sampled = min(np.linalg.norm(p[i] - p[j], axis=1).min() for i in range(3) for j in range(i))
    # The certificate is a lower bound for all t; a fine sample can only sit above it.
    assert doc["certified_min_separation_m"] <= sampled + 1e-6
    assert sampled >= 300.0


def test_no_safe_plan_exits_1_and_still_writes_json(tmp_path, capsys):
    scenario = tmp_path / "weak.yaml"
    scenario.write_text(WEAK_UAV)
    out = tmp_path / "weak.json"
    assert main([str(scenario), "--nodes", "20", "--json", str(out)]) == 1
    text = capsys.readouterr().out
    assert "VIOLATED" in text and "\nsafe        no\n" in text
    doc = json.loads(out.read_text())
    assert doc["safe"] is False and doc["status"] != "converged"
    assert doc["max_violation"]["thrust_max"] > 0.0
    assert doc["certified_min_separation_m"] is None  # one UAV: no pairs


def test_budget_exceeded_exits_1_with_nulls_not_nan(tmp_path):
    out = tmp_path / "b.json"
    proc = run_cli("case1", "--budget", "1e-6", "--json", out)
    assert proc.returncode == 1, proc.stderr
    doc = json.loads(out.read_text())  # strict JSON: NaN would not parse back as a number
    assert doc["status"] == "budget_exceeded" and doc["safe"] is False
    for key in ("T_s", "certified_min_separation_m"):
        assert doc[key] is None or math.isfinite(doc[key])


def test_interior_optimizer_gives_the_quality_mode_plan(tmp_path, capsys):
    out = tmp_path / "q.json"
    assert main(["case1", "--degree", "16", "--optimizer", "interior", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["safe"] and doc["T_s"] <= 1.005 * 190.918  # within 0.5 % of the GPM optimum
    assert doc["optimizer"] == "interior"
    assert all(len(u["control_points"]) == 17 for u in doc["uavs"])


def test_overrides_reach_the_problem(tmp_path, capsys):
    out = tmp_path / "o.json"
    main(["case1", "--degree", "7", "--nodes", "60", "--separation", "250", "--json", str(out)])
    doc = json.loads(out.read_text())
    assert (doc["separation_m"], doc["nodes"]) == (250.0, 60)
    assert [u["degree"] for u in doc["uavs"]] == [7, 7, 7]
    assert all(len(u["control_points"]) == 8 for u in doc["uavs"])
    assert "degree 7, 60 nodes, E_d 250 m" in capsys.readouterr().out


BAD_SCENARIO = """\
uavs:
  - id: a
    start: {position_m: [0, 0, 1000], speed_mps: -5, flight_path_angle_deg: 0, heading_deg: 0}
    goal: {position_m: [4000, 0, 1000], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
"""


@pytest.mark.parametrize("args, words", [
    (["{bad}"], "bad.yaml: uavs[0].start.speed_mps = -5: must be > 0"),
    (["no_such_scenario"], "scenario = 'no_such_scenario': no such file"),
    (["case1", "--degree", "2"], "--degree = 2"),
    (["case1", "--nodes", "5"], "--nodes = 5"),
    (["case1", "--separation", "-1"], "--separation = -1.0"),
    (["case1", "--separation", "nan"], "--separation = nan"),
    (["case1", "--budget", "-1"], "--budget = -1.0: must be a finite number of seconds > 0"),
    (["case1", "--budget", "inf"], "--budget = inf"),
    (["case1", "--json", "{tmp}/missing_dir/out.json"], "--json = "),
    (["case1", "--separation", "6000"], "--separation = 6000.0: "),
    (["case1", "--optimizer", "ipopt"], "--optimizer = 'ipopt': must be one of 'slsqp', 'interior'"),
    (["case1", "--wind", "1,2"], "--wind = '1,2': must be three numbers WX,WY,WZ"),
    (["case1", "--wind", "east"], "--wind = 'east': must be three numbers WX,WY,WZ"),
    (["case1", "--wind", "nan,0,0"], "--wind = 'nan,0,0': every component must be finite"),
    (["case1", "--wind", "0,18,0"], "--wind = '0,18,0': |w| = 18 m/s must be below the vehicle's v_min"),
])
def test_bad_input_exits_2_with_key_and_value(args, words, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BAD_SCENARIO)
    assert main([a.format(bad=bad, tmp=tmp_path) for a in args]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("bcbs-plan: error: ") and words in captured.err
    assert captured.out == ""  # refused before anything was solved or printed
    assert not (tmp_path / "missing_dir").exists()


def test_bad_input_in_a_real_process_exits_2_without_traceback(tmp_path):
    bad = tmp_path / "syntax.yaml"
    bad.write_text(BAD_SCENARIO.replace("speed_mps: -5,", "speed_mps: [-5,"))
    proc = run_cli(bad)
    assert proc.returncode == 2, proc.stderr
    assert "line 3" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("args", [["case1", "--degree", "six"], [], ["case1", "--no-such-flag"]])
def test_malformed_command_line_exits_2(args, capsys):
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    assert "usage: bcbs-plan" in capsys.readouterr().err


def test_list_names_every_packaged_scenario(capsys):
    assert main(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list_scenarios()
    assert "thrust_max_n 6 N" in lines[1]


def test_console_script_is_installed_and_agrees():
    exe = Path(sys.executable).with_name("bcbs-plan")
    if not exe.exists():
        pytest.skip("bcbs-plan console script not installed next to this interpreter")
    proc = subprocess.run([str(exe), "--list"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.split()[0] == "case1"


def test_plot_option_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")  # the optional "plot" extra (absent in scripts/test-noble's stack)
    out = tmp_path / "c1.png"
    proc = run_cli("case1", "--plot", out)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"plot        {out}" in proc.stdout


WINDY_SCENARIO = """\
wind_mps: [5, 0, 0]
uavs:
  - id: a
    start: {position_m: [0, 0, 1000], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
    goal: {position_m: [4000, 0, 1000], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
"""


def test_wind_option_plans_in_that_wind_and_reports_air_and_ground_speeds(tmp_path, capsys):
    out = tmp_path / "w.json"
    assert main(["case1", "--wind", "0,-8,0", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["wind_mps"] == [0.0, -8.0, 0.0] and doc["safe"]
    lo, hi = doc["airspeed_mps"]
    assert 18.0 - 1e-4 <= lo and hi <= 32.0 + 1e-4
    g_lo, g_hi = doc["ground_speed_mps"]
    assert g_hi > 32.5  # the ground speed leaves the envelope that the airspeed keeps
    text = capsys.readouterr().out
    assert "wind        (0, -8, 0) m/s ENU, |w| 8.00 m/s" in text
    assert f"speed       air {lo:.2f} .. {hi:.2f} m/s, ground {g_lo:.2f} .. {g_hi:.2f} m/s" in text
    # The same curves, checked independently: air = |p' - w|, ground = |p'|.
    speeds = []
    for u in doc["uavs"]:
        _, vel, _ = BezierTrajectory(np.array(u["control_points"]), doc["T_s"]).sample(np.linspace(0, doc["T_s"], 2001))
        speeds.append(np.linalg.norm(vel - [0.0, -8.0, 0.0], axis=1))
    assert min(s.min() for s in speeds) == pytest.approx(lo, abs=1e-9)


def test_wind_option_overrides_the_scenarios_wind(tmp_path, capsys):
    scenario = tmp_path / "windy.yaml"
    scenario.write_text(WINDY_SCENARIO)
    for extra, wind in (([], [5.0, 0.0, 0.0]), (["--wind", "0,0,0"], [0.0, 0.0, 0.0])):
        out = tmp_path / "o.json"
        assert main([str(scenario), *extra, "--json", str(out)]) == 0
        doc = json.loads(out.read_text())
        assert doc["wind_mps"] == wind
        # One UAV flying east at minimum time: airspeed v_max, ground speed v_max + w_x.
        assert doc["ground_speed_mps"][1] == pytest.approx(32.0 + wind[0], abs=0.01)
