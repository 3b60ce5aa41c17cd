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
import yaml

from bcbs_ros import demo
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.fleet_layout import (DEMO_PARAMETERS, PER_UAV_PARAMETERS, SIMULATORS, fleet_layout, fleet_params,
                                   ros_arguments, write_params_file)

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "launch" / "sim_fleet.launch.py"
CONFIG_FILES = ("planner.yaml", "follower.yaml", "sim_uav.yaml", "sim_jsbsim.yaml", "sim_clock.yaml", "case1_fleet.yaml")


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


def test_launch_file_starts_each_node_of_the_layout_in_its_namespace_with_its_params_files_only(tree):
    (node,) = _calls(tree, "Node")
    kw = _keywords(node)
    assert kw["package"].value == "bcbs_ros"
    assert isinstance(kw["executable"], ast.Attribute) and ast.unparse(kw["executable"]) == "spec.executable"
    assert ast.unparse(kw["namespace"]) == "spec.namespace or None"
    # No node name, no parameter values: the namespace and the files give them (as the demo).
    assert set(kw) == {"package", "executable", "namespace", "output", "parameters"}
    files, fleet_file = kw["parameters"].elts
    assert ast.unparse(files) == "os.path.join(share, spec.params_file)"
    assert ast.unparse(fleet_file) == "fleet_file"
    (written,) = [n for n in ast.walk(tree) if isinstance(n, ast.Assign) and ast.unparse(n.targets[0]) == "fleet_file"]
    (write,) = _calls(written, "write_params_file")
    assert ast.unparse(write.args[0]) == "fleet_params(problem, clock_observers=observers)"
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
    for simulator in SIMULATORS:
        for spec in fleet_layout(load_scenario("case1"), simulator=simulator):
            assert spec.params_file in installed["share/bcbs_ros/config"], spec
    for files in installed.values():
        for f in files:
            assert (REPO / f).is_file(), f


class _StartRecord:
    """Stands in for :class:`bcbs_ros.demo.Children` in the demo's own start-up code:
    keeps the (label, command) of every ``run`` instead of a process."""

    def __init__(self):
        self.runs = []

    def run(self, label, cmd):
        self.runs.append((label, cmd))


def _ros_arguments_of(cmd) -> list:
    return cmd[cmd.index("--ros-args") + 1:]


def test_the_demo_starts_the_layout_of_case1_with_its_monitor_only_with_namespaces_and_params_files(tmp_path):
    problem = load_scenario("case1")
    record = _StartRecord()
    installation = demo._start_nodes(record, problem, tmp_path, bag=False)
    layout = fleet_layout(problem, clock_observers=1)  # the demo's monitor reads /clock too
    fleet_file = tmp_path / demo.FLEET_FILE
    assert [label for label, _ in record.runs] == [s.label for s in layout]
    for spec, (label, cmd) in zip(layout, record.runs):
        assert cmd[:cmd.index("--ros-args")] == installation.command(spec.executable), label
        namespace = ["-r", f"__ns:=/{label.split('_')[0]}"] if spec.executable in PER_UAV_PARAMETERS else []
        assert _ros_arguments_of(cmd) == namespace + [
            "--params-file", str(installation.share_dir / "config" / f"{spec.executable}.yaml"),
            "--params-file", str(fleet_file)], label
    # Its fleet file: the scenario's values, the demo's rates, the monitor waited for.
    written = yaml.safe_load(fleet_file.read_text())
    assert written == fleet_params(problem, clock_observers=1, extra=DEMO_PARAMETERS)
    assert written["/sim_clock"]["ros__parameters"]["wait_for_subscribers"] == 8
    assert written["/uav2/follower"]["ros__parameters"] == {"use_sim_time": True, "rate_hz": 5.0}
    # With --bag the recorder is one more /clock reader sim time must wait for.
    demo._start_nodes(_StartRecord(), problem, tmp_path, bag=True)
    assert yaml.safe_load(fleet_file.read_text())["/sim_clock"]["ros__parameters"]["wait_for_subscribers"] == 9


def test_extra_parameters_of_the_demo_reach_every_node_of_their_executable_and_only_those(tmp_path):
    problem = load_scenario("case1")
    demo._start_nodes(_StartRecord(), problem, tmp_path, bag=False,
                      extra={"sim_uav": {"kp_per_s2": 0.2}, "follower": {"rate_hz": 10.0}})
    written = yaml.safe_load((tmp_path / demo.FLEET_FILE).read_text())
    for uid in ("uav1", "uav2", "uav3"):
        for key in (f"/{uid}/sim_uav", f"sim_{uid}"):
            assert written[key]["ros__parameters"]["kp_per_s2"] == 0.2, key
            assert written[key]["ros__parameters"]["rate_hz"] == 10.0, key  # the demo's own stays
        assert written[f"/{uid}/follower"]["ros__parameters"]["rate_hz"] == 10.0  # the flag's wins
    assert "kp_per_s2" not in written["/planner"]["ros__parameters"]


