"""Scenario files: the packaged paper cases, the round trip, and every refusal."""
import copy
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bcbs_ros.core import BoundaryState, Problem, ScenarioError, UavSpec, Vehicle
from bcbs_ros.core.scenario import (MAX_FILE_BYTES, circle_problem, dump_scenario, list_scenarios,
                                    load_scenario, scenario_from_dict, scenario_to_dict)

PAPER_CASES = ["case1", "case5", "case6", "case7", "case8", "case9",
               "case10", "case11", "case12", "case13"]

# Table 1 in metres and degrees, as printed.
TABLE1 = {
    "uav1": ((0.0, 3000.0, 3000.0), (0.0, -3000.0, 4000.0), -90.0),
    "uav2": ((2600.0, -1500.0, 3000.0), (-2600.0, 1500.0, 4000.0), 150.0),
    "uav3": ((-2600.0, -1500.0, 3000.0), (2600.0, 1500.0, 4000.0), 30.0),
}


def case1_dict():
    return scenario_to_dict(load_scenario("case1"))


def flatten(d, prefix=""):
    """{dotted path: leaf value} of a scenario mapping."""
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else k))
    elif isinstance(d, list) and not all(isinstance(x, (int, float)) for x in d):
        for i, v in enumerate(d):
            out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = d
    return out


# --------------------------------------------------------------- packaged cases

def test_list_scenarios_is_the_reproducible_paper_cases_in_order_beside_the_other_scenarios():
    # ERRATA item 10: cases 2-4 are not defined well enough to reproduce. Beside them,
    # case1_nofly (case 1 around a no-fly zone) and the scenarios of other airframes
    # (j3cub_case1: case 1's geometry for JSBSim's J3Cub).
    names = list_scenarios()
    assert [n for n in names if n.startswith("case") and n != "case1_nofly"] == PAPER_CASES
    assert {"case1_nofly", "j3cub_case1"} <= set(names)


def test_case1_is_tables_1_and_2():
    p = load_scenario("case1")
    assert p.ids == ("uav1", "uav2", "uav3")
    assert p.separation_m == 300.0 and p.nodes == 100
    for u in p.uavs:
        start, goal, heading_deg = TABLE1[u.id]
        assert u.start.position_m == start and u.goal.position_m == goal
        assert u.start.speed_mps == u.goal.speed_mps == 25.0
        assert u.start.flight_path_angle_rad == u.goal.flight_path_angle_rad == 0.0
        assert u.start.heading_rad == u.goal.heading_rad == math.radians(heading_deg)
        assert u.degree == (6, 6, 6)
        assert u.vehicle == Vehicle()  # Vehicle's defaults are Table 2


def test_case1_headings_point_from_start_to_goal():
    # Table 1's psi is ENU yaw: each UAV initially flies straight at its goal.
    for u in load_scenario("case1").uavs:
        d = u.goal.position[:2] - u.start.position[:2]
        v = u.start.velocity[:2]
        cross = d[0] * v[1] - d[1] * v[0]
        assert abs(cross) / (np.linalg.norm(d) * np.linalg.norm(v)) < 2e-3  # 2.60 km rounding
        assert d @ v > 0


@pytest.mark.parametrize("name, changed", [
    ("case5", {"vehicle.thrust_max_n": 6.0}),
    ("case6", {f"uavs[{i}].start.speed_mps": 18.0 for i in range(3)}),
    ("case7", {f"uavs[{i}].start.speed_mps": 22.0 for i in range(3)}),
    ("case8", {f"uavs[{i}].start.speed_mps": 28.0 for i in range(3)}),
    ("case9", {f"uavs[{i}].start.speed_mps": 32.0 for i in range(3)}),
    ("case10", {"vehicle.v_max_mps": 28.0}),
    ("case11", {"vehicle.v_max_mps": 30.0}),
    ("case12", {"vehicle.v_max_mps": 34.0}),
    ("case13", {"vehicle.v_max_mps": 40.0}),
])
def test_table3_cases_change_exactly_one_parameter_of_case1(name, changed):
    base, case = flatten(case1_dict()), flatten(scenario_to_dict(load_scenario(name)))
    assert base.keys() == case.keys()
    assert {k: v for k, v in case.items() if base[k] != v} == changed


