"""config/*.yaml: every node's parameters, and each node started with its files (issue 17).

The ``/**`` file of an executable serves every node of it; ``config/case1_fleet.yaml``
adds the per-UAV values under the node names bcbs-demo gives. Together they must give
each node of case 1's fleet what :func:`bcbs_ros.fleet_layout.fleet_layout` (the demo's
node set) gives it, and a node started with them must report those values through its
``get_parameters`` service.
"""
import math
import sys
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.fleet_layout import PER_UAV_PARAMETERS, fleet_layout
from bcbs_ros.ros import sim_clock
from bcbs_ros.ros.follower import follower_params
from bcbs_ros.ros.planner_params import planner_params
from bcbs_ros.ros.sim_uav import sim_params

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"
FLEET_FILE = CONFIG / "case1_fleet.yaml"
DECLARED = {"planner": planner_params, "follower": follower_params, "sim_uav": sim_params,
            "sim_clock": lambda: sim_clock.PARAMS}
#: rclpy declares use_sim_time on every node, false by default.
RCLPY_DEFAULTS = {"use_sim_time": False}
#: One node of each executable of case 1's fleet; uav2's follower and uav3's simulator,
#: so that their uav_id is not the default uav1.
NODES = (("planner", "planner"), ("follower", "follower_uav2"), ("sim_uav", "sim_uav3"),
         ("sim_clock", "sim_clock"))
#: Where each runs: a follower or simulator started without a namespace runs in /<uav_id>.
NODE_PATHS = {"planner": "planner", "follower_uav2": "uav2/follower_uav2", "sim_uav3": "uav3/sim_uav3",
              "sim_clock": "sim_clock"}


def _file_values(executable) -> dict:
    return yaml.safe_load((CONFIG / f"{executable}.yaml").read_text())["/**"]["ros__parameters"]


def _fleet_sections() -> dict:
    return {name: section["ros__parameters"] for name, section in yaml.safe_load(FLEET_FILE.read_text()).items()}


def _defaults(executable) -> dict:
    return {**RCLPY_DEFAULTS, **{p.name: p.default for p in DECLARED[executable]()}}


def _same(a, b) -> bool:
    """Equal values, floats to 1e-12 relative (degrees read back from radians)."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return not isinstance(a, bool) and not isinstance(b, bool) and math.isclose(a, b, rel_tol=1e-12)
    return a == b and type(a) is type(b)


def _differences(got: dict, want: dict) -> dict:
    return {k: (got.get(k), want[k]) for k in want if not _same(got.get(k), want[k])}


def _case1_layout() -> dict:
    return {spec.name: spec for spec in fleet_layout(load_scenario("case1"))}


def _from_files(executable, name) -> dict:
    """Every parameter of node ``name`` as its files set it: defaults, the ``/**`` file,
    then the node's section of the fleet file."""
    return {**_defaults(executable), **_file_values(executable), **_fleet_sections().get(name, {})}


@pytest.mark.parametrize("executable", sorted(DECLARED))
def test_params_file_lists_every_parameter_of_its_node_but_the_per_uav_ones(executable):
    declared = {p.name for p in DECLARED[executable]()}
    spec = next(s for s in _case1_layout().values() if s.executable == executable)
    rclpy_owned = set(spec.parameters) - declared  # use_sim_time where the demo sets it
    expected = declared - set(PER_UAV_PARAMETERS.get(executable, ())) | rclpy_owned
    assert set(_file_values(executable)) == expected


@pytest.mark.parametrize("executable", sorted(DECLARED))
def test_every_parameter_in_a_params_file_has_a_comment_line_above_it(executable):
    lines = (CONFIG / f"{executable}.yaml").read_text().splitlines()
    keys = set(_file_values(executable))
    for k, line in enumerate(lines):
        if line.startswith("    ") and not line.strip().startswith("#") and line.split(":")[0].strip() in keys:
            assert lines[k - 1].strip().startswith("#"), line


def test_fleet_file_holds_the_per_uav_parameters_of_each_case1_simulator_and_follower():
    layout = _case1_layout()
    sections = _fleet_sections()
    per_uav = {name: spec for name, spec in layout.items() if spec.executable in PER_UAV_PARAMETERS}
    assert set(sections) == set(per_uav)
    for name, spec in per_uav.items():
        assert set(sections[name]) == set(PER_UAV_PARAMETERS[spec.executable]), name


@pytest.mark.parametrize("executable, name", NODES)
def test_files_give_each_node_of_case1_the_values_of_the_demo_layout(executable, name):
    layout = _case1_layout()
    for node_name, spec in layout.items():
        if spec.executable == executable:
            want = {**_defaults(executable), **spec.parameters}
            assert _differences(_from_files(executable, node_name), want) == {}, node_name


def get_parameters(probe, node_name, names, timeout=60.0) -> dict:
    """{name: value} of ``names`` from another node's get_parameters service."""
    client = probe.node.create_client(GetParameters, f"/{node_name}/get_parameters")
    probe.wait_for(client.service_is_ready, timeout, f"/{node_name}/get_parameters")
    future = client.call_async(GetParameters.Request(names=list(names)))
    probe.wait_for(future.done, timeout, f"parameters of {node_name}")
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


def _command(executable, *files):
    cmd = [sys.executable, "-m", f"bcbs_ros.ros.{executable}", "--ros-args"]
    for f in files:
        cmd += ["--params-file", str(f)]
    return cmd


@pytest.mark.parametrize("executable, name", NODES)
def test_node_started_with_its_params_files_reports_their_values(launch, wall_probe, executable, name):
    want = _from_files(executable, name)
    # Not all defaults: a node that ignored its files would fail below.
    assert _differences(_defaults(executable), want)
    with launch(cmd=_command(executable, CONFIG / f"{executable}.yaml", FLEET_FILE), name=name):
        got = get_parameters(wall_probe, NODE_PATHS[name], sorted(want))
    assert _differences(got, want) == {}


@pytest.mark.parametrize("executable, key, value, words", [
    ("planner", "separation_m", -1, ["separation_m = -1.0", "must be in [1, 100000]"]),
    ("follower", "rate_hz", 0.0, ["rate_hz out of range", "value: 0.0"]),
    ("sim_uav", "v_max_mps", 10.0, ["v_max_mps", "must exceed v_min_mps"]),
    ("sim_clock", "speedup", 0.0, ["speedup out of range", "value: 0.0"]),
])
def test_params_file_with_a_bad_value_makes_the_node_refuse_to_start_naming_it(
        launch, tmp_path, executable, key, value, words):
    values = dict(_file_values(executable), **{key: value})
    bad = tmp_path / f"{executable}_bad.yaml"
    bad.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    with launch(cmd=_command(executable, bad), label=f"{executable}_bad", expect_exit=2) as proc:
        proc.popen.wait(timeout=60)
    assert proc.popen.returncode == 2, proc.output()
    for w in words:
        assert w in proc.output(), (w, proc.output())
