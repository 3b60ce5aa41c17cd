"""Multi-process ROS 2 test harness: every node in its own process, real DDS.

- ``ros_env``: a unique ROS_DOMAIN_ID per test (a lock file per id, so that parallel
  pytest runs on one machine never share a domain), logs in the test's tmp dir,
  discovery on localhost only; also applied to this process for the in-test probe.
- ``launch``: a context-manager factory that starts ``python -m bcbs_ros.ros.<node>`` (or
  any command) with ``--ros-args -p k:=v`` parameters and, on exit, stops it with SIGINT,
  waits, then SIGTERM (never SIGKILL). Every node must still run when the test stops it
  and exit with code 0 at SIGINT alone; a node that exits early, exits non-zero, or needs
  SIGTERM fails the test at teardown, its log tail in the message. A node that must
  refuse to start says so: ``launch(..., expect_exit=2)``.
- ``probe``: an rclpy node in this process, on a private Context, spun by a background
  executor thread; callbacks notify a condition so tests wait on events with timeouts.
  An error in a callback or in the spin thread is raised by the next ``wait_for`` and
  by ``close()``.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy._rclpy_pybind11 import InvalidHandle  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

#: Valid domain ids with the default port mapping on Linux.
DOMAIN_IDS = range(1, 102)
#: Seconds a node gets to exit after SIGINT, then after SIGTERM.
STOP_TIMEOUT_S = 15.0
_LOCK_DIR = pathlib.Path("/tmp/bcbs_ros_test_domains")


_used = [0]
#: Seconds a domain id rests after a test released it before another test takes it,
#: unless every free id is resting (then the one rested longest is taken).
DOMAIN_REST_S = 30.0


def _released_at(f) -> float:
    """The release time (``time.time()`` s) written in a held lock file, 0 if none."""
    f.seek(0)
    try:
        return float(f.read().strip() or 0.0)
    except ValueError:
        return 0.0


def _take_free_domain(order):
    """(domain id, its open lock file, flocked) of the first id of ``order`` that no one
    holds and that rested :data:`DOMAIN_REST_S`; failing that, the free one that rested
    longest."""
    resting = []  # (released at, domain, locked file) of free ids still resting
    try:
        for domain in order:
            f = open(_LOCK_DIR / f"{domain}.lock", "a+")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            released = _released_at(f)
            if time.time() - released >= DOMAIN_REST_S:
                return domain, f
            resting.append((released, domain, f))
        if not resting:
            raise RuntimeError("no free ROS_DOMAIN_ID")
        resting.sort(key=lambda r: r[0])
        _, domain, f = resting.pop(0)
        return domain, f
    finally:
        for _, _, other in resting:
            fcntl.flock(other, fcntl.LOCK_UN)
            other.close()


@contextlib.contextmanager
def _domain_lock():
    """Hold an flock on a free domain id for the duration; released if we die.

    Successive tests take different ids, so that no late DDS announcement of a node
    stopped by an earlier test shows up in the next test's graph: within one process by
    where the search starts, across processes (parallel pytest workers, or runs) by the
    release time each test writes into the lock file, which keeps an id resting for
    :data:`DOMAIN_REST_S`.
    """
    _LOCK_DIR.mkdir(exist_ok=True)
    _used[0] += 1
    start = (os.getpid() + 13 * _used[0]) % len(DOMAIN_IDS)
    ids = list(DOMAIN_IDS)
    domain, f = _take_free_domain(ids[start:] + ids[:start])
    try:
        yield domain
    finally:
        f.seek(0)
        f.truncate()
        f.write(f"{time.time():.3f}\n")
        f.flush()
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


@pytest.fixture
def ros_env(tmp_path, monkeypatch):
    with _domain_lock() as domain:
        env = dict(os.environ)
        prefix = env.get("AMENT_PREFIX_PATH", "")
        if sys.prefix not in prefix.split(os.pathsep):
            prefix = os.pathsep.join(p for p in (sys.prefix, prefix) if p)
        env.update({
            "ROS_DOMAIN_ID": str(domain),
            "ROS_LOG_DIR": str(tmp_path / "roslog"),
            "AMENT_PREFIX_PATH": prefix,
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "PYTHONUNBUFFERED": "1",
            # One BLAS thread per process: with ten processes on two cores, OpenBLAS's
            # spinning worker threads starve the solver (measured: seconds instead of ms).
            "OPENBLAS_NUM_THREADS": "1",
            "OMP_NUM_THREADS": "1",
        })
        env.pop("ROS_LOCALHOST_ONLY", None)
        for key in ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "AMENT_PREFIX_PATH", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
            monkeypatch.setenv(key, env[key])
        monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
        yield env


def format_param(value) -> str:
    """A parameter value as ``--ros-args -p`` expects it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_param(v) for v in value) + "]"
    if isinstance(value, str):
        return f"'{value}'" if value and value[0].isdigit() else value
    return str(value)


