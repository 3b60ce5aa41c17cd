"""Root conftest of the tests: puts ``test/`` on ``sys.path`` so that every test directory
imports the one independent reference, :mod:`reference`, whichever file pytest runs; marks
the tests that run ROS nodes over DDS ``graph``; and flies the one flight that two files
check, ``short_mission``."""
import pathlib
import signal
import sys

import pytest

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    # A run started in the background of a shell without job control inherits SIGINT
    # ignored, and so would every node a test starts: the tests that stop nodes with
    # SIGINT, as a user does, would see them ignore it.
    signal.signal(signal.SIGINT, signal.default_int_handler)

TESTS = str(pathlib.Path(__file__).resolve().parent)
if TESTS not in sys.path:
    sys.path.insert(0, TESTS)

#: The fixtures every test that runs ROS nodes over DDS uses, directly or through
#: ``launch``, ``probe`` and ``run_driver``: a domain id of its own.
GRAPH_FIXTURES = frozenset({"ros_env", "domain_id", "short_mission"})


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "graph: runs ROS nodes over DDS against sim or wall time (set by test/conftest.py from the "
        "fixtures used); .ci/run runs these on one worker and the others in parallel")


def pytest_collection_modifyitems(items):
    """Mark ``graph`` every test that takes a domain id: its nodes fly on the clock, and a
    parallel worker beside them takes the CPU time their timing bounds assume."""
    for item in items:
        if GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.graph)


@pytest.fixture(scope="session")
def short_mission(tmp_path_factory):
    """The demo's short case-1 mission flown once from the source tree, with ``--bag``
    when rosbags is installed (:func:`test_demo.fly_short_mission_from_the_tree`):
    ``test_demo.py`` checks the flight, ``test_demo_bag.py`` the bag it recorded."""
    from test_demo import fly_short_mission_from_the_tree
    return fly_short_mission_from_the_tree(tmp_path_factory.mktemp("short_mission") / "out")