@pytest.mark.parametrize("name", PAPER_CASES)
def test_packaged_files_name_themselves_and_describe_their_change(name):
    from bcbs_ros.core.scenario import _packaged_dir
    from bcbs_ros.core.scenario_yaml import parse_yaml
    data = parse_yaml((_packaged_dir() / f"{name}.yaml").read_text(), name)
    assert data["name"] == name
    words = data["description"]
    assert "E_d 300 m" in words and "degree 6" in words and "100 nodes" in words
    value = {"case5": "6 N", "case6": "18 m/s", "case7": "22 m/s", "case8": "28 m/s",
             "case9": "32 m/s", "case10": "28 m/s", "case11": "30 m/s", "case12": "34 m/s",
             "case13": "40 m/s"}.get(name, "Tables 1 and 2")
    assert value in words


# ------------------------------------------------------------------------- circle

def test_circle_of_three_is_case1_up_to_the_papers_rounding():
    circle, case1 = circle_problem(3), load_scenario("case1")
    for a, b in zip(circle.uavs, case1.uavs):
        assert a.id == b.id
        for end in ("start", "goal"):
            ea, eb = getattr(a, end), getattr(b, end)
            # Table 1 prints 3 cos 30 deg = 2.598 km as 2.60 km.
            assert np.max(np.abs(ea.position - eb.position)) < 2.0
            assert ea.heading_rad == eb.heading_rad
            assert ea.speed_mps == eb.speed_mps and ea.flight_path_angle_rad == eb.flight_path_angle_rad
    assert circle.uavs[1].start.position_m[0] == round(3000 * math.sqrt(3) / 2, 6)


@pytest.mark.parametrize("n", [1, 2, 6, 10])
def test_circle_geometry(n):
    p = circle_problem(n, radius_m=2000.0, start_alt_m=100.0, goal_alt_m=500.0, speed_mps=20.0)
    assert len(p.uavs) == n and p.ids == tuple(f"uav{k + 1}" for k in range(n))
    for k, u in enumerate(p.uavs):
        s, g = u.start.position, u.goal.position
        assert np.hypot(*s[:2]) == pytest.approx(2000.0, abs=1e-5)
        np.testing.assert_allclose(g[:2], -s[:2], atol=1e-6)  # diametrically opposite
        assert (s[2], g[2]) == (100.0, 500.0)
        theta = math.radians(90.0 - 360.0 * k / n)
        np.testing.assert_allclose(s[:2], 2000.0 * np.array([math.cos(theta), math.sin(theta)]), atol=1e-6)
        # Heading along the diameter, toward the goal, at both ends.
        for end in (u.start, u.goal):
            np.testing.assert_allclose(end.velocity, 20.0 * (g - s) * [1, 1, 0] / 4000.0, atol=1e-9)
            assert -math.pi < end.heading_rad <= math.pi
    if n > 1:
        gaps = [np.linalg.norm(p.uavs[k].start.position - p.uavs[k - 1].start.position) for k in range(1, n)]
        np.testing.assert_allclose(gaps, 2 * 2000.0 * math.sin(math.pi / n), atol=1e-5)


def test_circle_passes_options_through():
    p = circle_problem(4, separation_m=200.0, degree=8, nodes=50)
    assert (p.separation_m, p.nodes) == (200.0, 50) and all(u.degree == (8, 8, 8) for u in p.uavs)


@pytest.mark.parametrize("kwargs, field", [
    ({"n_uavs": 0}, "n_uavs"), ({"n_uavs": 2.0}, "n_uavs"), ({"n_uavs": True}, "n_uavs"),
    ({"n_uavs": 3, "radius_m": -1.0}, "radius_m"), ({"n_uavs": 3, "goal_alt_m": math.nan}, "goal_alt_m"),
    ({"n_uavs": 3, "speed_mps": 0.0}, "speed_mps"),
    # 40 UAVs on a 1 km circle are 157 m apart: closer than E_d before they move.
    ({"n_uavs": 40, "radius_m": 1000.0}, "start.position_m"),
])
def test_circle_refuses_bad_arguments(kwargs, field):
    kwargs = dict(kwargs)
    n = kwargs.pop("n_uavs")
    with pytest.raises(ValueError) as info:
        circle_problem(n, **kwargs)
    assert info.value.field.endswith(field)


# --------------------------------------------------------------------- round trip