def ros_args(params: dict, name: str | None = None, namespace: str | None = None) -> list:
    args = ["--ros-args"]
    if name:
        args += ["-r", f"__node:={name}"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    for k, v in params.items():
        args += ["-p", f"{k}:={format_param(v)}"]
    return args


class NodeProcess:
    """A child process running one node; output goes to ``log_path``.

    ``expect_exit`` is what the harness checks after :meth:`stop`: 0 (a node that runs
    until stopped and exits cleanly at SIGINT), another code (e.g. 2, refused to start),
    or None once the test ended the node itself (:meth:`end_with`) and checks the code.
    """

    #: Characters of the node's log quoted in an exit failure.
    LOG_TAIL_CHARS = 3000

    def __init__(self, popen: subprocess.Popen, log_path: pathlib.Path, label: str, expect_exit: int | None = 0):
        self.popen = popen
        self.log_path = log_path
        self.label = label
        self.expect_exit = expect_exit
        #: Set by the first stop(): was it still running, and the signal it exited after.
        self.alive_at_stop: bool | None = None
        self.stopped_by: str | None = None

    def output(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self) -> int:
        """SIGINT, wait, SIGTERM, wait; returns the exit code (raises if it will not stop).
        A second call returns the same code and keeps what the first recorded."""
        if self.alive_at_stop is None:
            self.alive_at_stop = self.alive()
        for sig in (signal.SIGINT, signal.SIGTERM):
            if self.popen.poll() is not None:
                break
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout=STOP_TIMEOUT_S)
                self.stopped_by = sig.name
            except subprocess.TimeoutExpired:
                continue
        if self.popen.poll() is None:
            raise RuntimeError(f"{self.label} did not stop after SIGINT and SIGTERM:\n"
                               f"{self.output()[-self.LOG_TAIL_CHARS:]}")
        return self.popen.returncode

    def end_with(self, sig: signal.Signals, timeout: float) -> int:
        """Send ``sig`` (a crash or a stop the test itself makes) and wait for the exit;
        returns the code, which the test then checks: the harness no longer does."""
        self.expect_exit = None
        self.popen.send_signal(sig)
        return self.popen.wait(timeout=timeout)

    def exit_problem(self) -> str | None:
        """After :meth:`stop`: why the exit was not the one expected (with the log
        tail), or None."""
        code, want = self.popen.returncode, self.expect_exit
        if want is None:
            return None
        if want != 0:
            problem = None if code == want else f"exited with code {code}, expected {want}"
        elif not self.alive_at_stop:
            problem = f"exited on its own with code {code} before the test stopped it"
        elif self.stopped_by != "SIGINT":
            problem = f"did not exit within {STOP_TIMEOUT_S:g} s of SIGINT (exit code {code} after SIGTERM)"
        else:
            problem = None if code == 0 else f"exited with code {code} at SIGINT"
        if problem is None:
            return None
        return f"{self.label} {problem}; its log ends:\n{self.output()[-self.LOG_TAIL_CHARS:]}"


@pytest.fixture
def launch(ros_env, tmp_path):
    """``with launch("sim_uav", {"uav_id": "uav1"}) as proc:`` or ``launch(cmd=[...])``.

    At teardown every node launched must have exited as expected (see
    :class:`NodeProcess`); all the nodes that did not are named in one failure.
    """
    counter = [0]
    launched = []

    @contextlib.contextmanager
    def _launch(node: str | None = None, params: dict | None = None, *, name: str | None = None,
                namespace: str | None = None, cmd: list | None = None, env: dict | None = None,
                label: str | None = None, expect_exit: int | None = 0):
        """``name`` renames the node (-r __node:=name), ``namespace`` puts it in one
        (-r __ns:=namespace); ``label`` only names the log;
        ``expect_exit`` is the exit code required (2: the node must refuse to start)."""
        counter[0] += 1
        label = label or name or (node and namespace and f"{node}{namespace.replace('/', '_')}") or node \
            or pathlib.Path(cmd[0]).name
        log_path = tmp_path / f"{counter[0]:02d}_{label}.log"
        if cmd is None:
            cmd = [sys.executable, "-m", f"bcbs_ros.ros.{node}"]
        full = list(cmd) + ros_args(params or {}, name, namespace)
        with open(log_path, "w") as log:
            popen = subprocess.Popen(full, env=env or ros_env, stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL)
        proc = NodeProcess(popen, log_path, label, expect_exit)
        launched.append(proc)
        try:
            yield proc
        finally:
            proc.stop()

    yield _launch
    problems = [p for p in (proc.exit_problem() for proc in launched) if p]
    if problems:
        pytest.fail("unclean node exit:\n\n" + "\n\n".join(problems), pytrace=False)


