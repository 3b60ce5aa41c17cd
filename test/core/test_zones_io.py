"""No-fly zones in and out: scenario files (round trip, refusals by key path) and bcbs-plan."""
import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from bcbs_ros.core.errors import ScenarioError
from bcbs_ros.core.scenario import dump_scenario, load_scenario, scenario_from_dict, scenario_to_dict
from bcbs_ros.core.zones import NoFlyZone

from reference import bezier

ZONES = (NoFlyZone((0.0, 0.0), 1000.0), NoFlyZone((1500.0, -250.5), 300.0, 3200.0, 3900.0),
         NoFlyZone((-2000.0, 2000.0), 150.0, -math.inf, 2500.0))


def test_packaged_case1_nofly_is_case1_with_a_1km_column_at_the_origin():
    p, base = load_scenario("case1_nofly"), load_scenario("case1")
    assert p.no_fly_zones == (NoFlyZone((0.0, 0.0), 1000.0),)
    assert dataclasses.replace(p, no_fly_zones=()) == base


def test_zones_round_trip_through_a_scenario_file(tmp_path):
    p = dataclasses.replace(load_scenario("case1"), no_fly_zones=ZONES)
    d = scenario_to_dict(p)
    assert d["no_fly_zones"][0] == {"center_m": [0.0, 0.0], "radius_m": 1000.0}  # open bounds left out
    assert d["no_fly_zones"][2] == {"center_m": [-2000.0, 2000.0], "radius_m": 150.0, "z_max_m": 2500.0}
    assert scenario_from_dict(d) == p
    dump_scenario(p, tmp_path / "z.yaml", name="zoned")
    back = load_scenario(tmp_path / "z.yaml")
    assert back == p and back.no_fly_zones == ZONES
    assert "no_fly_zones" not in scenario_to_dict(load_scenario("case1"))


def _case1_with(zones):
    d = scenario_to_dict(load_scenario("case1"))
    d["no_fly_zones"] = zones
    return d


@pytest.mark.parametrize("zones, field, words", [
    ([{"center_m": [0, 0], "radius_m": 0}], "no_fly_zones[0].radius_m", "> 0"),
    ([{"center_m": [0, 0], "radius_m": 10}, {"center_m": [0, 0], "radius_m": ".nan"}],
     "no_fly_zones[1].radius_m", "number"),
    ([{"center_m": [0, 0], "radius_m": 10, "z_min_m": 500, "z_max_m": 100}], "no_fly_zones[0].z_min_m",
     "below z_max_m"),
    ([{"center_m": [0, 0], "radius_m": 10, "height_m": 3}], "no_fly_zones[0].height_m", "unknown key"),
    ([{"radius_m": 10}], "no_fly_zones[0].center_m", "missing"),
    ({"center_m": [0, 0], "radius_m": 10}, "no_fly_zones", "list"),
    ([{"center_m": [0, 3000], "radius_m": 10}], "uavs[0].start.position_m", "0.0 m from its axis"),
    ([{"center_m": [2600, 1500], "radius_m": 50, "z_min_m": 3900}], "uavs[2].goal.position_m",
     "inside no_fly_zones[0]"),
])
def test_bad_zones_in_a_scenario_are_refused_by_key_path(zones, field, words):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_case1_with(zones))
    assert info.value.field == field and words in str(info.value), str(info.value)


def test_yaml_infinities_mean_open_bounds(tmp_path):
    zone = {"center_m": [0.0, 0.0], "radius_m": 500.0, "z_min_m": -math.inf, "z_max_m": math.inf}
    text = yaml.safe_dump(_case1_with([zone]), sort_keys=False)
    assert "-.inf" in text
    path = tmp_path / "inf.yaml"
    path.write_text(text)
    (got,) = load_scenario(path).no_fly_zones
    assert got.column and got.radius_m == 500.0


def test_bcbs_plan_reports_and_writes_the_zone_certificate(tmp_path, capsys):
    from bcbs_ros.cli import main

    out = tmp_path / "plan.json"
    assert main(["case1_nofly", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "no-fly 0" in text and "certified" in text
    doc = json.loads(out.read_text())
    (entry,) = doc["no_fly_zones"]
    assert entry["center_m"] == [0.0, 0.0] and entry["radius_m"] == 1000.0
    assert entry["z_min_m"] is None and entry["z_max_m"] is None
    assert entry["status"] == "certified" and 0.0 <= entry["clearance_lower_bound_m"] <= entry["clearance_sampled_m"]
    # The JSON's own control points, evaluated independently, stay outside the column.
    tau = np.linspace(0.0, 1.0, 20001)
    for uav in doc["uavs"]:
        pos = bezier(np.array(uav["control_points"]), tau)
        assert np.hypot(pos[:, 0], pos[:, 1]).min() >= 1000.0
    assert doc["safe"] is True
