"""config/*.yaml: every node's parameters, and each node started with its files (issue 17).

The ``/**`` file of an executable serves every node of it; ``config/case1_fleet.yaml``
(:func:`bcbs_ros.fleet_layout.fleet_params` of case 1) adds the scenario's values under
each node's fully qualified name (``/uav2/sim_uav``) and, for a UAV's node started by
name outside a namespace, under that name (``sim_uav2``). Together they must give each
node of case 1's fleet what :func:`bcbs_ros.fleet_layout.fleet_layout` and the demo's
rates (the demo's node set) give it, and a node started with them must report those
values through its ``get_parameters`` service.
"""
import math
import sys
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.fleet_layout import DEMO_PARAMETERS, NAMED_BY_UAV, PER_UAV_PARAMETERS, fleet_layout, fleet_params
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
#: One node of each executable of case 1's fleet, as (executable, its key in the fleet
#: file, its ROS arguments beside the files, where it runs); uav2's follower and uav3's
#: simulator, so that their uav_id is not the default uav1: in their namespaces, as
#: bcbs-demo starts them, and by name outside one (such a node runs in /<uav_id>).
NODES = (("planner", "/planner", [], "planner"),
         ("follower", "/uav2/follower", ["-r", "__ns:=/uav2"], "uav2/follower"),
         ("sim_uav", "/uav3/sim_uav", ["-r", "__ns:=/uav3"], "uav3/sim_uav"),
         ("sim_clock", "/sim_clock", [], "sim_clock"),
         ("follower", "follower_uav2", ["-r", "__node:=follower_uav2"], "uav2/follower_uav2"),
         ("sim_uav", "sim_uav3", ["-r", "__node:=sim_uav3"], "uav3/sim_uav3"))


def _file_values(executable) -> dict:
    return yaml.safe_load((CONFIG / f"{executable}.yaml").read_text())["/**"]["ros__parameters"]


def _fleet_sections() -> dict:
    return {name: section["ros__parameters"] for name, section in yaml.safe_load(FLEET_FILE.read_text()).items()}


def _defaults(executable) -> dict:
    return {**RCLPY_DEFAULTS, **{p.name: p.default for p in DECLARED[executable]()}}


def _same(a, b) -> bool:
    """Equal values, floats to 1e-12 relative (degrees read back from radians)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return not isinstance(a, bool) and not isinstance(b, bool) and math.isclose(a, b, rel_tol=1e-12)
    return a == b and type(a) is type(b)


def _differences(got: dict, want: dict) -> dict:
    return {k: (got.get(k), want[k]) for k in want if not _same(got.get(k), want[k])}


def _case1_layout() -> dict:
    return {spec.fqn: spec for spec in fleet_layout(load_scenario("case1"))}


def _from_files(executable, key) -> dict:
    """Every parameter of the node of fleet-file key ``key`` as its files and namespace set
    it: defaults, the uav_id of the namespace (a key /<uav_id>/<name>), the ``/**`` file,
    then the node's section of the fleet file, if any."""
    implied = {"uav_id": key.split("/")[1]} if key.count("/") == 2 else {}
    return {**_defaults(executable), **implied, **_file_values(executable), **_fleet_sections().get(key, {})}


def _demo_values(spec) -> dict:
    """Every parameter the demo gives node ``spec``: defaults, the uav_id of its namespace,
    its rates, the scenario's values."""
    implied = {"uav_id": spec.namespace[1:]} if spec.namespace else {}
    return {**_defaults(spec.executable), **implied, **DEMO_PARAMETERS[spec.executable], **spec.parameters}


@pytest.mark.parametrize("executable", sorted(DECLARED))
def test_params_file_lists_every_parameter_of_its_node_but_the_per_uav_ones(executable):
    declared = {p.name for p in DECLARED[executable]()}
    rclpy_owned = set(DEMO_PARAMETERS[executable]) - declared  # use_sim_time where the demo sets it
    expected = declared - set(PER_UAV_PARAMETERS.get(executable, ())) | rclpy_owned
    assert set(_file_values(executable)) == expected


@pytest.mark.parametrize("executable", sorted(DECLARED))
def test_every_parameter_in_a_params_file_has_a_comment_line_above_it(executable):
    lines = (CONFIG / f"{executable}.yaml").read_text().splitlines()
    keys = set(_file_values(executable))
    for k, line in enumerate(lines):
        if line.startswith("    ") and not line.strip().startswith("#") and line.split(":")[0].strip() in keys:
            assert lines[k - 1].strip().startswith("#"), line


def test_the_shipped_case1_fleet_file_is_what_fleet_params_gives_for_case1():
    shipped = yaml.safe_load(FLEET_FILE.read_text())
    generated = fleet_params(load_scenario("case1"))
    assert _same(shipped, generated), (shipped, generated)


def test_fleet_file_holds_the_per_uav_parameters_of_each_case1_simulator_and_follower_started_by_name():
    sections = _fleet_sections()
    for spec in _case1_layout().values():
        if spec.executable in PER_UAV_PARAMETERS:
            name = NAMED_BY_UAV[spec.executable].format(uav_id=spec.namespace[1:])
            assert set(sections[name]) == set(PER_UAV_PARAMETERS[spec.executable]), name
            assert sections[name]["uav_id"] == spec.namespace[1:]


@pytest.mark.parametrize("executable", sorted(DECLARED))
def test_files_give_each_node_of_case1_the_values_of_the_demo_in_its_namespace_and_by_name(executable):
    for fqn, spec in _case1_layout().items():
        if spec.executable == executable:
            want = _demo_values(spec)
            assert _differences(_from_files(executable, fqn), want) == {}, fqn
            if spec.namespace:
                name = NAMED_BY_UAV[executable].format(uav_id=spec.namespace[1:])
                assert _differences(_from_files(executable, name), want) == {}, name


def get_parameters(probe, node_name, names, timeout=60.0) -> dict:
    """{name: value} of ``names`` from another node's get_parameters service."""
    client = probe.node.create_client(GetParameters, f"/{node_name}/get_parameters")
    probe.wait_for(client.service_is_ready, timeout, f"/{node_name}/get_parameters")
    future = client.call_async(GetParameters.Request(names=list(names)))
    probe.wait_for(future.done, timeout, f"parameters of {node_name}")
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


def _command(executable, args, *files):
    cmd = [sys.executable, "-m", f"bcbs_ros.ros.{executable}", "--ros-args", *args]
    for f in files:
        cmd += ["--params-file", str(f)]
    return cmd


@pytest.mark.parametrize("executable, key, args, path", NODES, ids=[n[1].strip("/") for n in NODES])
def test_node_started_with_its_params_files_reports_their_values(launch, wall_probe, executable, key, args, path):
    want = _from_files(executable, key)
    # Not all defaults: a node that ignored its files would fail below.
    assert _differences(_defaults(executable), want)
    files = (CONFIG / f"{executable}.yaml", FLEET_FILE)
    with launch(cmd=_command(executable, args, *files), label=key.replace("/", "_")):
        got = get_parameters(wall_probe, path, sorted(want))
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
    with launch(cmd=_command(executable, [], bad), label=f"{executable}_bad", expect_exit=2) as proc:
        proc.popen.wait(timeout=60)
    assert proc.popen.returncode == 2, proc.output()
    for w in words:
        assert w in proc.output(), (w, proc.output())
