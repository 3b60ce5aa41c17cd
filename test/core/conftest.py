"""Shared fixtures of the core tests."""
import pytest

from core_cases import make_case1


@pytest.fixture(scope="session")
def case1_problem():
    return make_case1()


@pytest.fixture(scope="session")
def case1_result(case1_problem):
    from bcbs_ros.core.solver import solve
    return solve(case1_problem)
