"""The demo: its checks on constructed summaries, then short missions end to end over DDS.

The checks are closed forms on hand-made summaries (no flight). The end-to-end tests run
``python -m bcbs_ros.demo`` as a subprocess on a domain id held by the test harness's
lock (``test/ros/conftest.py``), stopped with SIGINT then SIGTERM if it overruns. The
short mission also reads its nodes' command lines from ``/proc``: each was started with
only a namespace and params files (issue 17's three-UAV fleet target). The short mission
from the source tree is flown once per session, with ``--bag`` when rosbags is installed
(the ``short_mission`` fixture of ``test/conftest.py``): this file checks its flight and
``test_demo_bag.py`` its bag.
"""
from __future__ import annotations

import contextlib
import importlib.util
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass

import pytest

from bcbs_ros import demo_checks
from bcbs_ros.demo_checks import ARRIVAL_WINDOW_S, GOAL_RADIUS_M, TRACKING_ALLOWANCE_M

REPO = pathlib.Path(__file__).resolve().parents[1]
E_D = 300.0
DUE_S = 200.0
#: Keys of ``demo_summary.json`` before the verdict existed; they stay.
FIGURE_KEYS = {"solve_time_ms", "T_s", "arrival_time_s", "arrival_spread_s", "arrival_miss_m", "min_separation_m",
               "separation_required_m", "worst_tracking_error_m", "tracking_error_m"}
NEW_KEYS = {"triggers", "arrival_due_s", "checks", "verdict", "wind_mps", "planner_wind_mps"}


def trigger(seq, ok=True, plan=True):
    return {"seq": seq, "answered_ok": ok, "plan_received": plan,
            "answer": f"trigger {seq}: plan published" if ok else f"trigger {seq} refused: stale odometry"}


def good_summary():
    """A flight that meets every check with room to spare."""
    return {
        "triggers": [trigger(1), trigger(2)],
        "min_separation_m": 400.0, "separation_required_m": E_D,
        "arrival_due_s": DUE_S,
        "arrival_time_s": {"uav1": DUE_S - 0.01, "uav2": DUE_S, "uav3": DUE_S + 0.02},
        "arrival_miss_m": {"uav1": 0.2, "uav2": 0.1, "uav3": 0.3},
    }


def with_(summary, **changes):
    out = dict(summary)
    for key, value in changes.items():
        out[key] = {**summary[key], **value} if isinstance(value, dict) and isinstance(summary[key], dict) else value
    return out


def test_a_flight_meeting_every_check_passes_with_one_line_and_exit_0():
    verdict = demo_checks.judge(good_summary())
    assert verdict.passed and verdict.exit_code == 0
    assert verdict.line.startswith("verdict: PASS (") and "\n" not in verdict.line
    assert "400.0 m" in verdict.line and f"{E_D - TRACKING_ALLOWANCE_M:g} m" in verdict.line
    # Worst arrival figures: uav3's miss and its 0.02 s past t0 + T.
    assert "0.30 m" in verdict.line and "0.020 s" in verdict.line
    assert [c.name for c in verdict.checks] == ["triggers", "separation", "arrival uav1", "arrival uav2",
                                                "arrival uav3"]
    doc = verdict.as_json()
    assert doc["verdict"] == verdict.line and all(c["passed"] for c in doc["checks"])


