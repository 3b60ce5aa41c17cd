"""ROS 2 adapters of bcbs_ros: message codec, QoS profiles, parameters, and the nodes.

Executables (``ros2 run bcbs_ros NAME`` or the console scripts of the same name):
``planner``, ``follower``, ``sim_uav``, ``sim_clock``. Every message conversion sits in
:mod:`.codec`, matching the layouts in ``msg_schemas/``. Imports rclpy and the message
packages; :mod:`bcbs_ros.core` never does.
"""
from __future__ import annotations

import os
import sys
import threading
import time


def run_node(factory, args=None) -> int:
    """``main()`` of every executable: init, build the node, spin until SIGINT/SIGTERM.

    Returns the process exit code: 0 after a signal, 2 when the node refused its
    parameters or inputs at start-up (the reason is printed), as the Jazzy demos do with
    ``rclpy.try_shutdown`` in ``finally``.
    """
    import rclpy
    from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                                  ParameterException)
    from rclpy.executors import ExternalShutdownException
    from rclpy._rclpy_pybind11 import RCLError

    from ..core.errors import BcbsError

    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # rclpy's SIGINT/SIGTERM handler shuts the context down; if that lands between the
        # executor's check of the context and its wait set, spin raises RCLError instead
        # of ExternalShutdownException, or a plain RuntimeError from take_message on a
        # subscription being torn down ("Unable to convert call argument '0' to Python
        # object"). A stop, not a failure, once the context is shut down; the error can
        # come a moment before the context says so, so that moment is waited for.
        # Anything else is raised.
        if not _shut_down_within(rclpy.ok, SHUTDOWN_GRACE_S):
            raise
    except (InvalidParameterValueException, InvalidParameterTypeException, ParameterException,
            BcbsError) as exc:
        print(f"[bcbs_ros] refused to start: {exc}", file=sys.stderr)
        code = 2
    finally:
        hung = False
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            hung = not _destroy_within(node, DESTROY_TIMEOUT_S)
        try:
            rclpy.try_shutdown()
        except RCLError:
            # The same race from the other side: the signal handler's shutdown landed
            # between try_shutdown's check and its own shutdown ("already called").
            if rclpy.ok():
                raise
        if hung:
            # rclpy's destroy_node can spin without end in its loop over the node's timers,
            # deaf to SIGTERM meanwhile: leave without the interpreter's clean-up rather
            # than never.
            print(f"[bcbs_ros] destroy_node did not return within {DESTROY_TIMEOUT_S:g} s; exiting",
                  file=sys.stderr, flush=True)
            os._exit(code)
    return code


#: Seconds a node's destruction may take at exit before the process leaves without it.
DESTROY_TIMEOUT_S = 5.0


#: Seconds a RuntimeError out of spin waits for the context's shutdown to show (above).
SHUTDOWN_GRACE_S = 1.0


def _shut_down_within(ok, timeout_s: float, poll_s: float = 0.01) -> bool:
    """True once ``ok()`` (``rclpy.ok``) is False, polling for up to ``timeout_s`` s."""
    deadline = time.monotonic() + timeout_s
    while ok():
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)
    return True


def _destroy_within(node, timeout_s: float) -> bool:
    """``node.destroy_node()`` in a daemon thread; False if it did not return in time."""
    done = threading.Thread(target=node.destroy_node, name="destroy_node", daemon=True)
    done.start()
    done.join(timeout_s)
    return not done.is_alive()


def fast_log(logger, severity, message):
    """``logger.log(message, severity)`` without rclpy's caller lookup (``severity`` an
    ``rclpy.logging.LoggingSeverity``).

    rclpy finds the calling frame with ``inspect.getframeinfo`` on every call, which reads
    source files: most of the executor's time on a refused trigger, a long first call on
    a restarted planner's path to its recovery report, and a share of a follower's path
    from a plan to its acceptance, enough for a storm of triggers to outrun the executor.
    The line goes to rcutils (console, log file, /rosout) exactly as rclpy would send it,
    attributed to this function.
    """
    if not logger.is_enabled_for(severity):
        return
    try:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        rclpy_implementation.rclpy_logging_rcutils_log(severity, logger.name, message, "_log", __file__, 0)
    except (ImportError, AttributeError, TypeError):  # another rclpy: its public path
        logger.log(message, severity)
