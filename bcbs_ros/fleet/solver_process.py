"""The solve in a persistent child process, so that the planner stays alive on its graph.

SciPy's SLSQP holds the GIL while its Fortran QP runs: a long solve in a thread of the
planner would stop every callback of its executor (heartbeat, triggers, odometry). A
:class:`SolverProcess` runs :func:`bcbs_ros.core.solver.solve` in one child interpreter
instead, started once and reused (its caches stay warm), fed the Problem, budget, options
and warm start and answering the PlanResult, pickled over a socket pair.

The child is a fresh interpreter (``python -m bcbs_ros.fleet.solver_process``: fork
followed at once by exec, as multiprocessing's ``spawn`` start method does, never a fork
that keeps running the parent's DDS threads), and it imports no ROS: started through
multiprocessing's ``spawn`` it would run the planner's main module again, rclpy and all.

- A hard deadline: a solve with a budget that is not back ``budget_s`` plus
  :func:`deadline_margin_s` after it began (SLSQP checks the budget only between its QP
  steps, and one step of a large fleet can take many seconds) is stopped with SIGTERM;
  the answer is a BUDGET_EXCEEDED result and a new child is started.
- A child that dies raises :class:`SolverProcessDied` (naming its exit code or signal);
  a new child is started for the next solve.
- The child never outlives the parent: it ends at the end of its socket (the parent
  closed it, or died), and the kernel sends it SIGTERM when the thread that started it
  ends (``PR_SET_PDEATHSIG``: the parent died during a solve). It ignores SIGINT (a
  Ctrl-C in a terminal reaches the whole process group; the parent decides). No SIGKILL.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection

from ..core.errors import BcbsError

#: Values of the planner's ``solver_isolation``: where its solves run.
SOLVER_ISOLATIONS = ("process", "thread")
#: Least margin of the hard deadline past the budget, s (a loaded machine's verification
#: and result transfer after a budget check).
MIN_DEADLINE_MARGIN_S = 5.0
#: The margin as a share of the budget (SLSQP overshoots a budget by about one QP step,
#: which grows with the fleet like the budget one gives it).
DEADLINE_MARGIN_SHARE = 0.5
#: How long a child may take from start to ready (imports, warm-up solve), s: a Python
#: start with SciPy on a loaded 2-core machine.
START_TIMEOUT_S = 120.0
#: After the end of its socket, how long an idle child gets to exit before SIGTERM, s.
EXIT_GRACE_S = 2.0
#: After SIGTERM, how long to wait for the child to end, s.
STOP_TIMEOUT_S = 10.0

_PR_SET_PDEATHSIG = 1  # prctl(2) option


def deadline_margin_s(budget_s: float) -> float:
    """Margin of the hard deadline past ``budget_s``, s: the larger of
    :data:`MIN_DEADLINE_MARGIN_S` and :data:`DEADLINE_MARGIN_SHARE` of the budget."""
    return max(MIN_DEADLINE_MARGIN_S, DEADLINE_MARGIN_SHARE * budget_s)


class SolverProcessDied(BcbsError):
    """The solver's child process ended during a solve (or before it was ready).

    Attributes
    ----------
    returncode : its exit status (negative: the signal that ended it), or None.
    what : the words of the answer, e.g. ``"ended by signal SIGTERM"``.
    """

    def __init__(self, returncode, what: str):
        self.returncode = returncode
        self.what = what
        super().__init__(f"the solver process {what}")


class SolverProcessClosed(BcbsError):
    """The solve was abandoned: :meth:`SolverProcess.close` was called."""


def exit_text(returncode) -> str:
    """A child's exit status in words: ``"ended by signal SIGTERM"``, ``"exited with code 1"``."""
    if returncode is None:
        return "stopped answering"
    if returncode < 0:
        try:
            return f"ended by signal {signal.Signals(-returncode).name}"
        except ValueError:
            return f"ended by signal {-returncode}"
    return f"exited with code {returncode}"


def package_root() -> str:
    """The directory this process imported ``bcbs_ros`` from (the one holding the package)."""
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def child_environment(environ, root: str, sys_path, stdlib: str) -> dict:
    """The child's environment: ``environ`` with ``root`` first on PYTHONPATH, so that the
    child imports the bcbs_ros this process runs, wherever it came from; unchanged when
    ``root`` comes after the standard library ``stdlib`` on this process's ``sys_path``:
    the site set-up put it there (a site directory, a ``.pth`` entry), and does the same
    in the child, while a site directory ahead of the standard library would let what is
    installed in it shadow a standard module, or the venv's numpy."""
    norm = [os.path.normpath(p) for p in sys_path if p]
    here, std = os.path.normpath(root), os.path.normpath(stdlib)
    if std in norm and here in norm[norm.index(std) + 1:]:
        return dict(environ)
    return dict(environ, PYTHONPATH=os.pathsep.join(p for p in (root, environ.get("PYTHONPATH")) if p))


