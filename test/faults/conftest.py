"""Fixtures of the fault tests (issue 5).

The multi-process harness of ``test/ros/conftest.py`` (domain ids, ``launch``, ``probe``)
is reused, not copied: :mod:`ros_harness` loads it under its own module name and its
fixtures are re-exported here. ``netns`` gives a private network namespace per test
(skipped with the reason when not root or without ``ip netns``/nftables), and
``run_driver`` runs the fault-mission driver inside it.
"""
from __future__ import annotations

import json
import pathlib
import signal
import subprocess
import sys

import pytest
from netns import UDP_ONLY_ENV, NetNamespace, unavailable_reason
from ros_harness import harness

DRIVER = pathlib.Path(__file__).resolve().parent / "fault_mission.py"

ros_env = harness.ros_env
launch = harness.launch
probe = harness.probe


@pytest.fixture
def netns():
    """A fresh network namespace (lo up, empty nftables chain), deleted afterwards."""
    reason = unavailable_reason()
    if reason:
        pytest.skip(reason)
    with NetNamespace.create() as ns:
        yield ns


@pytest.fixture
def run_driver(netns, ros_env, tmp_path):
    """``run_driver("mission", "--loss", "20")``: run :mod:`fault_mission` inside the test's
    namespace (UDP only) and return the JSON it wrote. The driver stops its own nodes;
    should it outlive ``timeout``, it gets SIGINT, then SIGTERM."""
    counter = [0]

    def _run(*args, timeout=600.0):
        counter[0] += 1
        out = tmp_path / f"driver{counter[0]}.json"
        extra = ["--out", str(out)]
        if args[0] == "mission":
            extra += ["--log-dir", str(tmp_path / f"driver{counter[0]}_logs")]
        env = {**ros_env, **UDP_ONLY_ENV}
        with open(tmp_path / f"driver{counter[0]}.log", "w") as log:
            popen = subprocess.Popen(netns.prefix + [sys.executable, str(DRIVER), *args, *extra], env=env,
                                     stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            try:
                popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                for sig in (signal.SIGINT, signal.SIGTERM):
                    popen.send_signal(sig)
                    try:
                        popen.wait(timeout=30.0)
                        break
                    except subprocess.TimeoutExpired:
                        continue
                pytest.fail(f"fault driver {args} did not finish in {timeout:g} s:\n"
                            f"{(tmp_path / f'driver{counter[0]}.log').read_text()[-3000:]}")
        if not out.exists():
            log = (tmp_path / f"driver{counter[0]}.log").read_text()
            pytest.fail(f"fault driver {args} wrote no result:\n{log[-3000:]}")
        result = json.loads(out.read_text())
        result["_log_dir"] = str(tmp_path / f"driver{counter[0]}_logs")
        return result

    return _run
