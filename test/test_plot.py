"""plot_result: the panels of the paper's Figs. 5 and 7, drawn from the real curves."""
import math
import struct
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from bcbs_ros.core import InvalidInputError, Problem  # noqa: E402
from bcbs_ros.core.boundary import fixed_control_points  # noqa: E402
from bcbs_ros.core.result import PlanResult, SolveStatus  # noqa: E402
from bcbs_ros.core.scenario import circle_problem, load_scenario  # noqa: E402
from bcbs_ros.core.solver import solve  # noqa: E402
from bcbs_ros.core.trajectory import BezierTrajectory  # noqa: E402
from bcbs_ros.plot import PLOT_SAMPLES, figure_result, plot_result  # noqa: E402

PANELS = ["Velocity", "Flight path angle", "Acceleration", "Angle of attack", "Roll angle", "Thrust"]


def offset_plan(problem, T=200.0, offset_m=400.0):
    """Curves that meet every boundary condition, bent sideways: a plan nobody verified."""
    cps = []
    for u in problem.uavs:
        n = u.max_degree
        F = fixed_control_points(u.start, u.goal, n, T)
        d = u.goal.position - u.start.position
        right = np.array([d[1], -d[0], 0.0]) / math.hypot(d[0], d[1])
        inner = [F[1] + (F[2] - F[1]) * k / (n - 2) + right * offset_m for k in range(1, n - 2)]
        cps.append(np.vstack([F[0], F[1], *inner, F[2], F[3]]))
    return PlanResult(SolveStatus.INFEASIBLE, "not solved", problem.ids, T, tuple(cps), 0, 0.0)


@pytest.fixture(scope="module")
def case1():
    problem = load_scenario("case1")
    return problem, solve(problem)


def axes_by_title(fig):
    return {ax.get_title(): ax for ax in fig.axes}


def hlines(ax):
    """y of every horizontal line (axhline) in the axes."""
    out = []
    for line in ax.get_lines():
        x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        if len(y) == 2 and y[0] == y[1] and tuple(x) == (0.0, 1.0):
            out.append(float(y[0]))
    return sorted(out)


def test_figure_has_every_panel_with_its_limits(case1):
    problem, result = case1
    fig = figure_result(problem, result, title="case1")
    axes = axes_by_title(fig)
    assert len(fig.axes) == 9
    assert "Trajectories, km, z up (o start, ^ goal)" in axes and axes.keys() >= set(PANELS)
    expected = {"Velocity": [18.0, 32.0], "Flight path angle": [-20.0, 30.0],
                "Acceleration": [10.0], "Angle of attack": [-10.0, 10.0],
                "Roll angle": [-24.0, 24.0], "Thrust": [0.0, 10.0]}
    for name, limits in expected.items():
        np.testing.assert_allclose(hlines(axes[name]), limits, rtol=1e-12)
    separation_axes = [ax for title, ax in axes.items() if "istance" in title or "Closest" in title]
    assert len(separation_axes) == 2
    cert = result.report.separation
    for ax in separation_axes:
        np.testing.assert_allclose(hlines(ax), sorted([300.0, cert.min_lower_bound_m]))
    assert fig._suptitle.get_text().startswith(f"case1: T = {result.T_s:.2f} s, converged, SAFE")