class _Child:
    """One child interpreter and the parent's end of its socket."""

    def __init__(self, warm_up: bool):
        mine, theirs = socket.socketpair()
        # -P: no working directory first on sys.path (``-m`` would put it there), so that a
        # source tree the planner was started in does not shadow the installed package.
        cmd = [sys.executable, "-P", "-m", __name__, "--fd", str(theirs.fileno()), "--parent", str(os.getpid())]
        if warm_up:
            cmd.append("--warm-up")
        env = child_environment(os.environ, package_root(), sys.path, os.path.dirname(os.__file__))
        try:
            self.popen = subprocess.Popen(cmd, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, env=env)
        finally:
            theirs.close()
        self.sock = mine
        self.conn = Connection(os.dup(mine.fileno()))
        self.ready = False

    @property
    def pid(self) -> int:
        return self.popen.pid

    def stop(self, busy: bool) -> int | None:
        """End the child: the end of its socket, then (at once if it is ``busy`` solving,
        else after :data:`EXIT_GRACE_S`) SIGTERM; its exit status (None if it outlived
        even SIGTERM)."""
        try:
            self.sock.shutdown(socket.SHUT_WR)  # an idle child reads the end and exits 0
        except OSError:
            pass
        steps = [(None, EXIT_GRACE_S)] if not busy else []
        for sig, wait_s in steps + [(signal.SIGTERM, STOP_TIMEOUT_S)]:
            if sig is not None and self.popen.poll() is None:
                self.popen.send_signal(sig)
            try:
                return self.popen.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                continue
        return None

    def release(self) -> None:
        """Close the parent's ends (after :meth:`stop`, by the thread that reads them)."""
        self.conn.close()
        self.sock.close()


class SolverProcess:
    """:func:`bcbs_ros.core.solver.solve` in a persistent child process.

    ``solve`` has the signature of the core's and may be called from one thread at a time;
    :meth:`close` from any thread (it wakes a solve in progress, which then raises
    :class:`SolverProcessClosed`). Keyword-only options: ``warm_up`` (the child solves
    case 1 once before it is ready, so that its first real solve does not pay for the
    first calls), ``deadline_of`` (``budget_s`` -> the hard deadline, s after the solve
    began; default: the budget plus :func:`deadline_margin_s`).
    """

    def __init__(self, *, warm_up: bool = True, deadline_of=None):
        self._warm_up = warm_up
        self._deadline_of = deadline_of or _budget_and_margin_s
        self._lock = threading.Lock()  # guards _child and _closing
        self._closing = False
        self._child: _Child | None = None
        self._restarts = 0
        self._busy = False  # a solve waits on the socket (close() then leaves it to that thread)
        self._start()

    @property
    def pid(self) -> int | None:
        """Process id of the current child (None once closed)."""
        child = self._child
        return None if child is None else child.pid

    @property
    def restarts(self) -> int:
        """Children started after the first (a deadline, or a child that died), count."""
        return self._restarts

    def _start(self):
        with self._lock:
            if self._closing:
                raise SolverProcessClosed("the solver process was closed")
            self._child = _Child(self._warm_up)

    def _replace(self, child: _Child) -> int | None:
        """Stop ``child``, start the next one; ``child``'s exit status."""
        code = child.stop(busy=True)
        child.release()
        self._restarts += 1
        self._start()
        return code

    def _wait_ready(self, child: _Child):
        """Wait for the child's ``ready``; raises SolverProcessDied if it never comes."""
        if child.ready:
            return
        deadline = time.monotonic() + START_TIMEOUT_S
        message = self._receive(child, deadline)
        if message is None:
            code = self._replace(child)
            raise SolverProcessDied(code, f"was not ready within {START_TIMEOUT_S:g} s of its start "
                                          f"({exit_text(code)})")
        if message[0] != "ready":
            raise RuntimeError(f"solver process: expected 'ready', got {message[0]!r}")
        child.ready = True

    def _receive(self, child: _Child, deadline: float | None):
        """The child's next message, or None at ``deadline`` (monotonic s; None: none).
        Raises SolverProcessDied (a new child started) at its end, SolverProcessClosed after
        :meth:`close`."""
        try:
            timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
            if child.conn.poll(timeout):
                return child.conn.recv()
            return None
        except (EOFError, OSError):
            self._lost(child)

    def _lost(self, child: _Child):
        """The end of ``child``'s socket: raise SolverProcessClosed after :meth:`close`, else
        SolverProcessDied once a new child is started."""
        if self._closing:
            child.release()
            raise SolverProcessClosed("the solver process was closed during the solve") from None
        code = self._replace(child)
        raise SolverProcessDied(code, f"{exit_text(code)} during the solve; a new one was started") from None

    def solve(self, problem, *, budget_s: float | None = None, options=None, warm_start=None):
        """The PlanResult of ``solve(problem, budget_s=..., options=..., warm_start=...)``
        from the child. Past the hard deadline (``budget_s`` + margin; none without a
        budget) a BUDGET_EXCEEDED result (the child stopped and replaced)."""
        child = self._child
        if child is None or self._closing:
            raise SolverProcessClosed("the solver process was closed")
        self._busy = True
        try:
            self._wait_ready(child)
            start = time.monotonic()  # the deadline counts from a child ready to solve
            limit_s = None
            if budget_s is not None and math.isfinite(budget_s) and budget_s > 0:
                limit_s = self._deadline_of(float(budget_s))
            deadline = None if limit_s is None else start + limit_s
            try:
                child.conn.send(("solve", problem, budget_s, options, warm_start))
            except OSError:
                self._lost(child)
            message = self._receive(child, deadline)
        finally:
            self._busy = False
        if message is None:
            self._replace(child)
            return _deadline_result(problem, budget_s, limit_s, time.monotonic() - start)
        kind, payload = message
        if kind == "error":  # solve() raised in the child (a bug, as it would be in a thread)
            raise RuntimeError(f"the solve raised in the solver process: {payload}")
        return payload

    def close(self) -> None:
        """Stop the child (no SIGKILL); later solves raise SolverProcessClosed. Idempotent."""
        with self._lock:
            self._closing = True
            child, self._child = self._child, None
        if child is not None:
            child.stop(busy=self._busy)
            if not self._busy:
                child.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _budget_and_margin_s(budget_s: float) -> float:
    """The default hard deadline: ``budget_s`` plus :func:`deadline_margin_s`, s."""
    return budget_s + deadline_margin_s(budget_s)


