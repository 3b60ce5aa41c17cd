"""Root conftest of the tests: puts ``test/`` on ``sys.path`` so that every test directory
imports the one independent reference, :mod:`reference`, whichever file pytest runs; and
the one flight that two files check, ``short_mission``."""
import pathlib
import sys

import pytest

TESTS = str(pathlib.Path(__file__).resolve().parent)
if TESTS not in sys.path:
    sys.path.insert(0, TESTS)


@pytest.fixture(scope="session")
def short_mission(tmp_path_factory):
    """The demo's short case-1 mission flown once from the source tree, with ``--bag``
    when rosbags is installed (:func:`test_demo.fly_short_mission_from_the_tree`):
    ``test_demo.py`` checks the flight, ``test_demo_bag.py`` the bag it recorded."""
    from test_demo import fly_short_mission_from_the_tree
    return fly_short_mission_from_the_tree(tmp_path_factory.mktemp("short_mission") / "out")
