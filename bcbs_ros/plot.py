"""Figures of a plan: what the paper's Figs. 5 and 7 show, for any problem and result.

* 3D trajectories (Fig. 5a) with start and goal marked;
* distance of every pair against time with the E_d line (Fig. 5b);
* v, gamma, |a|, alpha, phi and F_T against time with their limits (Fig. 7a-f).

matplotlib is an optional extra (``pip install bcbs_ros[plot]``): it is imported inside
the functions, and figures are drawn on the Agg canvas directly, so no GUI backend and
no pyplot global state are touched.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from .core.errors import BcbsError, InvalidInputError
from .core.problem import Problem
from .core.result import PlanResult
from .core.trajectory import BezierTrajectory

__all__ = ["figure_result", "plot_result", "require_matplotlib", "PLOT_SAMPLES"]

#: Samples per UAV along [0, T]: smooth at the figure's resolution, cheap to invert.
PLOT_SAMPLES = 1001
#: Up to this many pairs (4 UAVs) each gets its own labelled line; beyond, a legend of
#: pairs is unreadable, so all pairs are drawn grey under their pointwise minimum.
_LABELLED_PAIRS = 6


def require_matplotlib():
    """Import matplotlib or raise a BcbsError that says how to install it."""
    try:
        import matplotlib  # noqa: F401
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    except ImportError as exc:
        raise BcbsError(f"plotting needs matplotlib ({exc}); install it with "
                        "'pip install bcbs_ros[plot]' or 'apt install python3-matplotlib'") from None


def _trajectories(problem: Problem, result: PlanResult):
    if not isinstance(problem, Problem):
        raise InvalidInputError("problem", problem, "must be a Problem")
    if not isinstance(result, PlanResult):
        raise InvalidInputError("result", result, "must be a PlanResult")
    if not result.control_points or not math.isfinite(result.T_s) or result.T_s <= 0:
        raise InvalidInputError("result", result.status.value,
                                f"has no trajectories to plot ({result.message})")
    if tuple(result.uav_ids) != problem.ids:
        raise InvalidInputError("result.uav_ids", result.uav_ids,
                                f"do not match the problem's UAVs {problem.ids}")
    return [BezierTrajectory(result.control_points_of(u.id), result.T_s) for u in problem.uavs]


def _limit_lines(ax, values, label):
    """Dashed horizontal lines at the distinct limit values (UAVs may differ)."""
    for k, y in enumerate(sorted(set(values))):
        ax.axhline(y, color="0.25", linestyle="--", linewidth=1.0, label=label if k == 0 else None)


def _draw_distances(ax, problem, t, pairs, distances, cert):
    if len(pairs) <= _LABELLED_PAIRS:
        for (i, j), d in zip(pairs, distances):
            ax.plot(t, d, linewidth=1.4, label=f"{problem.uavs[i].id}-{problem.uavs[j].id}")
    else:
        for k, d in enumerate(distances):
            ax.plot(t, d, color="0.7", linewidth=0.7, label=f"each of {len(pairs)} pairs" if k == 0 else None)
        ax.plot(t, np.min(distances, axis=0), color="k", linewidth=1.6, label="closest pair")
    ax.axhline(problem.separation_m, color="red", linestyle="--", linewidth=1.2,
               label=f"E_d = {problem.separation_m:g} m")
    if cert is not None and cert.pair is not None and math.isfinite(cert.min_lower_bound_m):
        ax.axhline(cert.min_lower_bound_m, color="k", linestyle=":", linewidth=1.0,
                   label=f"certified >= {cert.min_lower_bound_m:.1f} m ({cert.status})")


def _draw_trajectories(ax3, problem, positions, colours):
    """The 3-D panel: each UAV's path in km, start and goal marked."""
    for u, p, c in zip(problem.uavs, positions, colours):
        ax3.plot(p[:, 0] / 1e3, p[:, 1] / 1e3, p[:, 2] / 1e3, color=c, linewidth=2.0, label=u.id)
        ax3.scatter(*(p[0] / 1e3), color=c, marker="o", s=30)
        ax3.scatter(*(p[-1] / 1e3), color=c, marker="^", s=40)
    ax3.set_xlabel("x east")
    ax3.set_ylabel("y north")
    # No z label: constrained layout ignores it and it runs into the next panel.
    ax3.set_title("Trajectories, km, z up (o start, ^ goal)")
    span = np.ptp(np.vstack(positions), axis=0)
    # Metres on every axis alike, but a thin climb still gets a readable height.
    ax3.set_box_aspect((max(span[0], 1.0), max(span[1], 1.0), max(span[2], 0.3 * max(span[:2].max(), 1.0))))
    ax3.legend(loc="upper left", fontsize=7, ncol=1 if len(positions) <= 6 else 2)