def _deadline_result(problem, budget_s: float, limit_s: float, elapsed_s: float):
    """The BUDGET_EXCEEDED result of a solve stopped at its hard deadline ``limit_s``."""
    from ..core.result import PlanResult, SolveStatus
    ids = tuple(getattr(u, "id", "") for u in getattr(problem, "uavs", ()))
    return PlanResult(SolveStatus.BUDGET_EXCEEDED,
                      f"solve_budget_s = {budget_s:g} s exceeded: the solver process was stopped after "
                      f"{elapsed_s:.3f} s (its hard deadline: {limit_s:g} s) and a new one started",
                      ids, math.nan, (), 0, elapsed_s)


def _die_with_parent(parent_pid: int) -> None:
    """SIGTERM to this process when the parent's starting thread ends (Linux); exit now if
    the parent is already gone."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the end of the socket still ends an idle child
        pass
    if os.getppid() != parent_pid:
        raise SystemExit(0)


def _serve(conn: Connection, warm_up: bool) -> int:
    """The child's loop: one solve per message until the end of the socket."""
    from ..core.solver import solve
    if warm_up:
        try:
            from ..core.scenario import load_scenario
            solve(load_scenario("case1"), budget_s=5.0)
        except Exception as exc:  # the warm-up only fills caches: the child still serves
            print(f"bcbs_ros solver process: warm-up failed: {type(exc).__name__}: {exc}", file=sys.stderr)
    conn.send(("ready", os.getpid()))
    while True:
        try:
            _, problem, budget_s, options, warm_start = conn.recv()
        except EOFError:
            return 0
        try:
            result = solve(problem, budget_s=budget_s, options=options, warm_start=warm_start)
        except Exception as exc:  # a bug: the parent raises it (not every exception pickles)
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
            continue
        conn.send(("result", result))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="the solver's child process (started by SolverProcess)")
    ap.add_argument("--fd", type=int, required=True)
    ap.add_argument("--parent", type=int, required=True)
    ap.add_argument("--warm-up", action="store_true")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(args.parent)
    conn = Connection(args.fd)
    try:
        return _serve(conn, args.warm_up)
    except (BrokenPipeError, ConnectionResetError):  # the parent went away mid-answer
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