def mixed_problem():
    """Per-UAV vehicles and degrees, angles that are not whole degrees."""
    base = Vehicle()
    light = base.with_changes(mass_kg=2.0, phi_max_rad=0.35)
    rng = np.random.default_rng(12345)
    uavs = []
    for k, (veh, deg) in enumerate([(base, (6, 6, 6)), (light, (6, 8, 10)), (base, (6, 6, 6))]):
        start = BoundaryState(tuple(rng.uniform(-5000, 5000, 3)), rng.uniform(19, 31),
                              rng.uniform(-0.3, 0.5), rng.uniform(-math.pi, math.pi))
        goal = BoundaryState(tuple(rng.uniform(-5000, 5000, 3)), rng.uniform(19, 31),
                             rng.uniform(-0.3, 0.5), rng.uniform(-math.pi, math.pi))
        uavs.append(UavSpec(id=f"a{k}", start=start, goal=goal, vehicle=veh, degree=deg))
    return Problem(uavs=tuple(uavs), separation_m=250.0, nodes=80)


@pytest.mark.parametrize("name", PAPER_CASES)
def test_packaged_round_trip_is_exact(name, tmp_path):
    p = load_scenario(name)
    assert scenario_from_dict(scenario_to_dict(p)) == p
    dump_scenario(p, tmp_path / "out.yaml", name=name, description="copy")
    assert load_scenario(tmp_path / "out.yaml") == p


def test_circle_round_trip_is_exact(tmp_path):
    p = circle_problem(7, degree=(6, 7, 8))
    dump_scenario(p, tmp_path / "c.yaml")
    assert load_scenario(str(tmp_path / "c.yaml")) == p


def test_mixed_round_trip_keeps_overrides_minimal(tmp_path):
    p = mixed_problem()
    d = scenario_to_dict(p)
    assert d["degree"] == 6 and "vehicle" not in d["uavs"][0] and "degree" not in d["uavs"][0]
    assert d["uavs"][1]["degree"] == [6, 8, 10]
    assert d["uavs"][1]["vehicle"] == {"mass_kg": 2.0, "phi_max_deg": pytest.approx(math.degrees(0.35))}
    dump_scenario(p, tmp_path / "m.yaml", name="mixed")
    q = load_scenario(tmp_path / "m.yaml")
    assert q.ids == p.ids and q.separation_m == 250.0 and q.nodes == 80
    for a, b in zip(p.uavs, q.uavs):
        assert a.degree == b.degree and a.start.position_m == b.start.position_m
        # An angle that never came from degrees may come back 1 ulp off.
        for end in ("start", "goal"):
            ea, eb = getattr(a, end), getattr(b, end)
            assert eb.heading_rad == pytest.approx(ea.heading_rad, rel=1e-15, abs=1e-300)
            assert eb.flight_path_angle_rad == pytest.approx(ea.flight_path_angle_rad, rel=1e-15, abs=1e-300)
            assert eb.speed_mps == ea.speed_mps
        assert b.vehicle.phi_max_rad == pytest.approx(a.vehicle.phi_max_rad, rel=1e-15)
        assert b.vehicle.mass_kg == a.vehicle.mass_kg


def test_dump_is_readable_yaml(tmp_path):
    dump_scenario(load_scenario("case1"), tmp_path / "c.yaml", name="case1")
    text = (tmp_path / "c.yaml").read_text()
    assert text.startswith("name: case1\n")
    assert "position_m: [0.0, 3000.0, 3000.0]" in text and "heading_deg: -90.0" in text


# ------------------------------------------------------------------------ refusals

def setp(d, path, value):
    """Set (or with value DELETE, remove) the entry at a dotted path like 'uavs[1].start.speed_mps'."""
    keys = []
    for part in path.split("."):
        name, *idx = part.replace("]", "").split("[")
        keys.append(name)
        keys.extend(int(i) for i in idx)
    node = d
    for k in keys[:-1]:
        node = node[k]
    if value is DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value


class _Delete:
    """The sentinel's type: a fixed repr, so that every pytest process (parallel workers
    included) gives the parametrized cases the same ids."""

    def __repr__(self):
        return "DELETE"


DELETE = _Delete()

