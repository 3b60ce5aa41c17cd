"""Starting points of the collocation NLP: a bowed straight line, a BCBS plan, an earlier solution.

Every seed is a :class:`Guess`: T and, per UAV, the states at the K+1 support points and
the end, and the controls at the K LG roots, in physical units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bcbs_ros.core import bernstein, dynamics
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.problem import Problem

from .lg import DEFAULT_COLLOCATION_NODES, gauss_nodes
from .results import CollocationResult

__all__ = ["Guess", "T_MIN_S", "straight_line_guess", "bcbs_guess", "collocation_guess", "seed_guess"]

#: Lower bound of T, s: T -> 0 makes the collocation equations degenerate.
T_MIN_S = 1.0


@dataclass(frozen=True)
class Guess:
    """Initial point: T (s), per UAV states (K+2, 6) and controls (K, 3), physical units."""

    T_s: float
    states: tuple
    controls: tuple
    kind: str


def _align_heading(psi: np.ndarray, target: float) -> np.ndarray:
    """Unwrapped ``psi`` shifted by a multiple of 2 pi so that psi[0] is nearest ``target``."""
    psi = np.unwrap(psi)
    return psi + 2.0 * math.pi * round((target - psi[0]) / (2.0 * math.pi))


def _states_from_path(uav, pos, vel):
    """States at the K+1 support points plus the end, from positions/velocities there."""
    speed = np.linalg.norm(vel, axis=1)
    gamma = np.arcsin(np.clip(vel[:, 2] / speed, -1.0, 1.0))
    psi = _align_heading(np.arctan2(vel[:, 1], vel[:, 0]), uav.start.heading_rad)
    return np.column_stack((pos, speed, gamma, psi))


def straight_line_guess(problem: Problem, nodes: int = DEFAULT_COLLOCATION_NODES, *,
                        T0_s: float | None = None, lateral_offset_m: float | None = None):
    """A straight-line start for every UAV, bowed sideways to break symmetric collisions.

    Each UAV flies ``p(s) = p_i + s (p_f - p_i) + 4 s (1 - s) h r`` (s = t/T), r the
    horizontal unit vector to the right of ``p_f - p_i`` and ``h`` the bow at mid-flight,
    at constant speed, with steady-flight (trim) controls.

    Parameters
    ----------
    T0_s : initial T, s; default ``max_i |p_f - p_i| / (0.94 v_max,i)`` (close to v_max,
        which is where minimum-time solutions fly).
    lateral_offset_m : h, m; default ``E_d / (2 sin(pi / N))`` (0 for one UAV): UAVs on a
        circle crossing at its centre then pass it on a ring of radius about E_d/2/sin(pi/N).
    """
    tau_lg, _ = gauss_nodes(nodes)
    tau01 = 0.5 * (np.concatenate(([-1.0], tau_lg, [1.0])) + 1.0)
    n_uav = len(problem.uavs)
    if T0_s is None:
        T0_s = max(u.straight_distance_m / (0.94 * u.vehicle.v_max_mps) for u in problem.uavs)
    if not np.isfinite(T0_s) or T0_s <= T_MIN_S:
        raise InvalidInputError("T0_s", T0_s, f"must be a finite number > {T_MIN_S} s")
    if lateral_offset_m is None:
        lateral_offset_m = 0.0 if n_uav == 1 else problem.separation_m / (2.0 * math.sin(math.pi / n_uav))
    states, controls = [], []
    for u in problem.uavs:
        d = u.goal.position - u.start.position
        right = np.array([d[1], -d[0], 0.0])
        norm = np.linalg.norm(right)
        right = right / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        s = tau01[:, None]
        pos = u.start.position + s * d + 4.0 * s * (1.0 - s) * lateral_offset_m * right
        vel = (d + 4.0 * (1.0 - 2.0 * s) * lateral_offset_m * right) / T0_s
        vel = vel / np.linalg.norm(vel, axis=1, keepdims=True) * np.clip(
            np.linalg.norm(vel, axis=1, keepdims=True), u.vehicle.v_min_mps, u.vehicle.v_max_mps)
        X = _states_from_path(u, pos, vel)
        states.append(X)
        # Steady-flight (trim) controls at each node's speed and climb: zero acceleration.
        fs = dynamics.invert(vel[1:-1], np.zeros_like(vel[1:-1]), u.vehicle)
        controls.append(np.column_stack((fs.thrust_n, fs.alpha_rad, fs.phi_rad)))
    return Guess(float(T0_s), tuple(states), tuple(controls), "straight_line")


def bcbs_guess(problem: Problem, control_points, T_s: float,
               nodes: int = DEFAULT_COLLOCATION_NODES):
    """Seed from a BCBS plan: evaluate its Bezier curves and invert Eq. (1) exactly.

    Parameters
    ----------
    control_points : sequence of ndarray (n+1, 3), one per UAV in problem order, ENU m.
    T_s : the plan's flight time, s.
    """
    if len(control_points) != len(problem.uavs):
        raise InvalidInputError("control_points", len(control_points),
                                f"need one array per UAV ({len(problem.uavs)})")
    if not np.isfinite(T_s) or T_s <= T_MIN_S:
        raise InvalidInputError("T_s", T_s, f"must be a finite number > {T_MIN_S} s")
    tau_lg, _ = gauss_nodes(nodes)
    tau01 = 0.5 * (np.concatenate(([-1.0], tau_lg, [1.0])) + 1.0)
    states, controls = [], []
    for u, P in zip(problem.uavs, control_points):
        P = np.asarray(P, dtype=float)
        pos = bernstein.evaluate(P, tau01)
        vel = bernstein.evaluate(P, tau01, 1) / T_s
        acc = bernstein.evaluate(P, tau01, 2) / T_s**2
        fs = dynamics.invert(vel, acc, u.vehicle)
        psi = _align_heading(np.asarray(fs.heading_rad), u.start.heading_rad)
        X = np.column_stack((pos, fs.speed_mps, fs.flight_path_angle_rad, psi))
        U = np.column_stack((fs.thrust_n, fs.alpha_rad, fs.phi_rad))[1:-1]
        states.append(X)
        controls.append(U)
    return Guess(float(T_s), tuple(states), tuple(controls), "bcbs")



def collocation_guess(result: CollocationResult, nodes: int = DEFAULT_COLLOCATION_NODES):
    """Warm start from an earlier collocation solution, re-interpolated to ``nodes`` roots."""
    if result.nodes == nodes:
        return Guess(result.T_s, tuple(tr.states for tr in result.trajectories),
                      tuple(tr.controls for tr in result.trajectories), "collocation")
    tau_lg, _ = gauss_nodes(nodes)
    t = 0.5 * (np.concatenate(([-1.0], tau_lg, [1.0])) + 1.0) * result.T_s
    return Guess(result.T_s, tuple(tr.state(t) for tr in result.trajectories),
                  tuple(tr.control(t[1:-1]) for tr in result.trajectories), "collocation")


def seed_guess(problem, seed, nodes: int) -> Guess:
    """The :class:`Guess` for ``seed`` (see :func:`~bcbs_ros.baseline.collocation.solve_collocation`)."""
    if seed is None or seed == "straight_line":
        return straight_line_guess(problem, nodes)
    if isinstance(seed, Guess):
        return seed
    if isinstance(seed, CollocationResult):
        return collocation_guess(seed, nodes)
    cps = getattr(seed, "control_points", None)
    if cps is not None:  # a PlanResult
        return bcbs_guess(problem, cps, float(seed.T_s), nodes)
    try:
        cps, T = seed
    except (TypeError, ValueError):
        raise InvalidInputError("seed", seed, "must be None, 'straight_line', a PlanResult "
                                "or (control_points, T_s)") from None
    return bcbs_guess(problem, cps, float(T), nodes)