class Probe:
    """An in-test rclpy node on its own Context, spun in a background thread.

    ``record(topic, type, qos)`` keeps every message (with its receive time) in a list;
    ``wait_for(predicate, timeout)`` blocks until ``predicate()`` is true, re-checking
    whenever a message arrives, and returns its last value. An exception in a callback
    or in the spin thread is kept in ``errors`` and raised by ``wait_for`` and ``close``,
    so that it does not show as an unrelated timeout.
    """

    def __init__(self, use_sim_time: bool = True):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(
            "bcbs_test_probe", context=self.context,
            parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.cond = threading.Condition()
        self.messages: dict = {}
        self.subscriptions: dict = {}
        #: (where, exception) of every failure: a topic's callback, or "spin".
        self.errors: list = []
        self._raised = False  # an error already raised by wait_for is not raised again at close
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            while not self._closing.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, InvalidHandle):
            # The one race there is: close() gave up waiting for this thread (a callback
            # ran long) and shut the context down or destroyed the node under spin_once.
            if not self._closing.is_set():
                self._fail("spin")
        except Exception:
            self._fail("spin")

    def _fail(self, where):
        with self.cond:
            self.errors.append((where, sys.exc_info()[1]))
            self.cond.notify_all()

    def _raise_errors(self):
        if self.errors:
            self._raised = True
            where, exc = self.errors[0]
            raise RuntimeError(f"the probe failed in {where}: {exc!r} "
                               f"({len(self.errors)} error(s) in all)") from exc

    def record(self, topic, msg_type, qos, callback=None):
        store = self.messages.setdefault(topic, [])

        def on_msg(msg):
            with self.cond:
                store.append(msg)
                try:
                    if callback is not None:
                        callback(msg)
                except Exception as exc:  # surfaced by wait_for, not lost in the spin thread
                    self.errors.append((topic, exc))
                self.cond.notify_all()

        self.subscriptions[topic] = self.node.create_subscription(msg_type, topic, on_msg, qos)
        return store

    def publisher(self, topic, msg_type, qos):
        return self.node.create_publisher(msg_type, topic, qos)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def wait_for(self, predicate, timeout: float, what: str = "condition"):
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                self._raise_errors()
                value = predicate()
                if value:
                    return value
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
                # Graph changes and clock ticks do not notify: re-check at least every 0.1 s.
                self.cond.wait(min(remaining, 0.1))

    def close(self):
        """Stop the spin thread, then the executor and node; raise what failed on the way."""
        self._closing.set()
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
        if not self._raised:
            self._raise_errors()


@pytest.fixture
def probe(ros_env):
    p = Probe()
    yield p
    p.close()


@pytest.fixture
def wall_probe(ros_env):
    """A probe on wall time, for tests whose nodes run without /clock."""
    p = Probe(use_sim_time=False)
    yield p
    p.close()


@pytest.fixture
def udp_transport(ros_env, monkeypatch):
    """Fast DDS over UDPv4 only, for every node of the test and the probe.

    Request it before ``probe`` / ``wall_probe`` in the test's arguments. A process
    killed with SIGKILL cannot remove its shared-memory segments and locks in /dev/shm;
    with the UDP transport alone it creates none. rmw_fastrtps ignores
    ``FASTDDS_BUILTIN_TRANSPORTS`` under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (it
    then builds its own transports, shared memory included: measured with
    :func:`ros_fleet.shared_memory_of`), and ``OFF`` with ``ROS_STATIC_PEERS=127.0.0.1`` does not
    discover at all, so this uses ``SUBNET``; the test's unique domain id keeps it apart.
    """
    for key, value in (("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4"), ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")):
        ros_env[key] = value
        monkeypatch.setenv(key, value)
    return ros_env

