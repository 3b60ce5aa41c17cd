"""Root conftest of the tests: puts ``test/`` on ``sys.path`` so that every test directory
imports the one independent reference, :mod:`reference`, whichever file pytest runs."""
import pathlib
import sys

TESTS = str(pathlib.Path(__file__).resolve().parent)
if TESTS not in sys.path:
    sys.path.insert(0, TESTS)