REFUSALS = [
    # (path to change, new value, expected field, words in the reason)
    ("seperation_m", 300.0, "seperation_m", "did you mean 'separation_m'"),
    ("uavs[1].start.speed", 25.0, "uavs[1].start.speed", "unknown key"),
    ("vehicle.mass", 2.6, "vehicle.mass", "did you mean 'mass_kg'"),
    ("uavs[0].colour", "red", "uavs[0].colour", "unknown key"),
    ("uavs", DELETE, "uavs", "missing"),
    ("uavs[0].goal", DELETE, "uavs[0].goal", "missing"),
    ("uavs[2].start.heading_deg", DELETE, "uavs[2].start.heading_deg", "missing"),
    ("uavs[1].id", DELETE, "uavs[1].id", "missing"),
    ("uavs[1].start.speed_mps", "fast", "uavs[1].start.speed_mps", "must be a number"),
    ("uavs[1].start.speed_mps", True, "uavs[1].start.speed_mps", "must be a number"),
    ("uavs[1].start.speed_mps", None, "uavs[1].start.speed_mps", "must be a number"),
    ("uavs[1].start.speed_mps", -5.0, "uavs[1].start.speed_mps", "must be > 0"),
    ("uavs[1].goal.speed_mps", 0, "uavs[1].goal.speed_mps", "must be > 0"),
    ("uavs[1].start.speed_mps", 40.0, "uavs[1].start.speed_mps", "speed limits [18, 32]"),
    ("uavs[0].goal.flight_path_angle_deg", 45.0, "uavs[0].goal.flight_path_angle_deg", "[-20, 30]"),
    ("separation_m", math.nan, "separation_m", "finite"),
    ("separation_m", -300.0, "separation_m", "> 0"),
    ("uavs[2].goal.position_m[2]", math.inf, "uavs[2].goal.position_m[2]", "finite"),
    ("uavs[2].goal.position_m", [1.0, 2.0], "uavs[2].goal.position_m", "3 numbers"),
    ("uavs[2].goal.position_m", "0, 0, 0", "uavs[2].goal.position_m", "3 numbers"),
    ("uavs[0].start.heading_deg", -math.inf, "uavs[0].start.heading_deg", "finite"),
    ("uavs[2].id", "uav1", "uavs[2].id", "duplicate of uavs[0].id"),
    ("uavs[2].id", 7, "uavs[2].id", "must be text"),
    ("uavs[2].id", "uav 3", "uavs[2].id", "ROS name token"),
    ("uavs[2].id", "3uav", "uavs[2].id", "ROS name token"),
    ("uavs[2].id", "", "uavs[2].id", "ROS name token"),
    # Regression: the scenario rule once allowed what the planner and the plan refuse.
    ("uavs[2].id", "_uav3", "uavs[2].id", "ROS name token"),
    ("uavs[2].id", "u" * 64, "uavs[2].id", "at most 63 characters"),
    ("degree", 2, "degree", "[3, 40]"),
    ("degree", 6.0, "degree", "integer"),
    ("degree", True, "degree", "integer"),
    ("degree", [6, 6], "degree", "3 integers"),
    ("uavs[1].degree", [6, "6", 6], "uavs[1].degree[1]", "integer"),
    ("nodes", 5, "nodes", "[10, 2000]"),
    ("nodes", "100", "nodes", "integer"),
    ("name", 12, "name", "text"),
    ("vehicle", [1, 2], "vehicle", "mapping"),
    ("vehicle.v_max_mps", 10.0, "vehicle.v_max_mps", "must exceed v_min_mps"),
    ("vehicle.mass_kg", "2.6", "vehicle.mass_kg", "must be a number"),
    ("vehicle.cd0", math.nan, "vehicle.cd0", "finite"),
    ("uavs[1].vehicle", {"phi_max_deg": 95.0}, "uavs[1].vehicle.phi_max_deg", "90 deg"),
    ("uavs[1].vehicle", {"alpha_max_deg": -3.0}, "uavs[1].vehicle.alpha_max_deg", "> 0"),
    ("uavs[1].vehicle", {"thrust_min_n": -1.0}, "uavs[1].vehicle.thrust_min_n", ">= 0"),
    ("vehicle.gamma_min_deg", 40.0, "vehicle.gamma_min_deg/gamma_max_deg", "gamma_min < gamma_max"),
    ("uavs", [], "uavs", "non-empty list"),
    ("uavs", {"id": "uav1"}, "uavs", "non-empty list"),
    ("uavs[0]", "uav1", "uavs[0]", "mapping"),
    ("uavs[1].start", None, "uavs[1].start", "mapping"),
    ("uavs[1].start.position_m", [10.0, 3000.0, 3000.0], "uavs[1].start.position_m", "closer than separation_m"),
    ("uavs[2].goal.position_m", [0.0, -2900.0, 3900.0], "uavs[2].goal.position_m", "141.4 m from uavs[0]"),
    ("wind_mps", [1.0, 2.0], "wind_mps", "3 numbers"),
    ("wind_mps", "10, 0, 0", "wind_mps", "3 numbers"),
    ("wind_mps", [0.0, math.nan, 0.0], "wind_mps[1]", "finite"),
    ("wind_mps", [0.0, "5", 0.0], "wind_mps[1]", "must be a number"),
    ("wind_mps", [18.0, 0.0, 0.0], "wind_mps", "below the vehicle's v_min = 18"),
    ("wnd_mps", [1.0, 0.0, 0.0], "wnd_mps", "did you mean 'wind_mps'"),
]