def test_layout_of_case1_holds_table_1_starts_in_namespaces_and_waits_for_every_node_of_the_fleet():
    specs = {s.fqn: s for s in fleet_layout(load_scenario("case1"))}
    assert sorted(specs) == ["/planner", "/sim_clock", "/uav1/follower", "/uav1/sim_uav", "/uav2/follower",
                             "/uav2/sim_uav", "/uav3/follower", "/uav3/sim_uav"]
    for spec in specs.values():  # every node keeps its executable's own name
        assert spec.name == spec.executable and spec.label == spec.fqn[1:].replace("/", "_")
    sim = specs["/uav2/sim_uav"].parameters  # Table 1: (2.6 km, -1.5 km, 3 km), 25 m/s, heading 150 deg
    assert sim["initial_position_m"] == [2600.0, -1500.0, 3000.0] and sim["initial_speed_mps"] == 25.0
    assert math.isclose(sim["initial_heading_deg"], 150.0) and sim["initial_flight_path_angle_deg"] == 0.0
    assert specs["/sim_clock"].parameters["wait_for_subscribers"] == 7  # 3 sims, 3 followers, the planner
    assert specs["/planner"].parameters["uav_ids"] == ["uav1", "uav2", "uav3"]
    for spec in specs.values():  # the namespace gives uav_id
        assert set(PER_UAV_PARAMETERS.get(spec.executable, ())) - {"uav_id"} <= set(spec.parameters), spec.fqn
        assert "uav_id" not in spec.parameters


def test_fleet_params_key_each_node_by_its_full_name_and_each_uav_node_by_its_plain_name_too():
    doc = fleet_params(load_scenario("case5"), clock_observers=2)  # case 5: thrust limit 6 N
    sections = {key: section["ros__parameters"] for key, section in doc.items()}
    assert set(doc) == {"/sim_clock", "/planner", *(f"/uav{k}/{n}" for k in (1, 2, 3) for n in ("sim_uav", "follower")),
                        *(f"{n}_uav{k}" for k in (1, 2, 3) for n in ("sim", "follower"))}
    assert sections["/sim_clock"] == {"wait_for_subscribers": 9}
    assert sections["/uav3/follower"] == {"thrust_max_n": 6.0}
    assert sections["follower_uav3"] == {"uav_id": "uav3", "thrust_max_n": 6.0}
    assert sections["sim_uav2"] == {"uav_id": "uav2", **sections["/uav2/sim_uav"]}
    # Case 1's followers need nothing beyond follower.yaml: no empty section.
    assert "/uav1/follower" not in fleet_params(load_scenario("case1"))


def test_a_scenario_wind_reaches_the_simulators_the_followers_and_the_planner():
    # A launch of a windy scenario must not fly it in still air: the sims' truth, the
    # planner's estimate and the followers' hold all take the scenario's wind_mps.
    problem = replace(load_scenario("case1"), wind_mps=(3.0, -4.0, 0.0))
    sections = {key: section["ros__parameters"] for key, section in fleet_params(problem).items()}
    for key in ("/planner", *(f"/uav{k}/{n}" for k in (1, 2, 3) for n in ("sim_uav", "follower"))):
        assert sections[key]["wind_mps"] == [3.0, -4.0, 0.0], key
    assert all("wind_mps" not in s["ros__parameters"] for s in fleet_params(load_scenario("case1")).values())


def test_a_written_fleet_file_reads_back_equal_and_without_yaml_aliases(tmp_path):
    doc = fleet_params(load_scenario("case1"))
    path = write_params_file(doc, tmp_path / "sub" / "fleet.yaml")
    text = path.read_text()
    assert yaml.safe_load(text) == doc
    assert "&" not in text and "*" not in text  # rcl's parser takes no anchors or aliases


def test_ros_arguments_are_the_namespace_then_the_files_in_order():
    sim, planner = fleet_layout(load_scenario("case1"))[1], fleet_layout(load_scenario("case1"))[-1]
    assert ros_arguments(sim, ["a.yaml", Path("b.yaml")]) == ["--ros-args", "-r", "__ns:=/uav1", "--params-file",
                                                              "a.yaml", "--params-file", "b.yaml"]
    assert ros_arguments(planner, ["a.yaml"]) == ["--ros-args", "--params-file", "a.yaml"]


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