@pytest.mark.parametrize("changes, name, shown", [
    ({"triggers": [trigger(1), trigger(2, ok=False, plan=False)]}, "triggers", "1 of 2"),
    ({"triggers": [trigger(1), trigger(2, plan=False)]}, "triggers", "trigger 2: no plan received"),
    ({"triggers": [trigger(1)]}, "triggers", "1 of 2"),
    ({"min_separation_m": E_D - TRACKING_ALLOWANCE_M - 0.1}, "separation", f"{E_D - TRACKING_ALLOWANCE_M - 0.1:.1f} m"),
    ({"min_separation_m": math.nan}, "separation", "nan m"),
    ({"arrival_miss_m": {"uav2": GOAL_RADIUS_M + 0.5}}, "arrival uav2", f"{GOAL_RADIUS_M + 0.5:.2f} m from its goal"),
    ({"arrival_miss_m": {"uav1": math.inf}}, "arrival uav1", "inf m from its goal"),
    ({"arrival_time_s": {"uav3": DUE_S + ARRIVAL_WINDOW_S + 0.2}}, "arrival uav3",
     f"{ARRIVAL_WINDOW_S + 0.2:.3f} s off t0 + T"),
    ({"arrival_time_s": {"uav1": DUE_S - ARRIVAL_WINDOW_S - 0.5}}, "arrival uav1",
     f"{ARRIVAL_WINDOW_S + 0.5:.3f} s off t0 + T"),
])
def test_each_check_failing_alone_fails_the_flight_naming_itself_and_its_value(changes, name, shown):
    verdict = demo_checks.judge(with_(good_summary(), **changes))
    assert verdict.exit_code == 1 and not verdict.passed
    assert [c.name for c in verdict.checks if not c.passed] == [name]
    assert verdict.line.startswith(f"verdict: FAIL: {name} ") and shown in verdict.line, verdict.line
    assert "limit" in verdict.line and "\n" not in verdict.line


def test_the_limits_themselves_pass():
    at_limits = with_(good_summary(), min_separation_m=E_D - TRACKING_ALLOWANCE_M,
                      arrival_miss_m={"uav1": GOAL_RADIUS_M},
                      arrival_time_s={"uav2": DUE_S + ARRIVAL_WINDOW_S, "uav3": DUE_S - ARRIVAL_WINDOW_S})
    assert demo_checks.judge(at_limits).exit_code == 0


def test_every_failed_check_is_listed_with_its_limit():
    verdict = demo_checks.judge(with_(good_summary(), min_separation_m=250.0, arrival_miss_m={"uav1": 12.0}))
    assert verdict.line == ("verdict: FAIL: separation 250.0 m, limit >= 290 m (E_d 300 m - tracking allowance "
                            "10 m); arrival uav1 12.00 m from its goal, 0.010 s off t0 + T, limit <= 10 m, <= 1 s")


def test_a_summary_without_arrivals_or_figures_fails():
    verdict = demo_checks.judge({"triggers": [trigger(1), trigger(2)]})
    assert verdict.exit_code == 1
    assert {c.name for c in verdict.checks if not c.passed} == {"separation", "arrivals"}


def test_a_flight_that_stopped_fails_with_its_reason_only():
    verdict = demo_checks.stopped("node(s) died: planner; see out/logs")
    assert verdict.exit_code == 1
    assert verdict.line == "verdict: FAIL: node(s) died: planner; see out/logs"
    assert verdict.as_json() == {"checks": [], "verdict": verdict.line}


def test_wind_flags_set_the_truth_and_the_estimate_and_refuse_bad_vectors(capsys):
    from bcbs_ros import demo
    args = demo._parse_args(["--wind", "0,-8,0", "--wind-error=3,0,0.5"])
    assert demo._winds(args) == {"sim_uav": [0.0, -8.0, 0.0], "sim_jsbsim": [0.0, -8.0, 0.0],
                                 "planner": [3.0, -8.0, 0.5], "follower": [3.0, -8.0, 0.5]}
    assert demo._winds(demo._parse_args([]))["planner"] == [0.0, 0.0, 0.0]
    for bad in ("8,0", "8,0,nan", "a,b,c"):
        with pytest.raises(SystemExit):
            demo._parse_args(["--wind", bad])
        assert f"'{bad}': need three finite numbers WX,WY,WZ (m/s)" in capsys.readouterr().err


# --- end to end -----------------------------------------------------------------------------

#: Sim speed of the end-to-end mission: the clock's steps (speedup / its 50 Hz) stay at
#: the followers' 5 Hz, so the sims keep up on a loaded machine.
SPEEDUP = 10.0
#: Sim seconds into plan 1 of the goal swap: early, so the mission is short.
SWAP_AT_S = 10.0
#: Wall seconds the whole demo may take (a loaded 2-core machine).
DEMO_TIMEOUT_S = 420.0
#: Wall seconds a stopped demo gets to stop its nodes and exit.
STOP_TIMEOUT_S = 60.0