@pytest.mark.parametrize("path, value, field, words", REFUSALS, ids=[f"{r[0]}={r[1]!r}" for r in REFUSALS])
def test_refusal_names_key_and_value(path, value, field, words):
    d = case1_dict()
    setp(d, path, value)
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(d)
    err = info.value
    assert err.field == field
    assert words in err.reason
    assert str(err).startswith(f"{field} = ")
    if value is not DELETE and field == path:
        assert repr(value) in str(err)


def test_per_uav_vehicle_override_checks_against_its_own_limits():
    d = case1_dict()
    d["uavs"][1]["vehicle"] = {"v_max_mps": 24.0}
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(d)
    assert info.value.field == "uavs[1].start.speed_mps" and "[18, 24]" in info.value.reason
    d["uavs"][1]["vehicle"] = {"v_max_mps": 26.0}
    p = scenario_from_dict(d)
    assert p.uavs[1].vehicle.v_max_mps == 26.0 and p.uavs[0].vehicle.v_max_mps == 32.0


@pytest.mark.parametrize("data", [None, [], "case1", 3])
def test_a_document_that_is_not_a_mapping_is_refused_by_name(data):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, where="my.yaml")
    assert info.value.field == "my.yaml"


def test_optional_keys_default_to_the_package_defaults():
    d = case1_dict()
    for key in ("separation_m", "degree", "nodes", "vehicle"):
        del d[key]
    p = scenario_from_dict(d)
    assert (p.separation_m, p.nodes, p.uavs[0].degree, p.uavs[0].vehicle) == (300.0, 100, (6, 6, 6), Vehicle())


# ---------------------------------------------------------------------- files

CASE1_TEXT = """\
separation_m: 300
uavs:
  - id: a
    start: {position_m: [0, 0, 1000], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
    goal: {position_m: [4000, 0, 1000], speed_mps: 25, flight_path_angle_deg: 0, heading_deg: 0}
"""