def test_plotted_curves_are_the_plan(case1):
    problem, result = case1
    axes = axes_by_title(figure_result(problem, result))
    t = np.linspace(0.0, result.T_s, PLOT_SAMPLES)
    for k, u in enumerate(problem.uavs):
        tr = BezierTrajectory(result.control_points[k], result.T_s)
        state = tr.flight_state(t, u.vehicle)
        checks = {"Velocity": state.speed_mps, "Flight path angle": np.degrees(state.flight_path_angle_rad),
                  "Acceleration": state.accel_mps2, "Angle of attack": np.degrees(state.alpha_rad),
                  "Roll angle": np.degrees(state.phi_rad), "Thrust": state.thrust_n}
        for name, values in checks.items():
            line = axes[name].get_lines()[k]
            assert line.get_label() == u.id
            np.testing.assert_allclose(line.get_ydata(), values, rtol=1e-12, atol=1e-12)
    p = [BezierTrajectory(P, result.T_s).sample(t)[0] for P in result.control_points]
    pair_lines = {ln.get_label(): ln for ln in axes["Distance between vehicles"].get_lines()}
    np.testing.assert_allclose(pair_lines["uav1-uav3"].get_ydata(), np.linalg.norm(p[0] - p[2], axis=1))
    closest = min(np.linalg.norm(p[i] - p[j], axis=1).min() for i in range(3) for j in range(i))
    assert any(t.startswith(f"Closest approach: {closest:.1f} m") for t in axes)


def test_unsafe_plan_is_drawn_and_says_so(tmp_path):
    problem = load_scenario("case1")
    fig = figure_result(problem, offset_plan(problem))
    assert "infeasible, NOT SAFE" in fig._suptitle.get_text()
    # The straight, offset curves fly past v_max = 32 m/s mid-way: visible above the line.
    vel = axes_by_title(fig)["Velocity"]
    assert max(np.max(ln.get_ydata()) for ln in vel.get_lines()[:3]) > 32.0


def test_png_is_written_at_the_figure_size(tmp_path, case1):
    problem, result = case1
    out = plot_result(problem, result, tmp_path / "case1.png", dpi=50)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (800, 650)  # 16 x 13 inches at 50 dpi


def test_many_uavs_draw_the_closest_pair_over_grey_pairs():
    problem = circle_problem(6)
    axes = axes_by_title(figure_result(problem, offset_plan(problem, offset_m=300.0)))
    labels = [ln.get_label() for ln in axes["Distance between vehicles"].get_lines()]
    assert "each of 15 pairs" in labels and "closest pair" in labels
    assert sum(not lab.startswith("_") for lab in labels) == 3  # pairs, closest, E_d


def test_per_uav_limits_are_all_drawn():
    problem = load_scenario("case1")
    fast = replace(problem.uavs[1], vehicle=problem.uavs[1].vehicle.with_changes(v_max_mps=34.0))
    problem = Problem(uavs=(problem.uavs[0], fast, problem.uavs[2]))
    axes = axes_by_title(figure_result(problem, offset_plan(problem)))
    assert hlines(axes["Velocity"]) == [18.0, 32.0, 34.0]


def test_single_uav_has_no_pairs():
    problem = circle_problem(1)
    fig = figure_result(problem, offset_plan(problem))
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert texts.count("one UAV: no pairs") == 2


def test_refuses_results_it_cannot_draw():
    problem = load_scenario("case1")
    empty = PlanResult(SolveStatus.BUDGET_EXCEEDED, "budget", problem.ids, math.nan, (), 0, 0.0)
    with pytest.raises(InvalidInputError) as info:
        figure_result(problem, empty)
    assert info.value.field == "result" and info.value.value == "budget_exceeded"
    other = offset_plan(circle_problem(4))
    with pytest.raises(InvalidInputError) as info:
        figure_result(problem, other)
    assert info.value.field == "result.uav_ids"
    with pytest.raises(InvalidInputError):
        plot_result(problem, offset_plan(problem), "/nonexistent_dir/x.png")


def test_importing_the_cli_and_plot_modules_does_not_import_matplotlib():
    code = "import sys, bcbs_ros.plot, bcbs_ros.cli; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "False", out.stderr


def test_without_matplotlib_plotting_says_how_to_install_it(tmp_path):
    # sys.modules[name] = None makes the real import machinery refuse the package.
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from bcbs_ros.cli import main\n"
            f"sys.exit(main(['case1', '--plot', {str(tmp_path / 'x.png')!r}]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "pip install bcbs_ros[plot]" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "x.png").exists()
