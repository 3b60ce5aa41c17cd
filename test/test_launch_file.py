"""launch/sim_fleet.launch.py and the node set it launches (bcbs_ros.fleet_layout), without
``launch``: that package and ``launch_ros`` are not installable here, so the file is read
with ``ast`` and its node set is compared with what bcbs-demo starts."""
import ast
import math
import os
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from bcbs_ros import demo
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.fleet_layout import PER_UAV_PARAMETERS, fleet_layout

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "launch" / "sim_fleet.launch.py"
CONFIG_FILES = ("planner.yaml", "follower.yaml", "sim_uav.yaml", "sim_clock.yaml", "case1_fleet.yaml")


@pytest.fixture(scope="module")
def tree():
    return ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))


@pytest.fixture(scope="module")
def distribution():
    """setup.py run up to its setup() call: the data_files and console scripts it declares."""
    from distutils.core import run_setup
    here = Path.cwd()
    try:
        os.chdir(REPO)  # setup.py globs relative to its directory
        return run_setup("setup.py", stop_after="init")
    finally:
        os.chdir(here)


def _calls(tree, name):
    """Every call of ``name(...)`` (a bare name) in the module."""
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
            and n.func.id == name]


def _keywords(call) -> dict:
    return {k.arg: k.value for k in call.keywords}


def test_launch_file_imports_only_launch_launch_ros_bcbs_ros_and_the_standard_library(tree):
    modules = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    tops = {m.split(".")[0] for m in modules}
    assert {"launch", "launch_ros", "bcbs_ros"} <= tops
    assert tops - {"launch", "launch_ros", "bcbs_ros"} <= set(sys.stdlib_module_names), tops


def test_launch_file_declares_the_scenario_and_clock_observer_arguments_with_loadable_defaults(tree):
    declared = {}
    for call in _calls(tree, "DeclareLaunchArgument"):
        name = call.args[0].value
        declared[name] = _keywords(call)["default_value"].value
        assert _keywords(call)["description"].value.strip(), name
    assert declared == {"scenario": "case1", "clock_observers": "0"}
    fleet_layout(load_scenario(declared["scenario"]), clock_observers=int(declared["clock_observers"]))
    assert [f.name for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)] == ["_fleet",
                                                                                  "generate_launch_description"]


def test_launch_file_starts_each_node_of_the_layout_with_its_params_file_then_its_values(tree):
    (node,) = _calls(tree, "Node")
    kw = _keywords(node)
    assert kw["package"].value == "bcbs_ros"
    for key in ("executable", "name"):
        assert isinstance(kw[key], ast.Attribute) and kw[key].attr == key and kw[key].value.id == "spec"
    files, values = kw["parameters"].elts
    assert ast.unparse(files) == "os.path.join(share, spec.params_file)"
    assert ast.unparse(values) == "dict(spec.parameters)"
    (share,) = _calls(tree, "FindPackageShare")
    assert share.args[0].value == "bcbs_ros"
    (loop,) = [n for n in ast.walk(tree) if isinstance(n, ast.comprehension)]
    assert ast.unparse(loop.iter) == "fleet_layout(problem, clock_observers=observers)"


def test_every_executable_of_the_layout_is_a_console_script_of_the_module_the_demo_runs(distribution):
    scripts = dict(line.replace(" ", "").split("=") for line in distribution.entry_points["console_scripts"])
    for spec in fleet_layout(load_scenario("case1")):
        assert scripts[spec.executable] == f"bcbs_ros.ros.{spec.executable}:main", spec.executable


def test_setup_installs_every_config_file_and_the_launch_file_under_share(distribution):
    installed = {d: set(files) for d, files in distribution.data_files}
    assert installed["share/bcbs_ros/config"] == {f"config/{name}" for name in CONFIG_FILES}
    assert installed["share/bcbs_ros/launch"] == {"launch/sim_fleet.launch.py"}
    for spec in fleet_layout(load_scenario("case1")):
        assert spec.params_file in installed["share/bcbs_ros/config"], spec
    for files in installed.values():
        for f in files:
            assert (REPO / f).is_file(), f


class _StartRecord:
    """Stands in for :class:`bcbs_ros.demo.Children` in the demo's own start-up code:
    keeps the (module, node name, parameters) of every ``start`` instead of a process."""

    def __init__(self):
        self.starts = []

    def start(self, module, name, params):
        self.starts.append((module, name, params))


def test_layout_of_case1_with_the_demo_monitor_is_the_node_set_the_demo_starts():
    problem = load_scenario("case1")
    record = _StartRecord()
    demo._start_nodes(record, problem, bag=False)
    layout = fleet_layout(problem, clock_observers=1)  # the demo's monitor reads /clock too
    assert [(s.executable, s.name, s.parameters) for s in layout] == record.starts
    # With --bag the recorder is one more /clock reader sim time must wait for.
    record = _StartRecord()
    demo._start_nodes(record, problem, bag=True)
    clock = dict(record.starts[0][2])
    assert record.starts[0][:2] == ("sim_clock", "sim_clock") and clock["wait_for_subscribers"] == 9


def test_layout_of_case1_holds_table_1_starts_and_waits_for_every_node_of_the_fleet():
    specs = {s.name: s for s in fleet_layout(load_scenario("case1"))}
    assert sorted(specs) == ["follower_uav1", "follower_uav2", "follower_uav3", "planner", "sim_clock",
                             "sim_uav1", "sim_uav2", "sim_uav3"]
    sim = specs["sim_uav2"].parameters  # Table 1: (2.6 km, -1.5 km, 3 km), 25 m/s, heading 150 deg
    assert sim["initial_position_m"] == [2600.0, -1500.0, 3000.0] and sim["initial_speed_mps"] == 25.0
    assert math.isclose(sim["initial_heading_deg"], 150.0) and sim["initial_flight_path_angle_deg"] == 0.0
    assert specs["sim_clock"].parameters["wait_for_subscribers"] == 7  # 3 sims, 3 followers, the planner
    assert specs["planner"].parameters["uav_ids"] == ["uav1", "uav2", "uav3"]
    for spec in specs.values():
        assert set(PER_UAV_PARAMETERS.get(spec.executable, ())) <= set(spec.parameters), spec.name


def test_layout_gives_a_scenario_vehicle_to_every_simulator_follower_and_the_planner():
    specs = fleet_layout(load_scenario("case5"))  # case 5: thrust limit 6 N, Table 2 otherwise
    for spec in specs:
        if spec.executable == "sim_clock":
            assert "thrust_max_n" not in spec.parameters
        else:
            assert spec.parameters["thrust_max_n"] == 6.0, spec.name
            assert "mass_kg" not in spec.parameters, spec.name


def test_layout_refuses_uavs_of_different_vehicles_and_a_negative_observer_count():
    problem = load_scenario("case1")
    mixed = replace(problem, uavs=(problem.uavs[0], problem.uavs[1],
                                   replace(problem.uavs[2], vehicle=load_scenario("case5").uavs[2].vehicle)))
    with pytest.raises(InvalidInputError, match="different vehicles"):
        fleet_layout(mixed)
    with pytest.raises(InvalidInputError, match="clock_observers"):
        fleet_layout(problem, clock_observers=-1)