def _draw_separation(full, zoom, problem, result, t, positions):
    """Pairwise distances over the flight, and a zoom on the closest approach (m)."""
    T = t[-1]
    pairs = list(itertools.combinations(range(len(positions)), 2))
    distances = [np.linalg.norm(positions[i] - positions[j], axis=1) for i, j in pairs]
    cert = result.report.separation if result.report is not None else None
    for ax in (full, zoom):
        _draw_distances(ax, problem, t, pairs, distances, cert)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("distance (m)")
        ax.grid(True, alpha=0.3)
    full.set_title("Distance between vehicles")
    full.set_ylim(bottom=0.0)
    full.set_xlim(0.0, T)
    if pairs:
        full.legend(fontsize=8)
        closest = np.min(distances, axis=0)
        k = int(np.argmin(closest))
        d_min, e_d = float(closest[k]), problem.separation_m
        # Closest approach, so a few metres against E_d can be read off.
        half = 0.12 * T
        zoom.set_xlim(max(0.0, t[k] - half), min(T, t[k] + half))
        zoom.set_ylim(0.9 * min(d_min, e_d), 1.15 * max(d_min, e_d) + 0.25 * e_d)
        zoom.set_title(f"Closest approach: {d_min:.1f} m at t = {t[k]:.1f} s")
    else:
        for ax in (full, zoom):
            ax.text(0.5, 0.5, "one UAV: no pairs", transform=ax.transAxes, ha="center")
        zoom.set_title("Closest approach")



def _draw_limits(fig, grid, problem, t, states, colours, widths):
    """Six panels, one per path limit: each UAV's value over t beside the limit lines."""
    T = t[-1]
    vehicles = [u.vehicle for u in problem.uavs]
    panels = [
        ("Velocity", "v (m/s)", lambda s: s.speed_mps,
         [([v.v_min_mps for v in vehicles], "v_min"), ([v.v_max_mps for v in vehicles], "v_max")]),
        ("Flight path angle", "gamma (deg)", lambda s: np.degrees(s.flight_path_angle_rad),
         [([math.degrees(v.gamma_min_rad) for v in vehicles] + [math.degrees(v.gamma_max_rad) for v in vehicles],
           "gamma limits")]),
        ("Acceleration", "|a| (m/s^2)", lambda s: s.accel_mps2,
         [([v.a_max_mps2 for v in vehicles], "a_max")]),
        ("Angle of attack", "alpha (deg)", lambda s: np.degrees(s.alpha_rad),
         [([math.degrees(v.alpha_max_rad) for v in vehicles] + [-math.degrees(v.alpha_max_rad) for v in vehicles],
           "+/- alpha_max")]),
        ("Roll angle", "phi (deg)", lambda s: np.degrees(s.phi_rad),
         [([math.degrees(v.phi_max_rad) for v in vehicles] + [-math.degrees(v.phi_max_rad) for v in vehicles],
           "+/- phi_max")]),
        ("Thrust", "F_T (N)", lambda s: s.thrust_n,
         [([v.thrust_min_n for v in vehicles] + [v.thrust_max_n for v in vehicles], "thrust limits")]),
    ]
    for k, (name, ylabel, value, limits) in enumerate(panels):
        ax = fig.add_subplot(grid[1 + k // 3, k % 3])
        for u, s, c, w in zip(problem.uavs, states, colours, widths):
            ax.plot(t, value(s), color=c, linewidth=w, label=u.id)
        for values, label in limits:
            _limit_lines(ax, values, label)
        ax.set_title(name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.set_xlim(0.0, T)
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best", ncol=1 if len(states) <= 4 else 2)



def figure_result(problem: Problem, result: PlanResult, *, title: str | None = None):
    """Build the figure (a ``matplotlib.figure.Figure`` on an Agg canvas); see module doc.

    Parameters
    ----------
    problem : the problem that was solved (vehicles and limits come from it).
    result : its PlanResult; must carry control points and a finite T (any status:
        an unsafe plan is drawn too, and the title says so).
    title : first title line (default: the number of UAVs).
    """
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    trajs = _trajectories(problem, result)
    T = result.T_s
    t = np.linspace(0.0, T, PLOT_SAMPLES)
    positions = [tr.sample(t)[0] for tr in trajs]
    states = [tr.flight_state(t, u.vehicle, wind_mps=problem.wind_mps) for tr, u in zip(trajs, problem.uavs)]

    fig = Figure(figsize=(16, 13), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 3, height_ratios=[1.35, 1.0, 1.0], width_ratios=[1.2, 1.0, 1.0])
    colours = [f"C{k % 10}" for k in range(len(trajs))]
    # Symmetric teams fly identical profiles: later UAVs drawn thinner so all stay visible.
    widths = [max(1.0, 2.8 - 0.8 * k) for k in range(len(trajs))]

    _draw_trajectories(fig.add_subplot(grid[0, 0], projection="3d"), problem, positions, colours)
    _draw_separation(fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[0, 2]), problem, result, t, positions)
    _draw_limits(fig, grid, problem, t, states, colours, widths)

    verdict = "SAFE" if result.safe else "NOT SAFE"
    head = title or f"{len(trajs)} UAV{'s' if len(trajs) != 1 else ''}"
    fig.suptitle(f"{head}: T = {T:.2f} s, {result.status.value}, {verdict}"
                 f" (E_d {problem.separation_m:g} m, degree {max(u.max_degree for u in problem.uavs)},"
                 f" {problem.nodes} nodes)", fontsize=13)
    return fig


def plot_result(problem: Problem, result: PlanResult, path, *, title: str | None = None,
                dpi: int = 100) -> Path:
    """Draw :func:`figure_result` into an image file (format from the suffix, e.g. .png).

    Returns
    -------
    Path of the written file.
    """
    fig = figure_result(problem, result, title=title)
    out = Path(path)
    try:
        fig.savefig(out, dpi=dpi)
    except (OSError, ValueError) as exc:
        raise InvalidInputError("plot path", str(path), f"cannot be written: {exc}") from None
    return out
