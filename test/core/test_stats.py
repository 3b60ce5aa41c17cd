"""SolveStats: typed, frozen, and rendered for JSON with only the keys of what happened."""
import dataclasses
import json

import pytest

from bcbs_ros.core.stats import SolveStats, StatsBuilder


def test_default_stats_render_as_an_empty_mapping():
    assert SolveStats().to_dict() == {}


def test_stats_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SolveStats().optimizer = "slsqp"


def test_rendering_lists_sequences_and_adds_slsqp_status_only_for_slsqp():
    s = SolveStats(optimizer="slsqp", optimizer_status=0, rounds=2, refinements=1,
                   working_set_rows=(10, 12), warm_start=(True, False))
    assert s.to_dict() == {"optimizer": "slsqp", "optimizer_status": 0, "rounds": 2, "refinements": 1,
                           "working_set_rows": [10, 12], "warm_start": [True, False], "slsqp_status": 0}
    assert json.loads(json.dumps(s.to_dict())) == s.to_dict()
    interior = SolveStats(optimizer="interior", optimizer_status=1, interior_iterations=(0,))
    assert interior.slsqp_status is None
    assert interior.to_dict() == {"optimizer": "interior", "optimizer_status": 1, "interior_iterations": [0]}


def test_builder_freezes_lists_into_tuples_and_keeps_scalars():
    b = StatsBuilder()
    b.working_set_rows.append(5)
    b.working_set_rows.append(7)
    b.interior_iterations.append(3)
    b.refinements += 1
    b.anytime_degree = 10
    s = b.freeze()
    assert s == SolveStats(working_set_rows=(5, 7), interior_iterations=(3,), refinements=1, anytime_degree=10)
    b.working_set_rows.append(9)  # the frozen record does not follow the builder
    assert s.working_set_rows == (5, 7)


def test_builder_and_record_have_the_same_fields():
    assert [f.name for f in dataclasses.fields(StatsBuilder)] == [f.name for f in dataclasses.fields(SolveStats)]


def test_a_degree_6_solve_counts_one_working_set_per_slsqp_round(case1_result):
    # Degree 6: no warm-start chain, one attempt, one SLSQP run per round.
    s = case1_result.stats
    assert case1_result.success and s.optimizer == "slsqp" and s.optimizer_status == s.slsqp_status == 0
    assert s.rounds == case1_result.rounds == len(s.working_set_rows)
    assert s.refinements <= s.rounds - 1 and s.warm_start_degrees == () and s.anytime_degree is None