@contextlib.contextmanager
def held_domain():
    """A ROS domain id held by the ROS tests' lock while in the ``with`` block."""
    pytest.importorskip("rclpy")
    faults = str(pathlib.Path(__file__).resolve().parent / "faults")
    sys.path.insert(0, faults)
    try:
        from ros_harness import harness
    finally:
        sys.path.remove(faults)
    with harness._domain_lock() as domain:
        yield domain


@pytest.fixture
def domain_id():
    """A ROS domain id held by the ROS tests' lock for the test's duration."""
    with held_domain() as domain:
        yield domain


class Demo:
    """``python -m bcbs_ros.demo`` in a subprocess; its output collected by a thread
    (``seen(text)`` waits for a text to appear)."""

    def __init__(self, domain, out, *extra, command=(sys.executable, "-m", "bcbs_ros.demo"), env=None):
        cmd = [*command, "--out", str(out), "--domain-id", str(domain), *extra]
        self.popen = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      text=True, env={**(env or _env()), "PYTHONUNBUFFERED": "1"},
                                      start_new_session=True)  # its own process group, as in a terminal
        self.text, self.cond = "", threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for chunk in iter(lambda: self.popen.stdout.read(1), ""):
            with self.cond:
                self.text += chunk
                self.cond.notify_all()

    def seen(self, text, timeout):
        with self.cond:
            return self.cond.wait_for(lambda: text in self.text or self.popen.poll() is not None, timeout) \
                and text in self.text

    def finish(self, timeout):
        """Exit code after waiting ``timeout`` s; overrunning, it is stopped (SIGINT, then
        SIGTERM) and the test fails."""
        try:
            code = self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            pytest.fail(f"the demo took longer than {timeout:g} s:\n{self.text[-3000:]}")
        self._reader.join(timeout=10.0)
        return code

    def stop(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            if self.popen.poll() is None:
                self.popen.send_signal(sig)
                try:
                    self.popen.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    continue


def _env():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def _node_commands(parent_pid: int) -> dict:
    """{executable: [argv, ...]} of the node processes, children of ``parent_pid``, each
    known by its ``-m bcbs_ros.ros.<executable>`` or its ``.../lib/bcbs_ros/<executable>``."""
    commands = {}
    for pid in pathlib.Path(f"/proc/{parent_pid}/task/{parent_pid}/children").read_text().split():
        argv = pathlib.Path(f"/proc/{pid}/cmdline").read_text().split("\0")[:-1]
        head = argv[:argv.index("--ros-args")]
        exe = head[head.index("-m") + 1].rsplit(".", 1)[-1] if "-m" in head else pathlib.Path(head[-1]).name
        commands.setdefault(exe, []).append(argv)
    return commands


def _assert_started_only_with_namespaces_and_params_files(commands: dict, config: pathlib.Path,
                                                         fleet_file: pathlib.Path):
    """Issue 17's target: each node's ROS arguments are its namespace (a UAV's nodes: one
    /uavN each) and params files, its executable's own from ``config``, then the demo's
    fleet file."""
    assert {exe: len(argvs) for exe, argvs in commands.items()} == {"sim_clock": 1, "sim_uav": 3, "follower": 3,
                                                                     "planner": 1}, commands
    for exe, argvs in commands.items():
        namespaces = set()
        for argv in argvs:
            args = argv[argv.index("--ros-args") + 1:]
            if exe in ("sim_uav", "follower"):
                assert args[0] == "-r" and args[1].startswith("__ns:=/"), argv
                namespaces.add(args[1].split("=", 1)[1])
                args = args[2:]
            assert args[0::2] == ["--params-file", "--params-file"], argv
            own, fleet = map(pathlib.Path, args[1::2])
            assert own == config / f"{exe}.yaml" and own.is_file(), argv
            assert fleet == fleet_file, argv
        if exe in ("sim_uav", "follower"):
            assert namespaces == {"/uav1", "/uav2", "/uav3"}, argvs


@dataclass(frozen=True)
class ShortFlight:
    """The short mission flown to its end: ``out`` its output directory, ``text`` the
    demo's output, ``code`` its exit code, ``commands`` its nodes' command lines
    ({executable: [argv, ...]}, read from /proc once trigger 1 was answered; empty if
    it never was)."""

    out: pathlib.Path
    text: str
    code: int
    commands: dict


def fly_short_mission(domain: int, out: pathlib.Path, *extra, **demo_options) -> ShortFlight:
    """Fly the short mission (:data:`SPEEDUP`, swap at :data:`SWAP_AT_S`) to its end."""
    demo = Demo(domain, out, "--speedup", f"{SPEEDUP:g}", "--swap-at", f"{SWAP_AT_S:g}", *extra, **demo_options)
    # Once trigger 1 is answered the fleet is flying: every node is up.
    commands = _node_commands(demo.popen.pid) if demo.seen("trigger 1 (", DEMO_TIMEOUT_S) else {}
    code = demo.finish(DEMO_TIMEOUT_S)
    return ShortFlight(out, demo.text, code, commands)


def source_tree_env() -> dict:
    """The tests' environment without any install of bcbs_ros in the ament index: the
    demo then runs the nodes with ``python -m`` and the tree's config/."""
    env = _env()
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(
        p for p in env.get("AMENT_PREFIX_PATH", sys.prefix).split(os.pathsep)
        if not (pathlib.Path(p) / "share" / "ament_index" / "resource_index" / "packages" / "bcbs_ros").exists())
    return env


def fly_short_mission_from_the_tree(out: pathlib.Path) -> ShortFlight:
    """The short mission from the source tree, recording a bag when rosbags is installed
    (the flight of both this file's source-tree test and ``test_demo_bag.py``)."""
    bag = ("--bag",) if importlib.util.find_spec("rosbags") is not None else ()
    with held_domain() as domain:
        return fly_short_mission(domain, out, *bag, env=source_tree_env())


def _check_short_mission(flight: ShortFlight) -> dict:
    """The short mission passed; returns its nodes' command lines."""
    text, out, code = flight.text, flight.out, flight.code
    assert flight.commands, text[-3000:]  # trigger 1 was answered
    assert "Traceback" not in text, text[-3000:]
    lines = text.replace("\r", "\n").splitlines()
    verdicts = [ln for ln in lines if ln.startswith("verdict:")]
    assert verdicts == [lines[-1]], text[-3000:]
    assert code == 0 and verdicts[0].startswith("verdict: PASS ("), text[-3000:]
    assert "summary:" in text and text.index("summary:") < text.index("verdict:")
    summary = json.loads((out / "demo_summary.json").read_text())
    assert set(summary) == FIGURE_KEYS | NEW_KEYS
    assert summary["verdict"] == verdicts[0]
    assert summary["wind_mps"] == summary["planner_wind_mps"] == [0.0, 0.0, 0.0]  # no --wind: still air
    assert [t["seq"] for t in summary["triggers"]] == [1, 2]
    assert all(t["answered_ok"] and t["plan_received"] for t in summary["triggers"])
    assert all(c["passed"] for c in summary["checks"]) and len(summary["checks"]) == 5
    assert len(summary["solve_time_ms"]) == len(summary["T_s"]) == 2
    assert set(summary["arrival_miss_m"]) == set(summary["arrival_time_s"]) == {"uav1", "uav2", "uav3"}
    assert (out / "logs" / "planner.log").exists()
    return flight.commands


def test_a_short_case1_mission_passes_its_checks_and_exits_without_a_traceback(short_mission):
    commands = _check_short_mission(short_mission)
    # python -m, the tree's config/.
    assert all("-m" in argv for argvs in commands.values() for argv in argvs), commands
    _assert_started_only_with_namespaces_and_params_files(commands, REPO / "config",
                                                         short_mission.out / "fleet_params.yaml")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The package's prefix in a colcon install of a copy of the sources."""
    pytest.importorskip("colcon_core")
    from colcon_build import colcon_install
    return colcon_install(tmp_path_factory.mktemp("colcon")) / "bcbs_ros"


def test_the_installed_demo_flies_the_mission_starting_the_installed_nodes_with_the_installed_files(
        domain_id, tmp_path, installed):
    """As a user after ``colcon build`` and ``source install/setup.bash``: ``ros2 run
    bcbs_ros bcbs-demo`` runs <prefix>/lib/bcbs_ros/bcbs-demo, whose nodes are the
    executables ros2 run finds beside it."""
    site = next((installed / "lib").glob("python3*/site-packages"))
    env = dict(_env(), AMENT_PREFIX_PATH=os.pathsep.join([str(installed), sys.prefix]), PYTHONPATH=str(site))
    out = tmp_path / "out"
    commands = _check_short_mission(fly_short_mission(
        domain_id, out, command=[str(installed / "lib" / "bcbs_ros" / "bcbs-demo")], env=env))
    for exe, argvs in commands.items():
        for argv in argvs:
            assert str(installed / "lib" / "bcbs_ros" / exe) in argv[:argv.index("--ros-args")], argv
    _assert_started_only_with_namespaces_and_params_files(commands, installed / "share" / "bcbs_ros" / "config",
                                                         out / "fleet_params.yaml")


@pytest.mark.parametrize("group, sig", [(True, signal.SIGINT), (False, signal.SIGTERM)],
                         ids=["ctrl_c_to_the_process_group", "sigterm_to_the_demo"])
def test_stopped_mid_flight_it_stops_every_node_and_fails_with_one_verdict_line(domain_id, tmp_path, group, sig):
    out = tmp_path / "out"
    demo = Demo(domain_id, out, "--speedup", "1")
    assert demo.seen("trigger 1 (", DEMO_TIMEOUT_S), demo.text[-3000:]
    if group:  # Ctrl-C in a terminal: the demo and every node get SIGINT at once
        os.killpg(demo.popen.pid, sig)
    else:
        demo.popen.send_signal(sig)
    code = demo.finish(STOP_TIMEOUT_S)
    assert "Traceback" not in demo.text, demo.text[-3000:]
    assert code == 1
    lines = [ln for ln in demo.text.replace("\r", "\n").splitlines() if ln.strip()]
    assert lines[-1] == f"verdict: FAIL: interrupted ({sig.name})", demo.text[-3000:]
    assert sum(ln.startswith("verdict:") for ln in lines) == 1
    assert json.loads((out / "demo_summary.json").read_text()) == {"checks": [], "verdict": lines[-1]}
    assert "could not stop" not in demo.text
    # Every node stopped on one signal, without a traceback of its own.
    logs = sorted((out / "logs").glob("*.log"))
    assert len(logs) == 8
    for log in logs:
        assert "Traceback" not in log.read_text(), f"{log.name}:\n{log.read_text()[-3000:]}"


def _child_running(parent_pid: int, executable: str) -> int:
    """Pid of the child of ``parent_pid`` running node ``executable``
    (``python -m bcbs_ros.ros.<executable>`` or ``.../lib/bcbs_ros/<executable>``)."""
    for pid in pathlib.Path(f"/proc/{parent_pid}/task/{parent_pid}/children").read_text().split():
        argv = pathlib.Path(f"/proc/{pid}/cmdline").read_text().split("\0")
        if f"bcbs_ros.ros.{executable}" in argv or any(a.endswith(f"/lib/bcbs_ros/{executable}") for a in argv):
            return int(pid)
    raise LookupError(executable)


def test_a_node_that_dies_mid_flight_fails_the_flight_naming_it(domain_id, tmp_path):
    out = tmp_path / "out"
    demo = Demo(domain_id, out, "--speedup", "1")
    assert demo.seen("trigger 1 (", DEMO_TIMEOUT_S), demo.text[-3000:]
    os.kill(_child_running(demo.popen.pid, "planner"), signal.SIGTERM)
    code = demo.finish(DEMO_TIMEOUT_S)
    assert "Traceback" not in demo.text, demo.text[-3000:]
    lines = [ln for ln in demo.text.replace("\r", "\n").splitlines() if ln.strip()]
    assert code == 1 and lines[-1].startswith("verdict: FAIL: node(s) died: planner;"), demo.text[-3000:]
    assert sum(ln.startswith("verdict:") for ln in lines) == 1