def write(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_small_file_with_integers_loads(tmp_path):
    p = load_scenario(write(tmp_path, CASE1_TEXT))
    assert p.uavs[0].goal.position_m == (4000.0, 0.0, 1000.0) and p.separation_m == 300.0


def test_yaml_syntax_error_names_file_and_line(tmp_path):
    text = CASE1_TEXT.replace("speed_mps: 25, flight", "speed_mps: [25, flight", 1)
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == str(path)
    assert "line 4" in info.value.reason
    assert "speed_mps: [25" in str(info.value)


def test_tab_indentation_is_a_syntax_error_with_its_line(tmp_path):
    path = write(tmp_path, CASE1_TEXT.replace("    goal:", "\tgoal:"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "line 5" in info.value.reason


def test_duplicate_yaml_key_is_refused_with_both_lines(tmp_path):
    path = write(tmp_path, CASE1_TEXT + "separation_m: 10\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "duplicate key 'separation_m' (first at line 1)" in info.value.reason
    assert "line 6" in info.value.reason


def test_exponent_floats_read_as_numbers(tmp_path):
    # PyYAML alone reads 3e2 and 3.0e2 as text.
    for spelling in ("3e2", "3.0e2", "3E+2", ".3e3"):
        p = load_scenario(write(tmp_path, CASE1_TEXT.replace("separation_m: 300", f"separation_m: {spelling}")))
        assert p.separation_m == 300.0
    assert load_scenario(write(tmp_path, CASE1_TEXT)).nodes == 100


def test_python_tags_are_refused(tmp_path):
    path = write(tmp_path, "!!python/object/apply:os.system ['true']\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "line 1" in info.value.reason


@pytest.mark.parametrize("source", ["case2", "nonexistent.yaml", "some/dir/case1"])
def test_unknown_source_lists_the_packaged_scenarios(source):
    with pytest.raises(ScenarioError) as info:
        load_scenario(source)
    assert info.value.field == "scenario" and info.value.value == source
    assert "case1, case1_nofly, case5" in info.value.reason


def test_packaged_name_with_suffix_and_local_file_precedence(tmp_path, monkeypatch):
    assert load_scenario("case5.yaml") == load_scenario("case5")
    monkeypatch.chdir(tmp_path)
    write(tmp_path, CASE1_TEXT, name="case5")  # an existing file wins over the packaged name
    assert load_scenario("case5").ids == ("a",)


def test_unreadable_sources_are_refused(tmp_path):
    for bad, words in [(tmp_path, "no such file"),
                       (write(tmp_path, "", "empty.yaml"), "empty"),
                       (write(tmp_path, "# only a comment\n", "c.yaml"), "empty")]:
        with pytest.raises(ScenarioError) as info:
            load_scenario(bad)
        assert words in info.value.reason
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"uavs: \xff\xfe\n")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(binary)
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    with pytest.raises(ScenarioError, match="larger than"):
        load_scenario(big)
    with pytest.raises(ScenarioError):
        load_scenario(42)


# ------------------------------------------------------------------------- fuzz

ANY_VALUE = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=8)


def _all_paths(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            p = f"{prefix}.{k}" if prefix else k
            yield p
            yield from _all_paths(v, p)
    elif isinstance(d, list):
        for i, v in enumerate(d):
            p = f"{prefix}[{i}]"
            yield p
            yield from _all_paths(v, p)


CASE1_PATHS = sorted(set(_all_paths(scenario_to_dict(load_scenario("case1")))))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.sampled_from(CASE1_PATHS), ANY_VALUE | st.just(DELETE)),
                      min_size=1, max_size=3))
def test_fuzzed_scenarios_load_or_raise_scenario_error(edits):
    d = copy.deepcopy(case1_dict())
    for path, value in edits:
        try:
            setp(d, path, value)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier edit removed or replaced the parent
    try:
        p = scenario_from_dict(d)
    except ScenarioError as err:
        assert err.field and isinstance(err.reason, str)
    else:
        assert isinstance(p, Problem)


@settings(max_examples=300, deadline=None)
@given(text=st.text(max_size=200))
def test_fuzzed_text_loads_or_raises_scenario_error(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "f.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError):
        load_scenario(path)


def test_angles_are_written_as_typed_and_otherwise_within_one_ulp():
    from bcbs_ros.core.scenario import _write_degrees
    for typed in (30.0, -20.0, 24.0, 150.0, -90.0, 0.1, 38.571428571428573, 1e-7):
        assert _write_degrees(math.radians(typed)) == typed
    angles = np.random.default_rng(12345).uniform(-math.pi, math.pi, 20000)
    back = np.array([math.radians(_write_degrees(x)) for x in angles])
    assert np.all(np.abs(back - angles) <= np.spacing(np.abs(angles)))
    assert np.mean(back == angles) > 0.85


# ------------------------------------------------------------------------- wind

def test_wind_round_trips_and_still_air_files_stay_without_the_key(tmp_path):
    d = case1_dict()
    assert "wind_mps" not in d
    d["wind_mps"] = [6.5, -2.0, 0.25]
    p = scenario_from_dict(d)
    assert p.wind_mps == (6.5, -2.0, 0.25)
    assert scenario_to_dict(p)["wind_mps"] == [6.5, -2.0, 0.25]
    dump_scenario(p, tmp_path / "w.yaml")
    assert "wind_mps: [6.5, -2.0, 0.25]" in (tmp_path / "w.yaml").read_text()
    assert load_scenario(tmp_path / "w.yaml") == p
    assert load_scenario("case1").wind_mps == (0.0, 0.0, 0.0)


def test_wind_is_checked_against_each_uavs_own_v_min():
    d = case1_dict()
    d["wind_mps"] = [0.0, 16.0, 0.0]
    assert scenario_from_dict(d).wind_mps == (0.0, 16.0, 0.0)
    d["uavs"][2]["vehicle"] = {"v_min_mps": 15.0}
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(d)
    assert info.value.field == "wind_mps" and "v_min = 15" in info.value.reason


def test_a_goal_airspeed_outside_the_limits_is_refused_whatever_the_wind():
    """Boundary speeds are air-relative: a tailwind does not make 35 m/s flyable."""
    d = case1_dict()
    d["wind_mps"] = [-10.0, 0.0, 0.0]
    d["uavs"][1]["goal"]["speed_mps"] = 35.0
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(d)
    assert info.value.field == "uavs[1].goal.speed_mps" and "speed limits [18, 32]" in info.value.reason
